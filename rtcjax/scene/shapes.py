"""Collision shapes of the planar model: which MuJoCo geom stands for each part (`Shapes`)."""

from __future__ import annotations

from dataclasses import dataclass

PLANE_HALF = 0.03              # m, half height of the collision band around Z_CENTRE


@dataclass(frozen=True)
class Shapes:
    """Which MuJoCo geom stands for each part in the planar model's collisions.

    All choices are exact in the plane (every collision shape is centred on the
    one mid-plane band); they differ in what MJX's collision code costs.

    * ``walls``: ``"plane"`` (each wall's inner face as a half-space; its line then
      also runs on beyond the open front) or ``"box"`` (the wall slabs). Inside the
      shelf both give the same contacts, and MJX's plane collisions are far cheaper
      than its box ones (benchmarks/RESULTS.md).
    * ``cylinders``: ``"capsule"`` (vertical) or ``"sphere"`` (at the mid-plane).
    * ``gripper``: ``"box"`` or ``"capsule"`` (palm along y, fingers along x:
      the same extents with rounded ends). Spheres and a capsule gripper are
      cheaper still, but the rounded gripper behaves differently at walls.
    """

    walls: str = "plane"
    cylinders: str = "capsule"
    gripper: str = "box"

    def __post_init__(self):
        for field, value, ok in (("walls", self.walls, ("box", "plane")), ("cylinders", self.cylinders, ("capsule", "sphere")),
                                 ("gripper", self.gripper, ("box", "capsule"))):
            if value not in ok:
                raise ValueError(f"Shapes.{field} must be one of {ok}, got {value!r}")


DEFAULT_SHAPES = Shapes()
FAST_SHAPES = Shapes(cylinders="sphere", gripper="capsule")
SHAPES = {"default": DEFAULT_SHAPES, "fast": FAST_SHAPES}


__all__ = ["Shapes", "DEFAULT_SHAPES", "FAST_SHAPES", "SHAPES", "PLANE_HALF"]
