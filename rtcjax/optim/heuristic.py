"""The straight-line heuristic (thesis Fig. 4.4): who blocks the straight reach, and where to put it.

Drive the straight reach with collisions on (one rollout in the batched core);
the first object that the gripper moves is the blocker. Its new place is
sampled collision-free and outside the swept volume of the straight reach,
first within ±0.30 m of the blocker, then anywhere on the shelf.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from .subgoal import ActionError, HighLevelAction, validate_action
from ..scene import gripper as G
from ..scene.controls import N_KNOTS
from ..scene.geometry import Rect, overlaps
from ..scene.se2 import wrap_angle
from ..scene.spec import Scene
from . import initial

MOVED = 0.01          # m: an object displaced this much by the straight reach was hit
NEAR = 0.30           # m: first sampling window around the blocker
CLEARANCE = 0.01      # m: gap kept to other objects and walls at the new place


def swept_path(pose, end, samples: int = 24, open_from: float = 0.5) -> list[Rect]:
    """Gripper footprints along the straight line from base pose ``pose`` to ``end`` (yaw the shorter
    way round), closed before the fraction ``open_from`` of the way and open after it."""
    out = []
    for t in np.linspace(0.0, 1.0, samples):
        yaw = pose[2] + t * wrap_angle(end[2] - pose[2], math)
        x = pose[0] + t * (end[0] - pose[0])
        y = pose[1] + t * (end[1] - pose[1])
        out += G.footprint(x, y, yaw, opening=1.0 if t >= open_from else 0.0)
    return out


def swept_volume(scene: Scene, pose, goal_xy, samples: int = 24) -> list[Rect]:
    """Gripper footprints (closed, then open) along the straight reach from ``pose`` to the goal."""
    return swept_path(pose, initial.reach_goal_pose(pose, goal_xy), samples)


def first_blocker(bm, x0, backend: str = "native") -> int | None:
    """Scene index of the first object the straight reach moves (None: the path is free)."""
    from ..dynamics import rollout

    goal = int(bm.goal_slot[0])
    pose = bm.robot_pose(x0)
    u = initial.reach(pose, bm.object_poses(x0)[goal, :2], N_KNOTS, bm.knot_dt)
    ro = rollout(bm, x0, u[None], backend=backend)
    objs = ro.objects[0, 0]                                    # (n+1, N, 3)
    disp = np.hypot(*(objs[:, :, :2] - objs[0:1, :, :2]).transpose(2, 0, 1))  # (n+1, N)
    slots = list(bm.slots[0])
    first_t, who = None, None
    for i, s in enumerate(slots):
        if s == goal:
            continue
        hit = np.nonzero(disp[:, s] > MOVED)[0]
        if len(hit) and (first_t is None or hit[0] < first_t or (hit[0] == first_t and disp[hit[0], s] > disp[first_t, slots[who]])):
            first_t, who = int(hit[0]), i
    return who


def place_outside(scene: Scene, index: int, avoid: list[Rect], rng: np.random.Generator, tries: int = 400) -> tuple[float, float] | None:
    """A collision-free (x, y) for object ``index`` outside ``avoid``: within ±NEAR of it first, then anywhere."""
    obj = scene.objects[index]
    others = [o.footprint() for j, o in enumerate(scene.objects) if j != index]
    s = scene.shelf
    walls = list(s.walls().values())
    windows = [(obj.x - NEAR, obj.x + NEAR, obj.y - NEAR, obj.y + NEAR), (s.x_min, s.x_max, s.y_min, s.y_max)]
    for lo_x, hi_x, lo_y, hi_y in windows:
        lo_x, hi_x = max(lo_x, s.x_min), min(hi_x, s.x_max)
        lo_y, hi_y = max(lo_y, s.y_min), min(hi_y, s.y_max)
        for _ in range(tries):
            x, y = rng.uniform(lo_x, hi_x), rng.uniform(lo_y, hi_y)
            fp = obj.footprint(x=x, y=y)
            if any(overlaps(fp, w, CLEARANCE) for w in walls) or any(overlaps(fp, o, CLEARANCE) for o in others):
                continue
            if any(overlaps(fp, a) for a in avoid):
                continue
            try:
                validate_action(scene, HighLevelAction(obj.name, float(x), float(y)))
            except ActionError:
                continue
            return float(x), float(y)
    return None


def place_accepted(scene: Scene, index: int, avoid: list[Rect], rng: np.random.Generator,
                   accept: Callable[[tuple[float, float]], bool] | None = None,
                   tries: int = 20) -> tuple[float, float] | None:
    """`place_outside` drawn again until ``accept(xy)`` holds: at most ``tries`` placements, None when none is
    accepted or none is found; ``accept`` None takes the first placement."""
    for _ in range(tries if accept is not None else 1):
        xy = place_outside(scene, index, avoid, rng)
        if xy is None:
            return None
        if accept is None or accept(xy):
            return xy
    return None


def straight_line_action(scene: Scene, bm, x0, rng: np.random.Generator, backend: str = "native",
                         accept: Callable[[Scene, HighLevelAction], bool] | None = None,
                         tries: int = 20) -> HighLevelAction:
    """The heuristic's action for the state x0 of ``scene`` (its poses): push the blocker aside, or reach now.

    ``accept(scene, action)``: a push it refuses (GRTC: both approach states in a wall) is drawn again, up to
    ``tries`` placements of the blocker (`place_accepted`), then the heuristic reaches instead; None accepts the
    first placement.
    """
    who = first_blocker(bm, x0, backend)
    if who is None:
        return HighLevelAction(scene.goal)
    goal = scene.objects[scene.goal_index]
    pose = bm.robot_pose(x0)
    avoid = swept_volume(scene, pose, (goal.x, goal.y))
    name = scene.objects[who].name
    ok = None if accept is None else (lambda xy: accept(scene, HighLevelAction(name, *xy)))
    xy = place_accepted(scene, who, avoid, rng, ok, tries)
    return HighLevelAction(scene.goal) if xy is None else HighLevelAction(name, *xy)


def candidate_actions(scene: Scene, bm, x0, rng: np.random.Generator, count: int = 8, backend: str = "native") -> list[HighLevelAction]:
    """Several heuristic pushes (different places for the blocker), plus reach-now."""
    who = first_blocker(bm, x0, backend)
    acts = [HighLevelAction(scene.goal)]
    if who is None:
        return acts
    goal = scene.objects[scene.goal_index]
    avoid = swept_volume(scene, bm.robot_pose(x0), (goal.x, goal.y))
    for _ in range(count):
        xy = place_outside(scene, who, avoid, rng)
        if xy is not None:
            acts.append(HighLevelAction(scene.objects[who].name, *xy))
    return acts


__all__ = ["swept_path", "swept_volume", "first_blocker", "place_outside", "place_accepted", "straight_line_action", "candidate_actions"]

