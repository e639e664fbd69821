"""`rtc solve`: plan and execute one scene, or several as one fleet; print progress and a summary.

Exit status: 0 every scene solved; 1 some scene not solved (a planning or
execution failure, the time limit); 2 bad input (nothing is planned).
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Optional

import typer

from .common import _check_backend, _check_world_noise, _devices, _fail, _load_scene, _output, _planner_settings, _serve_console


def _writable_file(path: Path | None, option: str) -> None:
    """Fail now (before any planning) when ``path``'s folder is missing or read-only."""
    if path is None:
        return
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        _fail(f"{option}: folder {str(folder)!r} does not exist")
    if not os.access(folder, os.W_OK):
        _fail(f"{option}: folder {str(folder)!r} is not writable")
    if path.is_dir():
        _fail(f"{option}: {str(path)!r} is a folder, not a file")


def parse_mismatch(text: str | None):
    """``mass=1.2,friction=0.8`` → a `Mismatch` (scales of the world's masses and frictions)."""
    from ..dynamics.world import Mismatch

    if not text:
        return None
    kw = {}
    for part in text.split(","):
        name, _, value = part.partition("=")
        name = name.strip()
        if name not in ("mass", "friction"):
            _fail(f"--mismatch: unknown quantity {name!r}; use mass=S,friction=S")
        try:
            v = float(value)
        except ValueError:
            _fail(f"--mismatch: {name} needs a number, got {value!r}")
        if not (0 < v < float("inf")):
            _fail(f"--mismatch: {name} scale must be a positive number, got {value!r}")
        kw[f"{name}_scale"] = v
    return Mismatch(**kw)


# grtc-hitl's simulated operator gives up on an object after this many failed pushes of it (none done since):
# results/ch3_grtc_cpu_T300_alg1_giveup3.md against the operator that ignores reports
GRTC_GIVE_UP = 3


def _give_up_note(k: int) -> str:
    return f"; it gives up on an object after {k} failed pushes" if k else "; it ignores failure reports"


def solve_cmd(
    paths: list[Path] = typer.Argument(..., help="scene JSON files: one robot each, all planned as one fleet"),
    planner: str = typer.Option("autonomous", help="autonomous, ol-autonomous, or-hitl-adaptive, or-hitl-fixed, adaptive-heuristic, or-hitl-sampled, or-hitl-early; "
                                "tree search (thesis ch. 3): rrt, kpiece, grtc-heuristic, grtc-hitl, namo"),
    operator: str = typer.Option("simulated", help="who answers the OR-HITL planners and grtc-hitl: simulated or console (a person, in a browser)"),
    help_after: float = typer.Option(20.0, help="or-hitl-fixed: seconds of planning without success before asking (Fixed z)"),
    poor: float = typer.Option(0.0, help="simulated operator: fraction of poor answers"),
    operator_give_up: Optional[int] = typer.Option(
        None, help="simulated operator: it proposes no more pushes of an object after this many failed pushes of it "
        "with no action done since (0: it never gives up, ignoring failure reports); default 3 for grtc-hitl, 0 for "
        "the OR-HITL planners (as their committed results were measured)"),
    port: int = typer.Option(8000, help="console operator: port on 127.0.0.1"),
    backend: str = typer.Option("auto", help="auto, native, mjx or mjx-warp"),
    devices: str = typer.Option("1", help="local devices (GPUs) a fleet's robots are split over: all or N (mjx, mjx-warp)"),
    seed: int = typer.Option(0, help="seed of the optimiser and the world noise (≥ 0)"),
    world_noise: float = typer.Option(0.0, help="world velocity-noise std (m/s, thesis: 0.02); 0 = none"),
    world: str = typer.Option("planar", help="the executing world: planar (the planner's model) or 3d (free joints on a floor)"),
    mismatch: Optional[str] = typer.Option(None, help="world model error, e.g. mass=1.2,friction=0.8 (scales)"),
    time_limit: float = typer.Option(180.0, help="seconds per scene: planning (wall) + human + execution (simulated); "
                                     "tree search: planning + guidance (T_overall)"),
    low_level: str = typer.Option("rrt", help="grtc-heuristic, grtc-hitl, namo: the searches' planner, rrt (thesis) or kpiece"),
    batch: Optional[int] = typer.Option(None, help="tree search: nodes expanded an iteration (RRT; KPIECE 4×); default 16 "
                                        "(a CPU), thousands on a GPU"),
    force_limit: Optional[float] = typer.Option(None, help="tree search: contact force (N) above which a state is invalid "
                                                "(thesis ch. 4's 60 N; off in ch. 3)"),
    try_reach: float = typer.Option(0.0, help="grtc-heuristic, grtc-hitl, namo: first plan the reach alone for this many "
                                    "seconds whenever the state is new, and ask for an action only when it fails "
                                    "(0: the thesis's Algorithm 1)"),
    reach_limit: float = typer.Option(0.0, help="with --try-reach: a reach the action source names is planned for at "
                                      "most this many seconds, then the next action is asked for (0: until the time limit)"),
    restart: Optional[int] = typer.Option(None, help="tree search: the reach search starts a fresh tree after this many "
                                          "iterations, on Luby's schedule (×1, 1, 2, 1, 1, 2, 4, …); 0: one tree, as "
                                          "OMPL; default 24 for rrt, 0 for kpiece"),
    max_iterations: Optional[int] = typer.Option(None, help="optimiser iterations per scene before it fails"),
    update: str = typer.Option("greedy", help="optimiser update: greedy (thesis) or mppi"),
    samples: int = typer.Option(15, help="noisy samples per iteration (k)"),
    costs: str = typer.Option("ch4", help="cost preset: ch4 or ch5 (the thesis's ch. 5 weights as written; "
                              "its feasibility test is rarely met with this gripper: benchmarks/RESULTS.md Session 45)"),
    settings: list[str] = typer.Option([], "--set", help="trajectory-optimisation planners: a planner setting KEY=VALUE "
                                       "(repeatable; rtcjax.optim.planners.PlannerConfig, e.g. restart_growth=1.5)"),
    out: Optional[Path] = typer.Option(None, "--out", help="folder: one <scene stem>.json per scene and summary.json"),
    json_out: Optional[Path] = typer.Option(None, "--json", help="one scene: write its result as JSON here"),
    render: Optional[Path] = typer.Option(None, "--render", help="one scene: write the executed motion here (.gif or .png)"),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="no per-iteration progress lines"),
):
    """Plan and execute scenes (several: as one fleet, one batched call per iteration).

    Exit status: 0 all solved, 1 some not solved, 2 bad input.
    """
    from ..fleet.solve import PLANNERS, solve_fleet
    from ..optim.costs import COST_PRESETS, CostConfig
    from ..optim.planners import load
    from ..optim.trajopt import OptConfig
    from ..search import GUIDED_PLANNERS, SEARCH_PLANNERS

    if planner not in PLANNERS and planner not in SEARCH_PLANNERS:
        _fail(f"unknown planner {planner!r}; choose one of {', '.join((*PLANNERS, *SEARCH_PLANNERS))}")
    if planner == "pgf":
        _fail("planner pgf allocates an operator over a fleet: use rtc warehouse --planner pgf --predictor DIR")
    _check_backend(backend)
    n_devices = _devices(devices, backend)
    if seed < 0:
        _fail(f"--seed must be a non-negative integer, got {seed}")
    if not (time_limit > 0 and time_limit < float("inf")):
        _fail(f"--time-limit must be a positive number of seconds, got {time_limit}")
    _check_world_noise(world_noise)
    if world not in ("planar", "3d"):
        _fail(f"--world must be planar or 3d, got {world!r}")
    if max_iterations is not None and max_iterations < 0:
        _fail(f"--max-iterations must be non-negative, got {max_iterations}")
    if update not in ("greedy", "mppi"):
        _fail(f"unknown update {update!r}; choose greedy or mppi")
    if samples < 1:
        _fail(f"--samples must be at least 1, got {samples}")
    if costs not in COST_PRESETS:
        _fail(f"unknown cost preset {costs!r}; choose {' or '.join(COST_PRESETS)}")
    if operator not in ("simulated", "console"):
        _fail(f"unknown operator {operator!r}; choose simulated or console")
    if not (help_after > 0 and help_after < float("inf")):
        _fail(f"--help-after must be a positive number of seconds, got {help_after}")
    if not 0.0 <= poor <= 1.0:
        _fail(f"--poor must be a fraction in [0, 1], got {poor}")
    if operator_give_up is not None:
        if operator_give_up < 0:
            _fail(f"--operator-give-up must be a whole number ≥ 0 (0: never), got {operator_give_up}")
        asks = planner == "grtc-hitl" or (planner in PLANNERS and load(planner).policy.answerer == "operator")
        if not asks or operator != "simulated":
            _fail("--operator-give-up is for the simulated operator of grtc-hitl and the OR-HITL planners "
                  f"(got planner {planner}, operator {operator})")
    if not 0 <= port <= 65535:
        _fail(f"--port must be 0 … 65535, got {port}")
    if render is not None and render.suffix.lower() not in (".gif", ".png"):
        _fail(f"--render: {render} must end in .gif or .png")
    if len(paths) > 1 and (json_out is not None or render is not None):
        _fail("--json and --render take one scene; for several scenes use --out DIR")
    stems = [p.stem for p in paths]
    if out is not None and len(set(stems)) != len(stems):
        dup = next(s for s in stems if stems.count(s) > 1)
        _fail(f"--out: two scenes share the file stem {dup!r}; their results would overwrite each other")
    if low_level not in ("rrt", "kpiece"):
        _fail(f"--low-level must be rrt or kpiece, got {low_level!r}")
    if force_limit is not None and not (force_limit > 0 and force_limit < float("inf")):
        _fail(f"--force-limit must be a positive number of newtons, got {force_limit}")
    if batch is not None and (batch < 1 or planner not in SEARCH_PLANNERS):
        _fail(f"--batch must be a positive number of nodes for a tree-search planner, got {batch} for {planner}")
    if not (try_reach >= 0 and try_reach < float("inf")):
        _fail(f"--try-reach must be a non-negative number of seconds, got {try_reach}")
    if try_reach > 0 and planner not in GUIDED_PLANNERS:
        _fail(f"--try-reach is for the guided planners ({', '.join(GUIDED_PLANNERS)}), not {planner}")
    if not (reach_limit >= 0 and reach_limit < float("inf")):
        _fail(f"--reach-limit must be a non-negative number of seconds, got {reach_limit}")
    if reach_limit > 0 and try_reach <= 0:
        _fail("--reach-limit works with --try-reach (Algorithm 1 as the thesis wrote it plans the reach until the time limit)")
    if force_limit is not None and planner not in SEARCH_PLANNERS:
        _fail(f"--force-limit is for the tree-search planners ({', '.join(SEARCH_PLANNERS)})")
    if restart is not None and (restart < 0 or planner not in SEARCH_PLANNERS):
        _fail(f"--restart must be a whole number of iterations ≥ 0 (0: one tree) for a tree-search planner, "
              f"got {restart} for {planner}")
    if settings and planner in SEARCH_PLANNERS:
        _fail(f"--set is for the trajectory-optimisation planners, not the tree search {planner}")
    overrides = _planner_settings(settings, own=("time_limit", "max_iterations", "help_after"),
                                  planner=planner) if settings else {}
    mm = parse_mismatch(mismatch)
    _writable_file(json_out, "--json")
    _writable_file(render, "--render")
    if out is not None:
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            _fail(f"--out: cannot make the folder {str(out)!r} ({e.strerror or e})")
        _writable_file(out / "summary.json", "--out")
    scenes = [_load_scene(p) for p in paths]
    if planner in SEARCH_PLANNERS:
        return _solve_search(paths, scenes, planner, time_limit, seed, backend, poor, world_noise, world, mm, low_level, quiet,
                             json_out, out, render, force_limit, batch, operator, port, try_reach,
                             GRTC_GIVE_UP if operator_give_up is None else operator_give_up, reach_limit, restart)
    cfg = load(planner, {**overrides, "time_limit": time_limit, "max_iterations": max_iterations, "cost": CostConfig.preset(costs),
                         "opt": OptConfig(k=samples, update=update), "help_after": help_after})
    one = len(scenes) == 1
    log = None if quiet or not one else (lambda line: typer.echo(line))
    op = None
    if cfg.policy.answerer == "operator":
        if operator == "simulated":
            from ..human.simulated import SimulatedOperator

            op = SimulatedOperator(seed=seed, poor=poor, backend="native", give_up=operator_give_up)
            typer.echo("operator: simulated (not a person)" + _give_up_note(operator_give_up or 0))
        else:
            from ..console import ConsoleOperator

            op = ConsoleOperator(port=port)
    person = op is not None and not op.simulated
    bar = None
    if not one:
        from tqdm import tqdm

        bar = tqdm(total=len(scenes), desc="robots done", unit="robot", file=sys.stderr)
    solved = [0]

    def finished(r, res):
        if res.success:
            solved[0] += 1
        if bar is not None:
            bar.set_postfix(solved=solved[0])
            bar.update(1)

    if person:
        _serve_console(port, op)
        typer.echo(f"operator: a person at the console, {op.url}")
    on_update = (lambda r, phase, sc, plan: op.update(r, phase, sc, plan)) if person else None
    import time

    t0 = time.perf_counter()
    try:
        results = solve_fleet(scenes, cfg, backend=backend, seed=seed, world_noise=world_noise, world_real=world,
                              mismatch=mm, log=log, operator=op, on_update=on_update, on_finish=finished, devices=n_devices)
    finally:
        if person:
            op.stop()
    wall = time.perf_counter() - t0
    if bar is not None:
        bar.close()
    for p, res in zip(paths, results):
        verdict = "success" if res.success else f"failure ({res.failure})"
        typer.echo(
            ("" if one else f"{p.name}: ")
            + f"{verdict}: planning {res.planning_time_s:.2f} s (wall), execution {res.execution_time_s:.2f} s (simulated), "
            f"{res.iterations} iterations, {res.replanning_iterations} replanning, {res.restarts} restarts"
            + (f"; human {res.human_time_s:.1f} s ({res.operator}), {res.human_inputs} inputs, {res.failed_inputs} failed"
               if res.operator else "")
        )
    if not one:
        typer.echo(f"{solved[0]}/{len(scenes)} solved in {wall:.1f} s of wall time (one fleet, backend {results[0].backend})")
    _write(paths, scenes, results, cfg, wall, seed, json_out, out, render)
    if solved[0] < len(scenes):
        raise typer.Exit(1)


def _solve_search(paths, scenes, planner, time_limit, seed, backend, poor, world_noise, world, mm, low_level, quiet,
                  json_out, out, render, force_limit=None, batch=None, operator="simulated", port=8000,
                  try_reach=0.0, give_up: int = 0, reach_limit: float = 0.0, restart: int | None = None) -> None:
    """The tree-search planners (``rtcjax.fleet.search_solve``): scenes one after the other, same outputs.

    ``grtc-hitl`` asks the simulated operator, or with ``operator="console"`` a person in the browser
    console (the OR-HITL protocol and validation; each scene is robot 0 of the page in turn).
    """
    op = None
    if planner == "grtc-hitl" and operator == "simulated":
        from ..search.grtc import simulated_operator

        op = simulated_operator(seed, poor=poor, give_up=give_up)
        typer.echo("operator: simulated (not a person)" + _give_up_note(give_up))
    elif planner == "grtc-hitl":
        op = _serve_console(port)
        typer.echo(f"operator: a person at the console, {op.url}")
    try:
        results = _search_each(paths, scenes, planner, time_limit, seed, backend, op, world_noise, world, mm, low_level,
                               quiet, force_limit, batch, try_reach, reach_limit, restart)
    finally:
        if op is not None and not op.simulated:
            op.stop()
    _search_report(paths, scenes, planner, time_limit, seed, results, json_out, out, render)


def _search_each(paths, scenes, planner, time_limit, seed, backend, op, world_noise, world, mm, low_level, quiet,
                 force_limit, batch, try_reach=0.0, reach_limit=0.0, restart=None) -> tuple[list, float]:
    """Solve the scenes one after the other; (results, wall s)."""
    import time

    from ..fleet.search_solve import solve_search

    one = len(scenes) == 1
    log = None if quiet or not one else (lambda line: typer.echo(line))
    t0 = time.perf_counter()
    results = []
    for p, sc in zip(paths, scenes):
        if op is not None and not op.simulated:
            op.label(0, p.stem)
            op.update(0, "planning", sc)
        res = solve_search(sc, planner, time_limit, seed, backend, op, world_noise, low_level=low_level, log=log,
                           world_real=world, mismatch=mm, force_limit=force_limit, batch=batch, try_reach_s=try_reach,
                           reach_s=reach_limit, restart=restart)
        if op is not None and not op.simulated:
            op.update(0, "done" if res.success else "failed", sc)
        results.append(res)
        verdict = "success" if res.success else f"failure ({res.failure})"
        typer.echo(("" if one else f"{p.name}: ")
                   + f"{verdict}: planning {res.planning_time_s:.2f} s (wall), execution {res.execution_time_s:.2f} s (simulated), "
                   f"{res.searches} searches, {res.iterations} iterations, {res.tree_nodes} tree nodes, {res.propagations} propagations"
                   + (f"; guidance {res.guidance_time_s:.1f} s ({res.operator}), {res.human_inputs} actions, "
                      f"{res.successful_actions} pushed, {res.failed_inputs} failed" if res.operator else ""))
    return results, time.perf_counter() - t0


def _search_report(paths, scenes, planner, time_limit, seed, results_wall, json_out, out, render) -> None:
    """The summary line, the result files; exit 1 when a scene was not solved."""
    from types import SimpleNamespace

    results, wall = results_wall
    one = len(scenes) == 1
    solved = sum(bool(r.success) for r in results)
    if not one:
        typer.echo(f"{solved}/{len(scenes)} solved in {wall:.1f} s of wall time (one after another, backend {results[0].backend})")
    _write(paths, scenes, results, SimpleNamespace(planner=planner, time_limit=time_limit), wall, seed, json_out, out, render,
           results[0].control_duration_s)
    if solved < len(scenes):
        raise typer.Exit(1)


def _write(paths, scenes, results, cfg, wall: float, seed: int, json_out, out, render, knot_dt: float | None = None) -> None:
    """The result files: ``--json`` (one scene), ``--out`` (one per scene and summary.json), ``--render``."""
    if json_out is not None:
        with _output(json_out) as tmp:
            tmp.write_text(json.dumps(results[0].to_json(), indent=1))
        typer.echo(f"wrote {json_out}")
    if out is not None:
        for p, res in zip(paths, results):
            with _output(out / f"{p.stem}.json") as tmp:
                tmp.write_text(json.dumps({"scene": str(p), **res.to_json()}, indent=1))
        with _output(out / "summary.json") as tmp:
            tmp.write_text(json.dumps(summary(paths, results, cfg, wall, seed), indent=1))
        typer.echo(f"wrote {len(results)} results and summary.json to {out}")
    if render is not None:
        _render(scenes[0], results[0], render, cfg.planner, knot_dt)


def summary(paths, results, cfg, wall_s: float, seed: int) -> dict:
    """The run in one dict: counts, failures by kind, times, one row per scene."""
    import statistics

    from ..optim.phases import FAILURES

    n = len(results)
    plan = [r.planning_time_s for r in results]
    return {
        "scenes": n,
        "solved": sum(bool(r.success) for r in results),
        "failures": {f: sum(r.failure == f for r in results) for f in FAILURES[1:]},
        "planner": cfg.planner,
        "backend": results[0].backend if results else None,
        "seed": seed,
        "time_limit_s": cfg.time_limit,
        "wall_s": wall_s,
        "planning_time_s": {"median": statistics.median(plan), "mean": statistics.fmean(plan), "max": max(plan)},
        "human_time_s": sum(r.human_time_s for r in results),
        "results": [{"scene": str(p), "success": bool(r.success), "failure": r.failure, "iterations": r.iterations,
                     "planning_time_s": r.planning_time_s, "total_time_s": r.total_time_s} for p, r in zip(paths, results)],
    }


def _render(scene, res, render: Path, planner: str, knot_dt: float | None = None) -> None:
    """The executed motion: knots ``knot_dt`` s apart (None: the trajectory planners' knot)."""
    import numpy as np

    from ..scene.controls import KNOT_DT
    from ..scene.render import render_frames_gif, render_scene

    verdict = "success" if res.success else f"failure ({res.failure})"
    with _output(render) as tmp:
        if render.suffix.lower() == ".gif":
            render_frames_gif(scene, res.robot_poses, res.object_poses, res.openings, tmp, knot_dt=knot_dt or KNOT_DT,
                              title=planner, outcome=verdict)
        else:
            render_scene(scene, path=tmp, robot_pose=res.robot_poses[-1], object_poses=np.asarray(res.object_poses[-1]),
                         opening=res.openings[-1], trail=np.asarray(res.robot_poses), title=f"{planner}: {verdict}")
    typer.echo(f"wrote {render}")
