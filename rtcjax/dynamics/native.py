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
from .types import Rollout, diverged, in_hand, normalize_inputs, sensed_force, sensed_static, to_ctrl

CHUNK = 2048  # simulations per Batch.rollout call (bounds the sensordata buffer)


class _Sub:
    """The shape facts `normalize_inputs` reads, for a subset of a model's robots."""

    def __init__(self, bm: BatchModel, R: int):
        self.R, self.nx = R, bm.nx


class NativeRollout:
    """Callable ``(x0, controls) -> Rollout`` over a `BatchModel`, on CPU threads."""

    def __init__(self, bm: BatchModel, nthread: int = 0, chunk: int = CHUNK):
        self.bm = bm
        self.nthread = nthread
        self.chunk = chunk
        self._batches: dict[int, mjbatch.Batch] = {}

    def replaced(self, bm: BatchModel, robots) -> "NativeRollout":
        """This rollout moved onto ``bm`` (same layout, some robots' scenes replaced): the engine's
        batches keep their simulations and take the new models."""
        self.bm = bm
        for K, b in self._batches.items():
            b.set_models([bm.models[r] for r in range(bm.R) for _ in range(K)])
        return self

    @classmethod
    def cached(cls, bm: BatchModel, **kw) -> "NativeRollout":
        key = ("native", tuple(sorted(kw.items())))
        if key not in bm._cache:
            bm._cache[key] = cls(bm, **kw)
        return bm._cache[key]

    def _get_batch(self, R: int, K: int) -> mjbatch.Batch:
        """The engine's batch of R × K simulations (robot r's sample k is simulation r·K + k), one per K."""
        if K not in self._batches:
            b = mjbatch.Batch(self.bm.model, nsim=R * K, nthread=self.nthread)
            if self.bm.R > 1:
                b.set_models([self.bm.models[r] for r in range(R) for _ in range(K)])
            self._batches[K] = b
        return self._batches[K]

    def __call__(self, x0, controls, robots=None) -> Rollout:
        """Roll out; ``robots`` (R_sub,) int picks a subset of the model's robots.

        With ``robots``, x0 is (R_sub, nx) or (R_sub, K, nx) and controls
        (R_sub, K, n, 4); only those robots' simulations run (the others' cost
        nothing), each as it would in a call of all R robots.
        """
        bm, idx = self.bm, self.bm.idx
        if robots is None:
            x, u = normalize_inputs(bm, x0, controls)
            sel = np.arange(bm.R)
        else:
            sel = np.asarray(robots, np.int64)
            if sel.ndim != 1 or len(sel) == 0 or sel.min() < 0 or sel.max() >= bm.R or len(np.unique(sel)) != len(sel):
                raise ValueError(f"robots must be distinct ids below {bm.R}, got {robots!r}")
            x, u = normalize_inputs(_Sub(bm, len(sel)), x0, controls)
            if np.any(np.diff(sel) < 0):  # the engine takes sorted ids: run sorted, answer in the caller's order
                order = np.argsort(sel)
                ro = self(x[order], u[order], robots=sel[order])
                back = np.argsort(order)
                return Rollout(*(a[back] for a in ro))
        R, K, n = u.shape[:3]
        B, N, S = R * K, bm.N, bm.steps_per_knot
        batch = self._get_batch(bm.R, K)
        ids_all = (sel[:, None] * K + np.arange(K)[None]).reshape(-1).astype(np.int32)
        full = B == bm.R * K
        qpos_all, qvel_all, ctrl_all = batch.bind("qpos"), batch.bind("qvel"), batch.bind("ctrl")
        batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        xf = x.reshape(B, bm.nx)
        qpos_all[ids_all] = xf[:, : bm.nq]
        qvel_all[ids_all] = xf[:, bm.nq :]
        qpos, qvel = (lambda: qpos_all[ids_all]), (lambda: qvel_all[ids_all])
        warn0 = batch.warning[ids_all, ..., 1].sum(axis=-1).copy() if batch.warning.ndim == 3 else None
        ctrls = to_ctrl(u).reshape(B, n, -1)

        knots_q = np.empty((B, n + 1, bm.nq))
        knots_v = np.empty((B, n + 1, bm.nv))
        knots_q[:, 0], knots_v[:, 0] = qpos(), qvel()
        force = np.zeros((B, n, N))
        static = np.zeros((B, n), bool)
        c = min(self.chunk, B)
        buf = np.empty((c, S, bm.model.nsensordata))
        fs, ss = idx.sens_force, idx.sens_static
        for k in range(n):
            ctrl_all[ids_all] = ctrls[:, k]
            for lo in range(0, B, c):
                hi = min(lo + c, B)
                ids = None if (full and lo == 0 and hi == B) else ids_all[lo:hi]
                out = buf[: hi - lo]
                batch.rollout(nstep=S, record=("sensordata",), ids=ids, out={"sensordata": out})
                force[lo:hi, k] = sensed_force(out, fs).max(axis=1)
                static[lo:hi, k] = sensed_static(out, ss).max(axis=1) > 0.5
            knots_q[:, k + 1], knots_v[:, k + 1] = qpos(), qvel()

        unstable = diverged(knots_q, knots_v).any(axis=1)
        if warn0 is not None:
            unstable |= batch.warning[ids_all, ..., 1].sum(axis=-1) > warn0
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


def step_states(bm: BatchModel, x0, controls) -> np.ndarray:
    """(K, T+1, nx) states after every single engine step of robot 0, on one MjData.

    x0: (nx,) start state; controls: (K, T, 4) controls, one per engine step (not per knot).
    For comparing engines step by step; rollouts use `NativeRollout`.
    """
    m, d = bm.model, mujoco.MjData(bm.model)
    x0, ctrl = np.asarray(x0, float), to_ctrl(np.asarray(controls, float))
    K, T = ctrl.shape[:2]
    out = np.empty((K, T + 1, bm.nx))
    for k in range(K):
        mujoco.mj_resetData(m, d)
        d.qpos[:], d.qvel[:] = x0[: bm.nq], x0[bm.nq :]
        out[k, 0] = np.concatenate([d.qpos, d.qvel])
        for t in range(T):
            d.ctrl[:] = ctrl[k, t]
            mujoco.mj_step(m, d)
            out[k, t + 1] = np.concatenate([d.qpos, d.qvel])
    return out
