"""A tiny warehouse sweep (2 planners × fleets of 1 and 2 robots, 3 orders each, native), run once per session."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.test_cli import ok, rtc

SPEC = """
kind = "warehouse"
name = "tiny"
backend = "native"

[grid]
planners = ["autonomous", "or-hitl-adaptive"]
robots = [1, 2]
orders = 3
seeds = 0
time_limits = 60
"""


def cell_outcomes(result: dict) -> list[tuple]:
    """What of a cell's orders is fixed by its seed (not its wall times): order, success, failure, iterations."""
    return [(o["order"], o["success"], o["failure"], o["iterations"]) for o in result["orders"]]


def results(out: Path) -> dict[str, dict]:
    return {p.parent.name: json.loads(p.read_text()) for p in (out / "cells").glob("*/result.json")}


@pytest.fixture(scope="session")
def tiny_sweep(tmp_path_factory):
    """The uninterrupted sweep, on a local pool of 2 processes; returns (folder, its stdout)."""
    root = tmp_path_factory.mktemp("sweep")
    (root / "tiny.toml").write_text(SPEC)
    r = ok(rtc("sweep", "tiny.toml", "--out", "sw", "--workers", "2", cwd=root, timeout=600))
    return root / "sw", r.stdout
