"""`rtc bench …`: benchmarks (numbers, not tests)."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Optional

import typer

from .common import _fail, _positive_ints, _require_warp

app = typer.Typer(no_args_is_help=True, help="Benchmarks (numbers, not tests).")


@app.command("rollout")
def bench_rollout(
    objects: str = typer.Option("10,20", help="object counts, comma separated"),
    batches: str = typer.Option("1,15,120,480,4096,16384", help="batch sizes, comma separated"),
    engines: str = typer.Option("native,mjx,raw-batch,raw-rollout", help="engines, comma separated (also mjx-warp)"),
    knots: int = typer.Option(8, help="knots per rollout"),
    repeats: int = typer.Option(3, help="timed repeats per config (median)"),
    max_seconds: float = typer.Option(30.0, help="skip configs predicted to take longer than this per call"),
    as_json: bool = typer.Option(False, "--json", help="print JSON instead of a table"),
    shapes: str = typer.Option("default", help="collision shapes of the planar model: default or fast"),
    out: Optional[Path] = typer.Option(None, "--out", help="also write the JSON here, rewritten after every row"),
):
    """Rollout throughput of rtcjax's backends beside the raw MuJoCo engine."""
    from ..bench import rollout as br
    from ..scene import SceneError
    from ..scene.shapes import SHAPES

    objs = _positive_ints(objects, "--objects")
    bs = _positive_ints(batches, "--batches")
    if knots < 1:
        _fail(f"--knots: expected a positive integer, got {knots}")
    if repeats < 1:
        _fail(f"--repeats: expected a positive integer, got {repeats}")
    engs = tuple(e.strip() for e in engines.split(","))
    bad = [e for e in engs if e not in br.ENGINES]
    if bad:
        _fail(f"unknown engine {bad[0]!r}")
    _require_warp("mjx-warp" in engs)
    if shapes not in SHAPES:
        _fail(f"--shapes: expected one of {', '.join(SHAPES)}, got {shapes!r}")
    if out is not None and not out.parent.is_dir():
        _fail(f"--out: folder {str(out.parent)!r} does not exist")
    log = (lambda s: print(s, file=sys.stderr)) if as_json else print
    hw = br.hardware()
    on_row = None if out is None else (lambda rows: br.write_json(out, rows, hw))
    try:
        rows = br.run(objs, bs, engs, knots=knots, repeats=repeats, max_seconds=max_seconds, log=log,
                      shapes=SHAPES[shapes], on_row=on_row)
    except SceneError as e:
        _fail(f"--objects: {str(e).removeprefix('n_objects: ')}")
    if out is not None:
        br.write_json(out, rows, hw)  # also when every config was skipped
    if as_json:
        typer.echo(json.dumps(br.as_json(rows, hw), indent=1))
    else:
        typer.echo(f"\nhardware: {hw['cpu']} ({hw['cores']} cores); JAX device {hw['jax_device']}; mujoco {hw['mujoco']}, jax {hw['jax']}\n")
        typer.echo(br.table(rows))


@app.command("plan")
def bench_plan(
    robots: str = typer.Option("1,4,16", help="fleet sizes R, comma separated"),
    backend: str = typer.Option("native", help="native, mjx or mjx-warp (auto: the default backend)"),
    time_limit: float = typer.Option(60.0, help="seconds per problem"),
    preset: str = typer.Option("ch4", help="scene preset of the problems (seeds 0 … R−1)"),
    baseline: bool = typer.Option(True, "--baseline/--no-baseline", help="also solve the R problems one at a time"),
    baseline_max: Optional[int] = typer.Option(None, help="the one-at-a-time baseline solves at most this many of the R problems"),
    devices: str = typer.Option("1", help="local devices (GPUs) the fleet's robots are split over: all or N (mjx, mjx-warp)"),
    seed: int = typer.Option(0, help="seed of the planners' draws and the world noise (≥ 0); the problems stay seeds 0 … R−1"),
    world_noise: float = typer.Option(0.0, help="the Worlds' velocity-noise std (m/s, thesis: 0.02); 0: each World is the "
                                            "planner's model, which native's plans meet exactly and a JAX backend's do not"),
    settings: list[str] = typer.Option([], "--set", help="a planner setting KEY=VALUE beyond the autonomous defaults "
                                       "(repeatable; e.g. restart_growth=1.5, restart_fresh_every=2)"),
    as_json: bool = typer.Option(False, "--json", help="print JSON instead of a table"),
    out: Optional[Path] = typer.Option(None, "--out", help="also write the JSON here, rewritten after every fleet size"),
):
    """Fleet planning: R problems as one fleet beside the same R one at a time, in one run."""
    from ..bench import plan as bp
    from ..bench.rollout import hardware
    from ..scene.random import PRESETS
    from .common import _check_backend, _check_world_noise, _devices, _planner_settings

    sizes = _positive_ints(robots, "--robots")
    _check_backend(backend)
    n_devices = _devices(devices, backend)
    if preset not in PRESETS:
        _fail(f"unknown preset {preset!r}; choose one of {', '.join(PRESETS)}")
    if not (time_limit > 0 and time_limit < float("inf")):
        _fail(f"--time-limit must be a positive number of seconds, got {time_limit}")
    if out is not None and not out.parent.is_dir():
        _fail(f"--out: folder {str(out.parent)!r} does not exist")
    hw = hardware()
    log = (lambda s: print(s, file=sys.stderr)) if as_json else print
    on_row = None if out is None else (lambda rows: bp.write_json(out, rows, hw))
    if baseline_max is not None and baseline_max < 1:
        _fail(f"--baseline-max must be at least 1, got {baseline_max}")
    if seed < 0:
        _fail(f"--seed must be non-negative, got {seed}")
    _check_world_noise(world_noise)
    overrides = _planner_settings(settings)
    rows = bp.run(sizes, backend, time_limit, preset, seed=seed, baseline=baseline, log=log, on_row=on_row, baseline_max=baseline_max,
                  devices=n_devices, progress=True, world_noise=world_noise, settings=overrides)
    if as_json:
        from dataclasses import asdict

        typer.echo(json.dumps({"hardware": hw, "rows": [asdict(r) for r in rows]}, indent=1))
    else:
        typer.echo(f"\nhardware: {hw['cpu']} ({hw['cores']} cores); JAX device {hw['jax_device']}; mujoco {hw['mujoco']}, jax {hw['jax']}\n")
        typer.echo(bp.table(rows))
