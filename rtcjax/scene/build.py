"""Build the MuJoCo model of a scene with `mujoco.MjSpec`.

Two models of the same scene exist:

* the **planar** model (``build_model``), which both backends run: the gripper
  and every object move on planar joints (slide x, slide y, hinge yaw), the
  shelf's support friction is joint friction (Coulomb ``frictionloss`` plus a
  little viscous damping), gravity is off, and every collision shape is one
  that MJX's JAX collision code handles: vertical capsules for cylinders
  (exactly a circle in the plane), boxes for boxes and the gripper, and each
  wall's inner face as a plane (a half-space; the slabs stay as visual geoms).
  All collision geometry shares one mid-plane band, so contacts are planar.
  MJX keeps only the closest ``MJX_MAX_CONTACTS`` candidate contacts a step.
* the **3-D** model (``build_model_3d``): objects on free joints with true
  cylinder/box geoms standing on a floor under gravity (elliptic friction
  cones). Native engine only; a "real world" for sim-to-real gaps and the
  reference the planar friction is calibrated against.

Objects occupy the slots of a `Layout` (`rtcjax.scene.layout`); the collision geoms are
chosen by `Shapes` (`rtcjax.scene.shapes`), the constants are in `rtcjax.scene.physics`,
the address maps in `rtcjax.scene.indices`.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from . import gripper as G
from .controls import V_MAX, W_MAX
from .indices import initial_qpos
from .layout import Layout, slot_objects
from .physics import (
    DEFAULT_TIMESTEP,
    FINGER_FORCE,
    FINGER_KP,
    GRAVITY,
    LOW_FRICTION,
    ROBOT_FORCE,
    ROBOT_KV,
    ROBOT_KV_YAW,
    ROBOT_TORQUE,
    support_friction,
)
from .shapes import DEFAULT_SHAPES, PLANE_HALF, Shapes
from .spec import Scene, SceneObject

# MJX keeps a constraint row block for every *candidate* contact of every step
# (201 for a 10-object shelf, 466 for 20), active or not; MuJoCo C only for the
# touching ones. The model's ``max_contact_points`` numeric makes MJX keep the
# closest this many (MuJoCo C ignores it). Clutter rollouts touch at most ~21 at
# once (tests/dynamics/test_contact_cap.py); tests/dynamics/test_backends.py holds
# MJX to the native engine with the cap active.
MJX_MAX_CONTACTS = 48
# Line-search iterations of the planar model's Newton solver. At 8, MuJoCo C's
# line search stops short in contact-rich steps: from the same state its step
# lands up to 1.6e-3 (m or rad; p99 1e-3) from MuJoCo Warp's, whose line search
# converges, so plans judged on mjx-warp drift away from the native world they
# execute in (chaotic contact turns that into centimetres within a reach). At
# 20 object positions agree to p99 ≤ 5e-6 m (max 9e-5; what is left is mostly
# object yaw, p99 ≤ 1.6e-4 rad), native 0–8 % slower (2-core CPU); the 8 Newton
# iterations at tolerance 1e-8 are not what differs.
# benchmarks/RESULTS.md (session 9), tests/dynamics/test_solver_agreement.py.
PLANAR_LS_ITERATIONS = 20
PLANAR_ITERATIONS = 8          # Newton iterations of the planar model's solver

# contype / conaffinity bits
_BIT_STATIC, _BIT_OBJECT, _BIT_ROBOT = 1, 2, 4

# sensor dataspec bits and reductions (mjSENS_CONTACT intprm)
_FOUND, _FORCE = 1, 2
_REDUCE_MAXFORCE = 2

_Q_Z_TO_X = [math.sqrt(0.5), 0.0, math.sqrt(0.5), 0.0]     # geom z axis along +x
_Q_Z_TO_Y = [math.sqrt(0.5), -math.sqrt(0.5), 0.0, 0.0]    # along +y
_Q_Z_TO_MX = [math.sqrt(0.5), 0.0, -math.sqrt(0.5), 0.0]   # along -x
_Q_Z_TO_MY = [math.sqrt(0.5), math.sqrt(0.5), 0.0, 0.0]    # along -y


def _add_walls(spec: mujoco.MjSpec, scene: Scene, floor: bool, shapes: Shapes = DEFAULT_SHAPES) -> list[str]:
    s = scene.shelf
    names = []
    collide = dict(contype=_BIT_STATIC, conaffinity=_BIT_OBJECT | _BIT_ROBOT, friction=[LOW_FRICTION, 0.005, 0.0001])
    grey = [0.6, 0.6, 0.6, 1.0]
    for name, r in s.walls().items():
        box = dict(type=mujoco.mjtGeom.mjGEOM_BOX, pos=[r.x, r.y, s.wall_height / 2.0], size=[r.hx, r.hy, s.wall_height / 2.0])
        if shapes.walls == "box":
            spec.worldbody.add_geom(name=name, rgba=grey, **box, **collide)
        else:
            # the inner face, its normal pointing into the shelf
            face, quat = {"wall_back": ((s.x_max, r.y), _Q_Z_TO_MX), "wall_left": ((r.x, s.y_max), _Q_Z_TO_MY),
                          "wall_right": ((r.x, s.y_min), _Q_Z_TO_Y)}[name]
            spec.worldbody.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_PLANE, pos=[*face, G.Z_CENTRE], quat=quat,
                                    size=[1.0, 1.0, 0.05], rgba=[0.6, 0.6, 0.6, 0.0], **collide)
            spec.worldbody.add_geom(name=f"{name}_visual", rgba=grey, contype=0, conaffinity=0, **box)
        names.append(name)
    if floor:
        spec.worldbody.add_geom(
            name="floor",
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            size=[5.0, 5.0, 0.1],
            contype=_BIT_STATIC,
            conaffinity=_BIT_OBJECT,
            friction=[LOW_FRICTION, 0.005, 0.0001],
            rgba=[0.9, 0.9, 0.85, 1.0],
        )
    return names


def _add_gripper(spec: mujoco.MjSpec, scene: Scene, shapes: Shapes = DEFAULT_SHAPES) -> list[str]:
    r = scene.robot
    body = spec.worldbody.add_body(name="gripper", pos=[0.0, 0.0, G.Z_CENTRE])
    joint_kw = dict(damping=0.0, armature=0.0)
    body.add_joint(name="robot_x", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0], **joint_kw)
    body.add_joint(name="robot_y", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 1, 0], **joint_kw)
    body.add_joint(name="robot_yaw", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1], **joint_kw)
    geom_kw = dict(
        contype=_BIT_ROBOT,
        conaffinity=_BIT_STATIC | _BIT_OBJECT,
        friction=[LOW_FRICTION, 0.005, 0.0001],
        rgba=[0.2, 0.3, 0.8, 1.0],
    )

    def part(half, long_axis):
        """Box of half sizes ``half``, or the capsule spanning it along ``long_axis`` (0 = x, 1 = y)."""
        if shapes.gripper == "box":
            return dict(type=mujoco.mjtGeom.mjGEOM_BOX, size=list(half))
        radius = half[1 - long_axis]
        return dict(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[radius, half[long_axis] - radius, 0.0],
                    quat=_Q_Z_TO_X if long_axis == 0 else _Q_Z_TO_Y)

    body.add_geom(name="palm", pos=[G.PALM_X, 0, 0], mass=G.BASE_MASS, **part(G.PALM_HALF, 1), **geom_kw)
    body.add_site(name="ee", pos=[G.EE_OFFSET, 0, 0], size=[0.005, 0.005, 0.005])
    names = ["palm"]
    for side, sign in (("left", 1.0), ("right", -1.0)):
        fb = body.add_body(name=f"finger_{side}", pos=[G.FINGER_X, sign * G.FINGER_Y_CLOSED, 0.0])
        fb.add_joint(
            name=f"finger_{side}",
            type=mujoco.mjtJoint.mjJNT_SLIDE,
            axis=[0, sign, 0],
            range=[0.0, G.FINGER_TRAVEL],
            limited=mujoco.mjtLimited.mjLIMITED_TRUE,
            damping=5.0,
        )
        fb.add_geom(name=f"finger_{side}", mass=G.FINGER_MASS, **part(G.FINGER_HALF, 0), **geom_kw)
        names.append(f"finger_{side}")
    del r
    return names


def _add_actuators(spec: mujoco.MjSpec) -> None:
    for jname, kv, limit, frc in (
        ("robot_x", ROBOT_KV, V_MAX, ROBOT_FORCE),
        ("robot_y", ROBOT_KV, V_MAX, ROBOT_FORCE),
        ("robot_yaw", ROBOT_KV_YAW, W_MAX, ROBOT_TORQUE),
    ):
        a = spec.add_actuator(name=f"v_{jname}", target=jname, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        a.set_to_velocity(kv=kv)
        a.ctrlrange = [-limit, limit]
        a.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        a.forcerange = [-frc, frc]
        a.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    for side in ("left", "right"):
        # force = kp * (travel * ctrl - q) - kv * qdot; ctrl 0 = closed, 1 = open
        a = spec.add_actuator(name=f"p_finger_{side}", target=f"finger_{side}", trntype=mujoco.mjtTrn.mjTRN_JOINT)
        a.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        a.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        gain = np.zeros(10)
        gain[0] = FINGER_KP * G.FINGER_TRAVEL
        bias = np.zeros(10)
        bias[1], bias[2] = -FINGER_KP, -2.0 * math.sqrt(FINGER_KP * G.FINGER_MASS)
        a.gainprm, a.biasprm = gain, bias
        a.ctrlrange = [0.0, 1.0]
        a.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        a.forcerange = [-FINGER_FORCE, FINGER_FORCE]
        a.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE


def _object_geom_kw(o: SceneObject, planar: bool, shapes: Shapes = DEFAULT_SHAPES) -> dict:
    kw = dict(
        contype=_BIT_OBJECT,
        conaffinity=_BIT_STATIC | _BIT_OBJECT | _BIT_ROBOT,
        friction=[o.friction, 0.005, 0.0001],
        mass=o.mass,
        rgba=[0.8, 0.4, 0.2, 1.0],
    )
    if o.shape == "cylinder":
        r = o.size[0]
        if planar and shapes.cylinders == "sphere":
            kw.update(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[r, 0.0, 0.0])
        elif planar:
            kw.update(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[r, PLANE_HALF, 0.0])
        else:
            kw.update(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[r, o.size[1], 0.0])
    else:
        hz = PLANE_HALF if planar else o.size[2]
        kw.update(type=mujoco.mjtGeom.mjGEOM_BOX, size=[o.size[0], o.size[1], hz])
    return kw


def _add_objects(spec: mujoco.MjSpec, objs: list[SceneObject], planar: bool, shapes: Shapes = DEFAULT_SHAPES) -> None:
    for i, o in enumerate(objs):
        if planar:
            body = spec.worldbody.add_body(name=f"obj{i}", pos=[0.0, 0.0, G.Z_CENTRE])
            fl, dl, ft, dt = support_friction(o)
            body.add_joint(name=f"obj{i}_x", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0], frictionloss=fl, damping=dl)
            body.add_joint(name=f"obj{i}_y", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 1, 0], frictionloss=fl, damping=dl)
            body.add_joint(name=f"obj{i}_yaw", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1], frictionloss=ft, damping=dt)
        else:
            body = spec.worldbody.add_body(name=f"obj{i}", pos=[o.x, o.y, o.half_height])
            body.add_freejoint(name=f"obj{i}_free")
        body.add_geom(name=f"obj{i}", **_object_geom_kw(o, planar, shapes))


def _add_sensors(spec: mujoco.MjSpec, n: int, grip: list[str], walls: list[str]) -> None:
    geom = mujoco.mjtObj.mjOBJ_GEOM
    for i in range(n):
        spec.add_sensor(name=f"force{i}", type=mujoco.mjtSensor.mjSENS_CONTACT, objtype=geom, objname=f"obj{i}",
                        intprm=[_FORCE, _REDUCE_MAXFORCE, 1])
    for g in grip:
        for w in walls:
            spec.add_sensor(name=f"static_{g}_{w}", type=mujoco.mjtSensor.mjSENS_CONTACT, objtype=geom, objname=g,
                            reftype=geom, refname=w, intprm=[_FOUND, 0, 1])
    jnt = mujoco.mjtObj.mjOBJ_JOINT
    for i in range(n):
        for ax in ("x", "y", "yaw"):
            spec.add_sensor(name=f"pose{i}_{ax}", type=mujoco.mjtSensor.mjSENS_JOINTPOS, objtype=jnt, objname=f"obj{i}_{ax}")
    for ax in ("x", "y", "yaw"):
        spec.add_sensor(name=f"robot_{ax}", type=mujoco.mjtSensor.mjSENS_JOINTPOS, objtype=jnt, objname=f"robot_{ax}")
    spec.add_sensor(name="ee", type=mujoco.mjtSensor.mjSENS_FRAMEPOS, objtype=mujoco.mjtObj.mjOBJ_SITE, objname="ee")


def _spec_common(timestep: float, planar: bool) -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    spec.modelname = "rtc_planar" if planar else "rtc_3d"
    o = spec.option
    o.timestep = timestep
    o.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    o.gravity = [0.0, 0.0, 0.0] if planar else [0.0, 0.0, -GRAVITY]
    o.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL if planar else mujoco.mjtCone.mjCONE_ELLIPTIC
    o.solver = mujoco.mjtSolver.mjSOL_NEWTON
    o.iterations = PLANAR_ITERATIONS if planar else 50
    o.ls_iterations = PLANAR_LS_ITERATIONS if planar else 50
    spec.compiler.degree = False
    return spec


def build_spec(
    scene: Scene,
    layout: Layout | None = None,
    timestep: float = DEFAULT_TIMESTEP,
    max_contacts: int | None = MJX_MAX_CONTACTS,
    shapes: Shapes = DEFAULT_SHAPES,
) -> mujoco.MjSpec:
    """MjSpec of the planar model of ``scene`` (objects in ``layout`` slots).

    ``max_contacts``: MJX's cap on contacts per step (None: every candidate).
    ``shapes``: the collision geoms (see `Shapes`).
    """
    layout = layout or Layout.of(scene)
    objs, _, _ = slot_objects(scene, layout)
    spec = _spec_common(timestep, planar=True)
    walls = _add_walls(spec, scene, floor=False, shapes=shapes)
    grip = _add_gripper(spec, scene, shapes)
    _add_objects(spec, objs, planar=True, shapes=shapes)
    _add_actuators(spec)
    _add_sensors(spec, layout.n, grip, walls)
    if max_contacts is not None:
        if max_contacts < 1:
            raise ValueError(f"max_contacts must be positive, got {max_contacts}")
        spec.add_numeric(name="max_contact_points", data=[float(max_contacts)])
    return spec


def build_model(
    scene: Scene,
    layout: Layout | None = None,
    timestep: float = DEFAULT_TIMESTEP,
    max_contacts: int | None = MJX_MAX_CONTACTS,
    shapes: Shapes = DEFAULT_SHAPES,
) -> mujoco.MjModel:
    """Compiled planar model; the scene's initial state is its keyframe ``start``.

    One compile: the keyframe is added holding ``qpos0`` and its qpos written into the compiled model (what
    `_spec_with_start`'s second compile gives, field for field; a compile is ~0.35 ms of a ``ch4`` order's build).
    """
    spec = build_spec(scene, layout, timestep, max_contacts, shapes)
    spec.add_key(name="start")
    model = spec.compile()
    model.key_qpos[0] = initial_qpos(model, scene, layout)
    return model


def _spec_with_start(scene, layout, timestep, max_contacts, shapes) -> mujoco.MjSpec:
    """`build_spec` plus the keyframe ``start`` holding the scene's initial qpos (in the spec: for `export_xml`)."""
    spec = build_spec(scene, layout, timestep, max_contacts, shapes)
    spec.add_key(name="start", qpos=initial_qpos(spec.compile(), scene, layout).tolist())
    return spec


def build_model_3d(scene: Scene, timestep: float = 0.002) -> mujoco.MjModel:
    """Compiled 3-D model: free-jointed objects on a floor under gravity (native only)."""
    spec = _spec_common(timestep, planar=False)
    _add_walls(spec, scene, floor=True, shapes=Shapes(walls="box"))   # the real slabs
    _add_gripper(spec, scene)
    _add_objects(spec, list(scene.objects), planar=False)
    _add_actuators(spec)
    model = spec.compile()
    q = model.qpos0.copy()
    r = scene.robot
    q[:3] = [r.x, r.y, r.yaw]
    spec.add_key(name="start", qpos=q.tolist())
    return spec.compile()


def export_xml(scene: Scene, path: str, timestep: float = DEFAULT_TIMESTEP, shapes: Shapes = DEFAULT_SHAPES) -> None:
    """Write the planar model as MJCF, loadable by ``mujoco.MjModel.from_xml_path``."""
    spec = _spec_with_start(scene, None, timestep, MJX_MAX_CONTACTS, shapes)
    from .mjcf import restore_precision

    with open(path, "w") as f:
        f.write(restore_precision(spec.to_xml(), spec))


__all__ = ["MJX_MAX_CONTACTS", "build_spec", "build_model", "build_model_3d", "export_xml"]
