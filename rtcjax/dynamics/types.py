"""Backend-independent value types and helpers of the batched core: the `Rollout` pytree,
control → actuator mapping, objects in hand, divergence test, input broadcasting.

Shapes: R robots, K samples per robot, n knots, N object slots.
Controls are ``(R, K, n, 4)``: (vx m/s, vy m/s, omega rad/s, gripper-open 0…1),
world frame, each held for ``knot_dt`` seconds.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..scene import gripper as G
from ..scene.controls import clip_controls
from .model import BatchModel

VEL_BLOWUP = 50.0     # m/s or rad/s: any joint faster than this is unstable
POS_BLOWUP = 20.0     # m: any coordinate further than this is unstable


class Rollout(NamedTuple):
    """Knot-level outcome of a batch of rollouts (a pytree of arrays).

    robot: (R, K, n+1, 3) gripper base pose x, y, yaw at each knot (knot 0 = x0).
    objects: (R, K, n+1, N, 3) object slot poses.
    ee: (R, K, n+1, 2) end-effector point in the plane.
    contact_force: (R, K, n, N) max contact-force magnitude (N) on each object
      over each knot interval, from any contact (objects, gripper, walls).
    robot_static_contact: (R, K, n) bool, gripper touched a wall in the interval.
    in_hand: (R, K, n+1, N) bool, object centre between the fingers.
    unstable: (R, K) bool, the simulation diverged (NaN or blow-up).
    final_state: (R, K, nx) state [qpos, qvel] after the last knot.
    """

    robot: np.ndarray
    objects: np.ndarray
    ee: np.ndarray
    contact_force: np.ndarray
    robot_static_contact: np.ndarray
    in_hand: np.ndarray
    unstable: np.ndarray
    final_state: np.ndarray


def to_ctrl(controls, xp=np):
    """Map (…, 4) controls to the model's (…, 5) actuator inputs, clipped to limits."""
    u = clip_controls(controls, xp)
    return xp.concatenate([u, u[..., 3:4]], axis=-1)


def sensed_force(sensordata, sens_force, xp=np):
    """(…, N) each object's largest contact force (N) from its contact sensor: sensordata (…, nsensordata),
    sens_force (N, 3) addresses (`scene.indices.Indices.sens_force`)."""
    return xp.sqrt(xp.sum(sensordata[..., sens_force] ** 2, axis=-1))


def sensed_static(sensordata, sens_static, xp=np):
    """(…,) the largest found-flag of the gripper × wall sensors (`Indices.sens_static`); above 0.5: a contact."""
    return xp.max(sensordata[..., sens_static], axis=-1)


def in_hand(robot, objects, xp=np):
    """(…, N) bool: object centres inside the region between the fingers.

    robot (…, 3) poses, objects (…, N, 3) poses.
    """
    dx = objects[..., 0] - robot[..., None, 0]
    dy = objects[..., 1] - robot[..., None, 1]
    c, s = xp.cos(robot[..., None, 2]), xp.sin(robot[..., None, 2])
    lx, ly = c * dx + s * dy, -s * dx + c * dy
    return (lx > G.HAND_X_MIN) & (lx < G.HAND_X_MAX) & (xp.abs(ly) < G.OPEN_GAP / 2.0)


def diverged(qpos, qvel, xp=np):
    """(…) bool over states (…, nq), (…, nv)."""
    bad = ~(xp.all(xp.isfinite(qpos), axis=-1) & xp.all(xp.isfinite(qvel), axis=-1))
    big = (xp.max(xp.abs(xp.nan_to_num(qvel, nan=0.0)), axis=-1) > VEL_BLOWUP) | (
        xp.max(xp.abs(xp.nan_to_num(qpos, nan=0.0)), axis=-1) > POS_BLOWUP
    )
    return bad | big


def normalize_inputs(bm: BatchModel, x0, controls):
    """Broadcast x0 to (R, K, nx) and controls to (R, K, n, 4) as float64 numpy."""
    u = np.asarray(controls, dtype=np.float64)
    if u.ndim == 3:  # (B, n, 4) for a single robot
        if bm.R != 1:
            raise ValueError(f"controls of shape {u.shape} need R = 1 robots, the model has {bm.R}")
        u = u[None]
    if u.ndim != 4 or u.shape[0] != bm.R or u.shape[-1] != 4:
        raise ValueError(f"controls must be (R={bm.R}, K, n, 4) or (K, n, 4) for one robot; got {u.shape}")
    R, K = u.shape[:2]
    x = np.asarray(x0, dtype=np.float64)
    if x.ndim == 1:
        x = np.broadcast_to(x, (R, K, bm.nx))
    elif x.ndim == 2:
        if x.shape[0] != R:
            raise ValueError(f"x0 of shape {x.shape} does not match R = {R}")
        x = np.broadcast_to(x[:, None], (R, K, bm.nx))
    if x.shape != (R, K, bm.nx):
        raise ValueError(f"x0 must be (nx={bm.nx},), (R, nx) or (R, K, nx); got {np.shape(x0)}")
    return np.ascontiguousarray(x), np.ascontiguousarray(u)
