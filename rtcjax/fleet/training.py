"""`rtc train` end to end in one process: generate fleet data, build features, train both predictors, report.

Data: warehouse runs (`rtcjax.fleet.warehouse`) on fresh random ``ch5`` orders — autonomous
runs for φ_auto; for φ_human, runs of ``or-hitl-sampled`` where the simulated operator answers
at sampled iterations (probability ``sample_help`` each iteration) and at local minima, one
operator per robot (no queue: the data shows what help does) — written to
``DIR/data/auto`` and ``DIR/data/human`` (each resumable). The predictors go to ``DIR/auto`` and
``DIR/human`` (orbax checkpoints + meta.json), the report to ``DIR/report.json``,
``DIR/scatter.png`` (predicted vs actual on the validation problems) and ``DIR/learning.png``.

The generation may go in parts (``part_s``: a GPU call of at most 10 minutes). Each part's wall seconds are
appended to ``DIR/data/<kind>/parts.jsonl``; the report sums them per kind, and says so when a part was killed
before it could write its line (its wall is unknown: the sum is then a lower bound).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Callable

import numpy as np

from ..predict.features import build, split
from ..predict.model import ModelConfig
from ..predict.train import Predictor, TrainConfig, train

THESIS_RMSE = {"auto": 58.6, "human": 157.5}
MIN_START_S = 60.0   # wall s a kind needs to be worth starting in a call that already generated the other kind:
# the fleet's set-up alone took 40 s on an H100 (Session 39: a φ_human part begun with little of --part-s left
# set up, then paused with no order done)


class GenerationPaused(Exception):
    """``part_s`` ran out before the φ_``kind`` data were complete: ``done`` of ``total`` orders are kept, and
    the same call continues them."""

    def __init__(self, kind: str, done: int, total: int):
        super().__init__(f"{done} of {total} φ_{kind} orders generated")
        self.kind, self.done, self.total = kind, done, total


def _parts(events: list[dict]) -> int:
    return sum(e["type"] == "part" for e in events)


def _count(folder: Path, type_: str) -> int:
    """Events of ``type_`` in ``folder/events.jsonl`` (0: no log yet), counted without parsing the log."""
    f = Path(folder) / "events.jsonl"
    if not f.exists():
        return 0
    key = f'"type": "{type_}"'.encode()
    with open(f, "rb") as fh:
        return sum(key in line for line in fh)


def generate(out: Path, kind: str, orders: int, seed: int, robots: int = 16, time_limit: float = 60.0, backend: str = "auto",
             preset: str = "ch5", progress: Callable | None = None, planning_clock_s: float | None = None,
             sample_help: float = 0.1, part_s: float | None = None, hardware: dict | None = None,
             costs: str = "ch4") -> list[dict]:
    """The event log of a warehouse run producing φ_auto (``kind='auto'``) or φ_human data (in ``out/data/kind``).

    ``costs``: the planner's cost preset (`WarehouseConfig.costs`; the thesis's ch. 5 data: ch5).
    ``planning_clock_s``: simulated seconds per batched planning call (`warehouse.call_clock`; None: wall time).
    ``part_s``: stop after this many wall seconds (`GenerationPaused`; the next call continues).
    ``hardware``: the machine running this part (`rtcjax.bench.rollout.hardware`), logged with its wall: data
    continued on another machine (a GPU's, then trained on a laptop) keeps which machine each part cost.
    """
    from .warehouse import EventLog, WarehouseConfig, WarehouseStopped, run_warehouse

    folder = Path(out) / "data" / kind
    planner = "autonomous" if kind == "auto" else "or-hitl-sampled"
    human = kind != "auto"
    R = min(robots, orders)
    # φ_human: an operator per robot, so the data shows what help does, not how long a request queues
    cfg = WarehouseConfig(robots=R, orders=orders, preset=preset, seed=seed + (1 if human else 0), planner=planner,
                          operators=R if human else 1, time_limit=time_limit, backend=backend,
                          planning_clock_s=planning_clock_s, sample_help=sample_help if human else 0.1, costs=costs)
    resume = (folder / "config.json").exists()
    before = _count(folder, "part") if resume else 0
    summary, t = None, time.perf_counter()
    try:
        summary = run_warehouse(cfg, folder, resume=resume, progress=progress, part_s=part_s)
    except WarehouseStopped as e:
        summary = e.summary
        raise
    finally:
        wall = time.perf_counter() - t
        events = EventLog.read(folder / "events.jsonl") if (folder / "events.jsonl").exists() else []
        if _parts(events) > before:   # a part ran (a resume of finished data runs none)
            _log_part(folder, wall, summary, hardware)
    if not summary["complete"]:
        raise GenerationPaused(kind, summary["orders"], orders)
    return events


def _log_part(folder: Path, wall_s: float, summary: dict | None, hardware: dict | None = None) -> None:
    """Append a part's wall (s), what it finished and the machine it ran on to ``folder/parts.jsonl``."""
    line = {"wall_s": wall_s, "orders_in_part": None if summary is None else summary.get("orders_last_part"),
            "complete": None if summary is None else summary.get("complete"), "hardware": hardware}
    with open(folder / "parts.jsonl", "a") as f:
        f.write(json.dumps(line) + "\n")


def generation_walls(folder: Path, events: list[dict] | None = None) -> dict:
    """What the data in ``folder`` (``DIR/data/<kind>``) cost: its parts, how many logged their wall, their sum (s),
    and ``machines``: the distinct machines the timed parts logged (None for a part that logged none).

    ``events``: its event log, when the caller has read it already."""
    from .warehouse import EventLog

    folder = Path(folder)
    lines = [json.loads(x) for x in (folder / "parts.jsonl").read_text().splitlines() if x.strip()] \
        if (folder / "parts.jsonl").exists() else []
    if events is None:
        events = EventLog.read(folder / "events.jsonl")
    parts = _parts(events)
    machines = []
    for x in lines:
        if x.get("hardware") not in machines:
            machines.append(x.get("hardware"))
    return {"parts": parts, "timed_parts": len(lines), "wall_s": sum(x["wall_s"] for x in lines),
            "wall_s_is_lower_bound": len(lines) < parts,   # a killed part logged no wall
            "orders": sum(e["type"] == "outcome" for e in events), "machines": machines}


def plot_scatter(out: Path, models: dict, name: str = "scatter.png", split: str = "validation") -> None:
    """Predicted vs actual per model: ``models`` {kind: (predicted (M,), actual (M,), rmse)} → ``out/name``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(models), figsize=(5 * len(models), 4.4))
    for ax, (kind, (pred, actual, r)) in zip(np.atleast_1d(axes), models.items()):
        ax.scatter(actual, pred, s=6, alpha=0.5)
        lo, hi = float(min(actual.min(), pred.min())), float(max(actual.max(), pred.max()))
        ax.plot([lo, hi], [lo, hi], "k--", lw=0.8, label="perfect")
        ax.set_title(f"φ_{kind}: {split} RMSE {r:.1f} (thesis {THESIS_RMSE[kind]})")
        ax.set_xlabel("actual total cost 10 iterations later")
        ax.set_ylabel("predicted")
        ax.legend()
    fig.tight_layout()
    fig.savefig(out / name, dpi=110)
    plt.close(fig)


def plot_learning(out: Path, metas: dict, name: str = "learning.png") -> None:
    """Train and validation RMSE per epoch of each model's training report → ``out/name``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4))
    for kind, m in metas.items():
        h = np.asarray(m["history"])
        if len(h):
            ax.plot(h[:, 0], label=f"φ_{kind} train")
            ax.plot(h[:, 1], "--", label=f"φ_{kind} validation")
    ax.set_xlabel("epoch")
    ax.set_ylabel("RMSE (cost units)")
    ax.set_yscale("log")
    ax.legend()
    ax.set_title("Learning curves")
    fig.tight_layout()
    fig.savefig(out / name, dpi=110)
    plt.close(fig)


def run(out: Path, auto_orders: int, human_orders: int, epochs: int, seed: int, backend: str = "auto", robots: int = 16,
        time_limit: float = 60.0, gen_progress: Callable | None = None, epoch_progress: Callable | None = None,
        planning_clock_s: float | None = None, sample_help: float = 0.1, preset: str = "ch5",
        part_s: float | None = None, hardware: dict | None = None, costs: str = "ch4") -> dict:
    """Generate, train and evaluate in one process; returns the report (also ``out/report.json``).

    ``costs``: the cost preset the data's fleets plan with, recorded in both checkpoints (`predict.train.train`).
    ``part_s``: wall seconds for this call's data generation (both kinds together); when they run out first,
    `GenerationPaused` (the finished orders are kept, and the same call continues them). A kind not finished is
    not begun in a call that generated orders of the other kind already and has less than `MIN_START_S` left (its
    set-up would use the rest and pause with nothing done). Training is not bounded.
    ``hardware``: the machine, as the caller describes it (`rtcjax.bench.rollout.hardware`), for the report.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    data, logs = {}, {}
    t0 = time.perf_counter()
    worked = False   # whether this call generated orders already (then a kind needs MIN_START_S to begin)
    for kind, n in (("auto", auto_orders), ("human", human_orders)):
        left = None if part_s is None else part_s - (time.perf_counter() - t0)
        done = _count(out / "data" / kind, "outcome") if left is not None else 0   # only a part needs it
        if left is not None and done < n and (left <= 0 or (worked and left < MIN_START_S)):
            raise GenerationPaused(kind, done, n)
        events = generate(out, kind, n, seed, robots, time_limit, backend, preset,
                          progress=None if gen_progress is None else (lambda c, kind=kind: gen_progress(kind, c)),
                          planning_clock_s=planning_clock_s, sample_help=sample_help,
                          part_s=None if left is None else max(left, 1e-3), hardware=hardware, costs=costs)
        logs[kind] = events
        worked = worked or sum(e["type"] == "outcome" for e in events) > done
        data[kind] = build([events], human=(kind == "human"))
    metas, scatter, train_s = {}, {}, {}
    for kind, ds in data.items():
        mc = ModelConfig(dropout=0.1 if kind == "human" else 0.0)
        tc = TrainConfig(epochs=epochs, seed=seed)
        t = time.perf_counter()
        metas[kind] = train(ds, out, kind, mc, tc,
                            progress=None if epoch_progress is None else (lambda e, a, b, kind=kind: epoch_progress(kind, e, a, b)),
                            costs=costs)
        train_s[kind] = time.perf_counter() - t
        p = Predictor(out / kind)
        _, va = split(ds, tc.val_fraction, tc.seed)
        scatter[kind] = (p(va.x), va.y, metas[kind]["rmse_val"])
    plot_scatter(out, scatter)
    plot_learning(out, metas)
    report = {
        "rmse_auto": metas["auto"]["rmse_val"], "rmse_human": metas["human"]["rmse_val"],
        "thesis_rmse": THESIS_RMSE, "rows": {k: m["rows"] for k, m in metas.items()},
        "epochs_run": {k: m["epochs_run"] for k, m in metas.items()},
        "orders": {"auto": auto_orders, "human": human_orders}, "seed": seed,
        "operator": "simulated (the φ_human data's help came from the simulated operator, at sampled iterations "
                    "and local minima)",
        "planning_clock_s": planning_clock_s, "sample_help": sample_help, "preset": preset, "costs": costs,
        # wall s the data cost, summed over the generation's parts (each with its own set-up and compiles)
        "generation": {k: generation_walls(out / "data" / k, logs[k]) for k in data},
        "training_wall_s": train_s,   # this call's (a resumed training: its remaining epochs only)
        "hardware": hardware,
    }
    tmp = out / ".report.json.tmp"
    tmp.write_text(json.dumps(report, indent=1))
    os.replace(tmp, out / "report.json")
    return report


__all__ = ["GenerationPaused", "generate", "generation_walls", "run", "plot_scatter", "plot_learning", "THESIS_RMSE"]
