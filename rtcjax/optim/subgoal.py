"""`HighLevelAction(object, x, y)`: push ``object`` to the point (x, y) (metres, world frame).

Choosing the goal object means "reach now" (x, y are then ignored).
`validate_action` checks an action against a scene and raises `ActionError`
with a one-line message a person can act on; the scene is never changed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..scene.geometry import bounds, overlaps
from ..scene.spec import Scene


class ActionError(ValueError):
    """An action that cannot be carried out; ``str(e)`` is the message to show."""


@dataclass(frozen=True)
class HighLevelAction:
    object: str
    x: float = 0.0
    y: float = 0.0

    def is_reach(self, scene: Scene) -> bool:
        return self.object == scene.goal

    def to_json(self) -> dict:
        return {"object": self.object, "x": self.x, "y": self.y}


def validate_action(scene: Scene, action: HighLevelAction) -> HighLevelAction:
    """Return ``action`` if it can be done in ``scene``; raise `ActionError` otherwise."""
    walls = scene.shelf.walls()
    name = action.object
    if name in walls or name in ("shelf", "floor"):
        raise ActionError(f"'{name}' is a static obstacle and cannot be pushed; click a movable object")
    names = scene.names
    if name not in names:
        raise ActionError(f"unknown object {name!r}; the scene has {', '.join(names)}")
    if action.is_reach(scene):
        return action
    x, y = action.x, action.y
    if not (isinstance(x, (int, float)) and isinstance(y, (int, float)) and math.isfinite(x) and math.isfinite(y)):
        raise ActionError(f"target ({x}, {y}) is not a finite point")
    s = scene.shelf
    for wname, rect in walls.items():
        if abs(x - rect.x) <= rect.hx and abs(y - rect.y) <= rect.hy:
            raise ActionError(f"target ({x:.3f}, {y:.3f}) is inside {wname}")
    if not (s.x_min < x < s.x_max and s.y_min < y < s.y_max):
        raise ActionError(
            f"target ({x:.3f}, {y:.3f}) is outside the shelf interior x {s.x_min:g}…{s.x_max:g}, y {s.y_min:g}…{s.y_max:g}"
        )
    obj = scene.objects[names.index(name)]
    fp = obj.footprint(x=x, y=y)
    lo_x, hi_x, lo_y, hi_y = bounds(fp)
    for wname, rect in walls.items():
        if overlaps(fp, rect):
            raise ActionError(f"'{name}' does not fit at ({x:.3f}, {y:.3f}): it would overlap {wname}")
    if lo_x < s.x_min:
        raise ActionError(f"'{name}' does not fit at ({x:.3f}, {y:.3f}): it would stick out of the shelf front")
    return action


__all__ = ["ActionError", "HighLevelAction", "validate_action"]
