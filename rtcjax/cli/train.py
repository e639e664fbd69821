"""`rtc train`: generate fleet data, train φ_auto and φ_human, and evaluate them, in one process.

Exit status: 0 trained (report.json written), 2 bad input or a damaged DIR (one line), 3 ``--part-s`` ended the
data generation before it was complete (the finished orders are kept, and the same command continues it), 4 an
error stopped the data generation part-way (one line; the finished orders are kept, and the same command
continues it).
"""

from __future__ import annotations

import sys
from pathlib import Path

import typer

from .common import _check_backend, _fail


def train_cmd(
    generate_auto: int = typer.Option(200, help="ch5 orders run autonomously for φ_auto (thesis: 4000)"),
    generate_human: int = typer.Option(100, help="ch5 orders where the simulated operator answers at sampled iterations, for φ_human (thesis: 1500)"),
    epochs: int = typer.Option(200, help="training epochs at most (early stopping on the validation RMSE)"),
    seed: int = typer.Option(0, help="seed of the orders, the split, the parameters and the batches (≥ 0)"),
    robots: int = typer.Option(16, help="robots of the generating fleets"),
    time_limit: float = typer.Option(60.0, help="seconds per generated order"),
    planning_clock: float = typer.Option(0.2, help="simulated seconds charged per batched planning call, so that the data "
                                         "depend on the seed alone, not on this machine's load"),
    wall_clock: bool = typer.Option(False, "--wall-clock", help="charge measured wall time instead of --planning-clock "
                                    "(the data then depend on the machine and its load)"),
    sample_help: float = typer.Option(0.1, help="φ_human runs: probability that the operator is asked at each iteration"),
    backend: str = typer.Option("auto", help="auto, native, mjx or mjx-warp"),
    preset: str = typer.Option("ch5", help="scene preset of the generated orders (ch5 as the thesis; heavy, … where help matters more)"),
    costs: str = typer.Option("ch4", help="the fleets' cost weights: ch4, or ch5 (thesis ch. 5: w_g 4000, 40 N, the "
                              "blocker term c_b; its feasibility test, total ≤ 20, is rarely met with this gripper: benchmarks/RESULTS.md "
                              "Session 45); a warehouse using the predictor must plan with the same"),
    part_s: float = typer.Option(None, "--part-s", help="stop the data generation after this many wall seconds (exit 3); "
                                 "the same command continues it"),
    out: Path = typer.Option(..., "--out", help="folder: data/, auto/, human/ (orbax checkpoints), report.json, *.png"),
):
    """Generate data with the batched fleet, train both predictors (flax, optax), checkpoint them (orbax), report RMSE."""
    from tqdm import tqdm

    from ..bench.rollout import hardware
    from ..fleet.training import GenerationPaused, run
    from ..fleet.warehouse import WarehouseError, WarehouseStopped
    from ..predict.train import PredictorError

    _check_backend(backend)
    for name, v in (("--generate-auto", generate_auto), ("--generate-human", generate_human), ("--epochs", epochs),
                    ("--robots", robots)):
        if v < 1:
            _fail(f"{name} must be at least 1, got {v}")
    from ..scene.random import PRESETS

    if preset not in PRESETS:
        _fail(f"--preset must be one of {', '.join(PRESETS)}, got {preset!r}")
    from ..optim.costs import COST_PRESETS

    if costs not in COST_PRESETS:
        _fail(f"--costs must be one of {', '.join(COST_PRESETS)}, got {costs!r}")
    if seed < 0:
        _fail(f"--seed must be a non-negative integer, got {seed}")
    if not (0 < planning_clock < float("inf")):
        _fail(f"--planning-clock must be a positive number of seconds, got {planning_clock}")
    if not 0.0 <= sample_help <= 1.0:
        _fail(f"--sample-help must be a probability in [0, 1], got {sample_help}")
    if not (time_limit > 0 and time_limit < float("inf")):
        _fail(f"--time-limit must be a positive number of seconds, got {time_limit}")
    if part_s is not None and not (part_s > 0 and part_s < float("inf")):
        _fail(f"--part-s must be a positive number of seconds, got {part_s}")
    bars: dict = {}

    def gen(kind, c):
        b = bars.setdefault(kind, tqdm(total=c["total"], desc=f"generating φ_{kind} orders", unit="order", file=sys.stderr))
        b.n = c["orders"]
        b.refresh()

    def ep(kind, e, a, v):
        b = bars.setdefault(f"ep-{kind}", tqdm(total=epochs, desc=f"training φ_{kind}", unit="epoch", file=sys.stderr))
        b.n = e + 1
        b.set_postfix(val_rmse=f"{v:.1f}")
        b.refresh()

    try:
        try:
            r = run(out, generate_auto, generate_human, epochs, seed, backend, robots, time_limit, gen, ep,
                    planning_clock_s=None if wall_clock else planning_clock, sample_help=sample_help, preset=preset,
                    part_s=part_s, hardware=hardware(), costs=costs)
        finally:   # the bars end their lines before any message below
            for b in bars.values():
                b.close()
    except (PredictorError, WarehouseError) as e:
        _fail(str(e))
    except WarehouseStopped as e:
        typer.echo(f"rtc: error: data generation stopped after {e.summary['orders']} orders: {e}; the finished orders "
                   "are kept: run the same command again to continue", err=True)
        raise typer.Exit(4)
    except GenerationPaused as e:
        typer.echo(f"rtc: data generation paused by --part-s after {e.done} of {e.total} φ_{e.kind} orders; the finished "
                   "orders are kept: run the same command again to continue", err=True)
        raise typer.Exit(3)
    typer.echo(f"φ_auto validation RMSE {r['rmse_auto']:.1f} (thesis 58.6), φ_human {r['rmse_human']:.1f} (thesis 157.5); "
               f"rows {r['rows']}; wrote {out}/report.json, scatter.png, learning.png")
    g = r["generation"]
    typer.echo("data generation: " + ", ".join(
        f"φ_{k} {v['orders']} orders in {'≥ ' if v['wall_s_is_lower_bound'] else ''}{v['wall_s']:.1f} wall s "
        f"({v['parts']} part{'s' if v['parts'] != 1 else ''})" for k, v in g.items()))
