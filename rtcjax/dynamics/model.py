"""`BatchModel`: R robots' scenes compiled into one model shape.

Every robot r has its own scene and its own `mujoco.MjModel` (sizes, masses
and frictions differ), but all share one `Layout` of object slots, so the
native engine can run them in one `mujoco.batch.Batch` and MJX in one vmap.
States are flat vectors ``x = [qpos, qvel]`` of length ``nx = nq + nv``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from ..scene.build import build_model
from ..scene.controls import KNOT_DT
from ..scene.indices import Indices, indices, initial_qpos
from ..scene.layout import Layout
from ..scene.physics import DEFAULT_TIMESTEP
from ..scene.shapes import DEFAULT_SHAPES, Shapes
from ..scene.spec import Scene


@dataclass(frozen=True, eq=False)
class BatchModel:
    """Compiled models of R scenes sharing one layout.

    Attributes:
      scenes: the R scenes, in robot order.
      layout: slot kinds shared by all robots (N slots).
      models: R compiled planar MjModels of identical sizes.
      idx: address maps (identical for every robot).
      slots: per robot, the slot of each of its scene objects.
      mask: (R, N) bool, True where a slot holds a real object.
      goal_slot: (R,) int, slot of each robot's goal object.
      knot_dt: seconds each control is held; steps_per_knot engine steps.
      shapes: the collision geoms the models were built with.
    """

    scenes: tuple[Scene, ...]
    layout: Layout
    models: tuple[mujoco.MjModel, ...]
    idx: Indices
    slots: tuple[np.ndarray, ...]
    mask: np.ndarray
    goal_slot: np.ndarray
    knot_dt: float
    steps_per_knot: int
    shapes: Shapes = DEFAULT_SHAPES
    _cache: dict = field(default_factory=dict, repr=False)

    @property
    def R(self) -> int:
        return len(self.scenes)

    @property
    def N(self) -> int:
        return self.layout.n

    @property
    def model(self) -> mujoco.MjModel:
        return self.models[0]

    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv

    @property
    def nx(self) -> int:
        return self.model.nq + self.model.nv

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)

    def robot(self, r: int) -> "BatchModel":
        """Robot r alone: a one-robot `BatchModel` that shares robot r's compiled model (cached)."""
        if self.R == 1 and r == 0:
            return self
        key = ("robot", r)
        if key not in self._cache:
            self._cache[key] = BatchModel(
                scenes=(self.scenes[r],), layout=self.layout, models=(self.models[r],), idx=self.idx, slots=(self.slots[r],),
                mask=self.mask[r : r + 1], goal_slot=self.goal_slot[r : r + 1], knot_dt=self.knot_dt,
                steps_per_knot=self.steps_per_knot, shapes=self.shapes,
            )
        return self._cache[key]

    def one(self, scene: Scene, model: mujoco.MjModel) -> "BatchModel":
        """A one-robot model of ``scene`` and its compiled ``model`` (`build_model` in this layout), sharing this
        model's indices and touching no cache (safe on another thread: e.g. a World for an order built ahead)."""
        sl, row, goal = self._place(scene)
        return BatchModel(scenes=(scene,), layout=self.layout, models=(model,), idx=self.idx, slots=(sl,), mask=row[None],
                          goal_slot=np.array([goal], self.goal_slot.dtype), knot_dt=self.knot_dt,
                          steps_per_knot=self.steps_per_knot, shapes=self.shapes)

    def _place(self, scene: Scene) -> tuple[np.ndarray, np.ndarray, int]:
        """Where ``scene``'s objects go in this layout: their slots, the (N,) bool mask of real objects, the goal's slot."""
        sl = self.layout.assign(scene)
        row = np.zeros(self.N, bool)
        row[sl] = True
        return sl, row, int(sl[scene.goal_index])

    def with_scenes(self, new: dict, models: dict | None = None) -> "BatchModel":
        """This model with robot r's scene replaced by ``new[r]`` (same layout; e.g. a robot's next order).

        Only the replaced robots' models are compiled (``models[r]``, when given, is robot r's built already:
        `build_model` (new[r], this layout, timestep and shapes), e.g. ahead on another thread); compiled
        rollouts in the cache are updated in place (`replaced`), so nothing is traced again while the model's
        static structure stays the same.
        """
        scenes, models_, slots = list(self.scenes), list(self.models), list(self.slots)
        mask, goal = self.mask.copy(), self.goal_slot.copy()
        ref = self.model
        given = models or {}
        for r, scene in new.items():
            m = given[r] if r in given else build_model(scene, self.layout, self.timestep, shapes=self.shapes)
            if (m.nq, m.nv, m.nu, m.ngeom, m.nsensordata) != (ref.nq, ref.nv, ref.nu, ref.ngeom, ref.nsensordata):
                raise ValueError(f"the new scene of robot {r} does not compile to the shared model shape")
            sl, mask[r], goal[r] = self._place(scene)
            scenes[r], models_[r], slots[r] = scene, m, sl
        bm = BatchModel(scenes=tuple(scenes), layout=self.layout, models=tuple(models_), idx=self.idx, slots=tuple(slots),
                        mask=mask, goal_slot=goal, knot_dt=self.knot_dt, steps_per_knot=self.steps_per_knot, shapes=self.shapes)
        for key, backend in self._cache.items():
            if hasattr(backend, "replaced"):
                bm._cache[key] = backend.replaced(bm, sorted(new))
        return bm

    def initial_state(self) -> np.ndarray:
        """(R, nx) states of every robot's scene at rest."""
        x = np.zeros((self.R, self.nx))
        for r, (s, m) in enumerate(zip(self.scenes, self.models)):
            x[r, : self.nq] = initial_qpos(m, s, self.layout)
        return x

    def object_poses(self, x: np.ndarray) -> np.ndarray:
        """(..., N, 3) slot poses from states (..., nx)."""
        return np.asarray(x)[..., self.idx.obj_qpos]

    def robot_pose(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(x)[..., self.idx.robot_qpos]


def make_batch_model(
    scenes: Scene | list[Scene],
    layout: Layout | None = None,
    timestep: float = DEFAULT_TIMESTEP,
    knot_dt: float = KNOT_DT,
    shapes: Shapes = DEFAULT_SHAPES,
    models=None,
) -> BatchModel:
    """Compile ``scenes`` (one or a list, one per robot) into a `BatchModel`.

    ``models``: one per scene, each ``build_model(scene, layout, timestep, shapes=shapes)`` built already (e.g. in a
    worker process, `rtcjax.fleet.prefetch.Builds`); needs ``layout``. None: they are built here.
    """
    if isinstance(scenes, Scene):
        scenes = [scenes]
    scenes = list(scenes)
    if not scenes:
        raise ValueError("make_batch_model: need at least one scene")
    if models is not None and (layout is None or len(models) != len(scenes)):
        raise ValueError(f"make_batch_model: {len(models)} models given for {len(scenes)} scenes"
                         + ("" if layout is not None else ", and no layout they were built in"))
    layout = layout or (Layout.of(scenes[0]) if len(scenes) == 1 else Layout.covering(scenes))
    steps = round(knot_dt / timestep)
    if steps < 1 or abs(steps * timestep - knot_dt) > 1e-9 * max(1.0, knot_dt):
        raise ValueError(f"knot_dt {knot_dt} s is not a whole number of {timestep} s steps")
    if models is None:
        models = tuple(build_model(s, layout, timestep, shapes=shapes) for s in scenes)
    else:
        models = tuple(models)
    ref = models[0]
    for r, m in enumerate(models[1:], 1):
        if (m.nq, m.nv, m.nu, m.ngeom, m.nsensordata) != (ref.nq, ref.nv, ref.nu, ref.ngeom, ref.nsensordata):
            raise ValueError(f"scene {r} does not compile to the shared model shape")
    slots = tuple(layout.assign(s) for s in scenes)
    mask = np.zeros((len(scenes), layout.n), bool)
    for r, sl in enumerate(slots):
        mask[r, sl] = True
    goal = np.array([sl[s.goal_index] for s, sl in zip(scenes, slots)], dtype=np.int32)
    return BatchModel(
        scenes=tuple(scenes),
        layout=layout,
        models=models,
        idx=indices(ref, layout.n),
        slots=slots,
        mask=mask,
        goal_slot=goal,
        knot_dt=knot_dt,
        steps_per_knot=steps,
        shapes=shapes,
    )
