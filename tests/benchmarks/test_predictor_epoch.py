"""benchmarks/predictor_epoch.py: seconds an epoch, `train` beside the per-batch loop, and its bad inputs."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "predictor_epoch.py"


def _run(*args):
    return subprocess.run([sys.executable, str(SCRIPT), *map(str, args)], capture_output=True, text=True, timeout=300)


def test_both_variants_time_every_epoch_on_the_same_rows(tmp_path):
    rng = np.random.default_rng(0)
    x = rng.uniform(0, 1, (260, 10))
    np.savez_compressed(tmp_path / "rows.npz", x=x, y=100 * x[:, 7] + 5, groups=np.arange(260) // 4)
    p = _run("--npz", tmp_path / "rows.npz", "--epochs", 2, "--out", tmp_path / "e.json")
    assert p.returncode == 0, p.stderr
    assert "| train: one device call an epoch" in p.stdout and "| plain loop: one call a batch" in p.stdout
    r = json.loads((tmp_path / "e.json").read_text())
    assert len(r["train_epoch_s"]) == len(r["loop_epoch_s"]) == 2 and min(r["loop_epoch_s"]) > 0
    assert r["rows"] == 260 and 0 < r["trained_rows"] < 260   # the loop trains on train's split, not all rows


def test_a_missing_or_malformed_input_is_one_line_and_exit_2(tmp_path):
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    np.savez(tmp_path / "narrow.npz", x=np.zeros((5, 3)), y=np.zeros(5), groups=np.zeros(5))
    for args in (["--npz", tmp_path / "bad.npz"], ["--npz", tmp_path / "narrow.npz"], ["--events", tmp_path / "none"],
                 []):
        p = _run(*args)
        assert p.returncode == 2 and p.stderr.startswith("predictor_epoch: ") and "Traceback" not in p.stderr, (args, p.stderr)
