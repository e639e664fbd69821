"""benchmarks/tail_mismatch.py: the tail by planner seed, from hand-written per-robot results beside Session 42's fleets."""

from __future__ import annotations

import contextlib
import importlib.util
import io
import json
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "tail_mismatch.py"
_spec = importlib.util.spec_from_file_location("tail_mismatch", SCRIPT)
tail_mismatch = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(tail_mismatch)


def _write(folder: Path, seed: int, lo: int, hi: int, slow: set[int]) -> None:
    per = {str(s): {"success": s != 7, "failure": None if s != 7 else "optimisation", "iterations": 30 if s in slow else 2}
           for s in range(lo, hi + 1)}
    (folder / f"seed{seed}_{lo}-{hi}.json").write_text(json.dumps({"conditions": {"exact": {"per_robot": per}}}))


def test_a_seed_covering_every_scene_is_counted_and_compared_with_each_run(tmp_path):
    gpu_only, native_only, both, nat, wrp = tail_mismatch.tails()
    assert len(nat) == len(wrp) == 1024 and len(gpu_only) == 18 and len(native_only) == 5 and len(both) == 14
    native_tail = sorted(set(native_only) | set(both))
    mine = {native_tail[0], native_tail[1], 7, 900}          # two of native seed 0's tail, a failure, one more
    _write(tmp_path, 5, 0, 511, {s for s in mine if s < 512})
    _write(tmp_path, 5, 512, 1023, {s for s in mine if s >= 512})
    _write(tmp_path, 6, 0, 511, set())                        # a seed that covers half the scenes is left out
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert tail_mismatch.seeds_table(tmp_path) == 0
    rows = [r for r in out.getvalue().splitlines() if r.startswith("| #")]
    assert len(rows) == 3 and "seed 6" not in out.getvalue()
    cells = [c.strip() for c in rows[2].split("|")[1:-1]]
    assert cells[0] == "#3 native, seed 5 (this CPU, exact World)" and cells[1] == "1023/1024" and cells[2] == "4"
    shared_native = len(mine & set(native_tail))
    assert cells[4] == f"{shared_native} / {len(mine & (set(gpu_only) | set(both)))} / 4"
    assert [c.strip() for c in rows[0].split("|")[1:-1]][2] == "19"   # Session 42's native tail, as RESULTS.md says
