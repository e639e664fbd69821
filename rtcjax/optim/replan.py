"""Online replanning (thesis Algorithm 4), with and without the human, and its open-loop baseline.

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
  ``or-hitl-adaptive`` online; at a local minimum ask the operator for a
                     high-level action (thesis OR-HITL Adaptive).
  ``or-hitl-fixed``  online; ask after ``help_after`` s of planning without
                     success (Fixed z).
  ``adaptive-heuristic`` as Adaptive, the straight-line heuristic answering.

An action (object, x, y) switches to the push phase (push cost + shared
penalties, push initial trajectory); once the object is within tolerance of
the target the robot backs off 0.07 m and reaches. A push that stalls is
reported to the operator as failed and the operator is asked again.

Time: ``planning_time_s`` is measured wall time; ``execution_time_s`` is
simulated (knots executed × knot duration); ``human_time_s`` is simulated for
a simulated operator and measured for a person; the time limit counts all.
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

PLANNERS = ("autonomous", "ol-autonomous", "or-hitl-adaptive", "or-hitl-fixed", "adaptive-heuristic")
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
    help_after: float = 20.0           # s of planning without success before or-hitl-fixed asks (Fixed z)
    ask_min_iterations: int = 10       # Adaptive: iterations of the current phase before a local minimum may ask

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
    human_time_s: float = 0.0          # simulated for a simulated operator, measured for a person
    human_inputs: int = 0
    failed_inputs: int = 0             # rejected or failed actions
    first_help_iteration: int | None = None
    operator: str | None = None        # "simulated" | "person" | None (no human)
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


class _Help:
    """The human (or heuristic) side of a solve: asks, validates, times and counts (side effects live here)."""

    def __init__(self, planner, operator, bm, seed, backend, clock, log, robot=0):
        self.robot = robot
        self.planner, self.operator, self.bm, self.backend, self.clock, self.log = planner, operator, bm, backend, clock, log
        self.rng = np.random.default_rng(seed + 7919)
        self.human_time = 0.0
        self.inputs = 0
        self.failed = 0
        self.first_iteration: int | None = None

    def ask(self, snapshot, x, reason: str, message: str | None, iteration: int, plan=(), remaining: float = float("inf")):
        """The validated action, or None when no valid answer came within ``remaining`` seconds."""
        from ..human.actions import ActionError, validate_action
        from ..human.operator import HelpRequest
        from .heuristic import straight_line_action

        if self.first_iteration is None:
            self.first_iteration = iteration
        for _ in range(20):
            if self.planner == "adaptive-heuristic":
                action = straight_line_action(snapshot, self.bm, x, self.rng, self.backend)
            else:
                import asyncio

                t = self.clock()
                req = HelpRequest(self.robot, snapshot, reason, tuple(plan), message)
                left = remaining
                try:
                    action = asyncio.run(asyncio.wait_for(self.operator.ask(req), None if left == float("inf") else max(left, 0.0)))
                except asyncio.TimeoutError:
                    self.human_time += self.clock() - t
                    return None
                waited = self.clock() - t
                self.human_time += self.operator.last_delay_s if getattr(self.operator, "simulated", False) else waited
                remaining -= self.operator.last_delay_s if getattr(self.operator, "simulated", False) else waited
            self.inputs += 1
            try:
                action = validate_action(snapshot, action)
            except ActionError as e:
                self.failed += 1
                message = f"rejected: {e}"
                if self.operator is not None:
                    self.operator.report(self.robot, action, message)
                continue
            if self.log:
                who = "heuristic" if self.operator is None else ("simulated operator" if self.operator.simulated else "operator")
                self.log(f"help ({reason}) from the {who}: " + ("reach now" if action.is_reach(snapshot) else f"push {action.object} to ({action.x:.3f}, {action.y:.3f})"))
            return action
        return None

    def report(self, action, outcome: str):
        if outcome != "done":
            self.failed += 1
        if self.operator is not None:
            self.operator.report(self.robot, action, outcome)


def _ee_path(bm, x, traj) -> np.ndarray:
    """(n+1, 2) kinematic end-effector points of ``traj`` from state x (for display)."""
    from ..dynamics.rollout import ee_point

    p = [bm.robot_pose(x)]
    for u in traj:
        p.append(initial.integrate(p[-1], [u], bm.knot_dt))
    return ee_point(np.asarray(p))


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
    operator=None,
    robot: int = 0,
    on_update: Callable | None = None,
) -> SolveResult:
    """Plan and execute ``scene`` with ``cfg.planner``; returns a `SolveResult`.

    ``world_noise`` is the thesis's velocity-noise std (m/s); ``bm`` may pass a
    prebuilt `BatchModel` of the scene (to share compiled functions);
    ``operator`` (an `rtcjax.human.Operator`) answers the OR-HITL planners;
    ``robot`` is this problem's id in its requests; ``on_update(phase, scene,
    plan)`` hears each phase change ("planning", "waiting", "executing",
    "done", "failed") with the live scene and the plan's ee points (n+1, 2).
    """
    import jax

    from ..dynamics.rollout import default_backend

    if cfg.planner.startswith("or-hitl") and operator is None:
        raise ValueError(f"planner {cfg.planner} needs an operator")
    backend = default_backend() if backend == "auto" else backend
    bm = bm or make_batch_model(scene)
    world = World(bm, noise_std=world_noise, seed=seed, real=world_real, mismatch=mismatch)
    reach_task = C.reach_task(bm, cfg.cost)
    task = reach_task
    key = jax.random.PRNGKey(seed)
    dt, n = bm.knot_dt, 8
    goal = int(bm.goal_slot[0])
    online = cfg.planner != "ol-autonomous"
    asks = cfg.planner in ("or-hitl-adaptive", "or-hitl-fixed", "adaptive-heuristic")
    help_ = _Help(cfg.planner, operator, bm, seed, backend, clock, log, robot)

    def tell(phase, plan=()):
        if on_update is not None:
            on_update(phase, world.snapshot(), [tuple(map(float, p)) for p in plan])
    names = list(scene.names)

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
    action = None          # the push being carried out, or None while reaching
    push_slot = -1
    message: str | None = None
    since_help = 0.0       # planning seconds since the last help or success (Fixed z)
    phase_iters = 0        # optimiser iterations since the task last changed

    def elapsed() -> float:
        return planning + world.time + help_.human_time

    def push_done(x) -> bool:
        xy = bm.object_poses(x)[push_slot, :2]
        return bool(np.hypot(*(xy - task.target[0])) <= task.push_tol[0])

    def take(act, x):
        nonlocal action, push_slot
        if act is None or act.is_reach(scene):
            action, push_slot = None, -1
            return reach_task, initial.reach(bm.robot_pose(x), bm.object_poses(x)[goal, :2], n, dt)
        i = names.index(act.object)
        slot = int(bm.slots[0][i])
        kind = scene.objects[i].shape
        tol = cfg.cost.push_tol_cylinder if kind == "cylinder" else cfg.cost.push_tol_box
        action, push_slot = act, slot
        t = C.with_push(reach_task, 0, slot, (act.x, act.y), tol)
        return t, initial.push(bm.robot_pose(x), bm.object_poses(x)[slot, :2], (act.x, act.y), n, dt)

    def execute(u):
        """Run one knot in the world and record it (controls and frames for the render)."""
        rep = world.step(u)
        executed.append(np.asarray(u, float))
        frames_r.append(bm.robot_pose(rep.x).tolist())
        frames_o.append(bm.object_poses(rep.x)[bm.slots[0]].tolist())
        frames_g.append(float(u[3]))
        return rep

    # Knot by which the current plan promised its goal; a shifted plan is
    # re-checked against that knot, so the pad cannot push the goal ever later.
    deadline: int | None = None

    tell("planning")
    while True:
        if world_goal_reached(bm, x, reach_task, cfg.cost):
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
        need_help = None
        while not st.success[0]:
            now = planning + (clock() - t0)
            if now + world.time + help_.human_time >= cfg.time_limit:
                break
            if cfg.max_iterations is not None and iterations >= cfg.max_iterations:
                break
            key, k_it = jax.random.split(key)
            st = iterate(st, k_it, evaluate, cfg.opt)
            iterations += 1
            spent += 1
            phase_iters += 1
            stall, stuck = stall_update(stall, st.mean_cost, cfg.stall)
            minima = minima + 1 if stuck[0] else 0
            if log:
                log(
                    f"iter {iterations:4d}  cost {float(st.mean_cost[0]):9.1f}  best {float(st.cost[0]):9.1f}  "
                    + " ".join(f"{t} {float(getattr(st.breakdown, t)[0]):.0f}" for t in C.TERMS if float(getattr(st.breakdown, t)[0]) > 0)
                    + f"  t {planning + clock() - t0:6.2f} s" + ("  local-min" if stuck[0] else "")
                )
            if st.success[0]:
                break
            if cfg.planner in ("or-hitl-adaptive", "adaptive-heuristic") and stuck[0] and phase_iters >= cfg.ask_min_iterations:
                need_help = "local-minimum"
                break
            if cfg.planner == "or-hitl-fixed" and since_help + (clock() - t0) >= cfg.help_after:
                need_help = "timeout"
                break
            if not asks and minima >= cfg.restart_patience:
                key, k_r = jax.random.split(key)
                st = restart(st, k_r, evaluate, st.best, cfg.restart_scale, np.array([True]), cfg.opt)
                stall = stall_init(st.mean_cost)
                minima = 0
                restarts += 1
        dt_plan = clock() - t0
        planning += dt_plan
        since_help += dt_plan
        last_bd = st.breakdown
        if need_help is not None:
            if action is not None:             # stuck while pushing: that push failed
                help_.report(action, "failed: the push could not be planned")
                message = f"push of {action.object} failed"
            snap = world.snapshot()
            tell("waiting", _ee_path(bm, x, st.best[0]))
            act = help_.ask(snap, x, need_help, message, iterations, plan=[tuple(map(float, p)) for p in _ee_path(bm, x, st.best[0])],
                            remaining=cfg.time_limit - elapsed())
            message = None
            since_help = 0.0
            if act is None:
                failure = "timeout"
                break
            task, traj = take(act, x)
            deadline = None
            phase_iters = 0
            tell("planning")
            continue
        if not st.success[0]:
            if cfg.max_iterations is not None and iterations >= cfg.max_iterations:
                failure = "optimisation"
            else:
                failure = "execution" if feasible_executed else "timeout"
            break
        since_help = 0.0
        if spent and executed:
            replans += 1
        traj = st.best[0]
        tell("executing", _ee_path(bm, x, traj))
        # -- execution -------------------------------------------------------
        steps = [traj[0]] if online else list(traj)
        finished_push = False
        for u in steps:
            if elapsed() >= cfg.time_limit:
                break
            rep = execute(u)
            x = rep.x
            deadline -= 1
            if rep.unstable:
                failure = "unstable"
                break
            if action is not None and push_done(x):
                finished_push = True
                break
            if world_goal_reached(bm, x, reach_task, cfg.cost):
                break
        if failure:
            break
        feasible_executed = True
        if finished_push:
            help_.report(action, "done")
            rep = execute(initial.back_off(bm.robot_pose(x), dt)[0])
            x = rep.x
            if rep.unstable:
                failure = "unstable"
                break
            task, traj = take(None, x)
            deadline = None
            phase_iters = 0
            continue
        pose, gxy = bm.robot_pose(x), bm.object_poses(x)[goal, :2]
        if online:
            pad = initial.goal_pad(pose, traj[1:], gxy, dt) if action is None else np.zeros(4)
            traj = initial.shift(traj, pad)
        else:                                  # open loop: a fresh plan of the same phase
            task, traj = take(action, x)

    success = failure is None
    tell("done" if success else "failed")
    return SolveResult(
        success=success,
        failure=failure,
        planning_time_s=planning,
        execution_time_s=world.time,
        total_time_s=planning + world.time + help_.human_time,
        iterations=iterations,
        replanning_iterations=replans,
        restarts=restarts,
        cost=_breakdown_dict(last_bd) if last_bd is not None else {},
        controls=[u.tolist() for u in executed],
        planner=cfg.planner,
        backend=backend,
        seed=seed,
        world_noise=world_noise,
        human_time_s=help_.human_time,
        human_inputs=help_.inputs,
        failed_inputs=help_.failed,
        first_help_iteration=help_.first_iteration,
        operator=None if operator is None else ("simulated" if operator.simulated else "person"),
        robot_poses=frames_r,
        object_poses=frames_o,
        openings=frames_g,
    )


__all__ = ["PLANNERS", "FAILURES", "PlannerConfig", "SolveResult", "solve", "world_goal_reached"]
