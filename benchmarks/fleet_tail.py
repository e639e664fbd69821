#!/usr/bin/env python3
"""How a planning fleet's robots finish over wall time: one curve per run, from `rtc bench plan --out` JSON
(its fleet rows' ``per_robot``) or from a log holding the fleet's progress bar (``R=N fleet: … n/N [mm:ss<``).

  python benchmarks/fleet_tail.py --out tail.png mjx-warp=plan_fleet_mjx-warp.json native=plan_fleet_native.log

A fleet's wall is its slowest robot's: the curve shows how much of it is the tail (robots that replan to their
time limit). Unsolved robots from JSON are marked ×. Exit status: 0 written, 2 an input that holds no fleet.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

BAR = re.compile(r"R=\s*(\d+) fleet:.*?(\d+)/(\d+) \[(?:(\d+):)?(\d+):(\d+)<")


def from_log(text: str) -> tuple[int, list[tuple[float, int]]]:
    """(R, [(s, robots done)]) from a tqdm bar's updates in ``text`` (its clock starts with the fleet's bar)."""
    pts, total = [], 0
    for line in text.replace("\r", "\n").splitlines():
        m = BAR.search(line)
        if m:
            total = int(m[3])
            pts.append((int(m[4] or 0) * 3600 + int(m[5]) * 60 + int(m[6]), int(m[2])))
    return total, pts


def from_json(data: dict) -> tuple[int, list[tuple[float, int]], list[float]]:
    """(R, [(s, robots done)], [s of each unsolved robot's finish]) from the first fleet row with ``per_robot``."""
    for row in data.get("rows", []):
        if row.get("mode") == "fleet" and row.get("per_robot"):
            done = sorted(r["done_s"] for r in row["per_robot"] if r["done_s"] is not None)
            failed = sorted(r["done_s"] for r in row["per_robot"] if not r["success"] and r["done_s"] is not None)
            return row["robots"], [(t, i + 1) for i, t in enumerate(done)], failed
    return 0, [], []


def load(path: Path):
    text = path.read_text()
    if path.suffix == ".json":
        return from_json(json.loads(text))
    return (*from_log(text), [])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", help="NAME=PATH (a plan JSON or a log with the fleet's progress bar)")
    ap.add_argument("--out", type=Path, required=True, help="PNG to write")
    ap.add_argument("--limit", type=float, default=60.0, help="the robots' time limit, s (a dashed line)")
    ap.add_argument("--title", default="", help="what the fleets were (e.g. '1 024 ch4 problems, one H100 host')")
    a = ap.parse_args(argv)
    curves = {}
    for spec in a.runs:
        name, _, p = spec.partition("=")
        if not p:
            name, p = Path(spec).stem, spec
        R, pts, failed = load(Path(p))
        if not pts:
            print(f"fleet_tail: error: {p} holds no fleet (no per_robot row, no progress bar)", file=sys.stderr)
            return 2
        curves[name] = (R, pts, failed)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    for name, (R, pts, failed) in curves.items():
        t, n = zip(*pts)
        pct = [100.0 * k / R for k in n]
        (line,) = ax.step(t, pct, where="post", label=f"{name}: {n[-1]}/{R} done by {t[-1]:.0f} s")
        for share in (50, 90):
            hit = next((ti for ti, p in zip(t, pct) if p >= share), None)
            if hit is not None:
                ax.plot([hit], [share], "o", color=line.get_color(), ms=4)
                ax.annotate(f"{share} % at {hit:.0f} s", (hit, share), textcoords="offset points", xytext=(6, -12),
                            fontsize=8, color=line.get_color())
        if failed:
            ax.plot(failed, [100.0 * (sum(ti <= f for ti in t)) / R for f in failed], "x", color=line.get_color(),
                    label=f"{name}: not solved ({len(failed)})")
    ax.axvline(a.limit, ls="--", c="gray", lw=0.8, label=f"time limit {a.limit:.0f} s")
    ax.set_xlabel("wall s since the fleet's start (set-up included)")
    ax.set_ylabel("robots done, solved or not (%)")
    ax.set_ylim(0, 101)
    ax.set_title(a.title or "Robots of one planning fleet done over wall time")
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(a.out, dpi=110)
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
