"""The `rtc` command: thin shells over the library.

Errors in user input (a malformed scene, wrong control shapes, an unknown
backend) print one line ``rtc: error: …`` and exit with status 2.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Optional

import typer

app = typer.Typer(add_completion=False, no_args_is_help=True, help="rtcjax: batched planning for reaching through clutter.")
scene_app = typer.Typer(no_args_is_help=True, help="Make, check, draw and export scene files.")
bench_app = typer.Typer(no_args_is_help=True, help="Benchmarks (numbers, not tests).")
app.add_typer(scene_app, name="scene")
app.add_typer(bench_app, name="bench")


class UserError(Exception):
    """Bad input from the user: reported in one line, exit status 2."""


def _fail(msg: str) -> None:
    typer.echo(f"rtc: error: {msg}", err=True)
    raise typer.Exit(2)


@contextlib.contextmanager
def _output(out: Path):
    """Yield a scratch path (same name, in a fresh folder beside ``out``); on success move it to ``out``.

    A failed command leaves no half-written ``out``; a folder that does not
    exist or cannot be written is a user error, not a traceback.
    """
    out = Path(out)
    try:
        tmpdir = tempfile.mkdtemp(prefix=".rtc-", dir=out.parent)
    except OSError as e:
        _fail(f"{out}: cannot write ({e.strerror or e})")
    try:
        tmp = Path(tmpdir) / out.name
        try:
            yield tmp
            os.replace(tmp, out)
        except OSError as e:
            _fail(f"{out}: cannot write ({e.strerror or e})")
    finally:
        shutil.rmtree(tmpdir, ignore_errors=True)


def _positive_ints(value: str, option: str) -> tuple[int, ...]:
    try:
        vals = tuple(int(v) for v in value.split(","))
    except ValueError:
        _fail(f"{option}: expected comma-separated integers, got {value!r}")
    if any(v < 1 for v in vals):
        _fail(f"{option}: expected positive integers, got {value!r}")
    return vals


def _load_scene(path: Path):
    from .scene import SceneError, load

    try:
        return load(path)
    except SceneError as e:
        _fail(str(e))


# ---------------------------------------------------------------------------
# rtc scene ...


@scene_app.command("random")
def scene_random(
    preset: str = typer.Option("ch4", help="ch3, ch4, ch4-boxes or ch5"),
    seed: int = typer.Option(0, help="random seed (same seed, same scene)"),
    objects: Optional[int] = typer.Option(None, "--objects", help="override the preset's object count"),
    out: Path = typer.Option(..., "-o", "--out", help="scene JSON to write"),
):
    """Write a random collision-free scene."""
    from .scene import SceneError, save
    from .scene.random import random_scene

    try:
        scene = random_scene(preset, seed, n_objects=objects)
    except SceneError as e:
        _fail(str(e).replace("n_objects:", "--objects:", 1))
    with _output(out) as tmp:
        save(scene, tmp)
    typer.echo(f"wrote {out}: preset {preset}, seed {seed}, {len(scene.objects)} objects, goal {scene.goal}")


@scene_app.command("validate")
def scene_validate(path: Path = typer.Argument(..., help="scene JSON")):
    """Check a scene file; prints 'ok' or one line naming the bad field (exit 2)."""
    scene = _load_scene(path)
    typer.echo(f"ok: {path}: {len(scene.objects)} objects, goal {scene.goal}")


@scene_app.command("render")
def scene_render(
    path: Path = typer.Argument(..., help="scene JSON"),
    out: Path = typer.Option(..., "-o", "--out", help="picture to write (PNG, SVG, PDF)"),
):
    """Draw the scene top-down: shelf, objects with names, goal highlighted, gripper."""
    from matplotlib.backend_bases import FigureCanvasBase

    from .scene.render import render_scene

    fmt = out.suffix.lower().lstrip(".")
    if fmt not in FigureCanvasBase.get_supported_filetypes():  # no suffix: matplotlib would write `out`.png
        _fail(f"{out}: unknown picture format {out.suffix or '(no suffix)'!r} (use .png, .svg or .pdf)")
    scene = _load_scene(path)
    with _output(out) as tmp:
        render_scene(scene, path=tmp, title=path.name)
    typer.echo(f"wrote {out}")


@scene_app.command("export")
def scene_export(
    path: Path = typer.Argument(..., help="scene JSON"),
    out: Path = typer.Option(..., "-o", "--out", help="MJCF XML to write"),
    timestep: Optional[float] = typer.Option(None, help="engine timestep (s); default the library's"),
):
    """Write the planar MuJoCo model the engine runs (loadable by mujoco.MjModel.from_xml_path)."""
    from .scene.build import DEFAULT_TIMESTEP, export_xml

    scene = _load_scene(path)
    ts = DEFAULT_TIMESTEP if timestep is None else timestep
    if not (ts > 0):
        _fail("--timestep must be positive")
    with _output(out) as tmp:
        export_xml(scene, str(tmp), timestep=ts)
    typer.echo(f"wrote {out} (timestep {ts} s)")


# ---------------------------------------------------------------------------
# rtc rollout


def _save_rollout(out: Path, r, bm) -> None:
    import numpy as np

    with _output(out) as tmp, open(tmp, "wb") as f:  # a file object: np.savez then writes exactly `out`
        np.savez(
            f,
            robot=r.robot[0],
            objects=r.objects[0][..., bm.slots[0], :],
            ee=r.ee[0],
            contact_force=r.contact_force[0][..., bm.slots[0]],
            robot_static_contact=r.robot_static_contact[0],
            in_hand=r.in_hand[0][..., bm.slots[0]],
            unstable=r.unstable[0],
            names=np.array(bm.scenes[0].names),
        )


@app.command("rollout")
def rollout_cmd(
    path: Path = typer.Argument(..., help="scene JSON"),
    controls: Path = typer.Option(..., "--controls", help="controls .npy of shape (B, n, 4): vx, vy, omega, open"),
    backend: str = typer.Option("auto", help="auto, native, mjx or mjx-warp"),
    out: Path = typer.Option(..., "-o", "--out", help=".npz to write"),
):
    """Roll out B control sequences from the scene's start; write knot states to .npz."""
    import numpy as np

    from .dynamics import make_batch_model, rollout

    _check_backend(backend)
    scene = _load_scene(path)
    try:
        u = np.load(controls, allow_pickle=False)
    except (OSError, ValueError) as e:
        _fail(f"{controls}: cannot read controls ({e})")
    if not isinstance(u, np.ndarray):  # an .npz archive
        u.close()
        _fail(f"{controls}: controls must be one .npy array, not an .npz archive")
    if u.ndim != 3 or u.shape[-1] != 4 or u.shape[0] < 1 or u.shape[1] < 1:
        _fail(f"{controls}: controls must have shape (B, n, 4), got {u.shape}")
    if u.dtype.kind not in "iuf" or not np.all(np.isfinite(u)):
        _fail(f"{controls}: controls must be finite real numbers, got dtype {u.dtype} or non-finite values")
    bm = make_batch_model(scene)
    t = time.perf_counter()
    r = rollout(bm, bm.initial_state(), u[None], backend=backend)
    dt = time.perf_counter() - t
    _save_rollout(out, r, bm)
    n_unstable = int(r.unstable.sum())
    typer.echo(f"wrote {out}: {u.shape[0]} rollouts × {u.shape[1]} knots in {dt:.2f} s ({n_unstable} unstable)")


# ---------------------------------------------------------------------------
# rtc demo (the README's main job for now)


@app.command("demo")
def demo(
    preset: str = typer.Option("ch4", help="scene preset"),
    seed: int = typer.Option(0, help="scene and noise seed"),
    samples: int = typer.Option(120, help="noisy rollouts in the batch"),
    backend: str = typer.Option("auto", help="auto, native, mjx or mjx-warp"),
    out: Path = typer.Option(Path("out"), "-o", "--out", help="folder for scene.json, rollouts.png, best.gif, solve.json, solve.gif"),
    solve_too: bool = typer.Option(True, "--solve/--no-solve", help="also solve the scene with the autonomous planner"),
):
    """Generate a random scene, roll out a batch of noisy reaches (throughput), then solve it and render the motion."""
    import numpy as np
    from tqdm import tqdm

    from .dynamics import N_KNOTS, default_backend, make_batch_model, rollout
    from .scene import SceneError, save
    from .scene.random import random_scene
    from .scene.render import render_frames_gif, render_scene

    _check_backend(backend)
    if samples < 1:
        _fail("--samples must be at least 1")
    backend = default_backend() if backend == "auto" else backend
    try:
        scene = random_scene(preset, seed)
    except SceneError as e:
        _fail(str(e))
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        _fail(f"{out}: cannot make the output folder ({e.strerror or e})")
    save(scene, out / "scene.json")
    bm = make_batch_model(scene)
    goal = scene.objects[scene.goal_index]
    r0 = scene.robot
    # straight-line reach: end-effector to just short of the goal, fingers open in the second half
    dist = np.hypot(goal.x - r0.x, goal.y - r0.y) - 0.18 - 0.035
    heading = np.arctan2(goal.y - r0.y, goal.x - r0.x)
    T = N_KNOTS * bm.knot_dt
    base = np.zeros((N_KNOTS, 4))
    base[:, 0], base[:, 1] = dist / T * np.cos(heading), dist / T * np.sin(heading)
    base[:, 2] = (heading - r0.yaw) / T
    base[N_KNOTS // 2 :, 3] = 1.0
    rng = np.random.default_rng(seed)
    u = base[None] + rng.normal(0, 0.04, (samples, N_KNOTS, 4)) * [1, 1, 1, 0]
    u[0] = base
    typer.echo(f"scene {preset} seed {seed}: {len(scene.objects)} objects; backend {backend}; {samples} rollouts of {T:.1f} s")
    times = []
    for _ in tqdm(range(3), desc="rollout batches", unit="batch", file=sys.stderr):
        t = time.perf_counter()
        r = rollout(bm, bm.initial_state(), u[None], backend=backend)
        times.append(time.perf_counter() - t)
    steady = min(times[1:])
    steps = samples * N_KNOTS * bm.steps_per_knot
    g = bm.goal_slot[0]
    dgoal = np.hypot(*(r.ee[0, :, -1] - r.objects[0, :, -1, g, :2]).T)
    best = int(np.argmin(np.where(r.unstable[0], np.inf, dgoal)))
    render_scene(scene, path=out / "rollouts.png", robot_pose=r.robot[0, best, -1], object_poses=r.objects[0, best, -1][bm.slots[0]],
                 opening=1.0, trail=r.robot[0, best], title=f"{preset} seed {seed}: best of {samples} (ee–goal {dgoal[best]*100:.1f} cm)")
    render_frames_gif(scene, r.robot[0, best], r.objects[0, best][:, bm.slots[0]], u[best, np.r_[0, :N_KNOTS], 3].clip(0, 1),
                      out / "best.gif")
    typer.echo(f"first call {times[0]:.2f} s (includes compile/setup), steady {steady*1e3:.1f} ms per batch")
    typer.echo(f"throughput: {samples/steady:,.0f} rollouts/s, {steps/steady:,.0f} engine steps/s")
    typer.echo(f"best rollout {best}: end-effector {dgoal[best]*100:.1f} cm from the goal; max contact force "
               f"{r.contact_force[0, best].max():.1f} N; wrote {out}/scene.json, rollouts.png, best.gif")
    if solve_too:
        from .optim.replan import PlannerConfig, solve

        res = solve(scene, PlannerConfig(time_limit=60.0), backend=backend, seed=seed, bm=bm)
        verdict = "success" if res.success else f"failure ({res.failure})"
        (out / "solve.json").write_text(json.dumps(res.to_json(), indent=1))
        render_frames_gif(scene, res.robot_poses, res.object_poses, res.openings, out / "solve.gif")
        typer.echo(f"solve (autonomous, online replanning): {verdict} — planning {res.planning_time_s:.2f} s (wall), "
                   f"execution {res.execution_time_s:.2f} s (simulated), {res.iterations} iterations; "
                   f"wrote {out}/solve.json, solve.gif")


# ---------------------------------------------------------------------------
# rtc solve


@app.command("solve")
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
    from .optim.costs import CostConfig
    from .optim.replan import PLANNERS, PlannerConfig, solve
    from .optim.trajopt import OptConfig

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
    from .dynamics import make_batch_model

    bm = make_batch_model(scene)
    op, closer = None, contextlib.nullcontext()
    if planner.startswith("or-hitl"):
        if operator == "simulated":
            from .human.simulated import SimulatedOperator

            op = SimulatedOperator({0: bm}, seed=seed, poor=poor, backend="native")
            typer.echo("operator: simulated (not a person)")
        else:
            from .console import ConsoleOperator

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

        from .scene.render import render_frames_gif, render_scene

        with _output(render) as tmp:
            if render.suffix.lower() == ".gif":
                render_frames_gif(scene, res.robot_poses, res.object_poses, res.openings, tmp)
            else:
                render_scene(scene, path=tmp, robot_pose=res.robot_poses[-1], object_poses=np.asarray(res.object_poses[-1]),
                             opening=res.openings[-1], trail=np.asarray(res.robot_poses), title=f"{planner}: {verdict}")
        typer.echo(f"wrote {render}")


# ---------------------------------------------------------------------------
# rtc console


@app.command("console")
def console_cmd(
    paths: list[Path] = typer.Argument(..., help="scene JSON files, one robot each"),
    planner: str = typer.Option("or-hitl-adaptive", help="or-hitl-adaptive or or-hitl-fixed"),
    port: int = typer.Option(8000, help="port of the console page"),
    host: str = typer.Option("127.0.0.1", help="address to serve on; another than loopback needs --token"),
    token: Optional[str] = typer.Option(None, help="access token (required off loopback)"),
    help_after: float = typer.Option(20.0, help="or-hitl-fixed: seconds without success before asking"),
    time_limit: float = typer.Option(180.0, help="per robot: planning + human + execution seconds"),
    seed: int = typer.Option(0, help="optimiser and world seed"),
    json_out: Optional[Path] = typer.Option(None, "--json", help="write every robot's result as JSON here"),
):
    """Run each scene as a robot and let a person guide them from a browser page."""
    import threading

    from .optim.replan import PlannerConfig, solve

    if planner not in ("or-hitl-adaptive", "or-hitl-fixed"):
        _fail(f"--planner must be or-hitl-adaptive or or-hitl-fixed for the console, got {planner!r}")
    if not (time_limit > 0 and time_limit < float("inf")):
        _fail(f"--time-limit must be a positive number of seconds, got {time_limit}")
    scenes = [_load_scene(p) for p in paths]
    from .console import ConsoleOperator

    try:
        op = ConsoleOperator(host=host, port=port, token=token)
    except ValueError as e:
        _fail(str(e))
    results: dict[int, object] = {}
    cfg = PlannerConfig(planner=planner, time_limit=time_limit, help_after=help_after)

    def run(r: int) -> None:
        res = solve(scenes[r], cfg, backend="native", seed=seed + r, operator=op, robot=r,
                    on_update=lambda phase, scene, plan, r=r: op.update(r, phase, scene, plan))
        results[r] = res
        typer.echo(f"robot {r} ({paths[r].name}): {'success' if res.success else 'failure (' + str(res.failure) + ')'}, "
                   f"human {res.human_time_s:.1f} s (a person), {res.human_inputs} inputs")

    try:
        op.start()
    except OSError as e:
        _fail(f"cannot serve on {host}:{port} ({e.strerror or e})")
    try:
        for r, s in enumerate(scenes):
            op.update(r, "planning", s)
        typer.echo(f"console: {op.url}  ({len(scenes)} robots, planner {planner}; Ctrl-C to stop)")
        threads = [threading.Thread(target=run, args=(r,), daemon=True) for r in range(len(scenes))]
        for t in threads:
            t.start()
        for t in threads:
            while t.is_alive():
                t.join(0.5)
    except KeyboardInterrupt:
        typer.echo("stopped")
    finally:
        op.stop()
    if json_out is not None:
        with _output(json_out) as tmp:
            tmp.write_text(json.dumps({str(r): res.to_json() for r, res in sorted(results.items())}, indent=1))


def _check_backend(backend: str) -> None:
    """Fail with one line on an unknown backend, or on mjx-warp without warp-lang."""
    from .dynamics import BACKENDS

    if backend not in BACKENDS:
        _fail(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
    _require_warp(backend == "mjx-warp")


def _require_warp(needed: bool) -> None:
    """Fail with one line when the mjx-warp backend is asked for without warp-lang."""
    if needed:
        from .dynamics.mjx_backend import warp_available

        if not warp_available():
            _fail("backend mjx-warp needs the warp-lang package: pip install 'rtcjax[warp]'")


# ---------------------------------------------------------------------------
# rtc bench rollout


@bench_app.command("rollout")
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
    from .bench import rollout as br
    from .scene.build import SHAPES

    from .scene import SceneError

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


def main() -> None:
    app()


if __name__ == "__main__":  # pragma: no cover
    main()
