"""Planar (SE(2)) angle helpers: angles in radians, quaternions (w, x, y, z)."""

from __future__ import annotations

import math

import numpy as np


def wrap_angle(a, xp=np):
    """Angle(s) ``a`` (rad) wrapped to [-π, π]; ``xp``: numpy, jax.numpy, or math for plain floats."""
    atan2 = math.atan2 if xp is math else xp.arctan2
    return atan2(xp.sin(a), xp.cos(a))


def quat_yaw(q, xp=np):
    """(…) yaw (rad) about +z of unit quaternions ``q`` (…, 4) in MuJoCo's (w, x, y, z) order."""
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return xp.arctan2(2 * (w * z + x * y), 1 - 2 * (y**2 + z**2))


__all__ = ["wrap_angle", "quat_yaw"]
