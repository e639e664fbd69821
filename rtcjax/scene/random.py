"""Random scene presets: collision-free rejection sampling, deterministic from a seed.

``random_scene(preset, seed)`` draws every number from
``numpy.random.default_rng(seed)``, so the same (preset, seed, n_objects,
max_tries) always gives the same :class:`~rtcjax.scene.spec.Scene`.

Placement rules, for every object footprint (circle or rotated rectangle):

* at least ``CLEARANCE`` from every other object, from the back and side walls
  and from the robot's starting gripper (palm and fingers, closed and open);
* at least ``FRONT_MARGIN`` behind the open front edge (``shelf.x_min``);
* centre inside the preset's region (e.g. the goal at the back).

The total work is bounded: ``max_tries`` is the number of candidate poses drawn
over the whole call (restarts included). When it runs out, :class:`SceneError`
says how many objects could be placed at best. A scene holds at most
:data:`~rtcjax.scene.spec.MAX_OBJECTS` objects.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from . import gripper
from .catalog import BOX, CYLINDER, HEAVY_CYLINDER, Kind
from .geometry import Circle, Footprint, Rect, bounds, separation
from .spec import MAX_OBJECTS, RobotPose, Scene, SceneError, SceneObject, Shelf, validate

CLEARANCE = 0.005     # gap kept between objects, and to walls and the robot (m)
FRONT_MARGIN = 0.02   # gap kept behind the open front edge (m)
RESTART_AFTER = 1000  # failed draws for one object before the whole scene is redrawn

PRESETS = ("ch4", "ch4-boxes", "ch5", "ch3", "heavy", "heavy-corner")


# Thesis ch. 3: an interior 0.59 m deep and 0.58 m wide starting 1.19 m ahead of the origin; the gripper
# starts just in front of its open edge, as in ch. 4 (finger tips 0.015 m past the front line).
CH3_SHELF = Shelf(x_min=1.19, x_max=1.78, y_min=-0.29, y_max=0.29, wall_thickness=0.01, wall_height=0.31)
CH3_ROBOT = RobotPose(x=CH3_SHELF.x_min - 0.20, y=0.0, yaw=0.0)

# A region is (x_lo, x_hi, y_lo, y_hi) for the centre; None = no limit beyond the shelf.
_Region = tuple[float | None, float | None, float | None, float | None]


@dataclass(frozen=True)
class _Preset:
    shelf: Shelf
    robot: RobotPose
    n_objects: int
    goal_kind: Kind
    other_kind: Kind
    goal_region: Callable[[Shelf], _Region]
    near_goal: float | None = None  # others' centres within this distance of the goal's (m)
    n_boxes: int = 0


_PRESETS: dict[str, _Preset] = {
    "ch4": _Preset(Shelf(), RobotPose(), 10, CYLINDER, CYLINDER, lambda s: (0.38, 0.56, -0.25, 0.25), near_goal=0.30),
    "ch4-boxes": _Preset(
        Shelf(), RobotPose(), 10, CYLINDER, CYLINDER, lambda s: (0.38, 0.56, -0.25, 0.25), near_goal=0.30, n_boxes=3
    ),
    "ch5": _Preset(Shelf(), RobotPose(), 20, CYLINDER, CYLINDER, lambda s: (0.50, 0.56, None, None)),
    "ch3": _Preset(
        CH3_SHELF, CH3_ROBOT, 10, HEAVY_CYLINDER, HEAVY_CYLINDER, lambda s: ((s.x_min + s.x_max) / 2.0, None, None, None)
    ),
    # Harder than the thesis's ch. 4 (where our planner is at 100 %): difficulty from mass and walls.
    # heavy: the ch4 shelf with 10 kg cylinders (as in ch. 3) clustered around the goal;
    # heavy-corner: the same with the goal pressed into the back-left corner.
    "heavy": _Preset(Shelf(), RobotPose(), 10, CYLINDER, HEAVY_CYLINDER, lambda s: (0.38, 0.56, -0.25, 0.25), near_goal=0.25),
    "heavy-corner": _Preset(Shelf(), RobotPose(), 10, CYLINDER, HEAVY_CYLINDER,
                            lambda s: (s.x_max - 0.07, None, s.y_max - 0.09, None), near_goal=0.25),
}
assert tuple(_PRESETS) == PRESETS


def _half_extent(kind: Kind, yaw: float) -> tuple[float, float]:
    """Half sizes of the axis-aligned bounding box of the footprint (m)."""
    if kind.shape == "cylinder":
        return kind.size[0], kind.size[0]
    c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
    hx, hy = kind.size[0], kind.size[1]
    return c * hx + s * hy, s * hx + c * hy


def _footprint(kind: Kind, x: float, y: float, yaw: float) -> Footprint:
    if kind.shape == "cylinder":
        return Circle(x, y, kind.size[0])
    return Rect(x, y, kind.size[0], kind.size[1], yaw)


def _intersect(lo: float, hi: float, a: float | None, b: float | None) -> tuple[float, float]:
    return (lo if a is None else max(lo, a)), (hi if b is None else min(hi, b))


class _Sampler:
    def __init__(self, preset: _Preset, rng: np.random.Generator, max_tries: int):
        self.p = preset
        self.rng = rng
        self.tries_left = max_tries
        s = preset.shelf
        self.obstacles: list[Footprint] = list(s.walls().values())
        r = preset.robot
        for opening in (0.0, 1.0):
            self.obstacles += gripper.footprint(r.x, r.y, r.yaw, opening=opening)

    def place(self, kind: Kind, region: _Region, placed: list[Footprint], goal_xy: tuple[float, float] | None):
        """Draw poses until one fits; None when this object is given up (restart or budget spent)."""
        s, rng = self.p.shelf, self.rng
        for _ in range(RESTART_AFTER):
            if self.tries_left <= 0:
                return None
            self.tries_left -= 1
            yaw = float(rng.uniform(-math.pi, math.pi)) if kind.shape == "box" else 0.0
            ex, ey = _half_extent(kind, yaw)
            x_lo, x_hi = _intersect(s.x_min + FRONT_MARGIN + ex, s.x_max - CLEARANCE - ex, region[0], region[1])
            y_lo, y_hi = _intersect(s.y_min + CLEARANCE + ey, s.y_max - CLEARANCE - ey, region[2], region[3])
            if goal_xy is not None and self.p.near_goal is not None:
                d = self.p.near_goal
                x_lo, x_hi = _intersect(x_lo, x_hi, goal_xy[0] - d, goal_xy[0] + d)
                y_lo, y_hi = _intersect(y_lo, y_hi, goal_xy[1] - d, goal_xy[1] + d)
            # Always draw both coordinates so the random stream does not depend on the outcome.
            u = rng.uniform(0.0, 1.0, size=2)
            if x_lo > x_hi or y_lo > y_hi:
                continue  # this yaw does not fit the region at all
            x = float(x_lo + u[0] * (x_hi - x_lo))
            y = float(y_lo + u[1] * (y_hi - y_lo))
            if goal_xy is not None and self.p.near_goal is not None:
                if math.hypot(x - goal_xy[0], y - goal_xy[1]) > self.p.near_goal:
                    continue
            fp = _footprint(kind, x, y, yaw)
            if bounds(fp)[0] < s.x_min + FRONT_MARGIN:
                continue
            if any(separation(fp, o) < CLEARANCE for o in self.obstacles):
                continue
            if any(separation(fp, o) < CLEARANCE for o in placed):
                continue
            return x, y, yaw
        return None


def random_scene(preset: str, seed: int, n_objects: int | None = None, max_tries: int = 20000) -> Scene:
    """A random collision-free scene of ``preset`` (one of :data:`PRESETS`).

    The first object is the goal (named ``"goal"``), the others ``o1 … o{n-1}``.
    ``n_objects`` overrides the preset's count (goal included). For
    ``ch4-boxes`` ``min(3, n_objects - 1)`` of the others are boxes, chosen at
    random. Raises :class:`SceneError` for an unknown preset, bad arguments, or
    when ``max_tries`` candidate poses did not suffice.
    """
    if preset not in _PRESETS:
        raise SceneError(f"preset: unknown preset {preset!r} (expected one of {', '.join(PRESETS)})")
    p = _PRESETS[preset]
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise SceneError(f"seed: expected a non-negative integer, got {seed!r}")
    n = p.n_objects if n_objects is None else n_objects
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise SceneError(f"n_objects: expected a positive integer (the goal counts), got {n_objects!r}")
    n = int(n)
    if n > MAX_OBJECTS:
        raise SceneError(f"n_objects: {n} objects; a scene holds at most {MAX_OBJECTS}")
    if isinstance(max_tries, bool) or not isinstance(max_tries, (int, np.integer)) or max_tries < 1:
        raise SceneError(f"max_tries: expected a positive integer, got {max_tries!r}")

    rng = np.random.default_rng(int(seed))
    n_boxes = min(p.n_boxes, n - 1)
    box_ids = set((1 + rng.choice(n - 1, size=n_boxes, replace=False)).tolist()) if n_boxes else set()
    kinds = [p.goal_kind] + [BOX if i in box_ids else p.other_kind for i in range(1, n)]
    # Goal first, then the bulkier boxes, then the rest.
    order = [0] + sorted(range(1, n), key=lambda i: (kinds[i].shape != "box", i))
    goal_region = p.goal_region(p.shelf)

    sampler = _Sampler(p, rng, int(max_tries))
    best = 0
    attempts = 0
    while sampler.tries_left > 0:
        attempts += 1
        poses: dict[int, tuple[float, float, float]] = {}
        placed: list[Footprint] = []
        goal_xy = None
        for i in order:
            region = goal_region if i == 0 else (None, None, None, None)
            pose = sampler.place(kinds[i], region, placed, goal_xy)
            if pose is None:
                break
            poses[i] = pose
            placed.append(_footprint(kinds[i], *pose))
            if i == 0:
                goal_xy = pose[:2]
        best = max(best, len(poses))
        if len(poses) == n:
            objects = tuple(
                SceneObject(
                    name="goal" if i == 0 else f"o{i}",
                    shape=kinds[i].shape,
                    size=tuple(float(v) for v in kinds[i].size),
                    mass=kinds[i].mass,
                    friction=kinds[i].friction,
                    x=poses[i][0],
                    y=poses[i][1],
                    yaw=poses[i][2],
                )
                for i in range(n)
            )
            return validate(Scene(objects=objects, goal="goal", shelf=p.shelf, robot=p.robot))
    raise SceneError(
        f"n_objects: could place only {best} of {n} objects for preset {preset!r} "
        f"(seed {seed}, {max_tries} tries over {attempts} attempt(s)); the shelf is too full: ask for {best} or fewer"
    )
