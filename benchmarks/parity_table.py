"""Issue 10 §3's table from `benchmarks/gpu_scale.sh`'s parity stage: per scene set and backend, the scenes
solved, execution failures (a plan that failed in the world), other failures, and median iterations.

Usage: ``python benchmarks/parity_table.py DIR`` (DIR holds ``<preset>_<objects>_<backend>/`` folders of
``rtc solve --out``); prints markdown. Exit 0, or 2 when DIR holds no such folders.
"""

from __future__ import annotations

import json
import statistics
import sys
from collections import Counter
from pathlib import Path


def rows(root: Path) -> list[str]:
    out = ["| scenes | backend | solved | execution failures | other failures | median iterations | both solved, same iterations |",
           "|---|---|---:|---:|---:|---:|---:|"]
    runs: dict = {}
    for d in sorted(p for p in root.iterdir() if p.is_dir()):
        res = {f.stem: json.loads(f.read_text()) for f in d.glob("*.json") if f.name != "summary.json"}
        if res:
            pre, nob, be = d.name.split("_", 2)   # <preset>_<objects>_<backend>, or <preset>_<what>_<backend>
            runs[(f"{pre}, {nob} objects" if nob.isdigit() else f"{pre}, {nob}", be)] = res
    for (name, be), res in runs.items():
        other = next((r for (n2, b2), r in runs.items() if n2 == name and b2 != be), {})
        fails = Counter(r["failure"] for r in res.values() if not r["success"])
        same = sum(1 for k, r in res.items() if r["success"] and other.get(k, {}).get("success")
                   and r["iterations"] == other[k]["iterations"])
        its = statistics.median(r["iterations"] for r in res.values())
        out.append(f"| {name} | {be} | {sum(r['success'] for r in res.values())}/{len(res)} | {fails.get('execution', 0)} | "
                   f"{sum(fails.values()) - fails.get('execution', 0)} {dict(fails) if fails else ''} | {its:g} | {same} |")
    return out if runs else []


if __name__ == "__main__":
    table = rows(Path(sys.argv[1])) if len(sys.argv) == 2 and Path(sys.argv[1]).is_dir() else []
    if not table:
        print("usage: parity_table.py DIR (folders <preset>_<objects>_<backend>/ of rtc solve --out)", file=sys.stderr)
        sys.exit(2)
    print("\n".join(table))
