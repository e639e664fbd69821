"""`rtc warehouse`: a fleet of robots fulfilling orders with simulated operators; report in the run folder.

Exit status: 0 when the run ends (whatever its successes), 2 bad input (nothing run, nothing overwritten),
3 when ``--part-s`` stopped it before every order was finished (``--resume`` continues it), 4 when an error
stopped it part-way (a GPU fault, an engine error: one line names it; the finished orders are summarised in the
run folder and ``--resume`` continues it).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import typer

from .common import _check_backend, _fail, _serve_console
from .solve import parse_mismatch


def warehouse_cmd(
    robots: int = typer.Option(6, help="robots R in the fleet"),
    orders: int = typer.Option(50, help="orders N (at least R); a robot that finishes one takes the next"),
    preset: str = typer.Option("ch4", help="scene preset of the orders: order i is preset's scene for seed (seed, i)"),
    seed: int = typer.Option(0, help="seed of the orders, optimisers, world noise and simulated operators (≥ 0)"),
    planner: str = typer.Option("or-hitl-adaptive", help="autonomous, ol-autonomous, or-hitl-adaptive, or-hitl-fixed, adaptive-heuristic, or-hitl-sampled, or-hitl-early, pgf"),
    operator: str = typer.Option("simulated", help="who helps: simulated, or console (a person at a browser page)"),
    port: int = typer.Option(8000, help="--operator console: port on 127.0.0.1 (0 picks a free one)"),
    operators: int = typer.Option(1, help="operators H (each helps one robot at a time)"),
    allocator: str = typer.Option("fcfs", help="which waiting robot an operator serves next: fcfs (pgf: the highest gain)"),
    predictor: str = typer.Option(None, help="--planner pgf: the folder rtc train wrote (auto/ and human/ predictors)"),
    time_limit: float = typer.Option(180.0, help="seconds per order: planning (wall) + human + queued + execution (simulated)"),
    help_after: float = typer.Option(20.0, help="or-hitl-fixed: planning seconds without success before asking"),
    planning_clock: float = typer.Option(None, help="simulated seconds charged per batched planning call (default: measured wall time)"),
    bid_threshold: float = typer.Option(1.0, help="pgf: a robot bids when its predicted gain of help exceeds this (cost units)"),
    bid_window: float = typer.Option(2.0, help="pgf: seconds (simulated) a bidding window stays open after its first bid"),
    sample_help: float = typer.Option(0.1, help="or-hitl-sampled: probability of asking at each iteration"),
    help_at: int = typer.Option(6, help="or-hitl-early: the goal-task iteration at which a robot asks once (beyond the thesis)"),
    gate_minima: bool = typer.Option(False, "--gate-minima", help="pgf: at a local minimum bid only when the predicted gain "
                                     "exceeds --bid-threshold too; otherwise restart as autonomous (beyond the thesis)"),
    plan_while_queued: bool = typer.Option(False, "--plan-while-queued", help="a robot whose request waits for a busy "
                                           "operator plans on (as autonomous) and withdraws it if it finds a plan first "
                                           "(simulated operators; beyond the thesis)"),
    max_help: int = typer.Option(None, "--max-help", help="human inputs an order may get; after them its robot asks "
                                 "no more, restarts as autonomous and gives up a push it is stuck on (default: no cap, as "
                                 "the thesis; beyond it)"),
    teams: str = typer.Option(None, "--teams", help="operator teams: each operator serves its own robots only, as "
                              "independent fleets of one operator side by side in one batched run; 'even' (R/H robots "
                              "each) or SIZExCOUNT items in robot order, e.g. 1x10,5x4 (--robots 30 --operators 14); "
                              "default: every operator serves every robot"),
    costs: str = typer.Option("ch4", help="the planner's cost weights: ch4, or ch5 (thesis ch. 5: w_g 4000, forces over "
                              "40 N, the blocker term c_b = 450 an object in the hand, feasible at ≤ 20: rarely met with this gripper, "
                              "benchmarks/RESULTS.md Session 45)"),
    world_noise: float = typer.Option(0.0, help="world velocity-noise std (m/s); 0 = none"),
    world: str = typer.Option("planar", help="the executing world: planar or 3d"),
    mismatch: str = typer.Option(None, help="world model error, e.g. mass=1.2,friction=0.8"),
    backend: str = typer.Option("auto", help="auto, native, mjx or mjx-warp"),
    devices: str = typer.Option("1", help="local devices (GPUs) the robots are split over: all or N (mjx, mjx-warp)"),
    out: Path = typer.Option(..., "--out", help="run folder: config.json, events.jsonl, summary.json, report.md, *.png"),
    resume: bool = typer.Option(False, "--resume", help="continue the run in --out (finished orders are kept)"),
    part_s: float = typer.Option(None, "--part-s", help="stop after this many wall seconds (exit 3); --resume continues"),
):
    """Run a warehouse: R robots, N orders, H simulated operators; summary.json, report.md and pictures in --out.

    Exit status: 0 the run ended, 2 bad input, 3 a --part-s part ended, 4 an error stopped it part-way (--resume
    continues both)."""
    from tqdm import tqdm

    from ..fleet.warehouse import WarehouseConfig, WarehouseError, WarehouseStopped, parse_teams, run_warehouse

    _check_backend(backend)
    if part_s is not None and not (part_s > 0 and part_s < float("inf")):
        _fail(f"--part-s must be a positive number of seconds, got {part_s}")
    mm = parse_mismatch(mismatch)
    try:
        team_sizes = parse_teams(teams, robots, operators)
        cfg = WarehouseConfig(robots=robots, orders=orders, preset=preset, seed=seed, planner=planner, operators=operators,
                              operator=operator, allocator=allocator, time_limit=time_limit, help_after=help_after, world_noise=world_noise,
                              world=world, predictor=predictor, mass_scale=mm.mass_scale if mm else 1.0,
                              friction_scale=mm.friction_scale if mm else 1.0, backend=backend, devices=devices,
                              planning_clock_s=planning_clock, bid_threshold=bid_threshold, bid_window=bid_window,
                              sample_help=sample_help, help_at=help_at, gate_minima=gate_minima, plan_while_queued=plan_while_queued,
                              max_help=max_help, teams=team_sizes, costs=costs)
    except WarehouseError as e:
        _fail(str(e))
    bars = []

    def progress(c):
        if not bars:
            bars.append(tqdm(total=orders, desc="orders done", unit="order", file=sys.stderr))
        bar = bars[0]
        bar.n = c["orders"]
        bar.set_postfix(successes=c["successes"])
        bar.refresh()

    person = None
    if cfg.operator == "console":
        person = _serve_console(port)
        typer.echo(f"console: {person.url}  (a person answers every robot's requests)")
    stopped = None
    try:
        s = run_warehouse(cfg, out, resume=resume, progress=progress, person=person, part_s=part_s)
    except WarehouseError as e:
        _fail(str(e))
    except WarehouseStopped as e:
        s, stopped = e.summary, e
    finally:
        for b in bars:
            b.close()
        if person is not None:
            person.stop()
    typer.echo(f"{s['successes']}/{s['orders']} orders fulfilled; optimisation {s['optimisation_time_s']['mean']:.2f} s, "
               f"human {s['human_time_per_order_s']['mean']:.2f} s ({s['operator_kind']} operator), total "
               f"{s['mean_total_time_s']:.2f} s per order; {s['orders_per_sim_hour']:.0f} orders per simulated hour; "
               f"ROHE {s['rohe']:.2f}; wall {s['wall_s_last_part']:.1f} s"
               + (f" ({s['orders_per_wall_s_after_first_last_part']:.2f} orders per wall s after "
                  f"{s['first_order_wall_s_last_part']:.1f} s to the first)"
                  if s.get("orders_per_wall_s_after_first_last_part") else "")
               + (f"; queue spent at {s['queue_spent_wall_s_last_part']:.1f} s"
                  if s.get("queue_spent_wall_s_last_part") is not None else ""))
    typer.echo(f"wrote {out}/summary.json, report.md, timeline.png, successes.png, times.png")
    if stopped is not None:
        typer.echo(f"rtc: error: the run stopped after {s['orders']}/{cfg.orders} orders: {stopped}; the finished "
                   "orders are kept: run again with --resume to continue", err=True)
        raise typer.Exit(4)
    if not s["complete"]:
        typer.echo(f"part done: {s['orders']}/{cfg.orders} orders finished; run again with --resume to continue")
        raise typer.Exit(3)
