"""The device scripts' set-up (benchmarks/gpu_env.sh) refuses an incomplete stash with one line and exit 2, before
installing anything (the device machine's time is scarce: a call that cannot run must say why at once)."""

from __future__ import annotations

import subprocess
from pathlib import Path

ENV = Path(__file__).resolve().parents[2] / "benchmarks" / "gpu_env.sh"


def _setup(tmp_path, parts, wheels=(), nparts=None):
    wst = tmp_path / "wst"
    wst.mkdir()
    for i in parts:
        (wst / f"part{i:02d}").write_bytes(b"x")
    for w in wheels:
        (wst / w).write_bytes(b"x")
    if nparts is not None:
        (wst / "nparts").write_text(f"{nparts}\n")
    r = subprocess.run(["bash", str(ENV)], cwd=tmp_path, capture_output=True, text=True, timeout=60,
                       env={"PATH": "/usr/bin:/bin", "WSTASH": str(wst), "OUT": str(tmp_path / "out")})
    return r, tmp_path / "site"


def test_a_missing_warp_part_is_named_before_anything_is_installed(tmp_path):
    r, _ = _setup(tmp_path, parts=[0, 1, 3], nparts=4, wheels=["mujoco-4.0.1-py3-none-any.whl"])
    assert r.returncode == 2
    assert "warp part 2 of 4 missing" in r.stdout + r.stderr


def test_without_a_parts_count_the_three_parts_of_the_old_layout_are_required(tmp_path):
    r, _ = _setup(tmp_path, parts=[0, 1])
    assert r.returncode == 2 and "warp part 2 of 3 missing" in r.stdout + r.stderr


def test_a_stash_without_wheels_says_so(tmp_path):
    r, _ = _setup(tmp_path, parts=[0, 1], nparts=2)
    assert r.returncode == 2 and "no MuJoCo wheels" in r.stdout + r.stderr
