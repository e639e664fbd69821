"""Push experiments comparing the planar model with the 3-D free-joint model.

`push_cases` builds a family of single-object pushes (straight and off-centre,
several directions); `compare_push` runs one on the planar model and on the
free-jointed object standing on a floor under gravity, both in the native
engine, and returns the final object poses. The support-friction constants of
`rtcjax.scene.physics` were chosen from this comparison
(experiments/calibrate_support_friction.py prints the grid).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ..scene import catalog, gripper as G
from ..scene.build import build_model, build_model_3d
from ..scene.indices import indices
from ..scene.physics import DEFAULT_TIMESTEP
from ..scene.se2 import quat_yaw
from ..scene.spec import RobotPose, Scene, SceneObject, Shelf


def _goal(kind: catalog.Kind) -> SceneObject:
    return SceneObject("goal", kind.shape, kind.size, kind.mass, kind.friction, 0.40, 0.0)


CYLINDER, BOX = _goal(catalog.CYLINDER), _goal(catalog.BOX)


@dataclass(frozen=True)
class PushCase:
    obj: SceneObject
    direction: float     # rad, push direction in the world
    offset: float        # m, lateral offset of the end-effector from the object centre
    speed: float = 0.1   # m/s
    push_s: float = 2.0  # s of pushing, then the gripper stops
    total_s: float = 3.0


def push_cases(directions=(-0.6, -0.3, 0.0, 0.3, 0.6), offsets=(-0.03, 0.0, 0.03)) -> list[PushCase]:
    return [PushCase(o, a, off) for o in (CYLINDER, BOX) for a in directions for off in offsets]


def _setup(case: PushCase):
    scene = Scene(objects=(case.obj,), goal="goal", shelf=Shelf(), robot=RobotPose())
    d = np.array([np.cos(case.direction), np.sin(case.direction)])
    lat = np.array([-d[1], d[0]])
    ee = np.array([case.obj.x, case.obj.y]) - 0.09 * d + case.offset * lat
    base = ee - G.EE_OFFSET * d
    return scene, [base[0], base[1], case.direction], [case.speed * d[0], case.speed * d[1], 0.0, 0.0, 0.0]


def _run(model: mujoco.MjModel, r0, ctrl, case: PushCase) -> mujoco.MjData:
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    data.qpos[:3] = r0
    mujoco.mj_forward(model, data)
    n_push = int(round(case.push_s / model.opt.timestep))
    for i in range(int(round(case.total_s / model.opt.timestep))):
        data.ctrl[:] = ctrl if i < n_push else 0.0
        mujoco.mj_step(model, data)
    return data


def compare_push(case: PushCase, timestep: float = DEFAULT_TIMESTEP) -> tuple[np.ndarray, np.ndarray]:
    """Final object pose (x, y, yaw) after the push: (planar, 3-D)."""
    scene, r0, ctrl = _setup(case)
    mp = build_model(scene, timestep=timestep)
    dp = _run(mp, r0, ctrl, case)
    planar = dp.qpos[indices(mp, 1).obj_qpos[0]].copy()
    m3 = build_model_3d(scene)
    d3 = _run(m3, r0, ctrl, case)
    j = m3.jnt_qposadr[m3.joint("obj0_free").id]
    q = d3.qpos[j : j + 7]
    yaw = quat_yaw(q[3:7])
    return planar, np.array([q[0], q[1], yaw])


def planar_push(case: PushCase, timestep: float) -> np.ndarray:
    """Final object pose of the push on the planar model at ``timestep``."""
    scene, r0, ctrl = _setup(case)
    mp = build_model(scene, timestep=timestep)
    return _run(mp, r0, ctrl, case).qpos[indices(mp, 1).obj_qpos[0]].copy()
