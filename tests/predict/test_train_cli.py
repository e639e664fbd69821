"""`rtc train` refuses bad input with one line and exit 2, writing nothing."""

from __future__ import annotations

import pytest

from tests.test_cli import rtc


@pytest.mark.parametrize("args, message", [
    (["--generate-auto", "0"], "--generate-auto must be at least 1"),
    (["--planning-clock", "0"], "--planning-clock must be a positive number"),
    (["--sample-help", "1.5"], "--sample-help must be a probability"),
    (["--preset", "attic"], "--preset must be one of"),
    (["--part-s", "0"], "--part-s must be a positive number"),
])
def test_train_bad_inputs_exit_2_with_one_line(tmp_path, args, message):
    r = rtc("train", "--out", tmp_path / "ckpt", *args, cwd=tmp_path)
    assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "ckpt").exists()
