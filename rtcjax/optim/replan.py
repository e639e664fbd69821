"""Online replanning (thesis Algorithm 4, without the human) and its open-loop baseline.

`solve` is the edge where side effects live: the `World` executes controls,
the wall clock measures planning time, and a ``log`` callback reports each
iteration. Everything it calls in `trajopt`, `costs`, `stall` and `initial`
is pure.

Planners:
  ``autonomous``     optimise until feasible, execute the first control, drop
                     it, pad the end with a goal-directed control, re-check the
                     remaining plan on the observed state, re-optimise if needed.
  ``ol-autonomous``  optimise until feasible, execute the whole trajectory,
                     re-optimise (from a fresh reach) only at its end.

Time: ``planning_time_s`` is measured wall time; ``execution_time_s`` is
simulated (knots executed × knot duration); the time limit counts both.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Callable

import numpy as np

from ..dynamics import make_batch_model
from ..dynamics.world import Mismatch, World
from ..scene.spec import Scene
from . import costs as C
from . import initial
from .stall import StallConfig, stall_init, stall_update
from .trajopt import OptConfig, init, iterate, make_evaluator, restart

PLANNERS = ("autonomous", "ol-autonomous")
FAILURES = (None, "optimisation", "execution", "timeout", "unstable")


@dataclass(frozen=True)
class PlannerConfig:
    planner: str = "autonomous"
    time_limit: float = 180.0          # s, planning (wall) + execution (simulated)
    max_iterations: int | None = None  # optimiser iterations before failure = "optimisation"
    cost: C.CostConfig = field(default_factory=C.CostConfig)
    opt: OptConfig = field(default_factory=OptConfig)
    stall: StallConfig = field(default_factory=StallConfig)
    restart_scale: float = 3.0         # noise multiple for a restart after a local minimum
    restart_patience: int = 4          # local minima in a row before a restart

    def __post_init__(self):
        if self.planner not in PLANNERS:
            raise ValueError(f"unknown planner {self.planner!r}; choose one of {', '.join(PLANNERS)}")
        if not (self.time_limit > 0 and np.isfinite(self.time_limit)):
            raise ValueError(f"time limit must be a positive number of seconds, got {self.time_limit}")


@dataclass
class SolveResult:
    success: bool
    failure: str | None
    planning_time_s: float
    execution_time_s: float
    total_time_s: float
    iterations: int
    replanning_iterations: int
    restarts: int
    cost: dict
    controls: list
    planner: str
    backend: str
    seed: int
    world_noise: float
    robot_poses: list = field(default_factory=list)      # (T, 3) world poses at each executed knot
    object_poses: list = field(default_factory=list)     # (T, n_scene, 3)
    openings: list = field(default_factory=list)         # (T,)

    def to_json(self) -> dict:
        d = asdict(self)
        for k in ("robot_poses", "object_poses", "openings"):
            d.pop(k)
        return d


def _breakdown_dict(bd: C.Breakdown, r: int = 0) -> dict:
    return {name: float(np.asarray(getattr(bd, name))[r]) for name in C.Breakdown._fields}


def world_goal_reached(bm, x, task: C.Task, cfg: C.CostConfig) -> bool:
    """Goal test on an observed state x (nx,)."""
    from ..dynamics.rollout import in_hand

    rob = bm.robot_pose(x)[None, None]
    obj = bm.object_poses(x)[None, None]
    return bool(C.goal_reached(rob, obj, in_hand(rob, obj), task.goal_slot, cfg)[0, 0])


def solve(
    scene: Scene,
    cfg: PlannerConfig = PlannerConfig(),
    backend: str = "auto",
    seed: int = 0,
    world_noise: float = 0.0,
    world_real: str = "planar",
    mismatch: Mismatch | None = None,
    log: Callable[[str], None] | None = None,
    clock: Callable[[], float] = time.perf_counter,
    bm=None,
) -> SolveResult:
    """Plan and execute ``scene`` with ``cfg.planner``; returns a `SolveResult`.

    ``world_noise`` is the thesis's velocity-noise std (m/s); ``bm`` may pass a
    prebuilt `BatchModel` of the scene (to share compiled functions).
    """
    import jax

    from ..dynamics.rollout import default_backend

    backend = default_backend() if backend == "auto" else backend
    bm = bm or make_batch_model(scene)
    world = World(bm, noise_std=world_noise, seed=seed, real=world_real, mismatch=mismatch)
    task = C.reach_task(bm, cfg.cost)
    key = jax.random.PRNGKey(seed)
    dt, n = bm.knot_dt, 8
    goal = int(bm.goal_slot[0])
    online = cfg.planner == "autonomous"

    x = world.observe()
    traj = initial.reach(bm.robot_pose(x), bm.object_poses(x)[goal, :2], n, dt)
    planning = 0.0
    executed: list[np.ndarray] = []
    frames_r = [bm.robot_pose(x).tolist()]
    frames_o = [bm.object_poses(x)[bm.slots[0]].tolist()]
    frames_g = [0.0]
    iterations = replans = restarts = 0
    feasible_executed = False
    failure: str | None = None
    last_bd = None

    def elapsed() -> float:
        return planning + world.time

    # Knot by which the current plan promised the goal; a shifted plan is
    # re-checked against that knot, so the pad cannot push the goal ever later.
    deadline: int | None = None

    while True:
        if world_goal_reached(bm, x, task, cfg.cost):
            break
        if elapsed() >= cfg.time_limit:
            failure = "execution" if feasible_executed else "timeout"
            break
        # -- optimisation (Algorithm 5) -----------------------------------
        t0 = clock()
        evaluate = make_evaluator(bm, x[None], task, cfg.cost, backend)
        st = None
        if deadline is not None and deadline >= 1:
            st = init(make_evaluator(bm, x[None], task, cfg.cost, backend, horizon=deadline), traj[None])
        if st is None or not st.success[0]:
            st = init(evaluate, traj[None])
            deadline = n
        stall = stall_init(st.mean_cost)
        minima = 0
        spent = 0
        while not st.success[0]:
            if planning + (clock() - t0) + world.time >= cfg.time_limit:
                break
            if cfg.max_iterations is not None and iterations >= cfg.max_iterations:
                break
            key, k_it = jax.random.split(key)
            st = iterate(st, k_it, evaluate, cfg.opt)
            iterations += 1
            spent += 1
            stall, stuck = stall_update(stall, st.mean_cost, cfg.stall)
            minima = minima + 1 if stuck[0] else 0
            if log:
                log(
                    f"iter {iterations:4d}  cost {float(st.mean_cost[0]):9.1f}  best {float(st.cost[0]):9.1f}  "
                    + " ".join(f"{t} {float(getattr(st.breakdown, t)[0]):.0f}" for t in C.TERMS if float(getattr(st.breakdown, t)[0]) > 0)
                    + f"  t {planning + clock() - t0:6.2f} s" + ("  local-min" if stuck[0] else "")
                )
            if minima >= cfg.restart_patience and not st.success[0]:
                key, k_r = jax.random.split(key)
                st = restart(st, k_r, evaluate, st.best, cfg.restart_scale, np.array([True]))
                stall = stall_init(st.mean_cost)
                minima = 0
                restarts += 1
        planning += clock() - t0
        last_bd = st.breakdown
        if not st.success[0]:
            if cfg.max_iterations is not None and iterations >= cfg.max_iterations:
                failure = "optimisation"
            else:
                failure = "execution" if feasible_executed else "timeout"
            break
        if spent and executed:
            replans += 1
        traj = st.best[0]
        # -- execution -------------------------------------------------------
        steps = [traj[0]] if online else list(traj)
        for u in steps:
            if elapsed() >= cfg.time_limit:
                break
            rep = world.step(u)
            deadline -= 1
            executed.append(np.asarray(u, float))
            x = rep.x
            frames_r.append(bm.robot_pose(x).tolist())
            frames_o.append(bm.object_poses(x)[bm.slots[0]].tolist())
            frames_g.append(float(u[3]))
            if rep.unstable:
                failure = "unstable"
                break
            if world_goal_reached(bm, x, task, cfg.cost):
                break
        if failure:
            break
        feasible_executed = True
        pose, gxy = bm.robot_pose(x), bm.object_poses(x)[goal, :2]
        if online:
            traj = initial.shift(traj, initial.goal_pad(pose, traj[1:], gxy, dt))
        else:
            traj = initial.reach(pose, gxy, n, dt)

    success = failure is None
    return SolveResult(
        success=success,
        failure=failure,
        planning_time_s=planning,
        execution_time_s=world.time,
        total_time_s=planning + world.time,
        iterations=iterations,
        replanning_iterations=replans,
        restarts=restarts,
        cost=_breakdown_dict(last_bd) if last_bd is not None else {},
        controls=[u.tolist() for u in executed],
        planner=cfg.planner,
        backend=backend,
        seed=seed,
        world_noise=world_noise,
        robot_poses=frames_r,
        object_poses=frames_o,
        openings=frames_g,
    )


__all__ = ["PLANNERS", "FAILURES", "PlannerConfig", "SolveResult", "solve", "world_goal_reached"]
