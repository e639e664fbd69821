"""A simulated operator (experiments and tests; every report labels it simulated).

It answers with privileged look-ahead: for each of the straight-line
heuristic's candidate pushes it places the object at the target in the
planner's model (as if the push had worked), rolls out the straight reach for
all candidates in one call of the batched core, and keeps the candidate whose
reach costs least. Its response time is simulated, drawn from a lognormal
distribution (default median 2.5 s, the thesis's mean human time per
Adaptive problem); it never sleeps. With probability ``poor`` it gives a
poor answer instead: a random valid push of a random non-goal object. ``accept`` narrows the
pushes it considers (GRTC-HITL: only pushes whose approach states a wall leaves reachable, as an
operator who knows the gripper must get behind the object would). ``give_up`` makes it heed failure
reports: after that many failed pushes of one object with no action done since, it proposes that
object no more for the robot's problem and falls back on its other candidates, at worst the reach; after
as many failed reaches (GRTC's reach limit, a full tree) it proposes a push while one is left. None
(the default) ignores the reports, as every result before session 24 did: it could propose the same
blocker's push twenty times in a row.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..optim import costs as C
from ..optim import heuristic as H
from ..optim import initial
from ..optim.subgoal import ActionError, HighLevelAction, validate_action
from ..scene.controls import N_KNOTS
from .operator import Answer, HelpRequest


@dataclass
class SimulatedOperator:
    """Operator answering from a model of each request's scene; its response times are simulated.

    Each problem (the request's ``order`` id) draws from its own generator
    seeded with (seed, order), so answers do not depend on which other robots
    asked first. ``bm_for`` may map robot ids to prebuilt one-scene models.
    """

    bm_for: dict = field(default_factory=dict)     # robot id → BatchModel of its scene (optional)
    seed: int = 0
    median_s: float = 2.5                          # median response time (s, simulated)
    sigma: float = 0.5                             # lognormal shape
    poor: float = 0.0                              # fraction of poor answers
    candidates: int = 8
    backend: str = "native"
    simulated: bool = True
    log: list = field(default_factory=list)
    accept: Callable | None = None                 # accept(scene, action) -> bool: pushes it would consider (None: all)
    give_up: int | None = None                     # failed pushes of one object (none done since) before it drops it (None or 0: never)

    def __post_init__(self):
        if not 0.0 <= self.poor <= 1.0:
            raise ValueError("poor must be a fraction in [0, 1]")
        if self.give_up is not None and (isinstance(self.give_up, bool) or not isinstance(self.give_up, int)
                                         or self.give_up < 0):
            raise ValueError(f"give_up must be a whole number ≥ 0 (0: never) or None, got {self.give_up!r}")
        self.give_up = self.give_up or None   # 0, as on the command line: it never gives up
        self._rngs: dict[int, np.random.Generator] = {}
        self._failed: dict[int, dict[str, int]] = {}   # robot → object → failed pushes since the last done action
        self._order: dict[int, int] = {}               # robot → the problem its failure counts belong to

    def _rng(self, order: int) -> np.random.Generator:
        if order not in self._rngs:
            self._rngs[order] = np.random.default_rng([self.seed, order])
        return self._rngs[order]

    def delay(self, order: int = 0) -> float:
        """A simulated response time (s) for problem ``order``."""
        return float(self.median_s * np.exp(self.sigma * self._rng(order).standard_normal()))

    async def ask(self, request: HelpRequest) -> Answer:
        delay = self.delay(request.order)
        return Answer(self.choose(request), delay, "simulated")

    def report(self, robot: int, action: HighLevelAction, outcome: str) -> None:
        """Hear what became of ``robot``'s ``action``: "done" or "failed: …" (kept in ``log``; counted for ``give_up``)."""
        self.log.append((robot, action, outcome))
        counts = self._failed.setdefault(robot, {})
        if outcome == "done":
            counts.clear()
        elif outcome.startswith("failed"):
            counts[action.object] = counts.get(action.object, 0) + 1

    def dropped(self, robot: int) -> set[str]:
        """Objects it no longer proposes to push for ``robot``'s problem (empty unless ``give_up`` is set)."""
        if self.give_up is None:
            return set()
        return {name for name, n in self._failed.get(robot, {}).items() if n >= self.give_up}

    # -- choosing -------------------------------------------------------------
    def choose(self, request: HelpRequest) -> HighLevelAction:
        from ..dynamics import make_batch_model

        scene = request.scene
        rng = self._rng(request.order)
        if self._order.get(request.robot) != request.order:   # a new problem for this robot: forget the old counts
            self._order[request.robot] = request.order
            self._failed.pop(request.robot, None)
        dropped = self.dropped(request.robot)
        bm = self.bm_for.get(request.robot) or make_batch_model(scene)
        x0 = state_of(bm, scene)
        if rng.random() < self.poor:
            return self._poor(scene, rng)
        acts = H.candidate_actions(scene, bm, x0, rng, self.candidates, self.backend)
        if self.accept is not None:
            acts = [a for a in acts if a.is_reach(scene) or self.accept(scene, a)]
        if dropped:
            acts = [a for a in acts if a.is_reach(scene) or a.object not in dropped]
            if scene.goal in dropped and any(not a.is_reach(scene) for a in acts):   # the reach failed as often:
                acts = [a for a in acts if not a.is_reach(scene)]                    # a push, while one is left
        if len(acts) == 1:
            return acts[0]
        return acts[int(np.argmin(self.score(bm, scene, x0, acts)))]

    def score(self, bm, scene, x0, acts) -> np.ndarray:
        """(len(acts),) reach cost after each action, with the pushed object teleported to its target."""
        from ..dynamics import rollout

        goal = int(bm.goal_slot[0])
        names = scene.names
        xs, us = [], []
        for a in acts:
            x = x0.copy()
            if not a.is_reach(scene):
                s = int(bm.slots[0][names.index(a.object)])
                x[bm.idx.obj_qpos[s][:2]] = [a.x, a.y]
            xs.append(x)
            us.append(initial.reach(bm.robot_pose(x), bm.object_poses(x)[goal, :2], N_KNOTS, bm.knot_dt))
        ro = rollout(bm, np.asarray(xs)[None], np.asarray(us)[None], backend=self.backend)
        bd = C.breakdown(ro, C.reach_task(bm), C.CostConfig())
        pushes = np.array([0.0 if a.is_reach(scene) else 1.0 for a in acts])
        return np.asarray(bd.total)[0] + 5.0 * pushes   # tie-break: fewer pushes

    def _poor(self, scene, rng) -> HighLevelAction:
        others = [o for o in scene.objects if o.name != scene.goal]
        s = scene.shelf
        for _ in range(200):
            o = others[int(rng.integers(len(others)))]
            a = HighLevelAction(o.name, float(rng.uniform(s.x_min, s.x_max)), float(rng.uniform(s.y_min, s.y_max)))
            try:
                return validate_action(scene, a)
            except ActionError:
                continue
        return HighLevelAction(scene.goal)


def state_of(bm, scene) -> np.ndarray:
    """(nx,) planner state of robot 0 of ``bm`` with the robot and object poses of ``scene`` (at rest)."""
    from ..scene.indices import initial_qpos

    x = np.zeros(bm.nx)
    x[: bm.nq] = initial_qpos(bm.models[0], scene, bm.layout)
    return x


__all__ = ["SimulatedOperator", "state_of"]
