"""Native backend: MuJoCo C stepped by `mujoco.batch.Batch` on all cores.

Each knot is one `Batch.rollout` call per chunk of simulations that records
the sensordata of every substep; per-knot maxima are reduced in numpy. The
engine threads run across simulations (nthread = 0: all CPUs).
"""

from __future__ import annotations

import numpy as np
import mujoco
from mujoco import batch as mjbatch

from ..scene.gripper import ee_point
from .model import BatchModel
from .types import Rollout, diverged, in_hand, normalize_inputs, to_ctrl

CHUNK = 2048  # simulations per Batch.rollout call (bounds the sensordata buffer)


class NativeRollout:
    """Callable ``(x0, controls) -> Rollout`` over a `BatchModel`, on CPU threads."""

    def __init__(self, bm: BatchModel, nthread: int = 0, chunk: int = CHUNK):
        self.bm = bm
        self.nthread = nthread
        self.chunk = chunk
        self._batch: mjbatch.Batch | None = None
        self._B = -1

    @classmethod
    def cached(cls, bm: BatchModel, **kw) -> "NativeRollout":
        key = ("native", tuple(sorted(kw.items())))
        if key not in bm._cache:
            bm._cache[key] = cls(bm, **kw)
        return bm._cache[key]

    def _get_batch(self, R: int, K: int) -> mjbatch.Batch:
        B = R * K
        if self._batch is None or self._B != B:
            b = mjbatch.Batch(self.bm.model, nsim=B, nthread=self.nthread)
            if self.bm.R > 1:
                b.set_models([self.bm.models[r] for r in range(R) for _ in range(K)])
            self._batch, self._B = b, B
        return self._batch

    def __call__(self, x0, controls) -> Rollout:
        bm, idx = self.bm, self.bm.idx
        x, u = normalize_inputs(bm, x0, controls)
        R, K, n = u.shape[:3]
        B, N, S = R * K, bm.N, bm.steps_per_knot
        batch = self._get_batch(R, K)
        batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        qpos, qvel, ctrl = batch.bind("qpos"), batch.bind("qvel"), batch.bind("ctrl")
        xf = x.reshape(B, bm.nx)
        qpos[:] = xf[:, : bm.nq]
        qvel[:] = xf[:, bm.nq :]
        warn0 = batch.warning[..., 1].sum(axis=-1).copy() if batch.warning.ndim == 3 else None
        ctrls = to_ctrl(u).reshape(B, n, -1)

        knots_q = np.empty((B, n + 1, bm.nq))
        knots_v = np.empty((B, n + 1, bm.nv))
        knots_q[:, 0], knots_v[:, 0] = qpos, qvel
        force = np.zeros((B, n, N))
        static = np.zeros((B, n), bool)
        c = min(self.chunk, B)
        buf = np.empty((c, S, bm.model.nsensordata))
        fs, ss = idx.sens_force, idx.sens_static
        for k in range(n):
            ctrl[:] = ctrls[:, k]
            for lo in range(0, B, c):
                hi = min(lo + c, B)
                ids = None if (lo == 0 and hi == B) else np.arange(lo, hi, dtype=np.int32)
                out = buf[: hi - lo]
                batch.rollout(nstep=S, record=("sensordata",), ids=ids, out={"sensordata": out})
                force[lo:hi, k] = np.sqrt((out[:, :, fs] ** 2).sum(-1)).max(axis=1)
                static[lo:hi, k] = out[:, :, ss].max(axis=(1, 2)) > 0.5
            knots_q[:, k + 1], knots_v[:, k + 1] = qpos, qvel

        unstable = diverged(knots_q, knots_v).any(axis=1)
        if warn0 is not None:
            unstable |= batch.warning[..., 1].sum(axis=-1) > warn0
        robot = knots_q[:, :, idx.robot_qpos]
        objects = knots_q[:, :, idx.obj_qpos]
        shape = (R, K)
        return Rollout(
            robot=robot.reshape(*shape, n + 1, 3),
            objects=objects.reshape(*shape, n + 1, N, 3),
            ee=ee_point(robot).reshape(*shape, n + 1, 2),
            contact_force=force.reshape(*shape, n, N),
            robot_static_contact=static.reshape(*shape, n),
            in_hand=in_hand(robot, objects).reshape(*shape, n + 1, N),
            unstable=unstable.reshape(shape),
            final_state=np.concatenate([knots_q[:, -1], knots_v[:, -1]], axis=-1).reshape(*shape, bm.nx),
        )
