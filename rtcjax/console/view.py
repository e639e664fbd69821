"""What the page draws: a `Scene` (plus plan and gripper) as plain JSON.

Everything is in the world frame, metres and radians. The gripper polygons come
from :func:`rtcjax.scene.gripper.footprint`, so the page never re-implements
the gripper geometry; boxes and walls are sent as their four corners.
"""

from __future__ import annotations

import numpy as np

from ..scene import gripper
from ..scene.geometry import Rect, bounds
from ..scene.spec import Scene

MARGIN = 0.03  # space around everything drawn (m)


def _corners(rect: Rect) -> list[list[float]]:
    return [[float(x), float(y)] for x, y in rect.corners()]


def as_plan(plan) -> list[list[float]]:
    """``plan`` — (n, 2) end-effector points (m), extra columns ignored — as a list of [x, y]."""
    if plan is None or len(plan) == 0:
        return []
    a = np.asarray(plan, dtype=float)
    if a.ndim != 2 or a.shape[1] < 2:
        raise ValueError(f"plan: expected (n, 2) points, got shape {a.shape}")
    if not np.isfinite(a[:, :2]).all():
        raise ValueError("plan: points must be finite")
    return a[:, :2].tolist()


def scene_view(scene: Scene, plan=(), opening: float = 1.0) -> dict:
    """JSON-ready drawing of ``scene``: shelf, walls, objects, gripper, ee point, plan and extent.

    ``opening`` is the finger opening, 0 (closed) … 1 (open). ``extent`` is
    [x_lo, x_hi, y_lo, y_hi] of everything drawn, with a margin of `MARGIN`.
    """
    s, r = scene.shelf, scene.robot
    walls = [{"name": n, "corners": _corners(w)} for n, w in s.walls().items()]
    objects = []
    boxes = [bounds(w) for w in s.walls().values()]
    for o in scene.objects:
        d = {"name": o.name, "shape": o.shape, "x": o.x, "y": o.y, "yaw": o.yaw, "goal": o.name == scene.goal}
        fp = o.footprint()
        if o.shape == "cylinder":
            d["radius"] = o.size[0]
        else:
            d.update(hx=o.size[0], hy=o.size[1], corners=_corners(fp))
        objects.append(d)
        boxes.append(bounds(fp))
    parts = gripper.footprint(r.x, r.y, r.yaw, opening=float(opening))
    boxes += [bounds(p) for p in parts]
    ee = gripper.ee_point(np.array([r.x, r.y, r.yaw], float)).tolist()
    pts = as_plan(plan)
    xs = [b[0] for b in boxes] + [b[1] for b in boxes] + [ee[0]] + [p[0] for p in pts]
    ys = [b[2] for b in boxes] + [b[3] for b in boxes] + [ee[1]] + [p[1] for p in pts]
    return {
        "shelf": {k: getattr(s, k) for k in ("x_min", "x_max", "y_min", "y_max", "wall_thickness")},
        "walls": walls,
        "objects": objects,
        "goal": scene.goal,
        "robot": {"x": r.x, "y": r.y, "yaw": r.yaw, "ee": ee, "gripper": [_corners(p) for p in parts]},
        "plan": pts,
        "extent": [min(xs) - MARGIN, max(xs) + MARGIN, min(ys) - MARGIN, max(ys) + MARGIN],
    }


__all__ = ["MARGIN", "as_plan", "scene_view"]
