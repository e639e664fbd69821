"""Physical constants and engine settings of the scene models: gravity, timesteps, the gripper's
actuator gains and limits, and the joint friction that stands in for the shelf's support friction.

SI units: m, s, kg, N, rad.
"""

from __future__ import annotations

import math

from .spec import SceneObject

GRAVITY = 9.81
DEFAULT_TIMESTEP = 0.0075      # s (50 steps a knot); see tests/dynamics/test_timestep.py
THESIS_TIMESTEP = 0.0015       # s
ROBOT_KV = 600.0               # N per (m/s) velocity-servo gain, x and y
ROBOT_KV_YAW = 60.0            # N m per (rad/s)
ROBOT_FORCE = 250.0            # N, actuator force limit (a wall stops the gripper)
ROBOT_TORQUE = 100.0           # N m
FINGER_KP = 2000.0             # N/m
FINGER_FORCE = 150.0           # N
# Support friction of the shelf under an object (see support_friction()).
COULOMB_FRACTION = 0.2         # share of mu*m*g held as per-axis Coulomb joint friction
SLIP_SPEED = 0.05              # m/s at which the viscous part supplies the rest of mu*m*g
TORSION_FACTOR = 2.0 / 3.0     # torsional friction radius = factor * footprint radius
CONTACT_MARGIN = 0.0           # m
LOW_FRICTION = 0.1             # walls, floor and gripper: contacts take the larger friction, the object's


def support_friction(o: SceneObject) -> tuple[float, float, float, float]:
    """Joint friction standing in for the shelf's Coulomb friction under ``o``.

    Returns (frictionloss N, damping N s/m) of the slide joints and
    (frictionloss N m, damping N m s/rad) of the yaw hinge. Per-axis Coulomb
    friction alone is a square limit surface: an object sliding along x would
    keep its full static friction along y and stick to whatever pushes it
    sideways. So only ``COULOMB_FRACTION`` of mu*m*g is Coulomb (it holds
    objects still) and the rest is isotropic viscous friction reaching mu*m*g
    at ``SLIP_SPEED``; calibrated against free-jointed objects on a floor
    (tests/dynamics/test_calibration.py).
    """
    f = o.friction * o.mass * GRAVITY
    r = TORSION_FACTOR * (o.size[0] if o.shape == "cylinder" else math.hypot(o.size[0], o.size[1]))
    a = COULOMB_FRACTION
    c = (1.0 - a) * f / SLIP_SPEED
    return a * f, c, a * f * r, c * r * r


__all__ = ["GRAVITY", "DEFAULT_TIMESTEP", "THESIS_TIMESTEP", "ROBOT_KV", "ROBOT_KV_YAW", "ROBOT_FORCE", "ROBOT_TORQUE", "FINGER_KP",
           "FINGER_FORCE", "COULOMB_FRACTION", "SLIP_SPEED", "TORSION_FACTOR", "CONTACT_MARGIN", "LOW_FRICTION", "support_friction"]
