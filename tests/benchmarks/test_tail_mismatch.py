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


def _variant(path: Path, conditions: dict[str, dict[int, tuple[bool, int, int]]]) -> str:
    """A --json file of hand-written robots: {condition: {seed: (success, iterations, restarts)}}."""
    path.write_text(json.dumps({"conditions": {c: {"per_robot": {str(s): {"success": ok, "iterations": it, "restarts": rs,
                                                                         "failure": None if ok else "optimisation"}
                                                                for s, (ok, it, rs) in per.items()}}
                                               for c, per in conditions.items()}}))
    return str(path)


def test_planner_variants_are_compared_robot_by_robot_with_the_reference(tmp_path):
    ref = _variant(tmp_path / "a.json", {"exact": {1: (True, 2, 0), 2: (False, 100, 9), 3: (True, 25, 2)},
                                         "noise=0.02": {1: (False, 100, 8), 2: (False, 100, 9), 3: (True, 3, 0)}})
    new = _variant(tmp_path / "b.json", {"exact": {1: (True, 2, 0), 2: (True, 40, 3), 3: (False, 100, 10)},
                                         "noise=0.02": {1: (True, 30, 3), 2: (True, 22, 2), 3: (True, 3, 0)}})
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert tail_mismatch.compare([f"thesis={ref}", f"fresh={new}"]) == 0
    rows = {tuple(c.strip() for c in r.split("|")[1:3]): [c.strip() for c in r.split("|")[3:-1]]
            for r in out.getvalue().splitlines() if r.startswith("| ") and not r.startswith("| World")}
    assert rows[("exact", "thesis")] == ["2/3", "1", "2", "127", "11", "—"]
    assert rows[("exact", "fresh")] == ["2/3", "1", "2", "142", "13", "1 : 1 (1.000)"]
    assert rows[("noise=0.02", "fresh")] == ["3/3", "0", "2", "55", "5", "2 : 0 (0.500)"]
    assert rows[("all", "fresh")] == ["5/6", "1", "4", "197", "18", "3 : 1 (0.625)"]
    assert rows[("all", "thesis")][:2] == ["3/6", "3"]


def test_variants_of_other_scenes_are_refused(tmp_path):
    import pytest

    ref = _variant(tmp_path / "a.json", {"exact": {1: (True, 2, 0)}})
    new = _variant(tmp_path / "b.json", {"exact": {2: (True, 2, 0)}})
    with pytest.raises(SystemExit, match="planned other scenes"):
        tail_mismatch.compare([f"a={ref}", f"b={new}"])
