"""Guided reaching through clutter (thesis Algorithm 1) over the batched tree searches, and the
unguided kinodynamic baselines, each executed in a `World`.

GRTC: a high-level action (object, x, y) from an action source → two approach states near the
object (`approach_states`, Fig. 3.3) → plan to either (``t_pushing`` s) → plan, from the approach
state reached, the push of the object into its target region (tolerance 0.1 m, ``t_pushing`` s)
→ execute both → the next action, until the action names the goal → plan the reach until
``t_overall``, execute it. A failed plan (or an action the scene refuses, `validate_action`)
goes back for the next action. Beyond the thesis, ``GRTCConfig.try_reach_s`` > 0 first plans the
reach alone for that long whenever the state is new (at the start, after each executed push) and
asks for an action only when that fails: guidance is spent only where the planner needs it; in that
mode a reach the source names that ends unsolved before ``t_overall`` (a full tree) is a failed
action too, and GRTC asks again.

Action sources: the straight-line heuristic (`HeuristicSource`, GRTC-Heuristic) and an
`Operator` (`OperatorSource`, GRTC-HITL: a `SimulatedOperator` or a person), asked with the
same `HelpRequest` and validated as in OR-HITL.

Time: ``t_overall`` counts planning (wall) and guidance time (a simulated operator's simulated
response times; the heuristic's wall time) and, when robots share an operator, the time spent
waiting for it; execution is simulated and reported apart (thesis §3.5.2: the
human-interaction time is inside the overall limit).

The loop is resumable: `grtc_steps` is a generator that yields an `Ask` each time it needs an
action and is sent a `Reply`, so one driver can interleave several robots that share one
operator (`rtcjax.fleet.search_parallel`); `solve_grtc` drives it with one action source.
"""

from __future__ import annotations

import asyncio
import math
import time
from dataclasses import dataclass, field
from typing import Callable, Generator, Protocol

import jax
import numpy as np

from ..dynamics import make_batch_model
from ..dynamics.world import World
from ..human.operator import HelpRequest
from ..optim.initial import base_for_ee
from ..optim.subgoal import ActionError, HighLevelAction, validate_action
from ..scene import gripper as G
from ..scene.geometry import overlaps
from ..scene.se2 import wrap_angle
from ..scene.spec import Scene
from . import kpiece, rrt
from . import problem as P
from .expand import SearchResult
from .space import Propagator, Validity, search_model

APPROACH_OFFSET = 0.055   # m: the end-effector this far from the object's enclosing circle (Fig. 3.3)


def approach_states(obj_xy, radius: float, target_xy, yaw_now: float = 0.0, offset: float = APPROACH_OFFSET) -> np.ndarray:
    """(2, 3) gripper base poses of the approach states x_a1, x_a2 (thesis Fig. 3.3).

    Both put the end-effector ``radius + offset`` behind the object centre on the target → object
    line (radius: the object's minimum enclosing circle); x_a1 turned 90° to the push direction
    (a sideways push, the gripper's side leading), x_a2 facing it (a forward push). Of the two
    90° turns, x_a1 takes the one nearer the gripper's current yaw ``yaw_now`` (rad).
    """
    o, t = np.asarray(obj_xy, float), np.asarray(target_xy, float)
    line = t - o
    n = float(np.hypot(*line))
    d = line / n if n > 1e-9 else np.array([1.0, 0.0])
    yaw = math.atan2(d[1], d[0])
    ee = o - (radius + offset) * d
    forward = base_for_ee(ee, yaw)
    sides = [base_for_ee(ee, yaw + s * math.pi / 2) for s in (1.0, -1.0)]
    side = min(sides, key=lambda p: abs(wrap_angle(p[2] - yaw_now, math)))
    return np.stack([side, forward])


def clear_of_walls(scene: Scene, poses) -> np.ndarray:
    """(k,) bool: the closed gripper at each base pose (k, 3) overlaps no wall and has no part
    behind the back wall or beyond a side wall's line within the shelf's depth.

    Such an approach state can never be reached (walls make states invalid), so GRTC drops it
    before planning rather than spend T_pushing on it."""
    s = scene.shelf
    walls = list(s.walls().values())

    def ok(p) -> bool:
        fp = G.footprint(*map(float, p), opening=0.0)
        if any(overlaps(f, w) for f in fp for w in walls):
            return False
        c = np.concatenate([f.corners() for f in fp])
        return not np.any((c[:, 0] > s.x_max) | (((c[:, 1] < s.y_min) | (c[:, 1] > s.y_max)) & (c[:, 0] > s.x_min)))

    return np.array([ok(p) for p in poses], bool)


def approachable(scene: Scene, action: HighLevelAction) -> bool:
    """True when some approach state of the push ``action`` in ``scene`` is clear of the walls."""
    o = scene.objects[scene.names.index(action.object)]
    r = scene.robot
    return bool(clear_of_walls(scene, approach_states((o.x, o.y), o.radius, (action.x, action.y), r.yaw)).any())


def simulated_operator(seed: int, poor: float = 0.0, median_s: float = 2.5, backend: str = "native",
                       give_up: int | None = None):
    """GRTC-HITL's simulated operator (`rtcjax.human.simulated.SimulatedOperator`): OR-HITL's, offering
    only pushes with an approach state clear of the walls (`approachable`); ``give_up``: it drops an object
    after that many failed pushes of it (None or 0: it ignores failure reports). ``rtc solve --operator
    simulated`` and the chapter-3 experiments all build it here."""
    from ..human.simulated import SimulatedOperator

    return SimulatedOperator(seed=seed, poor=poor, median_s=median_s, backend=backend, accept=approachable,
                             give_up=give_up)


# -- action sources -------------------------------------------------------------------------
class ActionSource(Protocol):
    label: str   # "heuristic" | "simulated" | "person"

    def next(self, scene: Scene, x, message: str | None) -> tuple[HighLevelAction | None, float]:
        """The next high-level action for the state x (nx,) of ``scene`` (its poses) and the seconds it took;
        ``message`` says why the previous action failed (None: it did, or there was none). None: no action."""
        ...


@dataclass
class HeuristicSource:
    """GRTC-Heuristic: the straight-line heuristic's action (`rtcjax.optim.heuristic`); its time is wall time.

    It proposes only pushes with an approach state clear of the walls (`approachable`, as the simulated
    operator): a placement of the blocker that GRTC would refuse unplanned is drawn again, and when none of
    ``tries`` is approachable it proposes the reach. (Without this, a blocker in a corner was proposed again and
    again, each refused at once, until ``max_actions`` ended the run long before ``t_overall``.)"""

    rng: np.random.Generator
    backend: str = "native"
    label: str = "heuristic"
    tries: int = 20

    def next(self, scene, x, message):
        from ..optim.heuristic import straight_line_action

        t0 = time.perf_counter()
        act = straight_line_action(scene, make_batch_model(scene), x, self.rng, self.backend, accept=approachable,
                                   tries=self.tries)
        return act, time.perf_counter() - t0


@dataclass
class OperatorSource:
    """GRTC-HITL: an `Operator` answers a `HelpRequest` (as in OR-HITL); its reported response time counts."""

    operator: object
    order: int = 0
    robot: int = 0

    @property
    def label(self) -> str:
        return "simulated" if self.operator.simulated else "person"

    def report(self, action: HighLevelAction, outcome: str) -> None:
        """Tell the operator what became of its action ("done", "failed: …"), as OR-HITL does."""
        self.operator.report(self.robot, action, outcome)

    def next(self, scene, x, message, t_s: float | None = None):
        """``t_s``: the robot's simulated time when it asks (s; None: unknown), passed on in the request."""
        req = HelpRequest(self.robot, scene, "retry" if message else "local-minimum", (), message, order=self.order, t_s=t_s)
        ans = asyncio.run(self.operator.ask(req))
        return ans.action, float(ans.response_s)


# -- configuration --------------------------------------------------------------------------
@dataclass(frozen=True)
class GRTCConfig:
    """Thesis ch. 3 values, with the batch sizes of a 2-core CPU run (B·m = 32–64 propagations an
    iteration: on a CPU the tree's depth per second matters more than its breadth; a GPU takes
    batches of thousands)."""

    t_overall: float = 300.0           # s: planning + guidance
    t_pushing: float = 10.0            # s: each approach and push plan
    push_tol: float = 0.1              # m: target region
    approach_tol_xy: float = 0.03      # m
    approach_tol_yaw: float = 0.2      # rad
    planner: str = "rrt"               # low-level planner: rrt | kpiece
    # the reach tree holds what 300 s of a 2-core CPU grows (16 384 filled after 130–210 s: session 26)
    # the reach restarts its tree on Luby's schedule of 24 iterations (`expand.search`; beyond the thesis)
    reach: rrt.RRTConfig = rrt.RRTConfig(batch=16, m=4, capacity=65536, goal_bias=0.1, restart=24)
    push: rrt.RRTConfig = rrt.RRTConfig(batch=8, m=4, capacity=4096, goal_bias=0.5)
    kpiece: kpiece.KPIECEConfig = kpiece.KPIECEConfig(batch=64, capacity=16384)
    max_actions: int = 1000            # proposed actions before giving up
    force_limit: float | None = None   # N: also invalid, any object contact force above this (ch. 4's limit; None: off)
    try_reach_s: float = 0.0           # s: before each action (at the start and after each executed push) first
                                       # plan the reach for this long and ask only if it fails; then a reach the
                                       # source names that ends unsolved early (a full tree) also goes back for
                                       # the next action (0: the thesis's Algorithm 1: ask first, that reach ends
                                       # the run). The try searches with the push settings (RRT: ``push``, goal
                                       # bias 0.5, one tree; KPIECE: goal bias ≥ 0.5): greedy, for the easy reaches
    reach_s: float = 0.0               # s: with try_reach_s > 0, a reach the source names is planned for at most
                                       # this long; unsolved by then, it goes back for the next action as a full
                                       # tree does (0: until t_overall). Beyond the thesis: a reach that has not
                                       # come in this long seldom comes, and another push is what frees it


def scaled(cfg: GRTCConfig, batch: int) -> GRTCConfig:
    """``cfg`` with every search expanding ``batch`` nodes an iteration (KPIECE: 4·batch, the same
    propagations a call as RRT's batch × m = 4) and trees of at least 16 iterations' growth."""
    if batch < 1:
        raise ValueError(f"batch must be at least 1, got {batch}")

    def r(c: rrt.RRTConfig) -> rrt.RRTConfig:
        return rrt.RRTConfig(**{**c.__dict__, "batch": batch, "capacity": max(c.capacity, 16 * batch * c.m)})

    k = kpiece.KPIECEConfig(**{**cfg.kpiece.__dict__, "batch": 4 * batch, "capacity": max(cfg.kpiece.capacity, 64 * batch)})
    return GRTCConfig(**{**cfg.__dict__, "reach": r(cfg.reach), "push": r(cfg.push), "kpiece": k})


@dataclass
class Outcome:
    """What a run did. Times in seconds; frames for rendering: robot poses (T, 3), object poses
    (T, n_scene, 3), openings (T,), the executed controls (T−1, 4)."""

    success: bool = False
    failure: str | None = None          # None | "optimisation" (a search ended unsolved before the limit:
                                        # a full tree; no action; max_actions proposed) | "timeout" | "execution" (the world missed the goal) | "unstable"
    planning_time_s: float = 0.0
    guidance_time_s: float = 0.0
    waiting_time_s: float = 0.0          # queued for an operator busy with other robots (simulated; 0 alone)
    execution_time_s: float = 0.0
    tree_nodes: int = 0
    propagations: int = 0
    searches: int = 0
    iterations: int = 0                  # search iterations (batched expansions), all searches
    control_duration_s: float = 1.0
    actions: int = 0                     # proposed high-level actions
    successful_actions: int = 0          # pushes planned and executed
    failed_actions: int = 0              # refused or not planned
    robot_poses: list = field(default_factory=list)
    object_poses: list = field(default_factory=list)
    openings: list = field(default_factory=list)
    controls: list = field(default_factory=list)
    log: list = field(default_factory=list)


class Runner:
    """One problem: the search model, propagator, the World, the clock and the bookkeeping."""

    def __init__(self, scene: Scene, cfg: GRTCConfig, key, backend: str = "native", world_noise: float = 0.0,
                 seed=0, clock: Callable[[], float] = time.perf_counter, log: Callable | None = None,
                 world_real: str = "planar", mismatch=None):
        self.scene, self.cfg, self.key, self.clock, self.echo = scene, cfg, key, clock, log
        self.bm = search_model(scene)
        self.prop = Propagator(self.bm, backend, Validity(force_limit=cfg.force_limit))
        self.world = World(self.bm, noise_std=world_noise, seed=seed, real=world_real, mismatch=mismatch)
        self.out = Outcome(control_duration_s=self.bm.knot_dt)
        self.x = self.world.observe()
        self._frame(self.x, 0.0)
        self._resume: tuple[bytes, int] | None = None   # (start state, schedule index) of the last unsolved reach

    # -- bookkeeping ----------------------------------------------------------------------
    def _frame(self, x, opening: float) -> None:
        bm = self.bm
        self.out.robot_poses.append(bm.robot_pose(x).tolist())
        self.out.object_poses.append(bm.object_poses(x)[bm.slots[0]].tolist())
        self.out.openings.append(float(opening))

    def note(self, line: str) -> None:
        self.out.log.append(line)
        if self.echo is not None:
            self.echo(line)

    def spent(self) -> float:
        """Seconds counted against ``t_overall``: planning + guidance + waiting for the operator."""
        return self.out.planning_time_s + self.out.guidance_time_s + self.out.waiting_time_s

    def timeline(self) -> float:
        """Where the robot is on its own timeline (s): `spent` plus the (simulated) execution so far."""
        return self.spent() + self.out.execution_time_s

    def left(self) -> float:
        return self.cfg.t_overall - self.spent()

    # -- planning and execution -----------------------------------------------------------
    def plan(self, problem: P.Problem, limit_s: float, kind: str) -> SearchResult:
        """One search of at most ``limit_s`` s with the configured low-level planner. A reach asked again from
        the state where the last reach ended unsolved (nothing executed since) goes on with that search's
        restart schedule (`expand.search`'s ``first_tree``): one interrupted search, not a new one."""
        self.key, k = jax.random.split(self.key)
        term = P.any_of(P.time_limit(max(limit_s, 1e-3)), P.solved())
        start = np.asarray(problem.start).tobytes()
        j = self._resume[1] if kind == "reach" and self._resume is not None and self._resume[0] == start else 1
        if self.cfg.planner == "kpiece":
            cfg = self.cfg.kpiece
            if kind != "reach":
                cfg = kpiece.KPIECEConfig(**{**cfg.__dict__, "goal_bias": max(cfg.goal_bias, 0.5)})
            res = kpiece.plan(problem, cfg, k, term, first_tree=j)
        else:
            res = rrt.plan(problem, self.cfg.reach if kind == "reach" else self.cfg.push, k, term, first_tree=j)
        if kind == "reach":
            self._resume = None if res.solved else (start, res.last_tree)
        o = self.out
        o.planning_time_s += res.planning_time_s
        o.tree_nodes += res.tree_size
        o.propagations += res.propagations
        o.searches += 1
        o.iterations += res.iterations
        self.note(f"{kind}: {'solved' if res.solved else 'failed (' + str(res.failure) + ')'} in {res.planning_time_s:.2f} s, "
                  f"{res.tree_size} nodes, {res.propagations} propagations, {len(res.controls)} controls, "
                  f"goal distance {res.goal_distance:.3f}")
        return res

    def execute(self, controls) -> bool:
        """Execute ``controls`` (T, 4) in the World; False if it went unstable."""
        for u in np.asarray(controls):
            rep = self.world.step(u)
            self.out.execution_time_s += self.bm.knot_dt
            self.out.controls.append(np.asarray(u, float).tolist())
            self._frame(rep.x, float(u[3]))
            self.x = rep.x
            if rep.unstable:
                self.out.failure = "unstable"
                return False
        return True

    def snapshot(self) -> Scene:
        return self.world.snapshot()

    def reached(self) -> bool:
        bm = self.bm
        g = P.ReachGoal(int(bm.goal_slot[0]))
        return bool(g.satisfied(bm.robot_pose(self.x)[None], bm.object_poses(self.x)[None])[0])

    def reach(self, retry: bool = False, limit_s: float = 0.0) -> Outcome | str:
        """Plan the reach until the overall limit, execute it, judge it in the World. ``retry``: a search
        that ended unsolved before the overall limit (a full tree, or ``limit_s`` s > 0 passed) returns its
        failure ("time": the limit passed; else the tree's) and the caller asks again, instead of failing the run."""
        o = self.out
        if self.left() <= 0:
            o.failure = "timeout"
            return o
        capped = retry and 0 < limit_s < self.left()
        res = self.plan(P.reach_problem(self.prop, self.x), limit_s if capped else self.left(), "reach")
        if not res.solved:
            if retry and (res.failure != "time" or capped) and self.left() > 0:
                return str(res.failure)
            o.failure = "timeout" if res.failure == "time" else "optimisation"
            return o
        if not self.execute(res.controls):
            return o
        o.success = self.reached()
        o.failure = None if o.success else "execution"
        return o


def solve_unguided(scene: Scene, cfg: GRTCConfig, key, **kw) -> Outcome:
    """RRT or KPIECE (``cfg.planner``) straight to the goal region, then execute (thesis ch. 3 baselines)."""
    return Runner(scene, cfg, key, **kw).reach()


def _report(source, action, outcome: str) -> None:
    if hasattr(source, "report"):
        source.report(action, outcome)


@dataclass(frozen=True)
class Ask:
    """GRTC asks for its next high-level action: the world's snapshot ``scene``, the state ``x`` (nx,),
    why the previous action failed (``message``; None: it did not, or there was none), when, on the
    robot's timeline (``t_s``: planning + guidance + waiting + execution so far, s), and the seconds
    of ``t_overall`` it has left (``left_s``: a shared operator books no time past them)."""

    scene: Scene
    x: np.ndarray
    message: str | None
    t_s: float
    left_s: float = math.inf


@dataclass(frozen=True)
class Reply:
    """The answer to an `Ask`: the action (None: the source has none), the seconds producing it took
    (guidance time) and the seconds the robot queued before its answer began (waiting time)."""

    action: HighLevelAction | None
    took_s: float
    waited_s: float = 0.0


def grtc_steps(run: Runner, report: Callable[[HighLevelAction, str], None] | None = None) -> Generator[Ask, Reply, Outcome]:
    """Algorithm 1 on ``run`` as a generator: yields an `Ask` whenever it needs an action, is sent the
    `Reply`, and returns the `Outcome`. ``report(action, outcome)`` hears what became of each action
    ("done", "failed: …"), as OR-HITL tells its operator."""
    cfg, o, bm = run.cfg, run.out, run.bm
    tell = report or (lambda a, outcome: None)
    message = None
    while run.left() > 0 and o.actions < cfg.max_actions:
        if cfg.try_reach_s > 0 and message is None:   # the state is new: first try the reach on its own
            r = run.plan(P.reach_problem(run.prop, run.x), min(cfg.try_reach_s, run.left()), "try-reach")
            if r.solved:
                if not run.execute(r.controls):
                    return o
                if run.reached():
                    o.success, o.failure = True, None
                    return o
                run.note("try-reach: executed, but the world missed the goal")
            if run.left() <= 0:
                break
        snap = run.snapshot()
        reply = yield Ask(snap, run.x, message, run.timeline(), run.left())
        act = reply.action
        o.guidance_time_s += reply.took_s
        o.waiting_time_s += reply.waited_s
        if act is None:                      # the source has no action to give (NAMO found no plan)
            run.note("no high-level action: the action source found no plan")
            o.failure = "optimisation"
            return o
        o.actions += 1
        if run.left() <= 0:                  # the answer came after the overall limit
            run.note(f"action {o.actions}: arrived after T_overall ({run.spent():.1f} s)")
            break
        try:
            act = validate_action(snap, act)
        except ActionError as e:
            o.failed_actions += 1
            message = f"rejected: {e}"
            run.note(f"action {o.actions}: {message}")
            tell(act, f"failed: {message}")
            continue
        if act.is_reach(snap):
            run.note(f"action {o.actions}: reach the goal")
            done = run.reach(retry=cfg.try_reach_s > 0, limit_s=cfg.reach_s)
            if isinstance(done, Outcome):
                return done
            o.failed_actions += 1
            message = "could not plan the reach to the goal " + (
                f"within the reach limit ({cfg.reach_s:g} s)" if done == "time" else "(the search tree filled)")
            tell(act, f"failed: {message}")
            continue
        i = snap.names.index(act.object)
        obj = snap.objects[i]
        slot = int(bm.slots[0][i])
        run.note(f"action {o.actions}: push {act.object} to ({act.x:.3f}, {act.y:.3f})")
        poses = approach_states((obj.x, obj.y), obj.radius, (act.x, act.y), float(bm.robot_pose(run.x)[2]))
        poses = poses[clear_of_walls(snap, poses)]
        if len(poses) == 0:
            o.failed_actions += 1
            message = f"{act.object} cannot be approached for that push: both approach states are in a wall"
            run.note(f"action {o.actions}: {message}")
            tell(act, f"failed: {message}")
            continue
        a = run.plan(P.pose_problem(run.prop, run.x, poses, cfg.approach_tol_xy, cfg.approach_tol_yaw),
                     min(cfg.t_pushing, run.left()), "approach")
        if not a.solved:
            o.failed_actions += 1
            message = f"could not plan the approach to {act.object}"
            tell(act, f"failed: {message}")
            continue
        b = run.plan(P.push_problem(run.prop, a.states[-1], slot, (act.x, act.y), cfg.push_tol),
                     min(cfg.t_pushing, run.left()), "push")
        if not b.solved:
            o.failed_actions += 1
            message = f"could not plan the push of {act.object}"
            tell(act, f"failed: {message}")
            continue
        if not run.execute(np.concatenate([a.controls, b.controls])):
            return o
        o.successful_actions += 1
        tell(act, "done")
        message = None
    if o.actions >= cfg.max_actions and run.left() > 0:   # the source's actions ran out, not the time
        run.note(f"gave up after {o.actions} proposed actions (max_actions), {run.left():.1f} s before T_overall")
        o.failure = "optimisation"
    else:
        o.failure = "timeout"
    return o


def drive(steps: Generator[Ask, Reply, Outcome], answer: Callable[[Ask], Reply]) -> Outcome:
    """Run one `grtc_steps` generator to its end, answering each `Ask` with ``answer``."""
    try:
        ask = next(steps)
        while True:
            ask = steps.send(answer(ask))
    except StopIteration as stop:
        return stop.value


def solve_grtc(scene: Scene, source: ActionSource, cfg: GRTCConfig, key, **kw) -> Outcome:
    """Algorithm 1 with ``source`` giving the high-level actions; see the module doc."""
    run = Runner(scene, cfg, key, **kw)
    return drive(grtc_steps(run, lambda a, outcome: _report(source, a, outcome)),
                 lambda ask: Reply(*source.next(ask.scene, ask.x, ask.message)))


__all__ = ["APPROACH_OFFSET", "approach_states", "clear_of_walls", "approachable", "simulated_operator", "ActionSource", "HeuristicSource", "OperatorSource", "GRTCConfig", "scaled",
           "Outcome", "Ask", "Reply",
           "Runner", "solve_unguided", "grtc_steps", "drive", "solve_grtc"]
