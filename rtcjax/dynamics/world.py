"""`World`: the executing environment the online replanner acts in.

The world runs the native engine on its own model of the scene, which the
planner never reads: the planar model (optionally with mass/friction
mismatch) or the 3-D free-joint model as a "real world". It executes one
control knot at a time and reports the state the planner observes, in the
planar model's coordinates ``x = [qpos, qvel]``.

Physics uncertainty follows the thesis: at every engine step each object
moving faster than ``noise_speed`` (0.05 m/s) gets Gaussian noise added to
its planar velocity. The thesis's std (0.02 m/s) was per 0.0015 s step; the
std here is scaled by sqrt(timestep / 0.0015) so that the diffusion per
second is the same at any timestep.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import mujoco
import numpy as np

from ..scene.build import build_model, build_model_3d
from ..scene.indices import indices
from ..scene.layout import Layout
from ..scene.physics import THESIS_TIMESTEP
from ..scene.se2 import quat_yaw
from ..scene.spec import Scene
from .model import BatchModel
from .types import diverged, in_hand, sensed_force, sensed_static, to_ctrl


@dataclass(frozen=True)
class Mismatch:
    """Multiplicative model error of the world relative to the planner's model."""

    mass_scale: float = 1.0
    friction_scale: float = 1.0


@dataclass(frozen=True)
class KnotReport:
    """What executing one knot did. Shapes: N object slots."""

    x: np.ndarray                 # (nx,) observed planar state after the knot
    contact_force: np.ndarray     # (N,) max contact force on each object (N)
    robot_static_contact: bool
    in_hand: np.ndarray           # (N,) bool
    unstable: bool
    time: float                   # simulated seconds since the world started


def _scaled(scene: Scene, mm: Mismatch) -> Scene:
    if mm == Mismatch():   # no mismatch: the scene itself (×1.0 changes no number; the copies cost 0.1 ms a World)
        return scene
    objs = tuple(replace(o, mass=o.mass * mm.mass_scale, friction=o.friction * mm.friction_scale) for o in scene.objects)
    return replace(scene, objects=objs)


class World:
    """A single executing simulation of robot 0 of ``bm`` (side effects live here).

    Args:
      bm: the planner's batch model (its layout and knot duration are used).
      robot: which robot's scene to execute.
      noise_std: thesis velocity-noise std (m/s per 0.0015 s step); 0 = none.
      noise_speed: objects slower than this (m/s) get no noise.
      mismatch: mass/friction scaling of the world's model.
      real: "planar" (the planner's model family) or "3d" (free joints + floor).
      seed: seed of the world's noise generator.
    """

    def __init__(
        self,
        bm: BatchModel,
        robot: int = 0,
        noise_std: float = 0.0,
        noise_speed: float = 0.05,
        mismatch: Mismatch | None = None,
        real: str = "planar",
        seed: int = 0,
    ):
        if real not in ("planar", "3d"):
            raise ValueError(f"unknown world model {real!r}; choose planar or 3d")
        if noise_std < 0:
            raise ValueError("noise_std must be non-negative")
        self.bm, self.robot, self.real = bm, robot, real
        self.noise_speed = noise_speed
        self.rng = np.random.default_rng(seed)
        mm = mismatch or Mismatch()
        scene = _scaled(bm.scenes[robot], mm)
        self.layout: Layout = bm.layout
        self.slots = bm.slots[robot]
        if real == "planar" and mm == Mismatch():   # the planner's own model (read only here; the data is ours)
            self.model = bm.models[robot]
            self._pidx = bm.idx   # one layout's indices, which the batch reads every robot's model by
        elif real == "planar":
            self.model = build_model(scene, bm.layout, bm.timestep, shapes=bm.shapes)
            self._pidx = indices(self.model, bm.N)
        else:
            self.model = build_model_3d(scene, timestep=bm.timestep)
        self.data = mujoco.MjData(self.model)
        mujoco.mj_resetDataKeyframe(self.model, self.data, 0)
        mujoco.mj_forward(self.model, self.data)
        self.noise_std_step = noise_std * np.sqrt(bm.timestep / THESIS_TIMESTEP)
        self.time = 0.0
        self._obj_v = self._object_velocity_adr()
        self._contact_geoms = self._object_geoms()
        m = self.model
        self._floor = m.geom("floor").id if real == "3d" else -2
        # per-geom lookups for the contact scan: 1 robot, 2 static (not the floor); object slot or -1
        self._geom_kind = np.zeros(m.ngeom, np.int8)
        self._geom_kind[m.geom_bodyid == 0] = 2
        if real == "3d":
            self._geom_kind[self._floor] = 0
        self._geom_kind[[m.geom(n).id for n in ("palm", "finger_left", "finger_right")]] = 1
        self._geom_slot = np.full(m.ngeom, -1)
        self._geom_slot[self._contact_geoms] = self.slots

    # -- addressing ---------------------------------------------------------
    def _object_velocity_adr(self) -> np.ndarray:
        """(n_scene, 2) qvel addresses of each scene object's planar velocity."""
        m = self.model
        if self.real == "planar":
            return self._pidx.obj_qvel[self.slots][:, :2]
        return np.array([[m.jnt_dofadr[m.joint(f"obj{i}_free").id] + k for k in (0, 1)] for i in range(len(self.slots))])

    def _object_geoms(self) -> np.ndarray:
        m = self.model
        if self.real == "planar":
            return np.array([m.geom(f"obj{s}").id for s in self.slots])
        return np.array([m.geom(f"obj{i}").id for i in range(len(self.slots))])

    # -- observation --------------------------------------------------------
    def observe(self) -> np.ndarray:
        """(nx,) planar state of the world as the planner's model encodes it."""
        bm, d = self.bm, self.data
        if self.real == "planar":
            return np.concatenate([d.qpos, d.qvel]).copy()
        x = bm.robot(self.robot).initial_state()[0]   # parked slots at rest; the rest is overwritten
        idx, nq = bm.idx, bm.nq
        x[idx.robot_qpos] = d.qpos[:3]
        x[idx.finger_qpos] = d.qpos[3:5]
        x[nq + idx.robot_qvel] = d.qvel[:3]
        for i, s in enumerate(self.slots):
            jq = self.model.jnt_qposadr[self.model.joint(f"obj{i}_free").id]
            jv = self.model.jnt_dofadr[self.model.joint(f"obj{i}_free").id]
            p, quat = d.qpos[jq : jq + 3], d.qpos[jq + 3 : jq + 7]
            yaw = quat_yaw(quat)
            x[idx.obj_qpos[s]] = [p[0], p[1], yaw]
            x[nq + idx.obj_qvel[s]] = [d.qvel[jv], d.qvel[jv + 1], d.qvel[jv + 5]]
        return x

    def snapshot(self) -> Scene:
        """The robot's scene with the world's current robot and object poses."""
        x = self.observe()
        scene = self.bm.scenes[self.robot]
        poses = self.bm.object_poses(x)[self.slots]
        rp = self.bm.robot_pose(x)
        return replace(scene.with_poses(poses), robot=replace(scene.robot, x=float(rp[0]), y=float(rp[1]), yaw=float(rp[2])))

    # -- execution ----------------------------------------------------------
    def _max_contact(self, force: np.ndarray) -> bool:
        """Raise ``force`` (N,) to each object's largest contact force (N) now; whether the robot touches a static geom.

        The planar worlds read the contact sensors the planner's costs read (`scene.indices`: ``sens_force``,
        ``sens_static``), as `WorldBatch` does for many worlds at once; the 3-D world, which has no such sensors,
        scans its contacts."""
        m, d = self.model, self.data
        if self.real == "planar":
            np.maximum(force, sensed_force(d.sensordata, self._pidx.sens_force), out=force)
            return bool(sensed_static(d.sensordata, self._pidx.sens_static) > 0.5)
        if d.ncon == 0:
            return False
        g = d.contact.geom[: d.ncon]                  # (ncon, 2) geom ids
        kind, slot = self._geom_kind[g], self._geom_slot[g]
        static = bool(np.any(((kind[:, 0] == 1) & (kind[:, 1] == 2)) | ((kind[:, 0] == 2) & (kind[:, 1] == 1))))
        f6 = np.zeros(6)
        for c in np.nonzero((slot >= 0).any(axis=1) & (g != self._floor).all(axis=1))[0]:
            mujoco.mj_contactForce(m, d, int(c), f6)
            fn = float(np.linalg.norm(f6[:3]))
            for s in slot[c]:
                if s >= 0 and fn > force[s]:
                    force[s] = fn
        return static

    def _noise(self, qvel: np.ndarray) -> None:
        """Add the thesis's velocity noise to ``qvel`` (nv,) in place: one draw of (n_scene, 2) from this world's
        generator whenever an object moves faster than ``noise_speed``."""
        if self.noise_std_step > 0:
            v = qvel[self._obj_v]
            moving = np.hypot(v[:, 0], v[:, 1]) > self.noise_speed
            if moving.any():
                noise = self.rng.normal(0.0, self.noise_std_step, size=v.shape)
                qvel[self._obj_v[moving]] += noise[moving]

    def step(self, control) -> KnotReport:
        """Execute one control (4,) for one knot; returns the `KnotReport`.

        A step that raises MuJoCo's bad-acceleration warning or leaves a non-finite velocity ends the knot early
        and the report says ``unstable``."""
        u = check_control(control)
        m, d = self.model, self.data
        d.ctrl[:] = to_ctrl(u)
        force = np.zeros(self.bm.N)
        static = False
        bad = False
        warn0 = d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number
        for _ in range(self.bm.steps_per_knot):
            self._noise(d.qvel)
            mujoco.mj_step(m, d)
            static |= self._max_contact(force)
            if d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > warn0 or not np.all(np.isfinite(d.qvel)):
                bad = True
                break
        return self._knot_done(force, static, bad)

    def _knot_done(self, force: np.ndarray, static: bool, bad: bool) -> KnotReport:
        """Advance the world's clock by one knot and report the state it is in now."""
        return knots_done([self], force[None], [static], [bad])[0]


def knots_done(worlds, force, static, bad) -> list[KnotReport]:
    """`World._knot_done` of worlds whose knot has run: ``force`` (n, N), ``static``, ``bad`` (n,); the checks run over
    all of them at once where they read one batch model (the same numbers: elementwise, row by row)."""
    worlds = list(worlds)
    if not worlds:
        return []
    bm = worlds[0].bm
    if any(w.bm is not bm for w in worlds):
        return [knots_done([w], force[i : i + 1], static[i : i + 1], bad[i : i + 1])[0] for i, w in enumerate(worlds)]
    x = np.stack([w.observe() for w in worlds])
    unstable = np.asarray(bad, bool) | diverged(x[:, : bm.nq], x[:, bm.nq :])
    hand = in_hand(bm.robot_pose(x), bm.object_poses(x))
    reports = []
    for i, w in enumerate(worlds):
        w.time += bm.knot_dt
        reports.append(KnotReport(x=x[i].copy(), contact_force=force[i], robot_static_contact=bool(static[i]),
                                  in_hand=hand[i], unstable=bool(unstable[i]), time=w.time))
    return reports


def check_control(control) -> np.ndarray:
    """``control`` as a (4,) float64 array; a clear error for any other shape or a non-finite number."""
    u = np.asarray(control, dtype=np.float64)
    if u.shape != (4,) or not np.all(np.isfinite(u)):
        raise ValueError(f"control must be 4 finite numbers, got {control!r}")
    return u
