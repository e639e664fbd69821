"""Planar footprints and their overlap tests (metres, radians).

A footprint is either a :class:`Circle` or an oriented :class:`Rect` in the
world plane. These are exact for the shapes the model uses: vertical
cylinders (capsules) are circles in the plane, boxes are rectangles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Circle:
    x: float
    y: float
    r: float


@dataclass(frozen=True)
class Rect:
    """Rectangle centred at (x, y), half sizes (hx, hy), rotated by yaw."""

    x: float
    y: float
    hx: float
    hy: float
    yaw: float = 0.0

    def corners(self) -> np.ndarray:
        """(4, 2) corners in the world frame."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        local = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], float) * [self.hx, self.hy]
        rot = np.array([[c, -s], [s, c]])
        return local @ rot.T + [self.x, self.y]

    def axes(self) -> np.ndarray:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.array([[c, s], [-s, c]])


Footprint = Circle | Rect


def _circle_rect_distance(c: Circle, r: Rect) -> float:
    """Signed distance between circle boundary and rectangle (negative = overlap)."""
    dx, dy = c.x - r.x, c.y - r.y
    cs, sn = math.cos(r.yaw), math.sin(r.yaw)
    lx, ly = cs * dx + sn * dy, -sn * dx + cs * dy
    qx, qy = abs(lx) - r.hx, abs(ly) - r.hy
    outside = math.hypot(max(qx, 0.0), max(qy, 0.0))
    inside = min(max(qx, qy), 0.0)
    return outside + inside - c.r


def _rect_rect_separation(a: Rect, b: Rect) -> float:
    """Largest separation along the SAT axes (negative = overlap depth bound)."""
    ca, cb = a.corners(), b.corners()
    best = -math.inf
    for axis in np.vstack([a.axes(), b.axes()]):
        pa, pb = ca @ axis, cb @ axis
        sep = max(pb.min() - pa.max(), pa.min() - pb.max())
        best = max(best, sep)
    return float(best)


def separation(a: Footprint, b: Footprint) -> float:
    """Separation between two footprints in metres; < 0 means they overlap.

    Exact for circle–circle and circle–rect; for rect–rect it is the SAT
    separation (exact sign, a lower bound on the true gap).
    """
    if isinstance(a, Circle) and isinstance(b, Circle):
        return math.hypot(a.x - b.x, a.y - b.y) - a.r - b.r
    if isinstance(a, Circle):
        return _circle_rect_distance(a, b)
    if isinstance(b, Circle):
        return _circle_rect_distance(b, a)
    return _rect_rect_separation(a, b)


def overlaps(a: Footprint, b: Footprint, clearance: float = 0.0) -> bool:
    """True when the footprints are closer than ``clearance`` (m)."""
    return separation(a, b) < clearance


def bounds(f: Footprint) -> tuple[float, float, float, float]:
    """Axis-aligned (x_min, x_max, y_min, y_max) of a footprint."""
    if isinstance(f, Circle):
        return f.x - f.r, f.x + f.r, f.y - f.r, f.y + f.r
    c = f.corners()
    return float(c[:, 0].min()), float(c[:, 0].max()), float(c[:, 1].min()), float(c[:, 1].max())



def overlapping_pairs(fps: list[Footprint], first_only: bool = False) -> list[tuple[int, int]]:
    """Index pairs (i, j), i > j, of footprints that overlap (separation < 0), sorted.

    Sweep and prune on the x extents of the bounding boxes finds the pairs
    whose boxes meet (O(N log N + K) for K such pairs); the exact test then
    runs on those in order, stopping at the first overlap with ``first_only``.
    """
    boxes = [bounds(f) for f in fps]
    order = sorted(range(len(fps)), key=lambda k: boxes[k][0])
    active: list[int] = []
    candidates = []
    for i in order:
        x0, _, y0, y1 = boxes[i]
        active = [j for j in active if boxes[j][1] >= x0]
        candidates += [(max(i, j), min(i, j)) for j in active if boxes[j][2] <= y1 and y0 <= boxes[j][3]]
        active.append(i)
    pairs = []
    for i, j in sorted(candidates):
        if separation(fps[i], fps[j]) < 0.0:
            pairs.append((i, j))
            if first_only:
                break
    return pairs
