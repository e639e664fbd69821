"""MJX backend: all R robots × K samples in one jit-compiled vmap.

The R robots' models are stacked leaf by leaf: a model field that differs
between robots (sizes, masses, frictions, ...) gets a leading R axis and is
vmapped; a field they share stays unbatched. Inside, a `lax.scan` over knots
holds a `lax.scan` over engine steps that carries the running maxima of the
per-object contact force and the gripper–wall contact flag.

Two MJX implementations run the same pytree program: ``impl="jax"`` (MJX's
XLA code, every device) and ``impl="warp"`` (MuJoCo Warp kernels called from
JAX; needs the optional ``warp-lang`` package). Under warp the R × K vmaps are
nested samples-outside, robots-inside, so world ``w = k·R + r`` and a model
field that differs between robots (leading R axis) is read by Warp at
``w mod R = r``.
"""

from __future__ import annotations

import functools
import gc
import os
import sys

import numpy as np

from ..compile_cache import enable_compilation_cache
from ..scene.gripper import ee_point
from .model import BatchModel
from .types import Rollout, diverged, in_hand, normalize_inputs, sensed_force, sensed_static, to_ctrl


IMPLS = ("jax", "warp")

# Warp allocates contacts and constraint rows up front: a pool of
# WARP_CONTACTS contacts per world (the JAX path keeps the closest
# MJX_MAX_CONTACTS = 48; clutter touches at most ~21 at once,
# tests/dynamics/test_contact_cap.py) and 4 pyramidal rows each plus one
# friction-loss row per dof. A call that overflows them (Warp then drops
# contacts) is run again with pools twice as large, up to WARP_CONTACTS_MAX;
# past that its rollouts are flagged unstable.
WARP_CONTACTS = 48
WARP_CONTACTS_MAX = 1024

# Who captures the CUDA graph of Warp's step on a GPU ("warp", "jax", "none",
# "warp_staged", "warp_staged_ex"); None leaves MJX's default ("warp" on a
# GPU, "jax" on a CPU, where no graph is captured). The environment variable
# RTC_WARP_GRAPH sets it for a whole process (a benchmark's knob; "default" or
# unset: None), and MjxRollout(warp_graph=...) for one rollout.
GRAPH_MODES = ("warp", "jax", "none", "warp_staged", "warp_staged_ex")
WARP_GRAPH_MODE: str | None = None if os.environ.get("RTC_WARP_GRAPH", "default") == "default" else os.environ["RTC_WARP_GRAPH"]


@functools.cache
def warp_available() -> bool:
    """True when MJX can use its Warp implementation (``warp-lang`` importable).

    Cached: ``auto`` asks on every GPU rollout, and a failed import is not."""
    try:
        import warp  # noqa: F401
    except Exception:
        return False
    return True


def _quiet_import_mjx():
    # MJX prints a line about the optional Warp backend at import when warp-lang is missing.
    import contextlib
    import io

    if warp_available():
        import warp

        warp.config.log_level = warp.LOG_WARNING  # no init or module-load lines on stdout (it may carry JSON)
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        from mujoco import mjx
    return mjx


# Static (numpy) model fields that may differ between robots without changing
# what the compiled step computes: keyframes are unused by a rollout and the
# heightfield bound is read only for heightfield collisions (there are none);
# Warp reads its static dof_length only when sleeping is enabled (it is not).
_UNUSED_STATIC = ("key_time", "key_qpos", "key_qvel", "key_act", "key_mpos", "key_mquat", "key_ctrl", "_impl.geom_rbound_hfield",
                  "_impl.dof_length")


def _harmonize(mx_list):
    """Give every model fixed (zero) values of the unused static fields.

    Robots of one batch then stack, and scenes of one layout share one static
    structure — so one compiled rollout serves every scene of that layout.
    """

    def get(m, path):
        for part in path.split("."):
            m = getattr(m, part)
        return m

    out = []
    for m in mx_list:
        fields = [f for f in _UNUSED_STATIC if _has(m, f)]
        out.append(m.tree_replace({f: np.zeros_like(np.asarray(get(m, f))) for f in fields}))
    return out


# Compiled rollouts shared by every MjxRollout with the same static structure
# (layout, steps per knot, sensors, robot axes): a new scene of a known layout
# costs no new trace or compile.
_FN_CACHE: dict = {}


def _has(m, path) -> bool:
    for part in path.split("."):
        if not hasattr(m, part):
            return False
        m = getattr(m, part)
    return True


def _to_default_device(leaf):
    """A leaf of a host-built model on JAX's default device (numpy leaves are static fields: they stay numpy)."""
    import jax

    return leaf if isinstance(leaf, np.ndarray) or not isinstance(leaf, jax.Array) else jax.device_put(np.asarray(leaf))


def stack_models(mx_list):
    """Stack R mjx.Models (built on the host, `MjxRollout._put`): returns (model, in_axes) for `jax.vmap`.

    A field equal for every robot is shared (axis None), the others stacked (axis 0); each ends on JAX's
    default device in one transfer.
    """
    import jax
    import jax.numpy as jnp

    mx_list = list(mx_list)
    # robots may share one mjx.Model (`MjxRollout._put_cached`): harmonize, flatten and read each distinct one once
    uniq = list({id(m): m for m in mx_list}.values())
    once = {id(u): jax.tree_util.tree_flatten(h) for u, h in zip(uniq, _harmonize(uniq))}
    flat = [once[id(m)] for m in mx_list]
    leaves0, treedef = flat[0]
    all_leaves = [leaves0]
    for r, (leaves, td) in enumerate(flat[1:], 1):
        if td != treedef:
            raise ValueError(f"robot {r}'s model has another static structure than robot 0's")
        all_leaves.append(leaves)
    host: dict = {}

    def read(leaf):
        if id(leaf) not in host:
            host[id(leaf)] = np.asarray(leaf)
        return host[id(leaf)]

    stacked, axes = [], []
    for i, l0 in enumerate(leaves0):
        col = [read(ls[i]) for ls in all_leaves]
        if all(c is col[0] or (c.shape == col[0].shape and np.array_equal(c, col[0], equal_nan=True)) for c in col[1:]):
            stacked.append(_to_default_device(l0))
            axes.append(None)
        else:
            stacked.append(jnp.asarray(np.stack(col)))
            axes.append(0)
    return jax.tree_util.tree_unflatten(treedef, stacked), jax.tree_util.tree_unflatten(treedef, axes)


# an MjModel's keyframe arrays: the start state, which an mjx.Model does not hold (`MjxRollout._model_key`)
_KEYFRAME_FIELDS = ("key_time", "key_qpos", "key_qvel", "key_act", "key_mpos", "key_mquat", "key_ctrl")


class MjxRollout:
    """Callable ``(x0, controls) -> Rollout`` on JAX's default device (GPU if any)."""

    def __init__(self, bm: BatchModel, dtype: str = "float32", sequential: bool | None = None, impl: str = "jax",
                 warp_contacts: int | None = None, warp_graph: str | None = None):
        import jax

        if impl not in IMPLS:
            raise ValueError(f"unknown MJX implementation {impl!r}; choose one of {', '.join(IMPLS)}")
        if impl == "warp" and not warp_available():
            raise RuntimeError("MJX impl 'warp' needs the warp-lang package: pip install 'rtcjax[warp]'")
        if impl == "warp" and dtype != "float32":
            raise ValueError("MJX impl 'warp' runs in float32 only")
        warp_contacts = WARP_CONTACTS if warp_contacts is None else warp_contacts
        if warp_contacts < 1:
            raise ValueError(f"warp_contacts must be positive, got {warp_contacts}")
        warp_graph = WARP_GRAPH_MODE if warp_graph is None else warp_graph
        if warp_graph is not None and warp_graph not in GRAPH_MODES:
            raise ValueError(f"unknown warp_graph {warp_graph!r} (argument or RTC_WARP_GRAPH); "
                             f"choose one of {', '.join(GRAPH_MODES)} or default")
        self.warp_graph = warp_graph
        enable_compilation_cache()
        self.mjx = _quiet_import_mjx()
        self.bm = bm
        self.dtype = dtype
        self.impl = impl
        self.warp_contacts = int(warp_contacts)  # grows when a call overflows the pool
        # On a CPU, vmap buys nothing over a sequential map (XLA runs a batch on
        # one core either way) and the batched LAPACK Cholesky of the Newton
        # solver deadlocks jaxlib 0.10's intra-op pool once batch × nv³ passes
        # its parallel threshold (seen at 15 samples of a 10-object shelf on 2
        # cores). So on a CPU every (robot, sample) runs in a `lax.map`.
        # Warp batches worlds itself, on a CPU too.
        self.sequential = (jax.default_backend() == "cpu" if sequential is None else sequential) and impl == "jax"
        self._puts: dict = {}     # `_put_cached`: one mjx.Model per distinct MuJoCo model
        self._put_all()

    def _put_all(self) -> None:
        """Put and stack every robot's model of ``self.bm``; the compiled programs' key follows, and the host copies
        of the shared fields (`replaced`) are read again when next needed."""
        keys = [self._model_key(m) for m in self.bm.models]
        self.mx, self.mx_axes = stack_models([self._put_cached(m, k) for m, k in zip(self.bm.models, keys)])
        self._key, self._shared_host = self._static_key(), None
        # models known to match the stack's shared fields (`replaced` skips reading them back): the stacked ones
        self._fits = set(keys)

    def _static_key(self) -> tuple:
        """What a compiled rollout depends on: the models' static structure and which fields are per robot."""
        import jax

        if self.impl == "warp":
            _check_warp_batchable(self.mx_axes)
        bm, treedef = self.bm, jax.tree_util.tree_structure(self.mx)
        return (self.impl, treedef, tuple(treedef.flatten_up_to(self.mx_axes)), bm.steps_per_knot, bm.nq, bm.N, self.dtype,
                self.sequential, bm.idx.sens_force.tobytes(), bm.idx.sens_static.tobytes(), self.warp_graph)

    def _put(self, m):
        """One robot's mjx.Model, built on the CPU device (cheap to read back; `stack_models` moves it; without a
        CPU backend, where JAX puts it)."""
        from .sharding import host_device

        with host_device():
            return _warp_model(self.mjx, m, self.warp_graph) if self.impl == "warp" else self.mjx.put_model(m)

    def _put_cached(self, m, key: bytes | None = None):
        """`_put` once per distinct model: robots whose MuJoCo models are byte for byte the same but for
        their keyframes (scenes that differ only in where things start: the state, which an mjx.Model does
        not hold) share one mjx.Model.

        A fleet of 1 000 robots of one layout then costs a few puts (~70–160 ms each for Warp), not 1 000.
        """
        key = self._model_key(m) if key is None else key   # ``key``: `_model_key(m)`, when known already
        if key not in self._puts:
            self._puts[key] = self._put(m)
        return self._puts[key]

    @staticmethod
    def _model_key(m) -> bytes:
        """A MuJoCo model's digest, its keyframes left out (`_put_cached`).

        The keyframes are zeroed in ``m`` itself for the save and put back (0.10 ms; a copy of the model to zero
        was 0.43 ms, most of a refill's `with_scenes` on a GPU host): nothing may read ``m``'s keyframes on
        another thread meanwhile (the fleet keys its models on the main thread, after their Worlds exist).
        """
        import hashlib

        import mujoco

        keys = [getattr(m, name) for name in _KEYFRAME_FIELDS]
        kept = [k.copy() for k in keys]
        try:
            for k in keys:
                k[...] = 0
            buf = np.empty(mujoco.mj_sizeModel(m), np.uint8)
            mujoco.mj_saveModel(m, None, buf)
        finally:
            for k, v in zip(keys, kept):
                k[...] = v
        return hashlib.blake2b(buf.tobytes(), digest_size=16).digest()

    def replaced(self, bm: BatchModel, robots) -> "MjxRollout":
        """This rollout moved onto ``bm`` (same layout, ``robots``' scenes replaced).

        A field batched per robot takes the new robots' values; a shared field
        the new scene changes makes the models stack anew (a new static structure,
        so one new compile). The old object is no longer valid afterwards.
        """
        import jax
        import jax.numpy as jnp

        leaves, treedef = jax.tree_util.tree_flatten(self.mx)
        axes = treedef.flatten_up_to(self.mx_axes)
        rows = sorted(int(r) for r in robots)
        if not rows:
            self.bm = bm
            return self
        keys = [self._model_key(bm.models[r]) for r in rows]
        batched = any(ax == 0 for ax in axes)
        if not batched and all(k in self._fits for k in keys):   # e.g. a preset's next orders: nothing to read or set
            self.bm = bm
            return self
        new = [[np.asarray(v) for v in jax.tree_util.tree_leaves(_harmonize([self._put_cached(bm.models[r], k)])[0])]
               for r, k in zip(rows, keys)]
        if self._shared_host is None:   # host copies of the shared fields, read back once
            self._shared_host = [None if ax == 0 else np.asarray(leaf) for leaf, ax in zip(leaves, axes)]
        for i, (leaf, ax) in enumerate(zip(leaves, axes)):
            if ax == 0:
                continue
            ref = self._shared_host[i]
            if not all(nl[i].shape == ref.shape and np.array_equal(nl[i], ref, equal_nan=True) for nl in new):
                self.bm = bm
                self._put_all()
                return self
        self._fits.update(keys)
        if not batched:
            self.bm = bm
            return self
        idx = np.asarray(rows)
        for i, (leaf, ax) in enumerate(zip(leaves, axes)):
            if ax == 0:
                leaves[i] = leaf.at[idx].set(jnp.asarray(np.stack([nl[i] for nl in new]), leaf.dtype))
        self.bm, self.mx = bm, jax.tree_util.tree_unflatten(treedef, leaves)
        return self

    def _fn(self):
        """The compiled rollout for the current contact pool (shared through _FN_CACHE)."""
        import jax

        key = self._key + ((self.warp_contacts,) if self.impl == "warp" else ())
        if key not in _FN_CACHE:
            _FN_CACHE[key] = jax.jit(self._build(self.warp_contacts))
        return _FN_CACHE[key]

    @classmethod
    def cached(cls, bm: BatchModel, **kw) -> "MjxRollout":
        key = ("mjx", tuple(sorted(kw.items())))
        if key not in bm._cache:
            bm._cache[key] = cls(bm, **kw)
        return bm._cache[key]

    def _build(self, contacts: int):
        """``(mx, x0 (R, K, nx), ctrl (R, K, n, nu)) -> (qpos, qvel, fmax, static, overflow)``."""
        import jax
        import jax.numpy as jnp

        mjx, bm, idx = self.mjx, self.bm, self.bm.idx
        S, nq = bm.steps_per_knot, bm.nq
        fs, ss = jnp.asarray(idx.sens_force), jnp.asarray(idx.sens_static)

        if self.impl == "warp":
            from mujoco.mjx.third_party.mujoco_warp._src.types import OverflowType as O

            mj = bm.model
            # bits that mean dropped contacts, rows or contact-sensor matches (Warp's default
            # 64 matches a sensor exceed any pool below 64 contacts a world)
            lost = int(O.NEFC | O.NJMAX_NNZ | O.BROADPHASE | O.NARROWPHASE | O.CONTACT_MATCH)

            def new_data(m, nworld):
                return warp_data(mjx, mj, contacts, nworld)

            def overflowed(d):
                return (d._impl.overflow & lost) != 0
        else:

            def new_data(m, nworld):
                return mjx.make_data(m)

            def overflowed(d):
                return jnp.zeros((), bool)

        def one(m, x0, ctrls, nworld=1):
            d = new_data(m, nworld)
            d = d.replace(qpos=x0[:nq], qvel=x0[nq:])

            def knot(d, u):
                d = d.replace(ctrl=u)

                def step(carry, _):
                    d, fmax, st = carry
                    d = mjx.step(m, d)
                    f = sensed_force(d.sensordata, fs, jnp)
                    return (d, jnp.maximum(fmax, f), jnp.maximum(st, sensed_static(d.sensordata, ss, jnp))), None

                init = (d, jnp.zeros(bm.N, d.qpos.dtype), jnp.zeros((), d.qpos.dtype))
                (d, fmax, st), _ = jax.lax.scan(step, init, None, length=S)
                return d, (d.qpos, d.qvel, fmax, st > 0.5)

            d, (q, v, f, st) = jax.lax.scan(knot, d, ctrls)
            q = jnp.concatenate([x0[None, :nq], q], axis=0)
            v = jnp.concatenate([x0[None, nq:], v], axis=0)
            return q, v, f, st, overflowed(d)

        if self.sequential:
            axes = jax.tree_util.tree_structure(self.mx).flatten_up_to(self.mx_axes)

            def flat(mx, x0, ctrls):
                R, K = x0.shape[:2]
                rob = jnp.repeat(jnp.arange(R), K)

                def body(args):
                    r, x, u = args
                    leaves, treedef = jax.tree_util.tree_flatten(mx)
                    m = treedef.unflatten([l if a is None else l[r] for l, a in zip(leaves, axes)])
                    return one(m, x, u)

                out = jax.lax.map(body, (rob, x0.reshape(R * K, *x0.shape[2:]), ctrls.reshape(R * K, *ctrls.shape[2:])))
                return jax.tree_util.tree_map(lambda a: a.reshape(R, K, *a.shape[1:]), out)

            return flat
        if self.impl == "warp":

            def nested(mx, x0, ctrls):
                R, K = x0.shape[:2]
                fn = lambda m, x, u: one(m, x, u, nworld=R * K)  # noqa: E731
                per_robot = jax.vmap(fn, in_axes=(self.mx_axes, 0, 0))  # inner: robots
                return jax.vmap(per_robot, in_axes=(None, 1, 1), out_axes=1)(mx, x0, ctrls)  # outer: samples

            return nested
        per_sample = jax.vmap(one, in_axes=(None, 0, 0))
        return jax.vmap(per_sample, in_axes=(self.mx_axes, 0, 0))

    @property
    def cache_key(self) -> tuple:
        """What the compiled program depends on: the static model structure and the contact pool."""
        return self._key + ((self.warp_contacts,) if self.impl == "warp" else ())

    def traced(self):
        """``(mx, x0 (R, K, nx), controls (R, K, n, 4)) -> (Rollout, overflow (R, K))`` of JAX arrays.

        Pure and traceable inside a caller's ``jit`` (pass `mx` as an argument so
        scenes of one layout share the compile); uses the current contact pool.
        ``Rollout.unstable`` includes the overflow flags; a caller that sees any
        overflow calls `grow_pool` and runs again.
        """
        import jax.numpy as jnp

        fn, idx, dt = self._build(self.warp_contacts), self.bm.idx, jnp.dtype(self.dtype)

        def run(mx, x0, controls):
            q, v, f, st, ovf = fn(mx, jnp.asarray(x0, dt), to_ctrl(jnp.asarray(controls, dt), jnp))
            robot, objects = q[..., idx.robot_qpos], q[..., jnp.asarray(idx.obj_qpos)]
            ro = Rollout(
                robot=robot,
                objects=objects,
                ee=ee_point(robot, jnp),
                contact_force=f,
                robot_static_contact=st,
                in_hand=in_hand(robot, objects, jnp),
                unstable=diverged(q, v, jnp).any(axis=-1) | ovf,
                final_state=jnp.concatenate([q[:, :, -1], v[:, :, -1]], axis=-1),
            )
            return ro, ovf

        return run

    # After a capture error that a rerun does not clear (NVIDIA/warp#1469: MuJoCo Warp's solver loop,
    # ``capture_while``, pauses a capture that XLA has forked work off, and CUDA refuses), the next mode:
    # warp_staged captures once into fixed buffers and replays the graph, so no capture meets XLA's streams
    # again; "none" captures nothing. On a CPU, where Warp captures no graphs (and staged ones are refused), "none".
    GRAPH_FALLBACK = {None: "warp_staged", "warp": "warp_staged", "jax": "warp_staged", "warp_staged_ex": "warp_staged",
                      "warp_staged": "none"}

    def fall_back_graph(self) -> bool:
        """Move Warp's CUDA-graph capture to the next mode of `GRAPH_FALLBACK` (the models are put again and
        the programs compile again); False when there is none (not Warp, or "none" already)."""
        import jax

        if self.impl != "warp" or self.warp_graph == "none":
            return False
        self.warp_graph = self.GRAPH_FALLBACK[self.warp_graph] if jax.default_backend() == "gpu" else "none"
        self._puts = {}
        self._put_all()
        return True

    def grow_pool(self) -> bool:
        """Double Warp's contact pool after an overflow; False when it is at its cap (or not Warp)."""
        if self.impl != "warp" or self.warp_contacts * 2 > WARP_CONTACTS_MAX:
            return False
        self.warp_contacts *= 2
        # each growth recompiles the calls and makes every later step costlier: say so, once per growth
        print(f"rtcjax: a Warp call overflowed its contact pool; {self.warp_contacts} contacts per world from now on",
              file=sys.stderr)
        return True

    def __call__(self, x0, controls) -> Rollout:
        import jax.numpy as jnp

        bm, idx = self.bm, self.bm.idx
        x, u = normalize_inputs(bm, x0, controls)
        R, K, n = u.shape[:3]
        dt = jnp.dtype(self.dtype)
        xs, us = jnp.asarray(x, dt), jnp.asarray(to_ctrl(u), dt)

        def run():
            q, v, f, st, ovf = self._fn()(self.mx, xs, us)
            return q, v, f, st, np.asarray(ovf)

        while True:
            q, v, f, st, ovf = rerun_warp_transient(run, self.impl == "warp", self.fall_back_graph)
            if not ovf.any() or not self.grow_pool():
                break
        q, v = np.asarray(q, np.float64), np.asarray(v, np.float64)
        robot, objects = q[..., idx.robot_qpos], q[..., idx.obj_qpos]
        return Rollout(
            robot=robot,
            objects=objects,
            ee=ee_point(robot),
            contact_force=np.asarray(f, np.float64),
            robot_static_contact=np.asarray(st),
            in_hand=in_hand(robot, objects),
            unstable=diverged(q, v).any(axis=-1) | ovf,
            final_state=np.concatenate([q[:, :, -1], v[:, :, -1]], axis=-1),
        )


# Warp 1.18 errors at CUDA-graph capture that a pure call survives when run once more.
WARP_TRANSIENT = (
    # Warp keeps one registry entry per CUDA stream without a reference count: each
    # FFI call wraps XLA's stream in a new ``wp.Stream``, and when an old wrapper is
    # garbage-collected it unregisters the stream the current call is about to
    # capture on. Seen once on an H100 (``benchmarks/gpu_h100_warp_profile.md``).
    "unknown stream",
    # ``cudaStreamEndCapture`` at the solver's ``capture_while`` found work forked
    # off XLA's stream and not joined back. Seen once on an H100 after 25 s of a
    # 1 000-robot warehouse (``results/gpu_s26/warehouse/wh_warp.log``); the plan
    # stage's 120 fleet steps on the same machine did not meet it.
    "capturing stream has unjoined work",
)


def warp_transient(e: BaseException) -> bool:
    """True for a Warp graph-capture error (`WARP_TRANSIENT`) after which a pure call may be run again."""
    return any(m in str(e) for m in WARP_TRANSIENT)


def rerun_warp_transient(call, warp: bool = True, fall_back=None):
    """``call()``, run once more after ``gc.collect()`` if it raised a `warp_transient` error.

    ``call`` must be pure (a jitted call with nothing donated) and must read what it
    needs from the device, since an error inside a dispatched call surfaces at the
    first read. A second error in a row reaches the caller, unless ``fall_back()``
    (given, and True: the caller now captures Warp's graphs another way, see
    `MjxRollout.fall_back_graph`) lets ``call`` run a third time. Any other error,
    or any error when ``warp`` is False, reaches the caller at once.
    """
    try:
        return call()
    except Exception as e:
        if not warp or not warp_transient(e):
            raise
    gc.collect()
    try:
        return call()
    except Exception as e:
        if not warp_transient(e) or fall_back is None or not fall_back():
            raise
        print(f"rtcjax: Warp's graph capture failed twice ({str(e).splitlines()[0][:160]}); "
              "running on with another graph mode", file=sys.stderr)
    gc.collect()
    return call()


def warp_data(mjx, m, contacts: int, nworld: int):
    """``mjx.make_data(m, impl="warp")`` for a call of ``nworld`` worlds with pools of
    ``contacts`` contacts a world (naconmax is one pool over all worlds) and their
    4 pyramidal rows each, plus one friction-loss row per dof."""
    return mjx.make_data(m, impl="warp", naconmax=contacts * nworld, njmax=4 * contacts + m.nv + 8)


def _warp_model(mjx, m, graph: str | None = None):
    """``mjx.put_model(m, impl="warp")`` with Warp's solver-iteration warnings off.

    Overflow warnings (contact pool, constraint rows) stay on: they mean lost contacts.
    ``graph``: the CUDA-graph mode (`GRAPH_MODES`), None for MJX's default.
    """
    import dataclasses

    from mujoco.mjx.third_party.mujoco_warp._src.types import OverflowType

    kw = {}
    if graph is not None:
        import warp as wp

        kw["graph_mode"] = wp.JaxCallableGraphMode[graph.upper()]
    mx = mjx.put_model(m, impl="warp", **kw)
    quiet = int(OverflowType.ALL & ~(OverflowType.ITERATIONS | OverflowType.LS_ITERATIONS))
    opt = mx.opt.replace(_impl=dataclasses.replace(mx.opt._impl, warn_overflow=quiet))
    return mx.replace(opt=opt)


def _check_warp_batchable(mx_axes) -> None:
    """Raise if robots differ in a model field that MuJoCo Warp reads but cannot batch per world."""
    import jax
    from mujoco.mjx.warp import types as wt

    bad = []
    for path, ax in jax.tree_util.tree_flatten_with_path(mx_axes, is_leaf=lambda a: a is None)[0]:
        if ax is None:
            continue
        name = ".".join(str(getattr(p, "name", p)) for p in path)
        batchable = wt._BATCH_DIM["Option" if name.startswith("opt.") else "Model"]
        # Fields Warp never reads (MJX-only statistics, dof_M0) are absent from its maps.
        if batchable.get(name.split(".")[-1], True) is False:
            bad.append(name)
    if bad:
        raise ValueError(f"MJX impl 'warp' cannot give robots different {', '.join(sorted(bad))}; "
                         "use impl 'jax' or one robot per call")


def device_summary() -> str:
    """One line naming JAX's default device(s)."""
    import jax

    devs = jax.devices()
    return f"{devs[0].platform}: {len(devs)} × {getattr(devs[0], 'device_kind', devs[0].platform)}"


__all__ = ["IMPLS", "MjxRollout", "stack_models", "device_summary", "warp_available", "warp_data", "warp_transient", "rerun_warp_transient"]
