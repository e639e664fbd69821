"""Object kinds and their default sizes (m), masses (kg) and frictions."""

from __future__ import annotations

from dataclasses import dataclass

KINDS = ("cylinder", "box")   # the object shapes a scene may hold


@dataclass(frozen=True)
class Kind:
    """shape: one of ``KINDS``; size: (radius, half_height) for a cylinder, (hx, hy, hz) for a box (m);
    mass (kg); friction: sliding friction coefficient."""

    shape: str
    size: tuple[float, ...]
    mass: float
    friction: float


CYLINDER = Kind("cylinder", (0.03, 0.05), 1.0, 0.3)
BOX = Kind("box", (0.04, 0.07, 0.05), 2.0, 0.5)
HEAVY_CYLINDER = Kind("cylinder", (0.03, 0.05), 10.0, 0.3)   # thesis ch. 3
DEFAULT = {"cylinder": CYLINDER, "box": BOX}                  # the default kind of each shape

__all__ = ["KINDS", "Kind", "CYLINDER", "BOX", "HEAVY_CYLINDER", "DEFAULT"]
