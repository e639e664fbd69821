"""Several GRTC-HITL robots sharing ONE operator (thesis §3.5.4, Table 3.2).

Each robot solves its own scene with Algorithm 1 (`rtcjax.search.grtc.grtc_steps`, the same
searches, keys and World as ``rtc solve --planner grtc-hitl``); whenever one needs a high-level
action it asks the one operator. A robot that asks while the operator is answering another
robot waits in a first-come-first-served queue; that wait is the robot's **waiting time**
(``queued_time_s`` of its `SearchSolveResult`; the thesis's "planner idle time"). It counts
against the robot's ``T_overall`` as planning and guidance time do (the robot's time limit runs
while it waits) and is reported apart from both. A request still queued when its robot's
``T_overall`` runs out expires without costing the operator anything, and an answer that would run
past it is cut there (the robot then has no time left and drops the action).

How the robots run at once: a **deterministic simulated-time account**, not threads. Every
robot has its own timeline, t = planning (measured wall time of its searches) + guidance (the
operator's response times: simulated for a simulated operator) + waiting + execution
(simulated, 1 s a control). The driver is a discrete-event loop over the robots' generators:
it always advances whichever is earliest — a robot computing from its time t (run to its next
request), or a queued request made at time t (booked on the operator from max(t, operator
free); `OperatorPool`) — so requests are served in the order of their times on the common
clock whatever order the computing happened in. Why not real concurrency: on the 2-core CPU this
project measures on, four robots' searches on threads would contend for two cores, so their
planning times would grow with the number of robots for reasons that have nothing to do with
sharing an operator, and the simulated operator's response times are simulated seconds that a
wall clock cannot interleave with without sleeping. Here each robot's searches run alone (as if
each robot had its computer, as in a warehouse), so the only difference between a robot guided
individually and in a group is the operator's queue. The order of events depends on the measured
planning times; given those it is exact (a robot that asks while the operator is busy waits
exactly the rest of the answer in progress and of those queued before it).

The operator's own compute (the simulated operator's look-ahead rollouts) is not on any
timeline: its answer takes its reported ``response_s``. ``switch_s`` (default 0) models a
person's distraction: an answer to a robot other than the one answered last takes that many
seconds more (guidance time; the thesis's person took 21.1 s per problem in groups of four
against 13.0 s alone, Table 3.2).
"""

from __future__ import annotations

import asyncio
import math
from dataclasses import dataclass, field
from typing import Callable, Generator

from ..human.operator import HelpRequest
from ..scene.spec import Scene
from ..search import grtc as G
from .search_solve import SearchSolveResult, search_config, search_result, search_runner
from .solve import OperatorPool, order_id


@dataclass
class Shared:
    """What a shared-operator run did: the robots' results (in the order of the scenes) and the
    operator's bookings (start s, end s, robot), on the common simulated clock."""

    results: list[SearchSolveResult]
    bookings: list[tuple[float, float, int]] = field(default_factory=list)

    @property
    def operator_busy_s(self) -> float:
        return sum(e - s for s, e, _ in self.bookings)

    @property
    def makespan_s(self) -> float:
        """When the last robot finished (s on the common clock)."""
        return max((r.total_time_s for r in self.results), default=0.0)


def share_operator(steps: list[Generator], answer: Callable[[int, object], tuple], pool: OperatorPool | None = None,
                   switch_s: float = 0.0) -> list:
    """Drive the robots' generators (each yields requests with a ``t_s``, its robot's time, and
    optionally ``left_s``, the seconds its limit has left: no booking passes it; each is sent
    a `grtc.Reply` and returns its outcome) on one simulated clock with the operator(s) of ``pool``
    (default one operator).

    ``answer(robot, request) -> (action, response_s)`` answers a request; the reply sent back
    carries ``took_s`` = response_s (+ ``switch_s`` if the operator last answered another robot)
    and ``waited_s`` = the queueing time. Returns the outcomes, in the order of ``steps``.
    Discrete-event order: the earliest of (a computing robot's time, a queued request's time) goes
    next; at equal times robots compute first (so requests made at the same time are all queued),
    then requests are served by (time, robot index)."""
    pool = pool or OperatorPool(1)
    if switch_s < 0:
        raise ValueError(f"switch_s must be ≥ 0, got {switch_s}")
    n = len(steps)
    ready: dict[int, G.Reply | None] = {i: None for i in range(n)}   # robot → the reply to send (None: start)
    clock = [0.0] * n
    pending: dict[int, object] = {}                                   # robot → its request
    outcomes: list = [None] * n
    last: int | None = None
    while ready or pending:
        events = [(clock[i], 0, i) for i in ready] + [(float(pending[i].t_s), 1, i) for i in pending]
        t, kind, i = min(events)
        if kind == 0:
            reply = ready.pop(i)
            try:
                req = next(steps[i]) if reply is None else steps[i].send(reply)
            except StopIteration as stop:
                outcomes[i] = stop.value
                continue
            if float(req.t_s) < clock[i] - 1e-9:
                raise RuntimeError(f"robot {i} asked at {req.t_s} s, before its clock {clock[i]} s")
            pending[i] = req
        else:
            req = pending.pop(i)
            action, response = answer(i, req)
            took = float(response) + (switch_s if last is not None and last != i else 0.0)
            # a request still queued when its robot's T_overall runs out expires unbooked; help is cut at it
            # (the robot then finds no time left and drops the action)
            waited, took = pool.serve_within(t, took, i, float(getattr(req, "left_s", math.inf)))
            if took > 0:
                last = i
            ready[i] = G.Reply(action, took, waited)
            clock[i] = t + waited + took
    return outcomes


def solve_shared(scenes: list[Scene], operator, time_limit: float = 300.0, seeds: list[int] | int = 0,
                 backend: str = "native", world_noise: float = 0.0, cfg: G.GRTCConfig | None = None,
                 low_level: str = "rrt", batch: int | None = None, switch_s: float = 0.0,
                 log: Callable[[int, str], None] | None = None) -> Shared:
    """GRTC-HITL on each of ``scenes`` at once, all asking the one ``operator`` (see the module doc).

    Robot i runs exactly as ``rtc solve scenes[i] --planner grtc-hitl --seed seeds[i]`` would
    (`solve_search`: same config, search key, World), except that its requests queue for the
    operator; with one scene the result equals `solve_search`'s (waiting 0). ``seeds``: one per
    scene, or one for all; ``log(robot, line)`` hears each robot's log lines. Each result's
    ``queued_time_s`` is its waiting time, inside ``total_time_s`` = planning + guidance + waiting
    + execution (the robot's finishing time on the common clock)."""
    from ..dynamics.rollout import default_backend

    scenes = list(scenes)
    if not scenes:
        raise ValueError("solve_shared: no scenes")
    seeds = [seeds] * len(scenes) if isinstance(seeds, int) else list(seeds)
    if len(seeds) != len(scenes):
        raise ValueError(f"solve_shared: {len(seeds)} seeds for {len(scenes)} scenes")
    backend = default_backend() if backend == "auto" else backend
    cfg = search_config("grtc-hitl", time_limit, cfg, low_level, None, batch)
    sources = [G.OperatorSource(operator, order=order_id(s), robot=i) for i, s in enumerate(scenes)]
    runs = [search_runner(s, cfg, seeds[i], backend, world_noise, None if log is None else (lambda line, i=i: log(i, line)))
            for i, s in enumerate(scenes)]
    steps = [G.grtc_steps(r, src.report) for r, src in zip(runs, sources)]
    pool = OperatorPool(1)

    def answer(i: int, ask: G.Ask):
        src = sources[i]
        req = HelpRequest(i, ask.scene, "retry" if ask.message else "local-minimum", (), ask.message, order=src.order,
                          t_s=ask.t_s)
        ans = asyncio.run(operator.ask(req))
        return ans.action, float(ans.response_s)

    outs = share_operator(steps, answer, pool, switch_s)
    results = [search_result(o, "grtc-hitl", cfg, backend, seeds[i], world_noise, sources[i].label) for i, o in enumerate(outs)]
    return Shared(results, [(s, e, r) for _, s, e, r in pool.busy])


__all__ = ["Shared", "share_operator", "solve_shared"]
