"""The batched core of the planner: one optimiser iteration for every robot of a `BatchModel`.

`Core.iterate` runs ask (noisy samples) → rollout → costs → tell (select,
stall update) for the robots in ``active``; `Core.evaluate` rolls out one given
trajectory per robot (the check of a shifted plan, a fresh start, a restart).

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

from collections import Counter

import jax
import jax.numpy as jnp
import numpy as np

from ..dynamics.types import Rollout
from . import costs as C
from .stall import StallConfig, stall_update
from .trajopt import OptConfig, ask, tell

# How often each compiled program was traced (tests count compilations with it).
TRACES: Counter = Counter()
_JIT: dict = {}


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
    """

    def __init__(self, bm, backend: str, cost: C.CostConfig, opt: OptConfig, stall: StallConfig = StallConfig(),
                 devices=1):
        from ..dynamics.rollout import default_backend
        from ..dynamics.sharding import RobotMesh, device_count

        self.bm = bm
        self.rollouts = 0   # trajectories simulated so far (on the JAX backends every robot's, active or not)
        self.backend = default_backend() if backend == "auto" else backend
        self.cost, self.opt, self.stall = cost, opt, stall
        if isinstance(devices, RobotMesh):   # an explicit mesh (also of one device: the sharded program on one GPU)
            self.mesh = devices
            device_count(devices.size, self.backend)
        else:
            n_dev = device_count(devices, self.backend)
            self.mesh = RobotMesh.make(n_dev) if n_dev > 1 else None   # None: one device, no sharding
        self._placed = (None, None)                               # (the model placed, its placement on the mesh)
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
        return _cached(key, lambda: _compiled(_jax_evaluate(rt.traced(), self.cost), mesh, specs(), 4, 2))

    def _model(self):
        """The stacked model to pass: as it is on one device; on a mesh, padded and placed (redone when it changes)."""
        mx = self._mjx.mx
        if self.mesh is None:
            return mx
        if self._placed[0] is not mx:
            self._placed = (mx, self.mesh.place_model(mx, self._mjx.mx_axes, self.bm.R))
        return self._placed[1]

    def _run_jax(self, kind: str, *args):
        R = self.bm.R
        if self.mesh is not None:
            args = self.mesh.place(args, R)
        while True:
            out = self._jax(kind)(self._model(), *args)
            if not bool(out[-1]) or not self._mjx.grow_pool():
                out = out[:-1]
                return out if self.mesh is None else self.mesh.unpad(out, R)

    # -- the two calls --------------------------------------------------------
    def iterate(self, x0, st, stall, keys, active, task: C.Task, horizon):
        """One iteration for the robots in ``active`` (R,) bool: returns (st, stall, stuck (R,), keys)."""
        active = np.asarray(active, bool)
        x0, task, horizon = jnp.asarray(x0, jnp.float32), _device(task), jnp.asarray(horizon, jnp.int32)
        if self.backend != "native":
            self.rollouts += self.bm.R * self.opt.k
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
            self.rollouts += self.bm.R
            return self._run_jax("evaluate", x0, controls, task, horizon)
        ro = self._native_rollout(x0, np.asarray(controls, np.float64)[:, None], active)
        return self._price(ro, task, horizon)

    def _native_rollout(self, x0, u, active) -> Rollout:
        """The active robots' rollouts of ``u`` (R, K, n, 4) on the engine, padded to all R."""
        rows = np.nonzero(active)[0]
        R, K, n = u.shape[:3]
        self.rollouts += len(rows) * K
        if len(rows) == 0:
            return _empty(self.bm, R, K, n)
        return _padded(self._native(np.asarray(x0, np.float64)[rows], u[rows], robots=rows), rows, R)

    def warm_up(self, x0, st, stall, keys, task: C.Task, n: int) -> None:
        """Compile (or load from the cache) both calls for these shapes, outside any timed planning.

        On the JAX backends this runs one iteration's rollouts; nothing changes state.
        """
        R = x0.shape[0]
        none = np.zeros(R, bool)
        self.iterate(x0, st, stall, keys, none, task, np.full(R, n))
        self.evaluate(x0, st.mean, none, task, np.full(R, n))


def _device(task: C.Task) -> C.Task:
    return C.Task(*(jnp.asarray(a) for a in task))


__all__ = ["Core", "TRACES"]
