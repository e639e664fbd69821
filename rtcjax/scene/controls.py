"""The control space of the planar gripper: ``(vx, vy, omega, open)`` per knot.

World-frame base velocities (m/s, m/s, rad/s) and the gripper opening (0 closed … 1 open),
each held for ``KNOT_DT`` seconds; a plan has ``N_KNOTS`` knots (8 × 0.375 s = 3 s, thesis
ch. 4/5). The model's actuator ranges are built from these limits (`rtcjax.scene.build`).
"""

from __future__ import annotations

import numpy as np

V_MAX = 0.25      # m/s, |vx| and |vy| (actuator ctrlrange)
W_MAX = 1.0       # rad/s, |omega| (actuator ctrlrange)
KNOT_DT = 0.375   # s each control is held (thesis ch. 4/5)
N_KNOTS = 8       # knots per plan


def clip_velocity(v, xp=np):
    """(…, 3) base velocities (vx, vy, omega) clipped to ±V_MAX m/s and ±W_MAX rad/s."""
    return xp.concatenate([xp.clip(v[..., 0:2], -V_MAX, V_MAX), xp.clip(v[..., 2:3], -W_MAX, W_MAX)], axis=-1)


def clip_controls(u, xp=np):
    """(…, 4) controls clipped to the velocity limits and the gripper range 0…1."""
    return xp.concatenate([clip_velocity(u[..., 0:3], xp), xp.clip(u[..., 3:4], 0.0, 1.0)], axis=-1)


__all__ = ["V_MAX", "W_MAX", "KNOT_DT", "N_KNOTS", "clip_velocity", "clip_controls"]
