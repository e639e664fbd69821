"""PGF (thesis ch. 5): bids from the predicted gain, the highest bid first, a local minimum bids too."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rtcjax.dynamics import make_batch_model
from rtcjax.fleet.solve import highest_gain
from rtcjax.fleet.warehouse import EventLog, WarehouseConfig, WarehouseError, resummarise, run_warehouse
from rtcjax.optim import step as S
from rtcjax.optim.planners import load
from rtcjax.predict.features import Dataset
from rtcjax.predict.model import ModelConfig
from rtcjax.predict.train import TrainConfig, train
from tests.optim.test_planner import WALLED, ticking


def test_the_allocator_serves_the_highest_bid_first():
    assert highest_gain([(0, 1.0, 5.0), (1, 0.5, 40.0), (2, 0.2, 5.0)]) == [1, 2, 0]


def _bids(gain_of_robot, threshold=1.0, ask_min=50):
    """Step two walled robots until one asks; the fake predictor gives row k (robot k: both are always ready
    together) the gain gain_of_robot[k]."""
    bm = make_batch_model([WALLED, WALLED])
    cfg = load("pgf", {"time_limit": 1e6, "bid_threshold": threshold, "ask_min_iterations": ask_min})
    fleet = S.Fleet.make(bm, cfg, "native", gain=lambda x: np.asarray([gain_of_robot[k] for k in range(len(x))]))
    fs = S.init(fleet, bm.initial_state(), [1, 2], 0)
    asks = []
    for _ in range(12):
        fs, eff = S.step(fleet, fs, ticking())
        asks += [e for e in eff if isinstance(e, S.Ask)]
        if asks:
            break
    return asks, fs


def test_a_robot_bids_when_its_gain_beats_the_threshold_and_not_below_it():
    asks, fs = _bids({0: 30.0, 1: 0.5})
    assert [(a.robot, a.reason) for a in asks] == [(0, "gain")] and asks[0].gain == pytest.approx(30.0)
    assert fs.robots.phase[1] == S.Phase.PLANNING
    none, _ = _bids({0: 0.5, 1: 0.9})
    assert none == []


def test_a_robot_at_a_local_minimum_bids_whatever_its_gain():
    asks, _ = _bids({0: -5.0, 1: -5.0}, ask_min=3)
    assert asks and all(a.reason == "local-minimum" for a in asks)


def test_pgf_needs_a_predictor():
    with pytest.raises(ValueError, match="needs a predictor"):
        S.Fleet.make(make_batch_model(WALLED), load("pgf"), "native")
    with pytest.raises(WarehouseError, match="needs --predictor"):
        WarehouseConfig(planner="pgf")


@pytest.mark.parametrize("queued", [False, True], ids=["waits", "plans-while-queued"])
def test_a_pgf_warehouse_runs_on_a_trained_predictor(tmp_path, queued):
    rng = np.random.default_rng(0)
    x = rng.uniform(0, 500, (400, 10))
    x[:, 0] = 10
    for kind, y in (("auto", x[:, 7] + 100.0), ("human", x[:, 7] - 100.0)):    # gain ≈ 200: every robot bids
        train(Dataset(x, y, np.arange(400) // 4), tmp_path / "pred", kind, ModelConfig(), TrainConfig(epochs=5, seed=0))
    cfg = WarehouseConfig(robots=2, orders=2, preset="heavy-corner", seed=0, planner="pgf", predictor=str(tmp_path / "pred"),
                          time_limit=6.0, backend="native", planning_clock_s=0.25, plan_while_queued=queued)
    s = run_warehouse(cfg, tmp_path / "w")
    assert s["orders"] == 2 and s["requests"] >= 1 and s["human_time_s"] > 0 and s["bids"] >= s["requests"]
    ev = EventLog.read(tmp_path / "w" / "events.jsonl")
    kinds = [e["type"] for e in ev]
    # every answered request was granted (a granted one may yet be withdrawn) and is one the summary counts
    assert kinds.count("answer") == s["requests"] and kinds.count("granted") >= s["requests"]
    # a window's verdict names its bid's iteration, and the robot's own at the close (later when it planned on)
    asked = {(e["order"], e["iteration"]) for e in ev if e["type"] == "request"}
    verdicts = [e for e in ev if e["type"] in ("granted", "refused")]
    assert verdicts and all((e["order"], e["iteration"]) in asked and e["close_iteration"] >= e["iteration"]
                            for e in verdicts)
    if queued:
        assert any(e["close_iteration"] > e["iteration"] for e in verdicts)
        # a summary written by an older reading of the log is re-derived from the events; measured keys are kept
        sfile = tmp_path / "w" / "summary.json"
        bad = {**s, "requests": s["bids"], "request_iteration_mean": -1.0}
        sfile.write_text(json.dumps(bad))
        old, new = resummarise(tmp_path / "w")
        assert old["requests"] == s["bids"] and json.loads(sfile.read_text())["requests"] == new["requests"]
        assert (new["requests"], new["request_iteration_mean"], new["wall_s_last_part"]) == (
            s["requests"], s["request_iteration_mean"], s["wall_s_last_part"])
    # the simulated planning clock: each batched call costs 0.25 s, whatever the machine's load
    for e in ev:
        if e["type"] == "outcome":
            assert e["planning_time_s"] / 0.25 == pytest.approx(round(e["planning_time_s"] / 0.25))
    with pytest.raises(WarehouseError, match="--predictor: .*meta.json missing"):
        run_warehouse(WarehouseConfig(**{**cfg.__dict__, "predictor": str(tmp_path / "nothing")}), tmp_path / "w2")
