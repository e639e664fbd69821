"""Straight-line initial trajectories (thesis §4.4.5) and the padding control.

Controls are (n, 4): (vx m/s, vy m/s, ω rad/s, open 0…1), world frame, each
held for ``dt`` seconds. Poses are (x, y, yaw) of the gripper base.
"""

from __future__ import annotations

import math

import numpy as np

from ..scene import gripper as G
from ..scene.controls import KNOT_DT, N_KNOTS, V_MAX, clip_velocity
from ..scene.se2 import wrap_angle

STOP_SHORT = 0.015   # m: the reach ends with the ee this far short of the goal centre
OPEN_NEAR = 0.15     # m: fingers open from the start when the ee is already this close
PRE_PUSH = 0.07      # m: ee behind the object on the object → target line before a push
PUSH_SHORT = 0.05    # m: the push ends with the ee this far short of the target
BACK_OFF = 0.07      # m: retreat after a push


def base_for_ee(ee_xy, yaw: float) -> np.ndarray:
    """Base pose (3,) that puts the end-effector at ``ee_xy`` facing ``yaw``."""
    return np.array([ee_xy[0] - G.EE_OFFSET * math.cos(yaw), ee_xy[1] - G.EE_OFFSET * math.sin(yaw), yaw])


def _segment(start, end, knots: int, dt: float) -> np.ndarray:
    """(knots, 3) constant velocities that move ``start`` to ``end`` (poses) in knots·dt s, clipped."""
    T = knots * dt
    v = clip_velocity(np.array([(end[0] - start[0]) / T, (end[1] - start[1]) / T, wrap_angle(end[2] - start[2], math) / T]))
    return np.repeat(v[None], knots, axis=0)


def reach_goal_pose(pose, goal_xy, stop_short: float = STOP_SHORT) -> np.ndarray:
    """Base pose at the end of a straight reach: facing the goal, ee ``stop_short`` before it."""
    yaw = math.atan2(goal_xy[1] - pose[1], goal_xy[0] - pose[0])
    d = np.array([math.cos(yaw), math.sin(yaw)])
    return base_for_ee(np.asarray(goal_xy) - stop_short * d, yaw)


def reach(pose, goal_xy, n: int = N_KNOTS, dt: float = KNOT_DT, stop_short: float = STOP_SHORT) -> np.ndarray:
    """(n, 4) straight line from the current pose to the reach pose; closed, then open for the second half."""
    end = reach_goal_pose(pose, goal_xy, stop_short)
    u = np.zeros((n, 4))
    u[:, :3] = _segment(pose, end, n, dt)
    near = np.hypot(*(G.ee_point(np.asarray(pose, float)) - np.asarray(goal_xy))) < OPEN_NEAR
    u[:, 3] = 1.0 if near else (np.arange(n) >= n // 2).astype(float)
    return u


def push(pose, obj_xy, target_xy, n: int = N_KNOTS, dt: float = KNOT_DT, pre: float = PRE_PUSH, short: float = PUSH_SHORT) -> np.ndarray:
    """(n, 4): half the knots to the pre-push pose behind the object, half pushing it toward the target; closed."""
    obj, tgt = np.asarray(obj_xy, float), np.asarray(target_xy, float)
    line = tgt - obj
    dist = float(np.hypot(*line))
    d = line / dist if dist > 1e-9 else np.array([math.cos(pose[2]), math.sin(pose[2])])
    yaw = math.atan2(d[1], d[0])
    pre_pose = base_for_ee(obj - pre * d, yaw)
    end_pose = base_for_ee(tgt - short * d, yaw)
    a = n // 2
    u = np.zeros((n, 4))
    u[:a, :3] = _segment(pose, pre_pose, a, dt)
    u[a:, :3] = _segment(pre_pose, end_pose, n - a, dt)
    return u


def back_off(pose, dt: float = KNOT_DT, distance: float = BACK_OFF) -> np.ndarray:
    """(1, 4) one knot retreating ``distance`` along −heading, fingers closed."""
    v = -distance / dt * np.array([math.cos(pose[2]), math.sin(pose[2])])
    return np.array([[*np.clip(v, -V_MAX, V_MAX), 0.0, 0.0]])


def integrate(pose, controls, dt: float = KNOT_DT) -> np.ndarray:
    """Kinematic end pose (3,) of ``controls`` from ``pose`` (free space, no contacts)."""
    u = np.asarray(controls)
    p = np.asarray(pose, float).copy()
    v = clip_velocity(u[:, :3])
    p[0] += v[:, 0].sum() * dt
    p[1] += v[:, 1].sum() * dt
    p[2] += v[:, 2].sum() * dt
    return p


def goal_pad(pose, remaining, goal_xy, dt: float = KNOT_DT, stop_short: float = STOP_SHORT) -> np.ndarray:
    """(4,) the control appended after a shift: from where ``remaining`` ends, one knot toward the reach pose.

    Fingers open: the pad is the end of a reach.
    """
    end = integrate(pose, remaining, dt)
    target = reach_goal_pose(end, goal_xy, stop_short)
    u = np.zeros(4)
    u[:3] = _segment(end, target, 1, dt)[0]
    u[3] = 1.0
    return u


def shift(controls, pad) -> np.ndarray:
    """(n, 4): drop the first control, append ``pad``."""
    u = np.asarray(controls)
    return np.concatenate([u[1:], np.asarray(pad, float)[None]], axis=0)


__all__ = ["reach", "push", "back_off", "goal_pad", "shift", "integrate", "reach_goal_pose", "base_for_ee"]
