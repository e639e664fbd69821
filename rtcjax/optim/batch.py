"""The batched core of the planner: one optimiser iteration for every robot of a `BatchModel`.

`Core.iterate` runs ask (noisy samples) → rollout → costs → tell (select,
stall update) for the robots in ``active``; `Core.evaluate` rolls out one given
trajectory per robot (the check of a shifted plan, a fresh start, a restart).
`Core.plan` does both at once for two disjoint sets of robots — the fleet
step's one call: one trajectory each for the robots in ``evals`` (priced at
two horizons), an iteration for the robots in ``going``.

* On the JAX backends `plan` is **one jit-compiled call** of W worlds, the
  eval robots' one each and the iterating robots' k each, gathered from the R
  robots' models and scattered back. W is rounded up to a *bucket* (one
  compile each), so a call costs what its robots need, not what the whole
  fleet would: on a GPU a call below a few thousand worlds costs the same
  latency whatever its size (buckets 2048 · 2^j, up to R·k); on a CPU every
  world costs and every compile is slow (two buckets: R worlds for a call of
  checks only, R·k for one with iterations). On a mesh each device runs its
  own robots' R / D · k world slots.

* On the JAX backends (``mjx``, ``mjx-warp``) each is **one jit-compiled
  call** over all R robots (the rollout traced inside, the models passed as
  arguments, so new scenes of a known layout reuse the compile). Robots
  outside ``active`` are rolled out too and ignored: one shape, one compile
  per (R, k, layout).
* On ``native`` the rollout is MuJoCo's threads on the host between a
  jitted ask and a jitted tell; only the active robots' simulations run.
* ``devices`` D > 1 (JAX backends only; or an explicit `RobotMesh`): the robot
  axis is split over D local devices (`rtcjax.dynamics.sharding`): the same
  program runs under `jax.shard_map` on each device's R_pad / D robots; R is
  padded with parked copies of robot 0 (never active, their rows dropped from
  every result, not counted in ``rollouts``). D = 1 is today's unsharded program.

Arrays in and out are JAX arrays (host numpy is converted at the edges).
``horizon`` (R,) int: the knot at which each robot's costs are judged.
"""

from __future__ import annotations

import math
import time
from collections import Counter

import jax
import jax.numpy as jnp
import numpy as np

from ..dynamics.types import Rollout
from ..env import env_number, env_whole
from . import costs as C
from .stall import StallConfig, stall_update
from .trajopt import OptConfig, ask, tell

# How often each compiled program was traced (tests count compilations with it).
TRACES: Counter = Counter()
_JIT: dict = {}
# A fused call below this many worlds costs a GPU about the same (its latency: the knots' steps in sequence;
# session 8: ~0.3 s for 1 920 worlds). The environment variable RTC_MIN_BUCKET overrides it for a process
# (a benchmark's knob: `STAGES=graph BUCKETS=… bash benchmarks/gpu_scale.sh`).
GPU_MIN_BUCKET = 2048
# Each bucket is this many times the one below it (rounded up to a multiple of 128 worlds). 2 gives few compiles
# and up to half a call of padding: Session 34's 1 000-robot warehouse stepped 5 544 worlds a call for 3 881 real
# ones. RTC_BUCKET_RATIO (a number > 1, at most 2) sets it for a process: finer buckets, more compiles, less padding.
BUCKET_RATIO = 2.0


def gpu_min_bucket() -> int:
    """`GPU_MIN_BUCKET`, or RTC_MIN_BUCKET when set (a whole number ≥ 1; anything else raises a one-line error)."""
    return env_whole("RTC_MIN_BUCKET", GPU_MIN_BUCKET, 1, None, "a whole number ≥ 1")


def _price(ro, task, horizon, cost: C.CostConfig):
    bd = C.breakdown(ro, task, cost, horizon)
    return bd, C.success(ro, task, bd, cost, horizon)


def _tell_step(st, stall, cand, bd, ok, active, opt: OptConfig, stall_cfg: StallConfig):
    st = tell(st, cand, bd, ok, opt, active)
    stall, stuck = stall_update(stall, st.mean_cost, stall_cfg, active)
    return st, stall, stuck


def _jax_iterate(run, cost, opt, stall_cfg):
    def iterate(mx, x0, st, stall, keys, active, task, horizon):
        TRACES["iterate"] += 1
        cand, keys = ask(keys, st, opt, active)
        R, K = cand.shape[:2]
        ro, ovf = run(mx, jnp.broadcast_to(x0[:, None], (R, K, x0.shape[-1])), cand)
        bd, ok = _price(ro, task, horizon, cost)
        st, stall, stuck = _tell_step(st, stall, cand, bd, ok, active, opt, stall_cfg)
        return st, stall, stuck, keys, jnp.any(ovf & active[:, None])

    return iterate


def _jax_evaluate(run, cost):
    def evaluate(mx, x0, controls, task, horizon):
        TRACES["evaluate"] += 1
        ro, ovf = run(mx, x0[:, None], controls[:, None])
        bd, ok = _price(ro, task, horizon, cost)
        return bd, ok, jnp.any(ovf)

    return evaluate


def _compiled(fn, mesh, model_specs, n_args: int, n_out: int):
    """``fn(mx, *args) -> (*outs, overflow)`` jitted; with a `RobotMesh`, run per device on its robots
    (every arg and out split along the robot axis; the overflow flag is any device's)."""
    if mesh is None:
        return jax.jit(fn)
    from ..dynamics.sharding import AXIS

    P = jax.sharding.PartitionSpec

    def local(*args):
        *outs, ovf = fn(*args)
        return (*outs, jax.lax.pmax(ovf.astype(jnp.int32), AXIS) > 0)

    return jax.jit(mesh.shard(local, (model_specs,) + (P(AXIS),) * n_args, (P(AXIS),) * n_out + (P(),)))


def _jax_plan(run, cost, opt, stall_cfg, mx_axes):
    """The fused call: W worlds (``rows`` (W,) robot of each world, R for padding; ``samp`` (W,) −1: the eval
    trajectory, s ≥ 0: sample s of the iteration) gathered from R robots, rolled out, scattered back, priced."""
    def plan(mx, x0, u_eval, h_eval, st, stall, keys, going, task, horizon, rows, samp):
        TRACES["plan"] += 1
        R = x0.shape[0]
        rows, samp = rows.reshape(-1), samp.reshape(-1)
        cand, new_keys = ask(keys, st, opt, going)
        K = cand.shape[1]
        real = rows < R
        rc = jnp.minimum(rows, R - 1)
        sc = jnp.maximum(samp, 0)
        is_e = real & (samp < 0)
        leaves, treedef = jax.tree_util.tree_flatten(mx)
        axes = treedef.flatten_up_to(mx_axes)
        mw = treedef.unflatten([leaf if ax is None else jnp.take(leaf, rc, axis=0) for leaf, ax in zip(leaves, axes)])
        u = jnp.where(is_e[:, None, None], u_eval[rc], cand[rc, sc])
        ro, ovf = run(mw, x0[rc][:, None], u[:, None])
        e_idx = jnp.where(is_e, rc, R)
        i_idx = jnp.where(real & (samp >= 0), rc, R)

        def scatter(a, idx, cols, col_idx, fill):
            base = jnp.full((R, cols) + a.shape[2:], fill, a.dtype)
            return base.at[idx, col_idx].set(a[:, 0], mode="drop")

        zero = jnp.zeros_like(rows)
        ro_e = type(ro)(*(scatter(a, e_idx, 1, zero, name == "unstable") for name, a in zip(type(ro)._fields, ro)))
        ro_i = type(ro)(*(scatter(a, i_idx, K, sc, name == "unstable") for name, a in zip(type(ro)._fields, ro)))
        bd_h, ok_h = _price(ro_e, task, h_eval, cost)
        bd_n, ok_n = _price(ro_e, task, horizon, cost)
        bd, ok = _price(ro_i, task, horizon, cost)
        st, stall, stuck = _tell_step(st, stall, cand, bd, ok, going, opt, stall_cfg)
        return (bd_h, ok_h, bd_n, ok_n, st, stall, stuck, new_keys), jnp.any(ovf[:, 0] & real)

    return plan


def bucket(worlds: int, limit: int, min_bucket: int, ratio: float = 2.0) -> int:
    """The world count a fused call of ``worlds`` runs at: the first of ``min_bucket``, then each ``ratio`` times the
    last (a ratio of 2 doubles; any other rounds up to a multiple of 128), that is ≥ worlds, at most ``limit``."""
    b = max(1, int(min_bucket))
    while b < worlds:
        b = 2 * b if ratio == 2.0 else max(b + 1, -(-math.ceil(b * ratio) // 128) * 128)
    return min(b, limit)


def bucket_ratio() -> float:
    """`BUCKET_RATIO`, or RTC_BUCKET_RATIO when set (a number in (1, 2]; anything else raises a one-line error)."""
    return env_number("RTC_BUCKET_RATIO", BUCKET_RATIO, 1.0, 2.0, "a number above 1 and at most 2")


def _native_tell(cost, opt, stall_cfg):
    def f(st, stall, cand, ro, task, horizon, active):
        TRACES["native-tell"] += 1
        bd, ok = _price(ro, task, horizon, cost)
        return _tell_step(st, stall, cand, bd, ok, active, opt, stall_cfg)

    return jax.jit(f)


def _cached(key, make):
    if key not in _JIT:
        _JIT[key] = make()
    return _JIT[key]


def _empty(bm, R: int, K: int, n: int) -> Rollout:
    """R × K rollouts of n knots that never count (all unstable)."""
    N = bm.N
    f, b = np.zeros, lambda *s: np.zeros(s, bool)
    return Rollout(f((R, K, n + 1, 3)), f((R, K, n + 1, N, 3)), f((R, K, n + 1, 2)), f((R, K, n, N)), b(R, K, n),
                   b(R, K, n + 1, N), np.ones((R, K), bool), f((R, K, bm.nx)))


def _padded(ro: Rollout, rows: np.ndarray, R: int) -> Rollout:
    """A rollout of ``rows`` of R robots as R robots' arrays; the missing rows unstable (never chosen)."""
    def pad(a, fill):
        out = np.full((R,) + a.shape[1:], fill, a.dtype)
        out[rows] = a
        return out

    return Rollout(*(pad(a, True if name == "unstable" else 0) for name, a in zip(Rollout._fields, ro)))


class Core:
    """Iterate and evaluate R robots' trajectories on one backend (see the module docstring).

    ``devices``: 1 (unsharded), N or "all" local devices, or a `RobotMesh` (JAX backends only).
    ``min_bucket``: the smallest world count of a fused `plan` call on a JAX backend ("auto": `gpu_min_bucket` on a GPU,
    None on a CPU — two buckets, R and R·k worlds; an int m: buckets m · 2^j, or m · ρ^j with RTC_BUCKET_RATIO ρ
    (`bucket`); ignored on a mesh, whose
    devices run their own R / D robots at R / D · k worlds each).
    """

    def __init__(self, bm, backend: str, cost: C.CostConfig, opt: OptConfig, stall: StallConfig = StallConfig(),
                 devices=1, min_bucket: int | str | None = "auto"):
        from ..dynamics.rollout import default_backend
        from ..dynamics.sharding import RobotMesh, device_count

        self.bm = bm
        self.reset_counts()
        self.backend = default_backend() if backend == "auto" else backend
        self.cost, self.opt, self.stall = cost, opt, stall
        if isinstance(devices, RobotMesh):   # an explicit mesh (also of one device: the sharded program on one GPU)
            self.mesh = devices
            device_count(devices.size, self.backend)
        else:
            n_dev = device_count(devices, self.backend)
            self.mesh = RobotMesh.make(n_dev) if n_dev > 1 else None   # None: one device, no sharding
        self._placed = (None, None)                               # (the model placed, its placement on the mesh)
        if min_bucket == "auto":
            min_bucket = gpu_min_bucket() if jax.default_backend() == "gpu" else None
        self.min_bucket = None if self.mesh is not None else min_bucket
        # the step from one bucket to the next (RTC_BUCKET_RATIO; read where there are buckets, like RTC_MIN_BUCKET)
        self.bucket_ratio = bucket_ratio() if self.backend != "native" else BUCKET_RATIO
        if self.backend == "native":
            from ..dynamics.native import NativeRollout

            self._native = NativeRollout.cached(bm)
            self._ask = _cached(("ask", opt), lambda: jax.jit(lambda k, s, a: ask(k, s, opt, a)))
            self._tell = _cached(("native-tell", cost, opt, stall), lambda: _native_tell(cost, opt, stall))
            self._price = _cached(("native-price", cost), lambda: jax.jit(lambda ro, t, h: _price(ro, t, h, cost)))
        else:
            from ..dynamics.mjx_backend import MjxRollout

            self._mjx = MjxRollout.cached(bm, **({"impl": "warp"} if self.backend == "mjx-warp" else {}))

    # -- JAX backends ---------------------------------------------------------
    def _jax(self, kind: str):
        rt, mesh = self._mjx, self.mesh
        key = (kind, rt.cache_key, self.cost) + ((self.opt, self.stall) if kind == "iterate" else ()) + (
            () if mesh is None else (tuple(d.id for d in mesh.mesh.devices.flat),))
        specs = lambda: None if mesh is None else mesh.model_specs(rt.mx, rt.mx_axes)  # noqa: E731
        if kind == "iterate":
            return _cached(key, lambda: _compiled(_jax_iterate(rt.traced(), self.cost, self.opt, self.stall), mesh, specs(), 7, 4))
        if kind == "plan":
            key = key + (self.opt, self.stall)
            return _cached(key, lambda: _compiled(_jax_plan(rt.traced(), self.cost, self.opt, self.stall, rt.mx_axes),
                                                  mesh, specs(), 11, 1))
        return _cached(key, lambda: _compiled(_jax_evaluate(rt.traced(), self.cost), mesh, specs(), 4, 2))

    def reset_counts(self) -> None:
        """Zero the counters a benchmark reads: ``rollouts`` (trajectories simulated; on the JAX backends' iterate
        and evaluate calls every robot's, active or not), ``calls`` (batched rollout calls), ``worlds_run`` (worlds
        those calls stepped, padding to a bucket included) and ``call_s`` (wall seconds inside them; JAX: dispatch
        to the first read, native: the engine)."""
        self.rollouts, self.calls, self.worlds_run, self.call_s = 0, 0, 0, 0.0

    @property
    def warp(self) -> dict | None:
        """On ``mjx-warp``: its contact pool now (contacts per world; it grows after an overflow) and its graph mode
        (None: MJX's default; a capture error moves it on); None on the other backends."""
        if self.backend != "mjx-warp":
            return None
        return {"contacts": int(self._mjx.warp_contacts), "graph": self._mjx.warp_graph}

    def _count(self, real: int, stepped: int) -> None:
        """One batched call of ``real`` trajectories, stepped as ``stepped`` worlds."""
        self.rollouts, self.calls, self.worlds_run = self.rollouts + real, self.calls + 1, self.worlds_run + stepped

    def _model(self):
        """The stacked model to pass: as it is on one device; on a mesh, padded and placed (redone when it changes)."""
        mx = self._mjx.mx
        if self.mesh is None:
            return mx
        if self._placed[0] is not mx:
            self._placed = (mx, self.mesh.place_model(mx, self._mjx.mx_axes, self.bm.R))
        return self._placed[1]

    def _run_jax(self, kind: str, *args):
        """Run the compiled ``kind`` call; again with larger Warp pools while its overflow flag is set,
        and once more after a Warp graph-capture error (`warp_transient`): the call is pure, nothing is donated."""
        from ..dynamics.mjx_backend import rerun_warp_transient

        R = self.bm.R
        if self.mesh is not None:
            args = self.mesh.place(args, R)

        def run():
            out = self._jax(kind)(self._model(), *args)
            return out, bool(out[-1])  # an error inside the call surfaces here, at the first read

        while True:
            t = time.perf_counter()
            out, overflow = rerun_warp_transient(run, self._mjx.impl == "warp", self._mjx.fall_back_graph)
            self.call_s += time.perf_counter() - t
            if not overflow or not self._mjx.grow_pool():
                out = out[:-1]
                return out if self.mesh is None else self.mesh.unpad(out, R)

    # -- the two calls --------------------------------------------------------
    def iterate(self, x0, st, stall, keys, active, task: C.Task, horizon):
        """One iteration for the robots in ``active`` (R,) bool: returns (st, stall, stuck (R,), keys)."""
        active = np.asarray(active, bool)
        x0, task, horizon = jnp.asarray(x0, jnp.float32), _device(task), jnp.asarray(horizon, jnp.int32)
        if self.backend != "native":
            self._count(self.bm.R * self.opt.k, self.bm.R * self.opt.k)
            act = jnp.asarray(active) if self.mesh is None else self.mesh.parked_mask(active, self.bm.R)  # parked: never active
            return self._run_jax("iterate", x0, st, stall, keys, act, task, horizon)
        cand, keys = self._ask(keys, st, jnp.asarray(active))
        ro = self._native_rollout(x0, np.asarray(cand, np.float64), active)
        st, stall, stuck = self._tell(st, stall, cand, ro, task, horizon, jnp.asarray(active))
        return st, stall, stuck, keys

    def evaluate(self, x0, controls, active, task: C.Task, horizon):
        """Roll out one trajectory (R, n, 4) per robot in ``active``: (Breakdown, ok) of (R, 1) arrays."""
        active = np.asarray(active, bool)
        x0, task, horizon = jnp.asarray(x0, jnp.float32), _device(task), jnp.asarray(horizon, jnp.int32)
        controls = jnp.asarray(controls, jnp.float32)
        if self.backend != "native":
            self._count(self.bm.R, self.bm.R)
            return self._run_jax("evaluate", x0, controls, task, horizon)
        ro = self._native_rollout(x0, np.asarray(controls, np.float64)[:, None], active)
        return self._price(ro, task, horizon)

    def plan(self, x0, u_eval, evals, h_eval, st, stall, keys, going, task: C.Task, horizon, clock=None):
        """The fleet step's one call: roll out ``u_eval`` (R, n, 4) for the robots in ``evals`` and make one
        iteration for the robots in ``going`` (R,) bool (disjoint sets).

        Returns ``(eval_h, eval_n, (st, stall, stuck, keys), waited)``: the eval trajectories' (Breakdown, ok)
        of (R, 1) priced at ``h_eval`` (R,) knots and at ``horizon`` (R,), the iteration's outcome as
        `iterate`'s, and (R,) the wall seconds (``clock()``) each robot waited for its part: the whole call on
        the JAX backends, its own engine call on ``native``.
        """
        clock = clock or (lambda: 0.0)
        t0 = clock()
        waited = np.zeros(self.bm.R)
        evals, going = np.asarray(evals, bool), np.asarray(going, bool)
        if (evals & going).any():
            raise ValueError("a robot cannot evaluate and iterate in the same call")
        R, K = self.bm.R, self.opt.k
        x0, task = jnp.asarray(x0, jnp.float32), _device(task)
        h_eval, horizon = jnp.asarray(h_eval, jnp.int32), jnp.asarray(horizon, jnp.int32)
        u_eval = jnp.asarray(u_eval, jnp.float32)
        if self.backend == "native":   # the engine's threads: only the robots that take part, two calls
            eval_h = eval_n = (None, None)
            if evals.any():
                ro = self._native_rollout(x0, np.asarray(u_eval, np.float64)[:, None], evals)
                eval_h, eval_n = self._price(ro, task, h_eval), self._price(ro, task, horizon)
                jax.block_until_ready(eval_n)
                t1 = clock()
                waited[evals], t0 = t1 - t0, t1
            out = (st, stall, jnp.zeros(R, bool), keys)
            if going.any():
                out = self.iterate(x0, st, stall, keys, going, task, horizon)
                jax.block_until_ready(out)
                waited[going] = clock() - t0
            return eval_h, eval_n, out, waited
        rows, samp = self._worlds(evals, going)
        self._count(int(evals.sum()) + K * int(going.sum()), int(rows.size))
        gm = jnp.asarray(going) if self.mesh is None else self.mesh.parked_mask(going, R)
        (bd_h, ok_h, bd_n, ok_n, st, stall, stuck, keys), = self._run_jax(
            "plan", x0, u_eval, h_eval, st, stall, keys, gm, task, horizon, rows, samp)
        waited[evals | going] = clock() - t0   # the overflow flag was read: the call has finished
        return (bd_h, ok_h), (bd_n, ok_n), (st, stall, stuck, keys), waited

    def buckets(self) -> list[int]:
        """Every world count a fused `plan` call can run at (unsharded JAX backends), smallest first."""
        R, K = self.bm.R, self.opt.k
        if self.min_bucket is None:
            return sorted({R, R * K})
        out, w = [], 1
        while True:
            b = bucket(w, R * K, self.min_bucket, self.bucket_ratio)
            if not out or b != out[-1]:
                out.append(b)
            if b >= R * K:
                return out
            w = b + 1

    def _worlds(self, evals, going, worlds: int | None = None):
        """(rows, samp) int32 of a fused call for the robots in ``evals`` and ``going`` (R,) bool: each world's
        robot (padding: the row count) and −1 (the eval trajectory) or its sample.

        Unsharded: (W,), the eval robots' worlds, then k per iterating robot, padded to the bucket (or to
        ``worlds``). On a mesh: (R_pad, k), robot r's k world slots in row r, with rows local to the device
        that holds the robot, so each device rolls out only its own robots.
        """
        R, K = self.bm.R, self.opt.k
        if self.mesh is not None:
            Rp = self.mesh.padded(R)
            loc = Rp // self.mesh.size
            ev, gp = self.mesh.parked_mask(evals, R), self.mesh.parked_mask(going, R)
            rows, samp = np.full((Rp, K), loc, np.int64), np.zeros((Rp, K), np.int64)
            local = np.arange(Rp) % loc
            rows[ev, 0], samp[ev, 0] = local[ev], -1
            rows[gp], samp[gp] = local[gp, None], np.arange(K)
            return jnp.asarray(rows, jnp.int32), jnp.asarray(samp, jnp.int32)
        e_rows, i_rows = np.nonzero(evals)[0], np.nonzero(going)[0]
        rows = np.concatenate([e_rows, np.repeat(i_rows, K)]).astype(np.int64)
        samp = np.concatenate([np.full(len(e_rows), -1), np.tile(np.arange(K), len(i_rows))]).astype(np.int64)
        W = next(b for b in self.buckets() if b >= len(rows)) if worlds is None else worlds
        pad = W - len(rows)
        rows, samp = np.concatenate([rows, np.full(pad, R)]), np.concatenate([samp, np.zeros(pad, np.int64)])
        return jnp.asarray(rows, jnp.int32), jnp.asarray(samp, jnp.int32)

    def _native_rollout(self, x0, u, active) -> Rollout:
        """The active robots' rollouts of ``u`` (R, K, n, 4) on the engine, padded to all R."""
        rows = np.nonzero(active)[0]
        R, K, n = u.shape[:3]
        if len(rows) == 0:
            return _empty(self.bm, R, K, n)
        self._count(len(rows) * K, len(rows) * K)
        t = time.perf_counter()
        ro = self._native(np.asarray(x0, np.float64)[rows], u[rows], robots=rows)
        self.call_s += time.perf_counter() - t
        return _padded(ro, rows, R)

    def warm_up(self, x0, st, stall, keys, task: C.Task, n: int):
        """Compile (or load from the cache) what `plan` runs for these shapes, outside any timed planning: on
        ``native`` the ask, the tell and the pricing, on the JAX backends the fused call at every bucket.

        Rolls out nothing that counts and changes no state; returns an eval's (Breakdown, ok) of (R, 1) for
        callers that warm up what follows.
        """
        R = x0.shape[0]
        none, h = np.zeros(R, bool), np.full(R, n)
        if self.backend == "native":
            self.iterate(x0, st, stall, keys, none, task, h)
            return self.evaluate(x0, st.mean, none, task, h)
        args = (jnp.asarray(x0, jnp.float32), jnp.asarray(st.mean, jnp.float32), jnp.asarray(h, jnp.int32), st, stall,
                keys, jnp.asarray(none) if self.mesh is None else self.mesh.parked_mask(none, R), _device(task),
                jnp.asarray(h, jnp.int32))
        # every bucket (one shape on a mesh): no compile inside timed planning
        worlds = [self._worlds(none, none)] if self.mesh is not None else [self._worlds(none, none, W) for W in self.buckets()]
        for rows, samp in worlds:
            (_, _, bd, ok, *_), = self._run_jax("plan", *args, rows, samp)
        return bd, ok


def _device(task: C.Task) -> C.Task:
    return C.Task(*(jnp.asarray(a) for a in task))


__all__ = ["Core", "TRACES"]
