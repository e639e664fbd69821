"""Object slots: a `Layout` fixes the shape kind of every slot, so scenes with fewer objects
share one compiled model shape; unused slots hold parked objects, far behind the robot,
that never touch anything.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .catalog import DEFAULT, KINDS
from .spec import Scene, SceneError, SceneObject

PARK_X, PARK_Y, PARK_SPACING = -3.0, 0.0, 0.3  # m, where unused slots wait (between the wall lines)
PARKED = {k: SceneObject("parked", kind.shape, kind.size, kind.mass, kind.friction, 0.0, 0.0) for k, kind in DEFAULT.items()}


@dataclass(frozen=True)
class Layout:
    """Shape kind of each object slot, e.g. ``("cylinder",)*7 + ("box",)*3``."""

    kinds: tuple[str, ...]

    @property
    def n(self) -> int:
        return len(self.kinds)

    @staticmethod
    def of(scene: Scene) -> "Layout":
        return Layout(tuple(o.shape for o in scene.objects))

    @staticmethod
    def covering(scenes: list[Scene]) -> "Layout":
        """Smallest layout every scene fits: the largest scene's kinds, plus extras."""
        base = list(max(scenes, key=lambda s: len(s.objects)).objects)
        kinds = [o.shape for o in base]
        for s in scenes:
            for k in KINDS:
                need = sum(o.shape == k for o in s.objects) - kinds.count(k)
                kinds += [k] * max(need, 0)
        return Layout(tuple(kinds))

    def assign(self, scene: Scene) -> np.ndarray:
        """Slot of each scene object, (N_scene,) int; scene order within a kind."""
        free = {k: [i for i, kk in enumerate(self.kinds) if kk == k] for k in KINDS}
        slots = []
        for o in scene.objects:
            if not free[o.shape]:
                raise SceneError(f"scene has more {o.shape} objects than the layout's {self.kinds.count(o.shape)} slots")
            slots.append(free[o.shape].pop(0))
        return np.asarray(slots, dtype=np.int32)


def slot_objects(scene: Scene, layout: Layout) -> tuple[list[SceneObject], np.ndarray, np.ndarray]:
    """Per-slot objects (parked where unused), slot of each scene object, mask."""
    slots = layout.assign(scene)
    objs: list[SceneObject | None] = [None] * layout.n
    for o, s in zip(scene.objects, slots):
        objs[s] = o
    mask = np.zeros(layout.n, bool)
    mask[slots] = True
    out = []
    for i, o in enumerate(objs):
        if o is None:
            p = PARKED[layout.kinds[i]]
            o = SceneObject(f"parked{i}", p.shape, p.size, p.mass, p.friction, PARK_X - PARK_SPACING * i, PARK_Y)
        out.append(o)
    return out, slots, mask


__all__ = ["PARK_X", "PARK_Y", "PARK_SPACING", "PARKED", "Layout", "slot_objects"]
