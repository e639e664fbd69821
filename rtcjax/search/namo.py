"""Non-prehensile NAMO (thesis §3.4.3, after Stilman et al.): a backward search for the high-level
plan, executed by the GRTC machinery.

Backward planning: the reach to the goal is swept as if the gripper passed through movable
objects (the straight reach's swept volume, `optim.heuristic.swept_volume`); the objects it
meets join a queue. Each object popped gets a place outside the accumulated swept volume
(`optim.heuristic.place_outside`), and the motion that would push it there — the gripper to the
forward approach state, then along the push, and the object's own path — is swept and added,
queueing the objects it meets. An earlier placement that a later sweep covers is queued again.
The plan exists when the queue empties; the last object planned is the first pushed. NAMO fails
when an object finds no place (the thesis: every 10-object scene, "filling up the space with the
robot swept volume") or after ``max_pops``. A place counts only if GRTC could push the object there (an
approach state clear of the walls, `grtc.approachable`; `PLACE_TRIES` draws): otherwise an object
against a wall got pushes that GRTC refused unplanned, replanned and refused again, up to ``max_actions``.

Swept volumes here are straight-line sweeps, not the low-level planner's paths through ghosts.
When a push fails in execution planning, the plan is recomputed from the state reached.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..optim.heuristic import place_accepted, swept_path, swept_volume
from ..optim.initial import base_for_ee
from ..optim.subgoal import HighLevelAction
from ..scene.geometry import overlaps
from ..scene.spec import Scene
from .grtc import GRTCConfig, Outcome, approach_states, approachable, solve_grtc

PUSH_SHORT = 0.05    # m: the sweep of a push ends with the ee this far short of the placement
PLACE_TRIES = 100    # places drawn for an object before it counts as having none GRTC could push it to


def _hits(scene: Scene, volume, skip) -> list[int]:
    """Indices of objects (not in ``skip``) whose footprint meets ``volume``, nearest the robot first."""
    r = scene.robot
    out = [i for i, o in enumerate(scene.objects) if i not in skip and any(overlaps(o.footprint(), v) for v in volume)]
    return sorted(out, key=lambda i: np.hypot(scene.objects[i].x - r.x, scene.objects[i].y - r.y))


def namo_plan(scene: Scene, pose, rng: np.random.Generator, max_pops: int = 50) -> list[HighLevelAction] | None:
    """The backward NAMO plan from base pose ``pose`` (3,) in ``scene``: actions in execution order, or None."""
    gi = scene.goal_index
    goal = scene.objects[gi]
    volume = swept_volume(scene, pose, (goal.x, goal.y))
    queue = _hits(scene, volume, {gi})
    placed: dict[int, tuple[float, float]] = {}
    order: list[int] = []
    pops = 0
    while queue:
        pops += 1
        if pops > max_pops:
            return None
        i = queue.pop(0)
        if i in placed:
            continue
        o = scene.objects[i]
        virtual = scene.with_poses([(*placed[j], s.yaw) if j in placed else (s.x, s.y, s.yaw) for j, s in enumerate(scene.objects)])
        xy = place_accepted(virtual, i, volume, rng, lambda c: approachable(scene, HighLevelAction(o.name, *c)),
                            PLACE_TRIES)  # a place GRTC could push it to: an approach state clear of walls
        if xy is None:
            return None
        _, forward = approach_states((o.x, o.y), o.radius, xy)
        d = np.asarray(xy) - (o.x, o.y)
        d = d / max(float(np.hypot(*d)), 1e-9)
        end = base_for_ee(np.asarray(xy) - (o.radius + PUSH_SHORT) * d, float(forward[2]))
        sweep = swept_path(pose, forward, open_from=2.0) + swept_path(forward, end, open_from=2.0)
        sweep += [o.footprint(x=float(o.x + t * (xy[0] - o.x)), y=float(o.y + t * (xy[1] - o.y))) for t in np.linspace(0, 1, 12)]
        volume = volume + sweep
        placed[i] = xy
        order.append(i)
        for j in list(placed):                     # an earlier placement the new sweep covers moves again
            if j != i and any(overlaps(scene.objects[j].footprint(x=placed[j][0], y=placed[j][1]), v) for v in sweep):
                del placed[j]
                order.remove(j)
                queue.append(j)
        queue += [j for j in _hits(scene, sweep, {gi, i, *placed}) if j not in queue]
    return [HighLevelAction(scene.objects[i].name, *placed[i]) for i in reversed(order)]


@dataclass
class NamoSource:
    """NAMO as a GRTC action source: plays its plan, replanning from the current state after a failure
    or when the plan runs out; None when NAMO finds no plan. Its time is wall time."""

    rng: np.random.Generator
    label: str = "namo"
    plans: int = 0
    pending: list = field(default_factory=list)

    def next(self, scene, x, message):
        t0 = time.perf_counter()
        if message is not None or not self.pending:
            r = scene.robot
            plan = namo_plan(scene, (r.x, r.y, r.yaw), self.rng)
            self.plans += 1
            if plan is None:
                return None, time.perf_counter() - t0
            self.pending = plan + [HighLevelAction(scene.goal)]
        return self.pending.pop(0), time.perf_counter() - t0


def solve_namo(scene: Scene, cfg: GRTCConfig, key, rng: np.random.Generator | None = None, **kw) -> Outcome:
    """NAMO's plan executed with GRTC's approach and push searches, then the reach."""
    return solve_grtc(scene, NamoSource(rng or np.random.default_rng(0)), cfg, key, **kw)


__all__ = ["namo_plan", "NamoSource", "solve_namo"]
