"""`rtc solve`: plan and execute one scene, print progress and a summary."""

from __future__ import annotations

import contextlib
import json
from pathlib import Path
from typing import Optional

import typer

from .common import _check_backend, _fail, _load_scene, _output


def solve_cmd(
    path: Path = typer.Argument(..., help="scene JSON"),
    planner: str = typer.Option("autonomous", help="autonomous, ol-autonomous, or-hitl-adaptive, or-hitl-fixed, adaptive-heuristic"),
    operator: str = typer.Option("simulated", help="who answers the OR-HITL planners: simulated or console (a person, in a browser)"),
    help_after: float = typer.Option(20.0, help="or-hitl-fixed: seconds of planning without success before asking (Fixed z)"),
    poor: float = typer.Option(0.0, help="simulated operator: fraction of poor answers"),
    port: int = typer.Option(8000, help="console operator: port on 127.0.0.1"),
    backend: str = typer.Option("auto", help="auto, native, mjx or mjx-warp"),
    seed: int = typer.Option(0, help="seed of the optimiser and the world noise"),
    world_noise: float = typer.Option(0.0, help="world velocity-noise std (m/s, thesis: 0.02); 0 = none"),
    time_limit: float = typer.Option(180.0, help="seconds: planning (wall) + execution (simulated)"),
    update: str = typer.Option("greedy", help="optimiser update: greedy (thesis) or mppi"),
    samples: int = typer.Option(15, help="noisy samples per iteration (k)"),
    costs: str = typer.Option("ch4", help="cost preset: ch4 or ch5"),
    json_out: Optional[Path] = typer.Option(None, "--json", help="write the result as JSON here"),
    render: Optional[Path] = typer.Option(None, "--render", help="write the executed motion here (.gif or .png)"),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="no per-iteration progress lines"),
):
    """Plan and execute a scene; print a progress line per iteration and a summary."""
    from ..optim.costs import CostConfig
    from ..fleet.solve import PLANNERS, PlannerConfig, solve
    from ..optim.trajopt import OptConfig

    if planner not in PLANNERS:
        _fail(f"unknown planner {planner!r}; choose one of {', '.join(PLANNERS)}")
    _check_backend(backend)
    if not (time_limit > 0 and time_limit < float("inf")):
        _fail(f"--time-limit must be a positive number of seconds, got {time_limit}")
    if not (world_noise >= 0 and world_noise < float("inf")):
        _fail(f"--world-noise must be a non-negative number (m/s), got {world_noise}")
    if update not in ("greedy", "mppi"):
        _fail(f"unknown update {update!r}; choose greedy or mppi")
    if samples < 1:
        _fail(f"--samples must be at least 1, got {samples}")
    if costs not in ("ch4", "ch5"):
        _fail(f"unknown cost preset {costs!r}; choose ch4 or ch5")
    if operator not in ("simulated", "console"):
        _fail(f"unknown operator {operator!r}; choose simulated or console")
    if not (help_after > 0 and help_after < float("inf")):
        _fail(f"--help-after must be a positive number of seconds, got {help_after}")
    if not 0.0 <= poor <= 1.0:
        _fail(f"--poor must be a fraction in [0, 1], got {poor}")
    if render is not None and render.suffix.lower() not in (".gif", ".png"):
        _fail(f"--render: {render} must end in .gif or .png")
    scene = _load_scene(path)
    cfg = PlannerConfig(planner=planner, time_limit=time_limit, cost=CostConfig.preset(costs), opt=OptConfig(k=samples, update=update),
                        help_after=help_after)
    log = None if quiet else (lambda line: typer.echo(line))
    from ..dynamics import make_batch_model

    bm = make_batch_model(scene)
    op, closer = None, contextlib.nullcontext()
    if planner.startswith("or-hitl"):
        if operator == "simulated":
            from ..human.simulated import SimulatedOperator

            op = SimulatedOperator({0: bm}, seed=seed, poor=poor, backend="native")
            typer.echo("operator: simulated (not a person)")
        else:
            from ..console import ConsoleOperator

            op = ConsoleOperator(port=port)
            closer = op
    with closer:
        if closer is op:
            typer.echo(f"operator: a person at the console, {op.url}")
        res = solve(scene, cfg, backend=backend, seed=seed, world_noise=world_noise, log=log, bm=bm, operator=op)
    verdict = "success" if res.success else f"failure ({res.failure})"
    typer.echo(
        f"{verdict}: planning {res.planning_time_s:.2f} s (wall), execution {res.execution_time_s:.2f} s (simulated), "
        f"{res.iterations} iterations, {res.replanning_iterations} replanning, {res.restarts} restarts"
        + (f"; human {res.human_time_s:.1f} s ({res.operator}), {res.human_inputs} inputs, {res.failed_inputs} failed" if res.operator else "")
    )
    if json_out is not None:
        with _output(json_out) as tmp:
            tmp.write_text(json.dumps(res.to_json(), indent=1))
        typer.echo(f"wrote {json_out}")
    if render is not None:
        import numpy as np

        from ..scene.render import render_frames_gif, render_scene

        with _output(render) as tmp:
            if render.suffix.lower() == ".gif":
                render_frames_gif(scene, res.robot_poses, res.object_poses, res.openings, tmp)
            else:
                render_scene(scene, path=tmp, robot_pose=res.robot_poses[-1], object_poses=np.asarray(res.object_poses[-1]),
                             opening=res.openings[-1], trail=np.asarray(res.robot_poses), title=f"{planner}: {verdict}")
        typer.echo(f"wrote {render}")
