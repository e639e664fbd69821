"""Drivers of the planning step: `solve_fleet` (R scenes, one batched call per iteration) and `solve` (one).

This is the edge where side effects live: each robot's `World` executes the
knots the step asks for, the wall clock measures planning time, operators
(or the straight-line heuristic) answer help requests, and callbacks report
progress. All planning logic is in `rtcjax.optim.step` (pure); planners are
built with `rtcjax.optim.planners.load`.

Reproducibility: robot r's optimiser key is the run seed's key folded with its
order id, its world noise is seeded with (seed, order id), a simulated
operator seeds its answers for the problem with them too. `solve_fleet` uses
a hash of each scene's content as its order id, so a scene gives the same
result alone or in any fleet (on ``native``, bit for bit, when the scenes
share one layout).

Time: ``planning_time_s`` is measured wall time (every batched call charged
to each robot in it); ``execution_time_s`` is simulated (knots executed ×
knot duration); ``human_time_s`` is simulated for a simulated operator and
measured for a person; the time limit counts all three.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import json
import math
import threading
import time
import zlib
from dataclasses import asdict, dataclass, field, replace
from typing import Callable, NamedTuple, Sequence

import numpy as np

from ..dynamics import make_batch_model
from ..dynamics.world import Mismatch, World
from ..dynamics.worlds import WorldBatch
from ..human.operator import HelpRequest
from ..optim import step as S
from ..optim.phases import FAILURES, Phase
from ..optim.planners import PLANNERS, PlannerConfig, load
from ..optim.subgoal import ActionError, validate_action
from ..scene.spec import Scene
from .bidding import Bidding

__all__ = ["Order", "PLANNERS", "FAILURES", "PlannerConfig", "SolveResult", "FleetRun", "OperatorPool", "fcfs", "highest_gain", "solve",
           "solve_fleet",
           "load", "order_id"]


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
    queued_time_s: float = 0.0         # waiting for a free operator (simulated; warehouse runs with several robots)
    queued_planning_s: float = 0.0     # plan_while_queued: requests queued while the robot planned on (in planning_time_s)
    human_inputs: int = 0
    failed_inputs: int = 0             # rejected or failed actions
    first_help_iteration: int | None = None
    operator: str | None = None        # "simulated" | "person" | "heuristic" | None (no help)
    robot_poses: list = field(default_factory=list)      # (T, 3) world poses at each executed knot
    object_poses: list = field(default_factory=list)     # (T, n_scene, 3)
    openings: list = field(default_factory=list)         # (T,)

    def to_json(self) -> dict:
        """Every field but the executed poses and openings (JSON types; `asdict` of the rest)."""
        heavy = ("robot_poses", "object_poses", "openings")
        d = asdict(replace(self, **dict.fromkeys(heavy, [])))   # not deep-copying (T, n, 3) poses to drop them
        for k in heavy:
            d.pop(k)
        return d


def order_id(scene: Scene) -> int:
    """A stable 31-bit id of a scene's content (its default order id)."""
    return zlib.crc32(json.dumps(scene.to_dict(), sort_keys=True).encode()) & 0x7FFFFFFF


# -- the help edge --------------------------------------------------------------------
class _Pending:
    def __init__(self, ask: S.Ask, snapshot: Scene, x, deadline: float, t0: float, t_s: float | None = None):
        self.ask, self.snapshot, self.x, self.deadline, self.t0, self.t_s = ask, snapshot, x, deadline, t0, t_s
        self.future: concurrent.futures.Future | None = None
        self.human_s = 0.0
        self.inputs = self.failed = 0
        self.attempts = 0
        self.message = ask.message


async def _cancel_all_and_stop() -> None:
    """Cancel every other task on the running loop, wait until each has ended, then stop the loop."""
    tasks = [t for t in asyncio.all_tasks() if t is not asyncio.current_task()]
    for t in tasks:
        t.cancel()
    await asyncio.gather(*tasks, return_exceptions=True)
    # tasks that ended in this loop iteration have their done callbacks (which resolve the callers' futures)
    # scheduled for the next: let them run before stopping, or those futures stay pending forever
    await asyncio.sleep(0)
    asyncio.get_running_loop().stop()


def _serve_forever(loop: asyncio.AbstractEventLoop) -> None:
    """The help desk's thread: run ``loop`` until it is stopped, then close it (here, where it ran).

    The operator's JAX work on this thread (a simulated operator prices its candidate pushes with `costs.breakdown`)
    runs on the host's CPU device, never on the fleet's GPU: a JAX op queued from here on the GPU's stream while the
    main thread's Warp call captures that stream joins the capture, and CUDA refuses it ("capturing stream has
    unjoined work": the H200 warehouse of Sessions 31-34, at its first answers, fleet step 12 for seed 0). jax's
    default device is per thread, so the fleet's own calls stay where they were.
    """
    from ..dynamics.sharding import host_device

    with host_device():
        try:
            loop.run_forever()
        finally:
            loop.close()


class HelpDesk:
    """Answers help requests: an `Operator` on its own event loop (robots keep planning meanwhile), or
    the straight-line heuristic at once. Validates answers, re-asks after a rejected one (20 tries),
    and gives up when the robot's time runs out."""

    MAX_TRIES = 20
    STOP_WAIT_S = 60.0      # close(): how long the operator's loop may take to stop

    def __init__(self, fleet: S.Fleet, operator, backend: str, seed: int, orders, robot_ids, clock, log):
        self.fleet, self.operator, self.backend, self.clock, self.log = fleet, operator, backend, clock, log
        self.orders, self.robot_ids = list(orders), list(robot_ids)
        self.seed = seed
        self.rngs = [np.random.default_rng([seed, o, 7919]) for o in self.orders]
        self.pending: dict[int, _Pending] = {}
        self.done: list = []
        self._loop = self._thread = None
        self._closing = threading.Event()   # set by close(): requests still queued on the loop end unanswered

    @property
    def source(self) -> str | None:
        if self.fleet.policy.answerer == "heuristic":
            return "heuristic"
        if self.operator is None:
            return None
        return "simulated" if self.operator.simulated else "person"

    def set_order(self, r: int, order: int) -> None:
        """Robot r works on a new order: its heuristic draws restart from (seed, order)."""
        self.orders[r] = order
        self.rngs[r] = np.random.default_rng([self.seed, order, 7919])

    def _loop_(self):
        if self._loop is None:
            self._closing.clear()
            self._loop = asyncio.new_event_loop()
            self._thread = threading.Thread(target=_serve_forever, args=(self._loop,), daemon=True, name="rtc-help")
            self._thread.start()
        return self._loop

    async def _ask(self, req: HelpRequest):
        """The operator's answer to ``req``, unless the desk closed while it queued behind other answers (a
        simulated operator answers synchronously, so a queued request cannot be cancelled once it runs)."""
        if self._closing.is_set():
            raise asyncio.CancelledError
        return await self.operator.ask(req)

    def close(self) -> None:
        self._closing.set()
        for p in self.pending.values():
            if p.future is not None:
                p.future.cancel()
        if self._loop is not None:
            # cancel what is still queued and let it finish cancelling, then the loop stops and its thread closes
            # it: a part that ends with requests in flight (rtc warehouse --part-s) left "Task was destroyed but it
            # is pending" otherwise. A busy loop (an operator scoring pushes on a loaded CPU) does all this once it
            # is free; we wait for it at most STOP_WAIT_S (its daemon thread ends with us at the latest)
            asyncio.run_coroutine_threadsafe(_cancel_all_and_stop(), self._loop)
            self._thread.join(self.STOP_WAIT_S)
            self._loop = None

    def submit(self, ask: S.Ask, snapshot: Scene, x, remaining_s: float, t_s: float | None = None) -> None:
        """Ask for help; ``t_s``: the robot's simulated time now (an allocator orders requests by it)."""
        p = _Pending(ask, snapshot, x, remaining_s, self.clock(), t_s)
        self.pending[ask.robot] = p
        self._try(p)

    def _try(self, p: _Pending) -> None:
        from ..optim.heuristic import straight_line_action

        r = p.ask.robot
        p.attempts += 1
        if self.fleet.policy.answerer == "heuristic":
            act = straight_line_action(p.snapshot, self.fleet.bm.robot(r), p.x, self.rngs[r], self.backend)
            self._answered(p, act, 0.0)
            return
        req = HelpRequest(self.robot_ids[r], p.snapshot, p.ask.reason, tuple(map(tuple, p.ask.plan.tolist())), p.message,
                          order=self.orders[r], t_s=p.t_s, gain=float(p.ask.gain))
        p.future = asyncio.run_coroutine_threadsafe(self._ask(req), self._loop_())

    def _answered(self, p: _Pending, action, response_s: float) -> None:
        r = p.ask.robot
        p.human_s += response_s
        p.deadline -= response_s
        p.inputs += 1
        try:
            action = validate_action(p.snapshot, action)
        except ActionError as e:
            p.failed += 1
            p.message = f"rejected: {e}"
            self.report(r, action, p.message)
            if p.attempts < self.MAX_TRIES and p.deadline > 0:
                self._try(p)
                return
            action = None
        if action is not None and self.log:
            what = "reach now" if action.is_reach(p.snapshot) else f"push {action.object} to ({action.x:.3f}, {action.y:.3f})"
            self.log(f"robot {self.robot_ids[r]}: help ({p.ask.reason}) from the {self.source} operator: {what}"
                     if self.source != "heuristic" else f"robot {self.robot_ids[r]}: help ({p.ask.reason}) from the heuristic: {what}")
        del self.pending[r]
        self.done.append((r, action, p.human_s, p.inputs, p.failed))

    def poll(self, block_s: float = 0.0) -> list:
        """Answers that arrived: (robot, action or None, human s, inputs, failed inputs)."""
        futures = [p.future for p in self.pending.values() if p.future is not None]
        if block_s > 0 and futures and not self.done:
            concurrent.futures.wait(futures, timeout=block_s, return_when=concurrent.futures.FIRST_COMPLETED)
        for r, p in list(self.pending.items()):
            if p.future is None:
                continue
            if p.future.done():
                f, p.future = p.future, None
                try:
                    ans = f.result()
                except Exception as e:  # an operator that broke: the robot gets no answer
                    if self.log:
                        self.log(f"robot {self.robot_ids[r]}: the operator failed ({e})")
                    del self.pending[r]
                    self.done.append((r, None, p.human_s + self.clock() - p.t0, p.inputs, p.failed))
                    continue
                self._answered(p, ans.action, float(ans.response_s))
            elif self.source == "person" and self.clock() - p.t0 >= p.deadline:    # a person who does not answer in time
                p.future.cancel()
                del self.pending[r]
                self.done.append((r, None, p.human_s + self.clock() - p.t0, p.inputs, p.failed))
        out, self.done = self.done, []
        return out

    def report(self, r: int, action, outcome: str) -> None:
        if self.operator is not None and self.fleet.policy.answerer == "operator":
            self.operator.report(self.robot_ids[r], action, outcome)


# -- the drivers ------------------------------------------------------------------------
def _iteration_line(e: S.Iterated, prefix: str) -> str:
    from ..optim import costs as C

    terms = " ".join(f"{t} {e.breakdown[t]:.0f}" for t in C.TERMS if e.breakdown[t] > 0)
    return (f"{prefix}iter {e.iteration:4d}  cost {e.mean_cost:9.1f}  best {e.cost:9.1f}  {terms}  t {e.planning_s:6.2f} s"
            + ("  local-min" if e.stuck else ""))


class OperatorPool:
    """H operators in simulated time: a request made at simulated time t (s, on its robot's
    timeline) that takes d s is served by the operator free soonest, from max(t, free);
    the wait is the time the robot queued. Requests are served in the order the
    allocator gives them (first-come-first-served: by request time).

    ``teams``: the operators split into that many equal teams (operator h in team h * teams // n);
    a robot's request (``team``: its team) is served by an operator of its own team only. One team
    (the default) is one pool that serves every robot; ``teams == n`` gives each operator its own robots:
    independent fleets of one operator each, run side by side in one batched fleet (the thesis's Fig. 5.5
    fleets, replicated).
    """

    def __init__(self, n: int = 1, teams: int = 1):
        if n < 1:
            raise ValueError(f"operators: need at least one, got {n}")
        if not 1 <= teams <= n or n % teams:
            raise ValueError(f"operator teams: need 1 to {n} teams that divide the {n} operators evenly, got {teams}")
        self.free = [0.0] * n
        self.teams = teams
        self.members = [[h for h in range(n) if h * teams // n == k] for k in range(teams)]
        self.busy: list[tuple[int, float, float, int]] = []   # (operator, start, end, robot)
        self.on_book: Callable | None = None                  # on_book(operator, start, end, robot)

    def serve(self, t: float, d: float, robot: int, team: int = 0) -> float:
        """Book the request; returns its queueing time (s)."""
        return self.serve_within(t, d, robot, team=team)[0]

    def free_at(self, team: int = 0) -> float:
        """Simulated time (s) at which the first operator of ``team`` is free (inf: all are with a robot)."""
        return min(self.free[h] for h in self.members[team])

    def claim(self, t: float, team: int = 0) -> int | None:
        """The operator of ``team`` free soonest at or before simulated time ``t`` (None: all busy then), held busy
        until `release` books the help it gave (plan_while_queued: the robot's request is taken at ``t``)."""
        free = [h for h in self.members[team] if self.free[h] <= t]
        if not free:
            return None
        h = min(free, key=lambda i: (self.free[i], i))
        self.free[h] = math.inf
        return h

    def release(self, h: int, start: float, d: float, robot: int) -> None:
        """Operator ``h`` (`claim`) helped ``robot`` from ``start`` for ``d`` s (simulated)."""
        self.free[h] = start + d
        self.busy.append((h, start, start + d, robot))
        if self.on_book is not None:
            self.on_book(h, start, start + d, robot)

    def serve_within(self, t: float, d: float, robot: int, left: float = math.inf,
                     team: int = 0) -> tuple[float, float]:
        """Book a request whose robot (of ``team``) has ``left`` s of its time limit from ``t``: (queued s, helped s).

        A request still queued when its robot's time runs out expires unbooked (``left``, 0):
        no operator spends time on a robot whose order is over. Help cut short by the limit
        is booked up to it. The robot's time is then up exactly when queued + helped == left.
        """
        h = min(self.members[team], key=lambda i: (max(self.free[i], t), i))
        start = max(self.free[h], t)
        if start - t >= left:
            return max(left, 0.0), 0.0
        d = min(d, left - (start - t))
        self.free[h] = start + d
        self.busy.append((h, start, start + d, robot))
        if self.on_book is not None:
            self.on_book(h, start, start + d, robot)
        return start - t, d


def fcfs(requests: list[tuple]) -> list[int]:
    """The OR-HITL allocator: (robot, request time s, gain) requests served first come, first served."""
    return [q[0] for q in sorted(requests, key=lambda q: (q[1], q[0]))]


def highest_gain(requests: list[tuple]) -> list[int]:
    """The PGF allocator's order of answers that arrived together: the highest predicted gain first.

    Which robot gets the operator at all is decided before, by the 2 s bidding windows in
    simulated time (`rtcjax.fleet.bidding`, driven by `FleetRun`): only window winners ask.
    """
    return [q[0] for q in sorted(requests, key=lambda q: (-q[2], q[1], q[0]))]


class Order(NamedTuple):
    """A robot's next order, as ``refill`` gives it: its scene and id, and what was built for it ahead, if anything:
    its ``model`` (`build_model` in the fleet's layout; `BatchModel.with_scenes`) and its ``world`` (`FleetRun.world_for`)."""

    scene: Scene
    order_id: int
    model: object = None
    world: World | None = None


# the driver's parts whose wall seconds `FleetRun.work` reports: "setup" (once), then per fleet step "refill" (new
# orders: scenes, models, worlds; "models" counts its batch model's update again on its own), "step"
# (`rtcjax.optim.step.step`, its batched call included), "handle" (the effects: the worlds' execution, which
# "execute" counts again on its own, and of it "execute_engine" the engine's calls of the batched knots; the
# observations, the event log's writes), "operators" (bidding windows, queues, answers) and "after" (the console's
# rows, the event log's fsync)
WALL_PARTS = ("setup", "refill", "models", "step", "handle", "execute", "execute_engine", "operators", "after")

# Backends whose batched calls run Python while the main thread waits in them: mjx-warp's Warp FFI callbacks, one
# per engine step on a GPU (400 a `ch4` plan call; one per kernel launch on a CPU), each needing the GIL. A worker
# busy in Python beside such a call delays each callback up to Python's switch interval (5 ms;
# `benchmarks/gil_waits.py`), and on the H200 the warehouse's call grew from 1.26 s (Session 33, worker
# unconstrained) to 1.80 s (Session 34, worker resumed in the calls), both `warp_staged`. So `FleetRun.on_wait`
# is not called around their step, unless ``FleetRun.wait_beside_callbacks`` (a run under a short switch interval,
# `rtcjax.fleet.prefetch.switch_interval`).
STEP_RUNS_PYTHON = frozenset({"mjx-warp"})


class FleetRun:
    """The driver loop over `rtcjax.optim.step` (see `solve_fleet`); ``refill`` lets robots take new orders.

    ``refill(robots) -> {robot: Order}`` (or ``(scene, order_id)`` pairs) is called with the robots that
    just finished; each robot named gets the new scene (same layout) and starts afresh, on the model and
    World the `Order` brings when they were built ahead.
    ``on_effect(run, effect)`` hears every effect (event logs); ``pool`` books simulated
    operators' time (their answers then also cost the robot the time it queued);
    ``base_s[r]``: where robot r's current order starts on its simulated timeline;
    ``on_progress(robot id, iteration, best total cost, order s so far, order id)`` hears every planner iteration
    (a console's rows).

    With ``cfg.plan_while_queued`` a request (a PGF bid: once it wins its window) joins ``queue`` while its
    robot plans on; each fleet step the allocator's first request whose robot's simulated time has reached
    a free operator of ``pool`` is served (`rtcjax.optim.step.serve`); without a pool of simulated operators
    (the heuristic, one robot alone) requests are served at once.

    ``team``: each robot's operator team (R ints, `OperatorPool`'s ``teams``; None: all in team 0). A robot
    bids, queues and is served within its team only: the teams are independent fleets that share the
    batched calls.
    """

    def __init__(self, scenes, cfg: PlannerConfig, backend: str = "auto", seed: int = 0, world_noise: float = 0.0,
                 world_real: str = "planar", mismatch: Mismatch | None = None, log=None, clock=time.perf_counter, bm=None,
                 operator=None, orders=None, robot_ids=None, on_update=None, on_finish=None, pool: OperatorPool | None = None,
                 allocator=fcfs, on_effect=None, layout=None, gain=None, on_progress=None, devices: int | str = 1,
                 team=None):
        from ..dynamics.rollout import default_backend

        scenes = list(scenes)
        if cfg.policy.answerer == "operator" and operator is None:
            raise ValueError(f"planner {cfg.planner} needs an operator")
        if cfg.plan_while_queued and cfg.policy.answerer == "operator" and not operator.simulated:
            raise ValueError("plan_while_queued: requests are queued in simulated time, for simulated operators only "
                             "(a person's requests wait at the console)")
        self.cfg, self.seed, self.log, self.clock = cfg, seed, log, clock
        self.world_noise, self.world_real, self.mismatch = world_noise, world_real, mismatch
        self.backend = default_backend() if backend == "auto" else backend
        self.bm = bm or make_batch_model(scenes, layout=layout)
        R = self.bm.R
        self.orders = [order_id(s) for s in scenes] if orders is None else list(orders)
        self.robot_ids = list(range(R)) if robot_ids is None else list(robot_ids)
        self.on_update, self.on_finish, self.on_effect, self.on_progress = on_update, on_finish, on_effect, on_progress
        self.pool, self.allocator = pool, allocator
        self.team = np.zeros(R, int) if team is None else np.asarray(team, int)
        n_teams = 1 if pool is None else pool.teams
        if self.team.shape != (R,) or (R and not 0 <= self.team.min() <= self.team.max() < n_teams):
            raise ValueError(f"team: need one operator team in 0..{n_teams - 1} for each of the {R} robots")
        self._team_robots = {int(k): np.nonzero(self.team == k)[0] for k in np.unique(self.team)}   # team -> its robots
        # PGF: bids go to windows in simulated time (rtcjax.fleet.bidding); the winner's wait for its window
        self.bids = Bidding(cfg.bid_window) if cfg.policy.ask == "gain" else None
        self.window_wait: dict[int, float] = {}
        self.queue: dict[int, S.Ask] = {}               # plan_while_queued: requests whose robots plan on
        self._served: dict[int, tuple[int, float]] = {}  # ... taken by operator h at simulated time t: (h, t)
        self._asks: dict[int, S.Ask] = {}
        t_setup = time.perf_counter()
        self.fleet = S.Fleet.make(self.bm, cfg, self.backend, gain, devices)
        self.worlds = [self._world(r) for r in range(R)]
        self._world_batch = WorldBatch()
        self.fs = S.init(self.fleet, np.stack([w.observe() for w in self.worlds]), self.orders, seed)
        S.warm_up(self.fleet, self.fs)   # compile before the clock runs
        self.fleet.core.reset_counts()
        self.steps = 0
        # wall s of the driver's parts (`work`): its set-up (the core, the worlds, the warm-up) and, per fleet step, ...
        self.wall_s = dict.fromkeys(WALL_PARTS, 0.0)
        self.wall_s["setup"] = time.perf_counter() - t_setup
        self.desk = HelpDesk(self.fleet, operator, self.backend, seed, self.orders, self.robot_ids, clock, log)
        self.frames = [self._frames0(r) for r in range(R)]
        self.results: list[SolveResult | None] = [None] * R
        self.base_s = np.zeros(R)
        self.asked_at: dict[int, float] = {}
        self.asked_gain: dict[int, float] = {}
        self.asked_iteration: dict[int, int] = {}
        # more hooks: on_answer(robot, action, human_s, queued_s, inputs, failed), on_phase(robot, phase, t_s),
        # after_step() (the event log syncs there), on_window(outcome) (PGF: a bidding window closed),
        # on_wait(True) just before the main thread waits in a call that needs no Python (a worker's time, `Ahead.resume`)
        # and on_wait(False) just after it: the worlds' knots in the engine's threads, and the planner's step, mostly
        # its batched calls, unless they run Python callbacks (`STEP_RUNS_PYTHON`)
        self.on_answer = self.on_phase = self.after_step = self.on_window = self.on_wait = None
        self.wait_beside_callbacks = False   # on_wait around the step even on `STEP_RUNS_PYTHON` backends
        self._shown = np.full(R, -1)
        self._prefix = (lambda r: "") if R == 1 else (lambda r: f"robot {self.robot_ids[r]}: ")

    def _world(self, r: int, bm=None, order_id: int | None = None) -> World:
        """Robot r's World for its order (of ``bm``'s robot r and ``order_id``: by default this fleet's)."""
        return World(self.bm if bm is None else bm, robot=r, noise_std=self.world_noise,
                     seed=[self.seed, self.orders[r] if order_id is None else order_id], real=self.world_real,
                     mismatch=self.mismatch)

    def world_for(self, scene: Scene, model, order_id: int) -> World:
        """The World of a future order (``scene``, its ``model`` in this fleet's layout) before a robot takes it:
        the one `_refill` would build, built ahead on a one-robot model (safe on another thread; `Order.world`)."""
        return self._world(0, self.bm.one(scene, model), order_id)

    def _frames0(self, r: int):
        x = self.fs.robots.x[r]
        return ([self.bm.robot_pose(x).tolist()], [self.bm.object_poses(x)[self.bm.slots[r]].tolist()], [0.0], [])

    def now_s(self, r: int) -> float:
        """Robot r's simulated time: its order's start plus the time the order has taken so far."""
        return float(self.base_s[r] + self.fs.robots.elapsed()[r])

    def _notify(self) -> None:
        if self.on_update is None and self.on_phase is None:
            return
        fs = self.fs
        for r in np.nonzero(fs.robots.phase != self._shown)[0]:
            self._shown[r] = fs.robots.phase[r]
            label = Phase(self._shown[r]).label
            if self.on_phase is not None:
                self.on_phase(r, label, self.now_s(r))
            if self.on_update is not None:
                plan = S.ee_path(self.bm, fs.robots.x[r], fs.robots.traj[r], self.bm.knot_dt)
                self.on_update(self.robot_ids[r], label, self.worlds[r].snapshot(), [tuple(map(float, p)) for p in plan])

    @contextlib.contextmanager
    def _waiting(self, no_python: bool = True):
        """``on_wait(True)`` before and ``on_wait(False)`` after the block, a wait of the main thread in a call that
        runs no Python (``no_python``; nothing without the hook or when the call does run Python)."""
        if self.on_wait is None or not no_python:
            yield
            return
        self.on_wait(True)
        try:
            yield
        finally:
            self.on_wait(False)

    @contextlib.contextmanager
    def _engine(self):
        """The batched knots' engine call: a wait (`_waiting`), its wall booked to "execute_engine"."""
        t = time.perf_counter()
        try:
            with self._waiting():
                yield
        finally:
            self.wall_s["execute_engine"] += time.perf_counter() - t

    def _execute(self, effects) -> dict:
        """Every Execute effect's knot, in its robot's World: a few one after another, more in one `WorldBatch`
        call (the same reports either way, bit for bit: each world has its own noise generator, and the batch steps
        its state as `World.step` does; below ~8 worlds the batch's per-step dispatch costs more than it saves)."""
        todo = [e for e in effects if isinstance(e, S.Execute)]
        if not todo:
            return {}
        t = time.perf_counter()
        if len(todo) < 8:
            out = {e.robot: self.worlds[e.robot].step(e.control) for e in todo}
        else:
            # a worker runs only inside the engine's call (the GIL released), not beside the Python around it
            reps = self._world_batch.step([self.worlds[e.robot] for e in todo], [e.control for e in todo],
                                          engine=self._engine)
            out = {e.robot: rep for e, rep in zip(todo, reps)}
        self.wall_s["execute"] += time.perf_counter() - t
        return out

    def _handle(self, effects) -> dict:
        reports, fs, bm = {}, self.fs, self.bm
        executed = self._execute(effects)
        elapsed = None
        for e in effects:
            if self.on_effect is not None:
                self.on_effect(self, e)
            if self.on_progress is not None and isinstance(e, S.Iterated):
                elapsed = fs.robots.elapsed() if elapsed is None else elapsed
                self.on_progress(self.robot_ids[e.robot], e.iteration, e.cost, float(elapsed[e.robot]), self.orders[e.robot])
            if isinstance(e, S.Execute):
                rep = executed[e.robot]
                reports[e.robot] = rep
                fr = self.frames[e.robot]
                fr[0].append(bm.robot_pose(rep.x).tolist())
                fr[1].append(bm.object_poses(rep.x)[bm.slots[e.robot]].tolist())
                fr[2].append(float(e.control[3]))
                fr[3].append(np.asarray(e.control, float).tolist())
            elif isinstance(e, S.Ask):
                r = e.robot
                self.asked_at[r] = self.now_s(r)
                self.asked_gain[r] = e.gain
                self.asked_iteration[r] = e.iteration
                if self.bids is not None:
                    self.bids.bid(r, self.asked_at[r], e.gain, int(self.team[r]))
                    self._asks[r] = e
                elif self.cfg.plan_while_queued:
                    self.queue[r] = e
                else:
                    self._submit(e)
            elif isinstance(e, S.Withdraw):
                self.queue.pop(e.robot, None)
                if self._asks.pop(e.robot, None) is not None:
                    self.bids.withdraw(e.robot)
            elif isinstance(e, S.Report):
                self.desk.report(e.robot, e.action, e.outcome)
            elif isinstance(e, S.Iterated) and self.log:
                self.log(_iteration_line(e, self._prefix(e.robot)))
            elif isinstance(e, S.Finished):
                res = _result(self.fleet, fs, e.robot, self.frames[e.robot], self.backend, self.seed, self.world_noise,
                              self.desk.source)
                self.results[e.robot] = res
                if self.on_finish is not None:
                    self.on_finish(e.robot, res)
        return reports

    def _left(self, r: int, wait_s: float = 0.0) -> float:
        """Seconds robot r's order has left of its time limit after waiting ``wait_s`` more."""
        return self.cfg.time_limit - float(self.fs.robots.elapsed()[r]) - wait_s

    def _submit(self, e: S.Ask, wait_s: float = 0.0) -> None:
        r, rb = e.robot, self.fs.robots
        self.desk.submit(e, self.worlds[r].snapshot(), rb.x[r], self._left(r, wait_s),
                         self.asked_at.get(r, 0.0) + wait_s)

    def _close_windows(self) -> None:
        """PGF: close the bidding windows no robot can still join; the winner asks, the others plan on."""
        if self.bids is None or not self.bids.windows:
            return
        rb, inside, queued = self.fs.robots, self.bids.bidding(), self.cfg.plan_while_queued
        live = S.active(self.fs) & (rb.phase != Phase.WAITING)
        outside = S.active(self.fs) & ~np.isin(np.arange(len(rb.phase)), list(inside))
        outcomes = []
        for k in self.bids.teams():   # each team's windows wait for its own robots only
            mine = self._team_robots[k]
            # a bidder that plans on through its window (queued) learns the outcome once its own time reaches the close
            could = [r for r in mine[live[mine]] if (queued and r in inside) or (not rb.asking[r] and r not in inside)]
            outcomes += self.bids.due(min((self.now_s(r) for r in could), default=float("inf")),
                                      not outside[mine].any(), team=k)
        for w in sorted(outcomes, key=lambda w: w.close_s):   # stable: one team's order as `Bidding.due` gave it
            if self.on_window is not None:
                self.on_window(w)
            for r in w.losers:   # plan_while_queued: they planned on all along, the wait costs nothing
                self._asks.pop(r)
                self.fs, eff = S.refuse(self.fleet, self.fs, r, 0.0 if queued else w.waits[r])
                self._handle(eff)
            ask = self._asks.pop(w.winner)
            self.fs, eff, message = S.concede_push(self.fleet, self.fs, w.winner)
            self._handle(eff)
            ask = replace(ask, message=message) if message else ask
            if queued:
                self.queue[w.winner] = ask
            else:
                self.window_wait[w.winner] = w.waits[w.winner]
                self._submit(ask, w.waits[w.winner])

    def _serve_queue(self) -> None:
        """plan_while_queued: hand queued requests to operators free by their robots' simulated time, in the
        allocator's order (see the class docstring), each team's to its own operators."""
        simulated = self.pool is not None and self.desk.source == "simulated"
        for k in sorted({int(self.team[q]) for q in self.queue}):
            self._serve_team(k, simulated)

    def _serve_team(self, k: int, simulated: bool) -> None:
        while True:
            mine = [q for q in self.queue if self.team[q] == k]
            if not mine:
                return
            free = self.pool.free_at(k) if simulated else -math.inf
            if free == math.inf:   # every operator is with a robot whose answer has not come yet
                return
            # the next free operator takes the allocator's first request made before it is free (else the first
            # of all), once that robot's timeline has reached it; the others queue on behind
            before = [q for q in mine if self.asked_at.get(q, 0.0) <= free] or mine
            r = self.allocator([(q, self.asked_at.get(q, 0.0), self.asked_gain.get(q, 0.0)) for q in before])[0]
            if self.now_s(r) < free or self._left(r) <= 0:   # not there yet; or out of time (it fails next step)
                return
            self.queue.pop(r)
            t = self.now_s(r)
            if simulated:
                self._served[r] = (self.pool.claim(t, k), t)
            self.fs, eff, ask = S.serve(self.fleet, self.fs, r, t - self.asked_at.get(r, t))
            self._handle(eff)
            self.asked_at[r] = t   # the operator's answer is booked from here
            self._submit(ask)

    def _answers(self, block_s: float) -> None:
        got = self.desk.poll(block_s)
        if not got:
            return
        by_robot = {a[0]: a for a in got}
        order = self.allocator([(r, self.asked_at.get(r, 0.0), self.asked_gain.get(r, 0.0)) for r in by_robot])
        for r in order:
            _, action, human_s, inputs, failed = by_robot[r]
            queued = self.window_wait.pop(r, 0.0)   # PGF: the wait for the bidding window to close
            if self.desk.source == "simulated":   # simulated time: the order's limit caps the wait and the help
                left = self._left(r, queued)
                served = self._served.pop(r, None)   # plan_while_queued: (operator, t) that took the request
                if self.pool is not None and served is None:
                    q, helped = self.pool.serve_within(self.asked_at.get(r, 0.0) + queued, human_s, r, left,
                                                       int(self.team[r]))
                else:
                    q, helped = 0.0, min(human_s, max(left, 0.0))
                    if served is not None:   # book the help its operator gave
                        self.pool.release(*served, helped, r)
                if q + helped >= left:   # the time ran out queued or being helped: the answer comes too late
                    action = None
                queued, human_s = queued + q, helped
            if self.on_answer is not None:
                self.on_answer(r, action, human_s, queued, inputs, failed)
            self.fs, eff = S.answer(self.fleet, self.fs, r, action, human_s, inputs, failed, queued_s=queued)
            self._handle(eff)

    def _refill(self, refill) -> None:
        done = [r for r in np.nonzero(~S.active(self.fs))[0] if self.results[r] is not None]
        if not done:
            return
        new = refill(done)
        if not new:
            return
        new = {r: Order(*o) for r, o in new.items()}
        for r in new:
            self.base_s[r] += self.fs.robots.elapsed()[r]
        t = time.perf_counter()
        self.bm = self.bm.with_scenes({r: o.scene for r, o in new.items()},
                                      {r: o.model for r, o in new.items() if o.model is not None})
        self.fleet = self.fleet.with_model(self.bm)
        self.wall_s["models"] += time.perf_counter() - t
        mask = np.zeros(self.bm.R, bool)
        for r, o in new.items():
            self.orders[r] = o.order_id
            self.desk.set_order(r, o.order_id)
            if o.world is not None:   # built ahead (`world_for`): it becomes robot r's (its bm is set below)
                o.world.robot = r
            self.worlds[r] = o.world if o.world is not None else self._world(r)
            mask[r] = True
            self.results[r] = None
        for r in range(self.bm.R):   # worlds keep their own model; they read poses through the batch model
            self.worlds[r].bm = self.bm
        x = np.stack([self.worlds[r].observe() if mask[r] else self.fs.robots.x[r] for r in range(self.bm.R)])
        self.fs = S.reset_robots(self.fleet, self.fs, x, self.orders, self.seed, mask)
        for r in new:
            self.frames[r] = self._frames0(r)
            self._shown[r] = -1
        self.fs, eff = S.initial_checks(self.fleet, self.fs)
        self._handle(eff)

    def work(self) -> dict:
        """What the fleet did so far: ``rollouts``, fleet ``steps``, batched ``calls``, ``worlds_run`` in them and
        ``call_s`` (wall s inside them; `Core.reset_counts`), ``warp`` (`Core.warp`), ``buckets`` (the world counts
        a fused call runs at, `Core.buckets`; None on native and on a mesh) and ``wall_s``: wall seconds by
        `WALL_PARTS`, with "calls" (= ``call_s``) and "step_host" ("step" less the calls)."""
        c = self.fleet.core
        wall = dict(self.wall_s)
        wall["calls"] = c.call_s
        wall["step_host"] = wall["step"] - c.call_s   # the step's own host work: the planner's bookkeeping, transfers
        buckets = c.buckets() if c.backend != "native" and c.mesh is None else None
        return dict(rollouts=c.rollouts, steps=self.steps, call_s=c.call_s, calls=c.calls, worlds_run=c.worlds_run,
                    warp=c.warp, buckets=buckets, wall_s={k: round(v, 3) for k, v in wall.items()})

    def run(self, refill=None, stop: Callable[[], bool] | None = None) -> list:
        """Run until every robot is done (and ``refill`` gives no more orders), or until ``stop()`` says so
        (checked after each fleet step; robots then stop mid-order); returns the last results."""
        w, now = self.wall_s, time.perf_counter

        def timed(part, t):   # book the wall since t to part; returns now
            t1 = now()
            w[part] += t1 - t
            return t1

        try:
            self.fs, eff = S.initial_checks(self.fleet, self.fs)
            self._handle(eff)
            self._notify()
            while True:
                t = now()
                if refill is not None:
                    self._refill(refill)
                t = timed("refill", t)
                if not S.active(self.fs).any():
                    break
                with self._waiting(self.backend not in STEP_RUNS_PYTHON or self.wait_beside_callbacks):
                    self.fs, eff = S.step(self.fleet, self.fs, self.clock)
                self.steps += 1
                t = timed("step", t)
                reports = self._handle(eff)
                self.fs, eff = S.observe(self.fleet, self.fs, reports)
                self._handle(eff)
                t = timed("handle", t)
                self._close_windows()
                self._serve_queue()
                busy = np.isin(self.fs.robots.phase, (Phase.PLANNING, Phase.EXECUTING, Phase.BACKING_OFF)).any()
                self._answers(0.0 if busy else 0.05)
                t = timed("operators", t)
                self._notify()
                if self.after_step is not None:
                    self.after_step()
                timed("after", t)
                if stop is not None and stop():
                    break
        finally:
            self.desk.close()
        return self.results


def solve_fleet(
    scenes: Sequence[Scene],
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
    orders: Sequence[int] | None = None,
    robot_ids: Sequence[int] | None = None,
    on_update: Callable | None = None,
    on_finish: Callable | None = None,
    stats: dict | None = None,
    on_progress: Callable | None = None,
    devices: int | str = 1,
) -> list[SolveResult]:
    """Plan and execute every scene of ``scenes`` as one fleet; one `SolveResult` per scene, in order.

    Every planner iteration of every planning robot runs in one batched call.
    ``bm``: a prebuilt `BatchModel` of the scenes; ``operator`` answers the
    OR-HITL planners; ``orders``: order ids (default: `order_id` of each
    scene); ``robot_ids``: the ids robots carry in help requests (default
    0 … R−1); ``on_update(robot, phase, scene, plan)`` hears each phase change
    ("planning", "waiting", "executing", "backing-off", "done", "failed") with
    the live scene and the plan's ee points (n+1, 2); ``on_finish(robot,
    result)`` hears each robot's result as it ends; ``stats`` (a dict) receives
    ``rollouts`` (trajectories simulated, warm-up excluded), ``steps``, ``call_s`` (wall seconds inside the batched
    rollout calls; the rest is the host's: worlds, bookkeeping, transfers), ``calls`` and ``worlds_run`` (worlds the calls
    stepped, padding to the call's bucket included), ``warp`` (`Core.warp`) and ``setup_s`` (wall seconds building the fleet before its
    first step: models, their placement on the device, the worlds); ``on_progress`` hears every
    planner iteration (see `FleetRun`); ``devices`` ("all" or N, JAX backends): local devices the fleet's robot
    axis is split over (`rtcjax.dynamics.sharding`).
    """
    t0 = time.perf_counter()
    run = FleetRun(scenes, cfg, backend, seed, world_noise, world_real, mismatch, log, clock, bm, operator, orders,
                   robot_ids, on_update, on_finish, on_progress=on_progress, devices=devices)
    setup_s = time.perf_counter() - t0
    try:
        return run.run()
    finally:
        if stats is not None:
            stats.update(run.work(), setup_s=setup_s)


def _result(fleet: S.Fleet, fs: S.FleetState, r: int, frames, backend: str, seed: int, world_noise: float,
            source: str | None) -> SolveResult:
    rb = fs.robots
    poses, objs, openings, controls = frames
    return SolveResult(
        success=bool(rb.phase[r] == Phase.DONE),
        failure=FAILURES[rb.failure[r]],
        planning_time_s=float(rb.planning_s[r]),
        execution_time_s=float(rb.exec_s[r]),
        total_time_s=float(rb.elapsed()[r]),
        iterations=int(rb.iterations[r]),
        replanning_iterations=int(rb.replans[r]),
        restarts=int(rb.restarts[r]),
        cost=S.breakdown_of(fs.opt, r) if rb.iterations[r] or rb.knots[r] else {},
        controls=list(controls),
        planner=fleet.cfg.planner,
        backend=backend,
        seed=seed,
        world_noise=world_noise,
        human_time_s=float(rb.human_s[r]),
        queued_time_s=float(rb.queued_s[r]),
        queued_planning_s=float(rb.queued_planning_s[r]),
        human_inputs=int(rb.inputs[r]),
        failed_inputs=int(rb.failed_inputs[r]),
        first_help_iteration=None if rb.first_help[r] < 0 else int(rb.first_help[r]),
        operator=source,
        robot_poses=list(poses),
        object_poses=list(objs),
        openings=list(openings),
    )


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
    """Plan and execute one ``scene`` with ``cfg.planner``: `solve_fleet` of one robot.

    ``world_noise`` is the thesis's velocity-noise std (m/s); ``bm`` may pass a
    prebuilt one-scene `BatchModel`; ``robot`` is this problem's id in its help
    requests; ``on_update(phase, scene, plan)`` hears each phase change.
    """
    cb = None if on_update is None else (lambda rid, phase, sc, plan: on_update(phase, sc, plan))
    return solve_fleet([scene], cfg, backend, seed, world_noise, world_real, mismatch, log, clock, bm, operator,
                       robot_ids=[robot], on_update=cb)[0]
