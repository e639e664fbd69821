"""The search's state space and its batched propagator (OMPL's ``StatePropagator`` + validity checker).

A state is the full system state of the planar model, ``x = [qpos, qvel]`` (nx,), robot and
objects, poses and velocities. A control is the ordinary ``(vx, vy, ω, open)`` of
`rtcjax.scene.controls`, held ``duration`` seconds (thesis ch. 3: 1 s). The propagator advances
B (state, control) pairs in ONE call of the batched core (`rtcjax.dynamics.rollout` with one
knot per pair), on ``native`` (MuJoCo's threads) or ``mjx`` / ``mjx-warp``.

Validity (thesis ch. 3): every real object inside the shelf region of the cost
(`rtcjax.optim.costs.shelf_region`), the gripper touching no wall during the interval (the
``static_*`` sensors the cost's wall term reads), the simulation stable; optionally (ch. 4)
no object's contact force above a limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import mujoco
import numpy as np

from ..dynamics import make_batch_model
from ..dynamics.model import BatchModel
from ..optim.costs import CostConfig, shelf_region
from ..scene.physics import DEFAULT_TIMESTEP
from ..scene.spec import Scene

CONTROL_DURATION = 1.0   # s each control is held (thesis ch. 3)


def search_model(scene: Scene, duration: float = CONTROL_DURATION) -> BatchModel:
    """A one-robot `BatchModel` of ``scene`` whose knot is one control held ``duration`` s.

    The timestep is the largest ``duration / k`` not above the default 0.0075 s (1 s: 134 steps
    of 1/134 s), so a control lasts exactly ``duration``.
    """
    if not (duration > 0 and math.isfinite(duration)):
        raise ValueError(f"control duration must be a positive number of seconds, got {duration}")
    steps = math.ceil(duration / DEFAULT_TIMESTEP - 1e-9)
    return make_batch_model(scene, timestep=duration / steps, knot_dt=duration)


def full_state(bm: BatchModel, robot=None, objects=None, robot_vel=None, object_vel=None, fingers=None) -> np.ndarray:
    """(nx,) state of robot 0 of ``bm``: its scene at rest with the given parts replaced.

    robot (3,) base pose; objects (N, 3) slot poses; robot_vel (3,); object_vel (N, 3);
    fingers (2,) finger joint positions (m).
    """
    x = bm.initial_state()[0]
    idx, nq = bm.idx, bm.nq
    if robot is not None:
        x[idx.robot_qpos] = np.asarray(robot, float)
    if objects is not None:
        x[idx.obj_qpos] = np.asarray(objects, float)
    if robot_vel is not None:
        x[nq + idx.robot_qvel] = np.asarray(robot_vel, float)
    if object_vel is not None:
        x[nq + idx.obj_qvel] = np.asarray(object_vel, float)
    if fingers is not None:
        x[idx.finger_qpos] = np.asarray(fingers, float)
    return x


def write_state(bm: BatchModel, data: mujoco.MjData, x) -> None:
    """Put the state ``x`` (nx,) into ``data`` (and recompute its derived quantities)."""
    x = np.asarray(x, float)
    if x.shape != (bm.nx,):
        raise ValueError(f"state must be ({bm.nx},), got {x.shape}")
    data.qpos[:] = x[: bm.nq]
    data.qvel[:] = x[bm.nq :]
    mujoco.mj_forward(bm.model, data)


def read_state(bm: BatchModel, data: mujoco.MjData) -> np.ndarray:
    """(nx,) state held by ``data``."""
    return np.concatenate([data.qpos, data.qvel]).copy()


@dataclass(frozen=True)
class Validity:
    """What makes a propagated state invalid (thesis ch. 3; ``force_limit``: ch. 4's, optional)."""

    cost: CostConfig = CostConfig()    # its shelf-region margins are the "within the shelf" test
    walls: bool = True                 # the gripper may not touch a wall
    force_limit: float | None = None   # N: no object contact force above this (None: not checked)


class Propagated(NamedTuple):
    """B propagations. states (B, nx) after the control; robot (B, 3); objects (B, N, 3);
    valid (B,) bool; outside (B,) some real object left the shelf region; static_contact (B,)
    gripper touched a wall; max_force (B,) N, largest object contact force; unstable (B,)."""

    states: np.ndarray
    robot: np.ndarray
    objects: np.ndarray
    valid: np.ndarray
    outside: np.ndarray
    static_contact: np.ndarray
    max_force: np.ndarray
    unstable: np.ndarray


def outside_region(objects, region, mask, xp=np):
    """(…) bool: some real object (mask (N,)) of ``objects`` (…, N, 3) is outside region (x_lo, x_hi, y_lo, y_hi)."""
    ox, oy = objects[..., 0], objects[..., 1]
    out = (ox < region[0]) | (ox > region[1]) | (oy < region[2]) | (oy > region[3])
    return xp.any(out & mask, axis=-1)


class Propagator:
    """``(states (B, nx), controls (B, 4)) -> Propagated``: one batched call of the rollout core.

    backend: ``native``, ``mjx`` or ``mjx-warp`` (`rtcjax.dynamics.rollout`). ``count`` adds up
    the propagations made, ``calls`` the batched calls.
    """

    def __init__(self, bm: BatchModel, backend: str = "native", validity: Validity = Validity()):
        if bm.R != 1:
            raise ValueError("a Propagator takes a one-robot model (search_model)")
        from ..dynamics.rollout import BACKENDS, default_backend

        if backend not in BACKENDS:
            raise ValueError(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
        self.bm, self.validity = bm, validity
        self.backend = default_backend() if backend == "auto" else backend
        self.region = np.asarray(shelf_region(bm.scenes[0], validity.cost))
        self.mask = np.asarray(bm.mask[0])
        self.count = 0
        self.calls = 0

    @property
    def duration(self) -> float:
        return self.bm.knot_dt

    def __call__(self, states, controls) -> Propagated:
        from ..dynamics import rollout

        x = np.asarray(states, float)
        u = np.asarray(controls, float)
        if x.ndim != 2 or x.shape[1] != self.bm.nx or u.shape != (x.shape[0], 4):
            raise ValueError(f"propagate: states (B, {self.bm.nx}) and controls (B, 4), got {x.shape} and {u.shape}")
        ro = rollout(self.bm, x[None], u[None, :, None, :], backend=self.backend)
        self.count += len(x)
        self.calls += 1
        robot, objects = ro.robot[0, :, -1], ro.objects[0, :, -1]
        outside = outside_region(objects, self.region, self.mask)
        static = np.asarray(ro.robot_static_contact[0, :, 0], bool)
        force = np.where(self.mask, ro.contact_force[0, :, 0], 0.0).max(axis=-1)
        unstable = np.asarray(ro.unstable[0], bool)
        valid = ~outside & ~unstable
        if self.validity.walls:
            valid &= ~static
        if self.validity.force_limit is not None:
            valid &= force <= self.validity.force_limit
        return Propagated(np.asarray(ro.final_state[0], float), robot, objects, valid, outside, static, force, unstable)

    def check(self, states) -> np.ndarray:
        """(B,) bool: the states themselves valid as far as poses tell (objects inside the region, finite)."""
        x = np.asarray(states, float)
        objects = x[:, self.bm.idx.obj_qpos]
        return ~outside_region(objects, self.region, self.mask) & np.all(np.isfinite(x), axis=-1)


__all__ = ["CONTROL_DURATION", "search_model", "full_state", "write_state", "read_state", "Validity", "Propagated",
           "Propagator", "outside_region"]
