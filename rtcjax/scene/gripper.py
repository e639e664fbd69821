"""Gripper geometry, in the gripper base frame (metres; +x points forward).

The base frame is the robot pose (x, y, yaw) of a scene. A palm box sits
ahead of the base; two parallel fingers extend from its front face. The
end-effector point lies between the fingers, ``EE_OFFSET`` ahead of the base
(the thesis value, 0.18 m). With the fingers open the gap between their inner
faces is ``OPEN_GAP`` (0.077 m, fits a 0.06 m cylinder).
"""

from __future__ import annotations

import math

import numpy as np

from .geometry import Rect

EE_OFFSET = 0.18          # end-effector point ahead of the base (m)
OPEN_GAP = 0.077          # inner gap with fingers open (m)
CLOSED_GAP = 0.0          # inner gap with fingers closed (m): flush, no wedge for objects

PALM_X = 0.095            # palm centre ahead of the base (m)
PALM_HALF = (0.02, 0.065, 0.02)  # palm half sizes (x, y, z) (m)
FINGER_HALF = (0.05, 0.008, 0.02)  # finger half sizes (m)
FINGER_X = PALM_X + PALM_HALF[0] + FINGER_HALF[0]  # finger centre x (m)
FINGER_TRAVEL = (OPEN_GAP - CLOSED_GAP) / 2.0      # each finger's stroke (m)
FINGER_Y_CLOSED = CLOSED_GAP / 2.0 + FINGER_HALF[1]  # finger centre |y| closed (m)

# Region between the fingers, used for "object in hand" (base frame, m).
HAND_X_MIN = PALM_X + PALM_HALF[0]
HAND_X_MAX = FINGER_X + FINGER_HALF[0]

Z_CENTRE = 0.05           # height of the gripper's mid-plane above the shelf (m)
BASE_MASS = 3.0           # kg, base + palm
FINGER_MASS = 0.1         # kg each


def footprint(x: float, y: float, yaw: float, opening: float = 0.0) -> list[Rect]:
    """World-frame rectangles of palm and fingers.

    ``opening`` is 0 (closed) … 1 (open).
    """
    c, s = math.cos(yaw), math.sin(yaw)

    def place(lx: float, ly: float, hx: float, hy: float) -> Rect:
        return Rect(x + c * lx - s * ly, y + s * lx + c * ly, hx, hy, yaw)

    fy = FINGER_Y_CLOSED + opening * FINGER_TRAVEL
    return [
        place(PALM_X, 0.0, PALM_HALF[0], PALM_HALF[1]),
        place(FINGER_X, fy, FINGER_HALF[0], FINGER_HALF[1]),
        place(FINGER_X, -fy, FINGER_HALF[0], FINGER_HALF[1]),
    ]


def ee_point(robot, xp=np):
    """(…, 2) world end-effector point (m) of base poses ``robot`` (…, 3) (x, y, yaw)."""
    return xp.stack(
        [robot[..., 0] + EE_OFFSET * xp.cos(robot[..., 2]), robot[..., 1] + EE_OFFSET * xp.sin(robot[..., 2])], axis=-1
    )
