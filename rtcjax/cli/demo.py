"""`rtc demo`: the README's main job (random scene, batch throughput, solve, render)."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import typer

from .common import _check_backend, _fail


def demo(
    preset: str = typer.Option("ch4", help="scene preset"),
    seed: int = typer.Option(0, help="scene and noise seed"),
    samples: int = typer.Option(120, help="noisy rollouts in the batch"),
    backend: str = typer.Option("auto", help="auto, native, mjx or mjx-warp"),
    out: Path = typer.Option(Path("out"), "-o", "--out", help="folder for scene.json, rollouts.png, best.gif, solve.json, solve.gif"),
    solve_too: bool = typer.Option(True, "--solve/--no-solve", help="also solve the scene with the autonomous planner"),
    robots: int = typer.Option(4, help="warehouse: robots (0: no warehouse)"),
    orders: int = typer.Option(8, help="warehouse: orders"),
):
    """Generate a random scene, roll out a batch of noisy reaches (throughput), solve it and render the motion;
    then run a small warehouse (robots × orders, one simulated operator) with its report in OUT/warehouse."""
    import numpy as np
    from tqdm import tqdm

    from ..dynamics import N_KNOTS, default_backend, make_batch_model, rollout
    from ..scene import SceneError, save
    from ..scene.gripper import EE_OFFSET
    from ..scene.random import random_scene
    from ..scene.render import render_frames_gif, render_scene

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
    dist = np.hypot(goal.x - r0.x, goal.y - r0.y) - EE_OFFSET - 0.035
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
                 opening=1.0, trail=r.robot[0, best], samples=r.robot[0],
                 title=f"{preset} seed {seed}: best of {samples} (ee–goal {dgoal[best]*100:.1f} cm)")
    render_frames_gif(scene, r.robot[0, best], r.objects[0, best][:, bm.slots[0]], u[best, np.r_[0, :N_KNOTS], 3].clip(0, 1),
                      out / "best.gif", title=f"{preset} seed {seed}: best of {samples} rollouts",
                      outcome=f"ee–goal {dgoal[best]*100:.1f} cm")
    typer.echo(f"first call {times[0]:.2f} s (includes compile/setup), steady {steady*1e3:.1f} ms per batch")
    typer.echo(f"throughput: {samples/steady:,.0f} rollouts/s, {steps/steady:,.0f} engine steps/s")
    typer.echo(f"best rollout {best}: end-effector {dgoal[best]*100:.1f} cm from the goal; max contact force "
               f"{r.contact_force[0, best].max():.1f} N; wrote {out}/scene.json, rollouts.png, best.gif")
    if solve_too:
        from ..fleet.solve import PlannerConfig, solve

        res = solve(scene, PlannerConfig(time_limit=60.0), backend=backend, seed=seed, bm=bm)
        verdict = "success" if res.success else f"failure ({res.failure})"
        (out / "solve.json").write_text(json.dumps(res.to_json(), indent=1))
        render_frames_gif(scene, res.robot_poses, res.object_poses, res.openings, out / "solve.gif",
                          title="autonomous (online replanning)", outcome=verdict)
        typer.echo(f"solve (autonomous, online replanning): {verdict} — planning {res.planning_time_s:.2f} s (wall), "
                   f"execution {res.execution_time_s:.2f} s (simulated), {res.iterations} iterations; "
                   f"wrote {out}/solve.json, solve.gif")
    if robots > 0:
        _warehouse(out / "warehouse", robots, orders, preset, seed, backend)


def _warehouse(folder: Path, robots: int, orders: int, preset: str, seed: int, backend: str) -> None:
    """The small warehouse of the main job: a fresh run folder each time (the demo's outputs are scratch)."""
    import shutil

    from tqdm import tqdm

    from ..fleet.warehouse import WarehouseConfig, WarehouseError, run_warehouse

    try:
        cfg = WarehouseConfig(robots=robots, orders=orders, preset=preset, seed=seed, planner="or-hitl-adaptive",
                              operators=1, backend=backend)
    except WarehouseError as e:
        _fail(str(e))
    shutil.rmtree(folder, ignore_errors=True)
    bar = tqdm(total=orders, desc="warehouse orders", unit="order", file=sys.stderr)

    def progress(c):
        bar.n = c["orders"]
        bar.set_postfix(fulfilled=c["successes"])
        bar.refresh()

    s = run_warehouse(cfg, folder, progress=progress)
    bar.close()
    typer.echo(f"\nwarehouse: {robots} robots, {orders} {preset} orders, planner or-hitl-adaptive, one simulated operator")
    rows = [("orders fulfilled", f"{s['successes']}/{s['orders']}"),
            ("optimisation s per order (mean)", f"{s['optimisation_time_s']['mean']:.2f}"),
            ("human s per order (mean, simulated)", f"{s['human_time_per_order_s']['mean']:.2f}"),
            ("total s per order (mean)", f"{s['mean_total_time_s']:.2f}"),
            ("requests for help", str(s["requests"])),
            ("orders per simulated hour", f"{s['orders_per_sim_hour']:.0f}"),
            ("wall time s", f"{s['wall_s_last_part']:.1f}")]
    w = max(len(k) for k, _ in rows)
    for k, v in rows:
        typer.echo(f"  {k:<{w}}  {v:>8}")
    typer.echo(f"wrote {folder}/summary.json, report.md, timeline.png, successes.png, times.png")
