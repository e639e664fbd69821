"""One planning step for a whole fleet: R robots advance together (thesis Algorithm 4, batched).

The per-robot planning state is a `FleetState` (host arrays of (R, …) for the
phase machine, JAX arrays for the optimiser), and three functions advance it,
state in, state out, returning *effects* for the edges instead of performing
them:

* `step` — every robot in `Phase.PLANNING` takes part in **one** batched
  call (`rtcjax.optim.batch.Core.plan`): a robot that starts an optimisation
  episode checks its shifted plan (or, after a restart, rolls out its
  perturbed mean), every other robot without a feasible plan makes one
  optimiser iteration; robots that hold a feasible plan emit the next knot to
  execute (`Execute`); stuck robots whose policy asks emit `Ask`. A robot
  whose check fails iterates from the next step on, so each robot sees the
  same sequence of rollouts and draws as in a loop of its own.
* `observe` — feed the outcome of executed knots (`World.step` reports).
* `answer` — feed an operator's (or the heuristic's) high-level action;
  `refuse` — a PGF bid lost its window: the robot plans on.
* With ``PlannerConfig.plan_while_queued`` a robot that asks stays in
  `Phase.PLANNING` (``Robots.asking``) and plans on, restarts included, until
  the edge hands its request to an operator (`serve`: then it waits for the
  answer); a feasible plan found first withdraws the request (`Withdraw`).

Robots executing, waiting, backing off, done or failed never block the
others. Time: each batched call's measured wall time is charged to every
robot that took part in it (the robot waited that long for its plan), as its
planning time; execution time is simulated (knots × knot duration) and human
time is what the edge reports (simulated for a simulated operator, measured
for a person). The time limit counts all three.

A robot's random draws come from its own key (split only when it iterates
or restarts), so its result does not depend on which robots share its batch.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..dynamics.types import in_hand
from ..scene.gripper import ee_point
from . import costs as C
from . import initial
from .batch import Core
from .phases import FAILURES, REASONS, Phase
from .planners import PlannerConfig, Policy
from .stall import StallState, stall_init
from .trajopt import OptState, perturb, restart, robot_keys, start

# The small state updates between batched calls, compiled once per shape (eager
# jnp would compile every op anew and count it as planning time).
_start = jax.jit(start)
_restart = jax.jit(restart)
_perturb = jax.jit(perturb, static_argnums=(2, 3))
_perturb_each = jax.jit(perturb, static_argnums=(3,))   # a noise multiple per robot (PlannerConfig.restart_growth)
_stall_init = jax.jit(stall_init)
# or-hitl-sampled: one uniform draw per robot from its key (folded, so the draw consumes no key)
_draws = jax.jit(jax.vmap(lambda k: jax.random.uniform(jax.random.fold_in(k, 0x5A3))))


# -- effects (what the edges must do) -------------------------------------------
@dataclass(frozen=True)
class Execute:
    """Run ``control`` (4,) for one knot in robot ``robot``'s World, then `observe` the report."""

    robot: int
    control: np.ndarray


@dataclass(frozen=True)
class Ask:
    """Robot ``robot`` waits for a high-level action; ``plan`` (n+1, 2) ee points of its best plan (m)."""

    robot: int
    reason: str
    message: str | None
    plan: np.ndarray
    iteration: int
    gain: float = 0.0     # PGF: the predicted gain of help that made the robot bid (cost units)


@dataclass(frozen=True)
class Withdraw:
    """Robot ``robot`` no longer needs the help it asked for (plan_while_queued: it found a feasible plan, or its
    order ended, before an operator took the request): drop its queued request or bid."""

    robot: int
    reason: str    # "solved" | "finished"


@dataclass(frozen=True)
class Report:
    """Tell whoever gave ``action`` what became of it ("done", "failed: …")."""

    robot: int
    action: object
    outcome: str


@dataclass(frozen=True)
class Iterated:
    """Robot ``robot`` made optimiser iteration ``iteration`` (for logs and event files)."""

    robot: int
    iteration: int
    mean_cost: float
    cost: float
    breakdown: dict
    stuck: bool
    planning_s: float
    task: str = "goal"    # "goal": reaching the goal object; "push": a human input's push


@dataclass(frozen=True)
class Finished:
    robot: int
    success: bool
    failure: str | None


# -- state ------------------------------------------------------------------------
class Robots(NamedTuple):
    """Host-side per-robot arrays (leading axis R). Times in seconds.

    phase: `Phase` values; fresh: planning robots that start an optimisation
    episode at the next step; restart: planning robots whose perturbed mean
    (held in ``traj``) the next step rolls out; x: (R, nx) last observed world state;
    traj: (R, n, 4) the plan to start from, or being executed; deadline: the
    knot by which the plan promised its goal (−1: none); cursor/end: the
    knots of ``traj`` being executed; iterations, replans, restarts: totals;
    spent: iterations of this episode; phase_iters: iterations since the task
    last changed; minima: local minima in a row; knots: knots executed;
    planning_s (wall), exec_s (simulated), human_s (the answers' response times),
    queued_s (waiting for a free operator, simulated); queued_planning_s: time a
    request queued while its robot planned on (plan_while_queued; inside planning_s,
    not counted twice); asking: a request of a planning robot is queued
    (plan_while_queued); since_help_s: planning
    since the last help or success; feasible_executed: part of a plan ran;
    failure / reason: indices into `FAILURES` / `REASONS`; inputs,
    failed_inputs: human inputs given and rejected or failed;
    first_help: the iteration of the first request (−1: none).
    """

    phase: np.ndarray
    fresh: np.ndarray
    restart: np.ndarray
    x: np.ndarray
    traj: np.ndarray
    deadline: np.ndarray
    cursor: np.ndarray
    end: np.ndarray
    iterations: np.ndarray
    replans: np.ndarray
    restarts: np.ndarray
    spent: np.ndarray
    phase_iters: np.ndarray
    minima: np.ndarray
    knots: np.ndarray
    planning_s: np.ndarray
    exec_s: np.ndarray
    human_s: np.ndarray
    queued_s: np.ndarray
    since_help_s: np.ndarray
    feasible_executed: np.ndarray
    failure: np.ndarray
    reason: np.ndarray
    inputs: np.ndarray
    failed_inputs: np.ndarray
    first_help: np.ndarray
    history: np.ndarray     # (R, 3, 3) (reach, force, blocker) of the best trajectory at iterations i−2, i−1, i
    gain: np.ndarray        # (R,) the last predicted gain of help (PGF), 0 otherwise
    asking: np.ndarray      # (R,) bool: plan_while_queued, a request is queued while the robot plans on
    queued_planning_s: np.ndarray   # (R,) s its requests queued while it planned on (plan_while_queued)

    def copy(self) -> "Robots":
        return Robots(*(a.copy() for a in self))

    def elapsed(self) -> np.ndarray:
        """(R,) s counted against the time limit: planning + execution + human + queued for an operator."""
        return self.planning_s + self.exec_s + self.human_s + self.queued_s


class FleetState(NamedTuple):
    """Everything that changes while R robots plan: see `Robots`; task (numpy `Task`), opt and stall
    (JAX, (R, …)), keys (R, 2); actions: per robot the push being carried out (or None);
    messages: feedback for the robot's next help request."""

    robots: Robots
    task: C.Task
    opt: OptState
    stall: StallState
    keys: jax.Array
    actions: tuple
    messages: tuple


@dataclass(frozen=True, eq=False)
class Fleet:
    """What does not change while the robots plan: the batch model, the core, the planner."""

    bm: object
    core: Core
    cfg: PlannerConfig
    gain: Callable | None = None   # PGF: features (M, 10) -> predicted gain of help (M,) (rtcjax.predict)

    @staticmethod
    def make(bm, cfg: PlannerConfig, backend: str = "auto", gain: Callable | None = None, devices: int | str = 1) -> "Fleet":
        """``devices``: local devices the robot axis is split over ("all" or N; JAX backends only, see `Core`)."""
        if cfg.policy.ask == "gain" and gain is None:
            raise ValueError(f"planner {cfg.planner} needs a predictor of the gain of help")
        return Fleet(bm, Core(bm, backend, cfg.cost, cfg.opt, cfg.stall, devices), cfg, gain)

    def with_model(self, bm) -> "Fleet":
        """The same fleet on ``bm`` (`BatchModel.with_scenes` of this one's: the compiled core carries over)."""
        self.core.bm = bm
        return Fleet(bm, self.core, self.cfg, self.gain)

    @property
    def policy(self) -> Policy:
        return self.cfg.policy

    @property
    def n(self) -> int:
        return self.cfg.n_knots

    @property
    def dt(self) -> float:
        return self.bm.knot_dt


def init(fleet: Fleet, x0, order_ids, seed: int, rows=None) -> FleetState:
    """Every robot planning its straight reach from its observed state ``x0`` (R, nx).

    ``order_ids`` (R,) int: each robot's order id; with ``seed`` they give its key. ``rows`` (R,) bool: only these
    robots' reaches are built, the others' trajectories are zeros (`reset_robots` keeps their own).
    """
    bm, n, R = fleet.bm, fleet.n, fleet.bm.R
    x0 = np.asarray(x0, np.float64)
    traj = np.zeros((R, n, 4))
    for r in range(R) if rows is None else np.nonzero(rows)[0]:
        traj[r] = initial.reach(bm.robot_pose(x0[r]), bm.object_poses(x0[r])[bm.goal_slot[r], :2], n, fleet.dt)
    zi, zf = np.zeros(R, np.int64), np.zeros(R)
    robots = Robots(
        phase=np.full(R, int(Phase.PLANNING), np.int8), fresh=np.ones(R, bool), restart=np.zeros(R, bool), x=x0.copy(), traj=traj,
        deadline=np.full(R, -1, np.int64), cursor=zi.copy(), end=zi.copy(), iterations=zi.copy(), replans=zi.copy(),
        restarts=zi.copy(), spent=zi.copy(), phase_iters=zi.copy(), minima=zi.copy(), knots=zi.copy(),
        planning_s=zf.copy(), exec_s=zf.copy(), human_s=zf.copy(), queued_s=zf.copy(), since_help_s=zf.copy(),
        feasible_executed=np.zeros(R, bool), failure=np.zeros(R, np.int8), reason=np.zeros(R, np.int8),
        inputs=zi.copy(), failed_inputs=zi.copy(), first_help=np.full(R, -1, np.int64),
        history=np.zeros((R, 3, 3)), gain=zf.copy(), asking=np.zeros(R, bool), queued_planning_s=zf.copy(),
    )
    task = C.reach_task(bm, fleet.cfg.cost)
    f32 = lambda v: jnp.full(R, v, jnp.float32)  # noqa: E731  (typed: a weak type would compile anew)
    zero_bd = C.Breakdown(*(f32(0.0) for _ in C.Breakdown._fields))
    u = jnp.asarray(traj, jnp.float32)
    opt = OptState(u, f32(jnp.inf), u, f32(jnp.inf), zero_bd, jnp.zeros(R, bool), jnp.zeros(R, jnp.int32))
    return FleetState(robots, task, opt, stall_init(f32(jnp.inf)), robot_keys(seed, order_ids),
                      (None,) * R, (None,) * R)


# -- helpers (pure) ---------------------------------------------------------------
def _set(t: tuple, r: int, v) -> tuple:
    return t[:r] + (v,) + t[r + 1:]


def ee_path(bm, x, traj, dt: float) -> np.ndarray:
    """(n+1, 2) kinematic end-effector points of ``traj`` (n, 4) from state x (for display)."""
    p = [bm.robot_pose(x)]
    for u in np.asarray(traj):
        p.append(initial.integrate(p[-1], [u], dt))
    return ee_point(np.asarray(p))


def breakdowns(opt: OptState) -> dict[str, np.ndarray]:
    """Every robot's best-trajectory cost terms, host arrays (R,) by name (one transfer a term)."""
    return {name: np.asarray(getattr(opt.breakdown, name)) for name in C.Breakdown._fields}


def breakdown_of(opt: OptState, r: int, terms: dict[str, np.ndarray] | None = None) -> dict:
    """The cost terms of robot r's best trajectory (``terms``: `breakdowns(opt)` when already taken)."""
    terms = breakdowns(opt) if terms is None else terms
    return {name: float(v[r]) for name, v in terms.items()}


def _withdraw(rb: Robots, r: int, why: str, effects: list) -> None:
    if rb.asking[r]:
        rb.asking[r] = False
        effects.append(Withdraw(int(r), why))


def _fail(rb: Robots, r: int, why: str, effects: list) -> None:
    _withdraw(rb, r, "finished", effects)
    rb.phase[r], rb.failure[r] = int(Phase.FAILED), FAILURES.index(why)
    effects.append(Finished(r, False, why))


def _done(rb: Robots, r: int, effects: list) -> None:
    _withdraw(rb, r, "finished", effects)
    rb.phase[r] = int(Phase.DONE)
    effects.append(Finished(r, True, None))


def _time_failure(rb: Robots, r: int) -> str:
    return "execution" if rb.feasible_executed[r] else "timeout"


def _take(fleet: Fleet, fs: FleetState, rb: Robots, r: int, action) -> FleetState:
    """Robot r starts a fresh optimisation of ``action`` (a push, or None / the goal: reach)."""
    bm, cfg, n = fleet.bm, fleet.cfg, fleet.n
    scene = bm.scenes[r]
    if action is None or action.is_reach(scene):
        task = C.with_reach(fs.task, r)
        action = None
    else:
        i = scene.names.index(action.object)
        slot = int(bm.slots[r][i])
        tol = cfg.cost.push_tol_cylinder if scene.objects[i].shape == "cylinder" else cfg.cost.push_tol_box
        task = C.with_push(fs.task, r, slot, (action.x, action.y), tol)
    rb.traj[r] = _straight(fleet, task, rb.x[r], r, action)
    rb.phase[r], rb.fresh[r], rb.restart[r], rb.deadline[r], rb.phase_iters[r] = int(Phase.PLANNING), True, False, -1, 0
    return fs._replace(task=task, actions=_set(fs.actions, r, action))


def _straight(fleet: Fleet, task: C.Task, x, r: int, action) -> np.ndarray:
    """(n, 4) robot r's straight-line trajectory (thesis §4.4.5) from state x for its task: the reach to its goal,
    or the push of ``action`` (its object in slot task.push_slot[r])."""
    bm, pose = fleet.bm, fleet.bm.robot_pose(x)
    if action is None:
        return initial.reach(pose, bm.object_poses(x)[bm.goal_slot[r], :2], fleet.n, fleet.dt)
    slot = int(np.asarray(task.push_slot)[r])
    return initial.push(pose, bm.object_poses(x)[slot, :2], (action.x, action.y), fleet.n, fleet.dt)


def _restart_means(fleet: Fleet, fs: FleetState, rb: Robots, opt: OptState, keys, restarts: np.ndarray):
    """(means (R, n, 4), new keys) of the ``restarts`` (R,) bool robots: every restart_fresh_every-th restart of an
    order (default: each) the task's straight line from the current state, the others the best so far, perturbed
    with restart_scale (growing by restart_growth a restart of the order)."""
    cfg = fleet.cfg
    base = opt.best
    if cfg.restart_fresh_every:
        anew = restarts & ((rb.restarts + 1) % cfg.restart_fresh_every == 0)
        if anew.any():
            line = np.asarray(base).copy()
            for r in np.nonzero(anew)[0]:
                line[r] = _straight(fleet, fs.task, rb.x[r], r, fs.actions[r])
            base = _pick_rows(jnp.asarray(anew), jnp.asarray(line, jnp.float32), base)   # compiled in warm_up
    if cfg.restart_growth == 1.0:
        return _perturb(keys, base, cfg.restart_scale, cfg.opt, restarts)
    scale = np.minimum(cfg.restart_scale * cfg.restart_growth ** rb.restarts.astype(float), cfg.restart_scale_max)
    return _perturb_each(keys, base, jnp.asarray(scale, jnp.float32), cfg.opt, restarts)


@jax.jit
def _world_checks(robot, objects, goal_slot, push_slot, target, push_tol, reach_tol):
    """(goal reached (R,), push done (R,)) for observed poses robot (R, 3), objects (R, N, 3)."""
    cfg = C.CostConfig(reach_tol=reach_tol)
    hand = in_hand(robot, objects, jnp)
    goal = C.goal_reached(robot[:, None], objects[:, None], hand[:, None], goal_slot, cfg)[:, 0]
    pushed = C.push_distance(objects[:, None], C.Task(goal_slot, push_slot, target, push_tol, None, None))[:, 0]
    return goal, (push_slot >= 0) & (pushed <= push_tol)


def world_checks(fleet: Fleet, fs: FleetState, x) -> tuple[np.ndarray, np.ndarray]:
    """(R,) bool each: the goal is in the hand; the push object is within tolerance of its target."""
    bm, t = fleet.bm, fs.task
    g, p = _world_checks(jnp.asarray(bm.robot_pose(x), jnp.float32), jnp.asarray(bm.object_poses(x), jnp.float32),
                         jnp.asarray(t.goal_slot), jnp.asarray(t.push_slot), jnp.asarray(t.target, jnp.float32),
                         jnp.asarray(t.push_tol, jnp.float32), fleet.cfg.cost.reach_tol)
    return np.asarray(g), np.asarray(p)


# -- the step -----------------------------------------------------------------------
def step(fleet: Fleet, fs: FleetState, clock: Callable[[], float]) -> tuple[FleetState, list]:
    """Advance every planning robot by one planner iteration (one batched call); see the module docstring.

    ``clock()`` reads wall seconds (the only side effect: planning time is measured).
    """
    cfg, pol, core, n = fleet.cfg, fleet.policy, fleet.core, fleet.n
    rb, effects = fs.robots.copy(), []
    opt, stall, keys = fs.opt, fs.stall, fs.keys
    R = rb.phase.shape[0]
    planning = rb.phase == Phase.PLANNING

    # 1. who takes part in this step's one call: robots starting an episode (the check of their shifted plan)
    #    or a restart evaluate a trajectory; robots without a feasible plan iterate (the two sets are disjoint)
    for r in np.nonzero(planning & (rb.fresh | rb.restart | ~np.asarray(opt.success)) & (rb.elapsed() >= cfg.time_limit))[0]:
        _fail(rb, r, _time_failure(rb, r), effects)
    planning = rb.phase == Phase.PLANNING
    evals = planning & (rb.fresh | rb.restart)
    going = planning & ~evals & ~np.asarray(opt.success)
    if cfg.max_iterations is not None:
        for r in np.nonzero(going & (rb.iterations >= cfg.max_iterations))[0]:
            _fail(rb, r, "optimisation", effects)
        going &= rb.phase == Phase.PLANNING
    if not (evals.any() or going.any()):
        return _execute(fleet, fs, rb, opt, stall, keys, effects)
    fresh, restarts = evals & rb.fresh, evals & rb.restart & ~rb.fresh   # a new episode drops a pending restart
    check = fresh & (rb.deadline >= 1)
    (bd_h, ok_h), (bd_n, ok_n), (opt_i, stall_i, stuck, keys), waited = core.plan(
        rb.x, rb.traj, evals, np.where(check, rb.deadline, n), opt, stall, keys, going, fs.task, np.full(R, n), clock)
    rb.planning_s[:] += waited
    rb.since_help_s[:] += waited
    opt, stall = opt_i, stall_i

    # 2a. the evaluated robots: a shifted plan that still keeps its deadline goes on; else the whole horizon
    if evals.any():
        passed = check & np.asarray(ok_h)[:, 0]
        mp = jnp.asarray(passed)
        bd = C.Breakdown(*(jnp.where(mp[:, None], h, f) for h, f in zip(bd_h, bd_n)))
        ok = jnp.where(mp[:, None], ok_h, ok_n)
        opt = _start(rb.traj, bd, ok, fresh, opt)
        rb.deadline[fresh & ~passed] = n
        rb.minima[fresh], rb.spent[fresh], rb.fresh[fresh] = 0, 0, False
        if restarts.any():
            opt = _restart(opt, jnp.asarray(rb.traj, jnp.float32), bd_n, ok_n, restarts)
        rb.restart[evals] = False
        stall = _stall_init(opt.mean_cost, evals, stall)

    # 2b. the iterated robots: their counters, then who asks for help and who restarts (at the next call)
    if going.any():
        stuck = np.asarray(stuck)
        rb.iterations[going] += 1
        rb.spent[going] += 1
        rb.phase_iters[going] += 1
        rb.minima[going] = np.where(stuck[going], rb.minima[going] + 1, 0)
        mc, cost, succ = np.asarray(opt.mean_cost), np.asarray(opt.cost), np.asarray(opt.success)
        terms = breakdowns(opt)
        hist = np.stack([terms["reach"], terms["force"], terms["blocker"]], -1)
        rb.history[going] = np.concatenate([rb.history[going, 1:], hist[going, None]], axis=1)
        # the predictors and the sampled requests of the φ_human data are about the goal task: a push in progress
        # neither bids nor draws (it still asks at a local minimum, as OR-HITL)
        reaching = np.asarray(fs.task.push_slot) < 0
        if pol.ask == "gain":     # every planning robot's bid, in one batched call of the predictor
            ready = going & ~succ & (rb.phase_iters >= 3) & reaching
            rb.gain[:] = 0.0
            if ready.any():
                n_obj = np.array([len(s.objects) for s in fleet.bm.scenes], float)
                x = np.concatenate([n_obj[:, None], rb.history.reshape(R, 9)], axis=1)[ready]
                rb.gain[ready] = np.asarray(fleet.gain(x), float)
        for r in np.nonzero(going)[0]:
            effects.append(Iterated(int(r), int(rb.iterations[r]), float(mc[r]), float(cost[r]), breakdown_of(opt, r, terms),
                                    bool(stuck[r]), float(rb.planning_s[r]), "goal" if reaching[r] else "push"))
        asks, restarts = np.zeros(R, bool), np.zeros(R, bool)
        draws = np.asarray(_draws(keys)) if pol.ask == "sampled" else None
        for r in np.nonzero(going & ~succ)[0]:
            if rb.asking[r]:   # plan_while_queued: it asked already and plans on as autonomous does, restarts included
                restarts[r] = rb.minima[r] >= cfg.restart_patience
                continue
            if cfg.max_help is not None and rb.inputs[r] >= cfg.max_help and pol.ask is not None:
                # its help is spent: it plans on as autonomous does; a push it is stuck on is given up for the goal
                if fs.actions[r] is not None and stuck[r] and rb.phase_iters[r] >= cfg.ask_min_iterations:
                    rb.reason[r] = REASONS.index("local-minimum")
                    _push_failed(fs, rb, r, effects)
                    fs = _take(fleet, fs, rb, r, None)
                else:
                    restarts[r] = rb.minima[r] >= cfg.restart_patience
                continue
            if pol.ask == "sampled" and reaching[r] and draws[r] < cfg.sample_help and rb.phase_iters[r] >= 3:   # a row
                asks[r], rb.reason[r] = True, REASONS.index("sampled")
            elif (pol.ask == "early" and reaching[r] and rb.first_help[r] < 0 and rb.inputs[r] == 0
                  and rb.phase_iters[r] == cfg.help_at):
                asks[r], rb.reason[r] = True, REASONS.index("early")
            elif pol.ask in ("local-minimum", "sampled", "early") and stuck[r] and rb.phase_iters[r] >= cfg.ask_min_iterations:
                asks[r], rb.reason[r] = True, REASONS.index("local-minimum")
            elif pol.ask == "timeout" and rb.since_help_s[r] >= cfg.help_after:
                asks[r], rb.reason[r] = True, REASONS.index("timeout")
            elif pol.ask == "gain" and rb.gain[r] > cfg.bid_threshold:
                asks[r], rb.reason[r] = True, REASONS.index("gain")
            elif (pol.ask == "gain" and stuck[r] and rb.phase_iters[r] >= cfg.ask_min_iterations
                  and not (cfg.gate_minima and reaching[r])):   # a robot at a local minimum bids too (unless gated)
                asks[r], rb.reason[r] = True, REASONS.index("local-minimum")
            elif pol.restarts and rb.minima[r] >= cfg.restart_patience:
                restarts[r] = True
        if restarts.any():   # the perturbed means are drawn now; the next call rolls them out
            u, keys = _restart_means(fleet, fs, rb, opt, keys, restarts)
            rb.traj[restarts] = np.asarray(u)[restarts]
            rb.restart[restarts] = True
            rb.minima[restarts] = 0
            rb.restarts[restarts] += 1
        fs = fs._replace(opt=opt)
        for r in np.nonzero(asks)[0]:
            fs = _ask(fleet, fs, rb, r, effects)
    return _execute(fleet, fs, rb, opt, stall, keys, effects)


def _execute(fleet: Fleet, fs: FleetState, rb: Robots, opt, stall, keys, effects: list) -> tuple[FleetState, list]:
    """The end of `step`: robots with a feasible plan start executing it; every executing robot's next knot."""
    cfg, pol, n = fleet.cfg, fleet.policy, fleet.n
    succ = np.asarray(opt.success)
    # 3. a feasible plan is executed
    best = None
    for r in np.nonzero((rb.phase == Phase.PLANNING) & succ)[0]:
        best = np.asarray(opt.best) if best is None else best
        _withdraw(rb, r, "solved", effects)
        rb.since_help_s[r] = 0.0
        if rb.spent[r] and rb.knots[r]:
            rb.replans[r] += 1
        rb.traj[r] = best[r]
        rb.phase[r], rb.cursor[r], rb.end[r] = int(Phase.EXECUTING), 0, (1 if pol.online else n)

    # 4. the next knot of every executing robot (or its back-off)
    for r in np.nonzero(rb.phase == Phase.EXECUTING)[0]:
        if rb.elapsed()[r] >= cfg.time_limit:
            _fail(rb, r, "execution", effects)
        else:
            effects.append(Execute(int(r), rb.traj[r, rb.cursor[r]].copy()))
    for r in np.nonzero(rb.phase == Phase.BACKING_OFF)[0]:
        effects.append(Execute(int(r), initial.back_off(fleet.bm.robot_pose(rb.x[r]), fleet.dt)[0]))
    return fs._replace(robots=rb, opt=opt, stall=stall, keys=keys), effects


def _ask(fleet: Fleet, fs: FleetState, rb: Robots, r: int, effects: list) -> FleetState:
    """Robot r asks for help and waits (`_wait`); with plan_while_queued it plans on (``asking``) until `serve`,
    which then gives the verdict on a push in progress and sends the message."""
    if fleet.cfg.plan_while_queued:
        rb.asking[r] = True
        effects.append(_request(fleet, fs, rb, r, fs.messages[r]))
        return fs
    fs, ask = _wait(fleet, fs, rb, r, effects)
    effects.append(ask)
    return fs


def _request(fleet: Fleet, fs: FleetState, rb: Robots, r: int, message: str | None) -> Ask:
    """Robot r's help request as an operator sees it now: its best plan's ee points (m) and its iteration."""
    plan = ee_path(fleet.bm, rb.x[r], np.asarray(fs.opt.best[r]), fleet.dt)
    return Ask(int(r), REASONS[rb.reason[r]], message, plan, int(rb.iterations[r]), float(rb.gain[r]))


def _wait(fleet: Fleet, fs: FleetState, rb: Robots, r: int, effects: list) -> tuple[FleetState, Ask]:
    """Robot r stops planning for an answer; returns the state and its request. Stuck or out of time while
    pushing: that push failed (a `Report` into ``effects``); a PGF bid, which may be refused and plan on, or a
    sampled request is no verdict on the push (PGF's comes when the bid wins its window, `concede_push`)."""
    message = fs.messages[r]
    if fleet.policy.ask != "gain":
        message = _push_failed(fs, rb, r, effects) or message
    rb.phase[r] = int(Phase.WAITING)
    return fs._replace(messages=_set(fs.messages, r, None)), _request(fleet, fs, rb, r, message)


def _push_failed(fs: FleetState, rb: Robots, r: int, effects: list) -> str | None:
    """A robot asking at a local minimum or out of time with a push in progress: that push failed (its message)."""
    action = fs.actions[r]
    if action is None or REASONS[rb.reason[r]] not in ("local-minimum", "timeout"):
        return None
    effects.append(Report(int(r), action, "failed: the push could not be planned"))
    rb.failed_inputs[r] += 1
    return f"push of {action.object} failed"


def concede_push(fleet: Fleet, fs: FleetState, r: int) -> tuple[FleetState, list, str | None]:
    """PGF: robot r's bid won its window; if it bid at a local minimum during a push, that push failed.

    Returns the state, the `Report` effect (if any) and the message for the operator (None: no failed push).
    A bid that lost its window plans on with its push, so the verdict waits until here.
    """
    rb, effects = fs.robots.copy(), []
    message = _push_failed(fs, rb, r, effects)
    return fs._replace(robots=rb), effects, message


def serve(fleet: Fleet, fs: FleetState, r: int, queued_s: float = 0.0) -> tuple[FleetState, list, Ask]:
    """plan_while_queued: robot r's queued request reaches an operator after ``queued_s`` (simulated, planned on
    meanwhile); it stops planning and waits for the answer (`_wait`: the verdict on a push it planned on
    comes here).

    Returns the state, the effects (a `Report` when the push it asked about failed) and the request as the
    operator sees it now (the robot's current best plan and iteration).
    """
    rb, effects = fs.robots.copy(), []
    if not (rb.asking[r] and rb.phase[r] == Phase.PLANNING):
        raise ValueError(f"robot {r} has no queued request")
    rb.asking[r] = False
    rb.queued_planning_s[r] += queued_s
    fs, ask = _wait(fleet, fs, rb, r, effects)
    return fs._replace(robots=rb), effects, ask


def observe(fleet: Fleet, fs: FleetState, reports: dict) -> tuple[FleetState, list]:
    """Feed ``reports`` {robot: `World.step` report} of the knots executed after `step`."""
    if not reports:
        return fs, []
    bm, n, dt, pol = fleet.bm, fleet.n, fleet.dt, fleet.policy
    rb, effects = fs.robots.copy(), []
    for r, rep in reports.items():
        rb.x[r] = rep.x
        rb.exec_s[r] += dt
        rb.knots[r] += 1
    goal, pushed = world_checks(fleet, fs, rb.x)
    for r, rep in sorted(reports.items()):
        if rb.phase[r] == Phase.BACKING_OFF:
            if rep.unstable:
                _fail(rb, r, "unstable", effects)
            else:
                fs = _take(fleet, fs, rb, r, None)
            continue
        rb.deadline[r] -= 1
        rb.cursor[r] += 1
        if rep.unstable:
            _fail(rb, r, "unstable", effects)
        elif fs.actions[r] is not None and pushed[r]:
            rb.feasible_executed[r] = True
            effects.append(Report(int(r), fs.actions[r], "done"))
            rb.phase[r] = int(Phase.BACKING_OFF)
        elif goal[r]:
            _done(rb, r, effects)
        elif rb.cursor[r] >= rb.end[r]:
            rb.feasible_executed[r] = True
            if pol.online:
                x = rb.x[r]
                pad = (initial.goal_pad(bm.robot_pose(x), rb.traj[r, 1:], bm.object_poses(x)[bm.goal_slot[r], :2], dt)
                       if fs.actions[r] is None else np.zeros(4))
                rb.traj[r] = initial.shift(rb.traj[r], pad)
                rb.phase[r], rb.fresh[r] = int(Phase.PLANNING), True
            else:  # open loop: a fresh plan of the same phase
                fs = _take(fleet, fs, rb, r, fs.actions[r])
    return fs._replace(robots=rb), effects


def answer(fleet: Fleet, fs: FleetState, r: int, action, human_s: float = 0.0, inputs: int = 0, failed: int = 0,
           message: str | None = None, queued_s: float = 0.0) -> tuple[FleetState, list]:
    """Robot r's help request is answered with ``action`` (None: no valid answer in time → it fails).

    ``human_s``: the time the answer took (simulated or measured); ``inputs``/``failed``:
    answers given and rejected on the way; ``message``: feedback for a later request;
    ``queued_s``: how long the request waited for a free operator (simulated).
    """
    rb, effects = fs.robots.copy(), []
    if rb.first_help[r] < 0 and rb.phase[r] == Phase.WAITING:
        rb.first_help[r] = rb.iterations[r]   # the iteration of the first request that was answered
    rb.human_s[r] += human_s
    rb.queued_s[r] += queued_s
    rb.inputs[r] += inputs
    rb.failed_inputs[r] += failed
    rb.since_help_s[r] = 0.0
    if rb.phase[r] != Phase.WAITING:
        return fs._replace(robots=rb), effects
    if action is None:   # no answer in time: out of time waiting (after a push that was executed: "execution")
        _fail(rb, r, _time_failure(rb, r), effects)
        return fs._replace(robots=rb), effects
    fs = _take(fleet, fs._replace(messages=_set(fs.messages, r, message)), rb, r, action)
    return fs._replace(robots=rb), effects


def refuse(fleet: Fleet, fs: FleetState, r: int, waited_s: float = 0.0) -> tuple[FleetState, list]:
    """Robot r's bid lost its window (PGF): it waited ``waited_s`` (simulated) and plans on where it was
    (plan_while_queued: it planned on all along, and ``waited_s`` is 0)."""
    rb = fs.robots.copy()
    rb.queued_s[r] += waited_s
    rb.asking[r] = False
    if rb.phase[r] == Phase.WAITING:
        rb.phase[r] = int(Phase.PLANNING)
    return fs._replace(robots=rb), []


def reset_robots(fleet: Fleet, fs: FleetState, x0, order_ids, seed: int, robots) -> FleetState:
    """``fs`` with ``robots`` (R,) bool starting afresh (a new order each: ``fleet.bm`` holds their scenes).

    x0: (R, nx) observed states (rows of other robots are ignored); order_ids:
    (R,) the new orders' ids (keys come from ``seed`` and these).
    """
    robots = np.asarray(robots, bool)
    x = np.where(robots[:, None], np.asarray(x0, np.float64), fs.robots.x)
    new = init(fleet, x, order_ids, seed, robots)

    def rows(a, b):
        return np.where(robots.reshape((-1,) + (1,) * (np.ndim(a) - 1)), a, b)

    opt, stall, keys = _pick_rows(jnp.asarray(robots), (new.opt, new.stall, new.keys), (fs.opt, fs.stall, fs.keys))
    return FleetState(
        robots=Robots(*(rows(a, b) for a, b in zip(new.robots, fs.robots))),
        task=C.Task(*(rows(a, b) for a, b in zip(new.task, fs.task))),
        opt=opt,
        stall=stall,
        keys=keys,
        actions=tuple(None if robots[r] else a for r, a in enumerate(fs.actions)),
        messages=tuple(None if robots[r] else a for r, a in enumerate(fs.messages)),
    )


@jax.jit
def _pick_rows(m, new, old):
    """Pytrees of (R, …) leaves: row r of ``new`` where m[r], else of ``old`` (one call, not one per leaf)."""
    return jax.tree_util.tree_map(lambda a, b: jnp.where(m.reshape((-1,) + (1,) * (a.ndim - 1)), a, b), new, old)


def warm_up(fleet: Fleet, fs: FleetState) -> None:
    """Compile (or load from JAX's cache) every call `step` makes, for these shapes, changing nothing.

    Drivers call it before their clock runs, so compiling is never planning time.
    """
    rb, n, R = fs.robots, fleet.n, fs.robots.phase.shape[0]
    none = np.zeros(R, bool)
    bd, ok = fleet.core.warm_up(rb.x, fs.opt, fs.stall, fs.keys, fs.task, n)
    _start(rb.traj, bd, ok, none, fs.opt)
    u, _ = _perturb(fs.keys, fs.opt.best, fleet.cfg.restart_scale, fleet.cfg.opt, none)
    if fleet.cfg.restart_growth != 1.0:
        _perturb_each(fs.keys, fs.opt.best, jnp.full(R, fleet.cfg.restart_scale, jnp.float32), fleet.cfg.opt, none)
    _restart(fs.opt, u, bd, ok, none)
    _stall_init(fs.opt.mean_cost, none, fs.stall)
    if fleet.policy.ask == "sampled":
        _draws(fs.keys)
    world_checks(fleet, fs, rb.x)
    _pick_rows(jnp.asarray(none), (fs.opt, fs.stall, fs.keys), (fs.opt, fs.stall, fs.keys))   # a refill's
    if fleet.cfg.restart_fresh_every:   # a restart from the straight line
        _pick_rows(jnp.asarray(none), fs.opt.best, fs.opt.best)


def initial_checks(fleet: Fleet, fs: FleetState) -> tuple[FleetState, list]:
    """Robots whose goal is already in the hand at the start are done."""
    goal, _ = world_checks(fleet, fs, fs.robots.x)
    rb, effects = fs.robots.copy(), []
    for r in np.nonzero(goal & (rb.phase == Phase.PLANNING))[0]:
        _done(rb, r, effects)
    return fs._replace(robots=rb), effects


def active(fs: FleetState) -> np.ndarray:
    """(R,) bool: robots not yet done or failed."""
    return fs.robots.phase < Phase.DONE


__all__ = ["Execute", "Ask", "Withdraw", "Report", "Iterated", "Finished", "Robots", "FleetState", "Fleet", "init", "step", "observe",
           "answer", "refuse", "serve", "concede_push", "initial_checks", "warm_up", "reset_robots", "active", "ee_path", "breakdowns", "breakdown_of", "world_checks"]
