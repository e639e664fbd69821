"""`rtc train` end to end in one process: generate fleet data, build features, train both predictors, report.

Data: warehouse runs (`rtcjax.fleet.warehouse`) on fresh random ``ch5`` orders — autonomous
runs for φ_auto; for φ_human, runs of ``or-hitl-sampled`` where the simulated operator answers
at sampled iterations (probability ``sample_help`` each iteration) and at local minima, one
operator per robot (no queue: the data shows what help does) — written to
``DIR/data/auto`` and ``DIR/data/human`` (each resumable). The predictors go to ``DIR/auto`` and
``DIR/human`` (orbax checkpoints + meta.json), the report to ``DIR/report.json``,
``DIR/scatter.png`` (predicted vs actual on the validation problems) and ``DIR/learning.png``.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Callable

import numpy as np

from ..predict.features import build, split
from ..predict.model import ModelConfig
from ..predict.train import Predictor, TrainConfig, train

THESIS_RMSE = {"auto": 58.6, "human": 157.5}


def generate(out: Path, kind: str, orders: int, seed: int, robots: int = 16, time_limit: float = 60.0, backend: str = "auto",
             preset: str = "ch5", progress: Callable | None = None, planning_clock_s: float | None = None,
             sample_help: float = 0.1) -> list[dict]:
    """The event log of a warehouse run producing φ_auto (``kind='auto'``) or φ_human data (in ``out/data/kind``).

    ``planning_clock_s``: simulated seconds per batched planning call (`warehouse.call_clock`; None: wall time).
    """
    from .warehouse import EventLog, WarehouseConfig, run_warehouse

    folder = Path(out) / "data" / kind
    planner = "autonomous" if kind == "auto" else "or-hitl-sampled"
    human = kind != "auto"
    R = min(robots, orders)
    # φ_human: an operator per robot, so the data shows what help does, not how long a request queues
    cfg = WarehouseConfig(robots=R, orders=orders, preset=preset, seed=seed + (1 if human else 0), planner=planner,
                          operators=R if human else 1, time_limit=time_limit, backend=backend,
                          planning_clock_s=planning_clock_s, sample_help=sample_help if human else 0.1)
    run_warehouse(cfg, folder, resume=(folder / "config.json").exists(), progress=progress)
    return EventLog.read(folder / "events.jsonl")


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
        planning_clock_s: float | None = None, sample_help: float = 0.1, preset: str = "ch5") -> dict:
    """Generate, train and evaluate in one process; returns the report (also ``out/report.json``)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    data = {}
    for kind, n in (("auto", auto_orders), ("human", human_orders)):
        events = generate(out, kind, n, seed, robots, time_limit, backend, preset,
                          progress=None if gen_progress is None else (lambda c, kind=kind: gen_progress(kind, c)),
                          planning_clock_s=planning_clock_s, sample_help=sample_help)
        data[kind] = build([events], human=(kind == "human"))
    metas, scatter = {}, {}
    for kind, ds in data.items():
        mc = ModelConfig(dropout=0.1 if kind == "human" else 0.0)
        tc = TrainConfig(epochs=epochs, seed=seed)
        metas[kind] = train(ds, out, kind, mc, tc,
                            progress=None if epoch_progress is None else (lambda e, a, b, kind=kind: epoch_progress(kind, e, a, b)))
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
        "planning_clock_s": planning_clock_s, "sample_help": sample_help, "preset": preset,
    }
    tmp = out / ".report.json.tmp"
    tmp.write_text(json.dumps(report, indent=1))
    os.replace(tmp, out / "report.json")
    return report


__all__ = ["generate", "run", "plot_scatter", "plot_learning", "THESIS_RMSE"]
