"""`rtc train` end to end in one process (the issue's contract): the batched fleet generates the data, both
predictors train and checkpoint, `report.json` comes out, and `rtc warehouse --planner pgf --predictor DIR` runs
on them. The data depend on the seed alone under the default simulated planning clock.

Small on purpose: 2 robots, `heavy-corner` (the shape `tests/fleet/test_pgf.py` compiles), 5 s orders."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from rtcjax.cli import app
from rtcjax.fleet.training import generate
from rtcjax.fleet.warehouse import EventLog
from rtcjax.predict.train import Gain, Predictor

ORDERS, SEED, ROBOTS, LIMIT_S, PRESET = 3, 3, 2, 5.0, "heavy-corner"
ARGS = ["--generate-auto", str(ORDERS), "--generate-human", str(ORDERS), "--epochs", "4", "--robots", str(ROBOTS),
        "--time-limit", str(LIMIT_S), "--preset", PRESET, "--sample-help", "1.0", "--backend", "native", "--seed", str(SEED)]


def _costs(events):
    return sorted((e["order"], e["iteration"], round(float(e["total"]), 6)) for e in events if e["type"] == "iteration")


def test_rtc_train_generates_trains_reports_and_pgf_runs_on_it(tmp_path):
    out = tmp_path / "ckpt"
    r = CliRunner().invoke(app, ["train", *ARGS, "--out", str(out)])
    assert r.exit_code == 0, r.output
    rep = json.loads((out / "report.json").read_text())
    assert math.isfinite(rep["rmse_auto"]) and math.isfinite(rep["rmse_human"])
    assert all(rep["rows"][k]["train"] > 0 and rep["rows"][k]["validation"] > 0 for k in ("auto", "human"))
    assert rep["planning_clock_s"] == 0.2 and rep["operator"].startswith("simulated")
    for f in ("scatter.png", "learning.png", "auto/meta.json", "human/meta.json"):
        assert (out / f).stat().st_size > 0, f
    x = np.asarray([[10] + [50.0, 0.0, 10.0] * 3])
    assert np.isfinite(Predictor(out / "auto")(x)).all() and np.isfinite(Gain(out)(x)).all()

    # the seed alone decides the data: a second generation of the φ_auto orders, on a machine as loaded as it
    # happens to be, plans the same iterations with the same costs
    again = generate(tmp_path / "again", "auto", ORDERS, SEED, robots=ROBOTS, time_limit=LIMIT_S, backend="native",
                     preset=PRESET, planning_clock_s=rep["planning_clock_s"])
    first = EventLog.read(out / "data" / "auto" / "events.jsonl")
    assert _costs(again) == _costs(first) and len(_costs(first)) > 0

    w = tmp_path / "pgf"
    r = CliRunner().invoke(app, ["warehouse", "--robots", "2", "--orders", "2", "--preset", PRESET, "--seed", "0",
                                 "--planner", "pgf", "--predictor", str(out), "--operator", "simulated",
                                 "--time-limit", "5", "--planning-clock", "0.25", "--backend", "native", "--out", str(w)])
    assert r.exit_code == 0, r.output
    s = json.loads((w / "summary.json").read_text())
    assert s["orders"] == 2 and "rohe" in s


def test_rtc_train_stopped_by_an_error_in_generation_says_so_and_exits_4(tmp_path, monkeypatch):
    """An error part-way through the fleet's data generation (a GPU fault) is one line and exit 4, not a traceback:
    the warehouse summarised what it finished, and the same command continues it."""
    from rtcjax.fleet import training
    from rtcjax.fleet.warehouse import WarehouseStopped

    def stopped(*a, **k):
        raise WarehouseStopped({"orders": 2, "stopped_by": "RuntimeError: capturing stream has unjoined work"})

    monkeypatch.setattr(training, "run", stopped)
    r = CliRunner().invoke(app, ["train", *ARGS, "--out", str(tmp_path / "ckpt")])
    assert r.exit_code == 4, r.output
    assert "stopped after 2 orders: RuntimeError: capturing stream has unjoined work" in r.output
    assert "same command" in r.output and "Traceback" not in r.output


def test_rtc_train_in_parts_exits_3_continues_and_reports_what_the_data_cost(tmp_path, monkeypatch):
    """`--part-s` ends the generation at the end of a fleet step (exit 3, nothing trained); the same command
    continues it. The report sums each kind's parts' wall, and says when a part left no wall (killed)."""
    from rtcjax.fleet.training import generation_walls

    out = tmp_path / "ckpt"
    r = CliRunner().invoke(app, ["train", *ARGS, "--part-s", "0.01", "--out", str(out)])
    assert r.exit_code == 3, r.output
    assert "paused by --part-s after" in r.output and f"of {ORDERS} φ_auto orders" in r.output
    assert "same command" in r.output and "Traceback" not in r.output
    # on a line of its own, not after the progress bar's last update
    assert any(x.startswith("rtc: data generation paused") for x in r.output.replace("\r", "\n").splitlines())
    assert not (out / "report.json").exists() and not (out / "data" / "human").exists()
    first = [json.loads(x) for x in (out / "data" / "auto" / "parts.jsonl").read_text().splitlines()]
    assert len(first) == 1 and first[0]["complete"] is False and first[0]["wall_s"] > 0
    assert first[0]["hardware"]["cores"] >= 1   # each part logs the machine it ran on

    # a call that finishes φ_auto with less than MIN_START_S left does not begin φ_human (its set-up would use
    # the rest and pause with nothing done): it pauses before it, and φ_human has no part yet
    from rtcjax.bench.rollout import hardware
    from rtcjax.fleet import training
    monkeypatch.setattr(training, "MIN_START_S", 1e9)
    with pytest.raises(training.GenerationPaused) as e:
        training.run(out, ORDERS, ORDERS, 4, SEED, "native", ROBOTS, LIMIT_S, planning_clock_s=0.2, sample_help=1.0,
                     preset=PRESET, part_s=1e8, hardware=hardware())
    assert (e.value.kind, e.value.done) == ("human", 0) and not (out / "data" / "human").exists()
    assert training._count(out / "data" / "auto", "outcome") == ORDERS
    monkeypatch.undo()

    r = CliRunner().invoke(app, ["train", *ARGS, "--out", str(out)])
    assert r.exit_code == 0, r.output
    g = json.loads((out / "report.json").read_text())["generation"]
    assert (g["auto"]["parts"], g["auto"]["timed_parts"], g["auto"]["orders"]) == (2, 2, ORDERS)
    assert (g["human"]["parts"], g["human"]["orders"]) == (1, ORDERS) and not g["auto"]["wall_s_is_lower_bound"]
    assert g["auto"]["wall_s"] > first[0]["wall_s"] and "φ_auto 3 orders in" in r.output
    rep = json.loads((out / "report.json").read_text())
    assert rep["training_wall_s"]["auto"] > 0 and rep["hardware"]["cores"] >= 1
    assert g["auto"]["machines"] == [rep["hardware"]]   # both parts ran here: one machine

    # a part killed before it could log its wall: the sum is then a lower bound, and says so
    lines = (out / "data" / "auto" / "parts.jsonl").read_text().splitlines()
    (out / "data" / "auto" / "parts.jsonl").write_text(lines[1] + "\n")
    w = generation_walls(out / "data" / "auto")
    assert (w["parts"], w["timed_parts"], w["wall_s_is_lower_bound"]) == (2, 1, True)
    # a part line from before parts logged their machine: an unknown machine beside the known one
    old = json.loads(lines[0])
    old.pop("hardware")
    (out / "data" / "auto" / "parts.jsonl").write_text(json.dumps(old) + "\n" + lines[1] + "\n")
    assert generation_walls(out / "data" / "auto")["machines"] == [None, rep["hardware"]]
