"""`WorldBatch`: one knot of many planar `World`s at once, their engine steps on one `mujoco.batch.Batch`.

A fleet executes a knot in hundreds of worlds per planning step. `World.step` runs 50 engine steps with numpy
between them (the thesis's velocity noise and the contact sensors); in Python, one world after another, that is
~3.5 ms a knot, and threads do not help, since the numpy holds the GIL. Here each engine step is one
`Batch.step` call for all the worlds (the engine's threads, no GIL), and the noise, the sensor maxima and the
stability checks are numpy over all of them, so the host's share per engine step no longer grows with the
number of worlds in Python. Noiseless worlds need nothing between their engine steps: their whole knot is one
`Batch.rollout` (one call into the engine's threads and one GIL release a knot, not 50), the sensor maxima read
from its records.

The result is bit for bit `World.step`'s, world by world: each world's state is loaded into the batch, the same
noise is drawn from the same generator in the same order, the engine steps the same states, and the state is
written back into the world's `MjData` after the knot (`tests/dynamics/test_world_batch.py`). The 3-D worlds
(free joints, no contact sensors) step alone through `World.step`.
"""

from __future__ import annotations

import contextlib
from typing import Callable, ContextManager, Sequence

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from .types import sensed_force, sensed_static, to_ctrl
from .world import KnotReport, World, check_control, knots_done

_BADQACC = int(mujoco.mjtWarning.mjWARN_BADQACC)


def _state_fields(m: mujoco.MjModel) -> list[str]:
    """The fields of ``m``'s integration state (mjSTATE_INTEGRATION) that have a size in this model."""
    spec = int(mujoco.mjtState.mjSTATE_INTEGRATION)
    d = mujoco.MjData(m)
    return [f for f, bit in mjbatch._STATE_FIELDS.items()
            if int(bit) & spec and hasattr(d, f) and np.size(getattr(d, f)) > 0]


def _sizes(m: mujoco.MjModel) -> tuple:
    """The sizes that must agree for models to share one `mujoco.batch.Batch`."""
    return m.nq, m.nv, m.nu, m.nsensordata, m.ngeom, m.nbody


class WorldBatch:
    """Executes one knot in each of many worlds (see the module docstring).

    Args:
      nthread: the engine's threads (0: all CPUs).
    """

    def __init__(self, nthread: int = 0):
        self.nthread = nthread
        self._batch: mjbatch.Batch | None = None
        self._key = None
        self._fields: list[str] = []

    def _batch_for(self, worlds: Sequence[World]) -> mjbatch.Batch:
        """A batch of at least len(worlds) simulations of their layout, running each world's own model."""
        m0 = worlds[0].model
        key = _sizes(m0)   # `step` checked that the worlds share it
        if self._batch is None or self._key != key or self._batch.nsim < len(worlds):
            n = max(len(worlds), 2 * self._batch.nsim if self._batch is not None and self._key == key else 1)
            self._batch, self._key, self._fields = mjbatch.Batch(m0, nsim=n, nthread=self.nthread), key, _state_fields(m0)
        b = self._batch
        b.set_models([w.model for w in worlds] + [m0] * (b.nsim - len(worlds)))
        return b

    def step(self, worlds: Sequence[World], controls,
             engine: Callable[[], ContextManager] | None = None) -> list[KnotReport]:
        """Execute ``controls[i]`` (4,) for one knot in ``worlds[i]``; their reports, in order.

        Each world must appear once. Planar worlds run together; 3-D worlds run alone (`World.step`).
        ``engine()``: a context entered around each call into the engine's threads that runs no Python (the
        noiseless worlds' knot, one `Batch.rollout`), and only there: a caller's worker thread may run Python
        then (`rtcjax.fleet.solve.FleetRun.on_wait`). Beside a busy Python thread the rest would crawl: each
        per-world `Batch.get_data` releases the GIL and waits up to the switch interval (5 ms) to get it back
        (a knot of 300 worlds on the 2-core CPU: 0.087 s alone, 0.452 s beside a busy thread, 0.146 s with it let
        run inside the engine's call only; `benchmarks/gil_waits.py --engines worlds`)."""
        worlds = list(worlds)
        controls = [check_control(c) for c in controls]
        if len(controls) != len(worlds):
            raise ValueError(f"{len(worlds)} worlds but {len(controls)} controls")
        if len({id(w) for w in worlds}) != len(worlds):
            raise ValueError("WorldBatch.step: a world appears twice in one call")
        reports: list[KnotReport | None] = [None] * len(worlds)
        planar = [i for i, w in enumerate(worlds) if w.real == "planar"]
        for i, w in enumerate(worlds):
            if w.real != "planar":
                reports[i] = w.step(controls[i])
        if planar and len({_sizes(worlds[i].model) for i in planar}) > 1:
            raise ValueError("WorldBatch.step: the worlds of one call must share one layout (their models' sizes)")
        # noiseless worlds run their knot in one engine call; noisy ones step by step (the noise goes in between)
        quiet = [i for i in planar if worlds[i].noise_std_step == 0]
        noisy = [i for i in planar if worlds[i].noise_std_step > 0]
        engine = engine or contextlib.nullcontext
        if quiet:
            reps = self._step_quiet([worlds[i] for i in quiet], [controls[i] for i in quiet], engine)
            for i, rep in zip(quiet, reps):
                reports[i] = rep
        if noisy:   # engine steps with numpy between them: no wait long enough for another thread
            for i, rep in zip(noisy, self._step_planar([worlds[i] for i in noisy], [controls[i] for i in noisy])):
                reports[i] = rep
        return reports  # type: ignore[return-value]

    def _load(self, ws: list[World], us: list[np.ndarray]) -> mjbatch.Batch:
        """A batch whose first len(ws) simulations hold the worlds' models, states and controls."""
        b = self._batch_for(ws)
        n = len(ws)
        for f in self._fields:
            rows = b.bind(f)
            rows[:n] = np.stack([np.asarray(getattr(w.data, f), np.float64).reshape(-1) for w in ws]).reshape(rows[:n].shape)
        b.bind("ctrl")[:n] = np.stack([to_ctrl(u) for u in us])
        return b

    def _step_quiet(self, ws: list[World], us: list[np.ndarray],
                    engine: Callable[[], ContextManager]) -> list[KnotReport]:
        """Noiseless worlds: the knot's engine steps in one `Batch.rollout` (one call into the engine's threads, not
        one a step), the sensor maxima from its records. A simulation whose warning counters rise stops there, as
        `World.step` stops at a bad acceleration; a world where another warning rose or a velocity went non-finite
        (where the two could part) runs its knot again through `World.step`, from its state before the knot."""
        b = self._load(ws, us)
        n, S = len(ws), ws[0].bm.steps_per_knot
        fs, ss = ws[0]._pidx.sens_force, ws[0]._pidx.sens_static
        warn0 = b.warning[:n, :, 1].copy()
        with engine():
            rec = b.rollout(nstep=S, record=("sensordata", "qvel"), ids=np.arange(n, dtype=np.int32))
        sd, qv = rec["sensordata"], rec["qvel"]
        force = sensed_force(sd, fs).max(axis=1)
        static = (sensed_static(sd, ss) > 0.5).any(axis=1)
        rose = b.warning[:n, :, 1] > warn0
        bad = rose[:, _BADQACC]
        again = (rose.sum(axis=1) > bad) | ~np.isfinite(qv).all(axis=(1, 2))
        done = [i for i in range(n) if not again[i]]
        for i in done:
            b.get_data(i, ws[i].data)
        reports: list = [None] * n
        for i, rep in zip(done, knots_done([ws[i] for i in done], force[done], static[done], bad[done])):
            reports[i] = rep
        for i in np.nonzero(again)[0]:
            reports[i] = ws[i].step(us[i])
        return reports

    def _step_planar(self, ws: list[World], us: list[np.ndarray]) -> list[KnotReport]:
        b = self._load(ws, us)
        n, N, S = len(ws), ws[0].bm.N, ws[0].bm.steps_per_knot
        qvel, sd = b.bind("qvel"), b.bind("sensordata")
        fs, ss = ws[0]._pidx.sens_force, ws[0]._pidx.sens_static
        warn0 = b.warning[:n, _BADQACC, 1].copy()
        force, static, bad = np.zeros((n, N)), np.zeros(n, bool), np.zeros(n, bool)
        noisy = [i for i, w in enumerate(ws) if w.noise_std_step > 0]
        # the objects' planar velocities of the noisy worlds, flattened: owner world, its qvel addresses, its speed
        owner = np.concatenate([np.full(len(ws[i]._obj_v), i) for i in noisy]) if noisy else np.zeros(0, int)
        adr = np.concatenate([ws[i]._obj_v for i in noisy]) if noisy else np.zeros((0, 2), int)
        speed = np.concatenate([np.full(len(ws[i]._obj_v), ws[i].noise_speed) for i in noisy]) if noisy else np.zeros(0)
        ids = np.arange(n, dtype=np.int32)
        for _ in range(S):
            if len(owner):
                vx, vy = qvel[owner, adr[:, 0]], qvel[owner, adr[:, 1]]
                live = ~bad[owner]
                for i in np.unique(owner[live & (np.hypot(vx, vy) > speed)]):
                    ws[i]._noise(qvel[i])     # the world's own draw (the same test again, on its row)
            b.step(ids=ids)
            now = sd[ids]
            force[ids] = np.maximum(force[ids], sensed_force(now, fs))
            static[ids] |= sensed_static(now, ss) > 0.5
            broke = (b.warning[ids, _BADQACC, 1] > warn0[ids]) | ~np.isfinite(qvel[ids]).all(axis=1)
            if broke.any():
                bad[ids[broke]] = True
                ids = ids[~broke]
                if len(ids) == 0:
                    break
        for i, w in enumerate(ws):
            b.get_data(i, w.data)
        return knots_done(ws, force, static, bad)

