"""Address maps of a built planar model: where robot, fingers and objects live in qpos, qvel
and sensordata (`Indices`, `indices`), and the qpos of a scene's start (`initial_qpos`)."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from .layout import Layout, slot_objects
from .spec import Scene


@dataclass(frozen=True)
class Indices:
    """Where things live in qpos/qvel/ctrl/sensordata of a built model."""

    n_slots: int
    robot_qpos: np.ndarray        # (3,) x, y, yaw
    finger_qpos: np.ndarray       # (2,)
    obj_qpos: np.ndarray          # (N, 3)
    robot_qvel: np.ndarray        # (3,)
    obj_qvel: np.ndarray          # (N, 3)
    sens_force: np.ndarray        # (N, 3) contact force of each object's max contact
    sens_static: np.ndarray       # (9,) found-flags gripper geom × wall
    sens_obj_pose: np.ndarray     # (N, 3)
    sens_robot_pose: np.ndarray   # (3,)
    sens_ee: np.ndarray           # (3,)
    nu: int


def initial_qpos(model: mujoco.MjModel, scene: Scene, layout: Layout | None = None) -> np.ndarray:
    """qpos of the planar model with the scene's robot and object poses, (nq,)."""
    layout = layout or Layout.of(scene)
    objs, _, _ = slot_objects(scene, layout)
    idx = indices(model, layout.n)
    q = model.qpos0.copy()
    q[idx.robot_qpos] = [scene.robot.x, scene.robot.y, scene.robot.yaw]
    for i, o in enumerate(objs):
        q[idx.obj_qpos[i]] = [o.x, o.y, o.yaw]
    return q


def indices(model: mujoco.MjModel, n_slots: int) -> Indices:
    """Address maps of a planar model with ``n_slots`` objects."""

    def jq(name):
        return model.jnt_qposadr[model.joint(name).id]

    def jv(name):
        return model.jnt_dofadr[model.joint(name).id]

    def sa(name):
        s = model.sensor(name)
        return np.arange(model.sensor_adr[s.id], model.sensor_adr[s.id] + model.sensor_dim[s.id])

    axes = ("x", "y", "yaw")
    static = [model.sensor(i).name for i in range(model.nsensor) if model.sensor(i).name.startswith("static_")]
    return Indices(
        n_slots=n_slots,
        robot_qpos=np.array([jq(f"robot_{a}") for a in axes]),
        finger_qpos=np.array([jq("finger_left"), jq("finger_right")]),
        obj_qpos=np.array([[jq(f"obj{i}_{a}") for a in axes] for i in range(n_slots)], dtype=int).reshape(n_slots, 3),
        robot_qvel=np.array([jv(f"robot_{a}") for a in axes]),
        obj_qvel=np.array([[jv(f"obj{i}_{a}") for a in axes] for i in range(n_slots)], dtype=int).reshape(n_slots, 3),
        sens_force=np.array([sa(f"force{i}") for i in range(n_slots)], dtype=int).reshape(n_slots, 3),
        sens_static=np.concatenate([sa(n) for n in static]),
        sens_obj_pose=np.array([[sa(f"pose{i}_{a}")[0] for a in axes] for i in range(n_slots)], dtype=int).reshape(n_slots, 3),
        sens_robot_pose=np.array([sa(f"robot_{a}")[0] for a in axes]),
        sens_ee=sa("ee"),
        nu=model.nu,
    )


__all__ = ["Indices", "indices", "initial_qpos"]
