"""The backend-independent `rollout` entry point: picks and calls a backend.

Shapes and the `Rollout` result: `rtcjax.dynamics.types`.
"""

from __future__ import annotations

from .model import BatchModel
from .types import Rollout

BACKENDS = ("auto", "native", "mjx", "mjx-warp")


def pick_backend(gpu: bool, warp: bool, dtype: str = "float32") -> str:
    """The backend ``auto`` means: ``mjx-warp`` on a GPU with ``warp-lang`` (float32 only),
    ``mjx`` on a GPU without it (or for float64), else ``native``.

    On one H100, ``mjx-warp`` steps the 10-object shelf 6.5–9.9× faster than the raw
    engine on the host's 16 cores, MJX's JAX code 0.6–0.9× (``benchmarks/RESULTS.md``).
    """
    if not gpu:
        return "native"
    return "mjx-warp" if warp and dtype == "float32" else "mjx"


def default_backend(dtype: str = "float32") -> str:
    """`pick_backend` for this process: does JAX see a GPU, is ``warp-lang`` importable."""
    try:
        import jax

        gpu = any(d.platform == "gpu" for d in jax.devices())
    except Exception:  # pragma: no cover - no usable JAX
        gpu = False
    from .mjx_backend import warp_available

    return pick_backend(gpu, gpu and warp_available(), dtype)  # no warp import on a CPU


def rollout(bm: BatchModel, x0, controls, backend: str = "auto", **kw) -> Rollout:
    """Roll out every robot's K control sequences from x0; see `Rollout`.

    backend: ``native`` (MuJoCo C on all cores), ``mjx`` (MJX's JAX code),
    ``mjx-warp`` (MJX calling MuJoCo Warp kernels; needs ``warp-lang``) or
    ``auto`` (`pick_backend`: ``mjx-warp`` on a GPU with ``warp-lang``, ``mjx`` on a
    GPU without it, else ``native``).

    x0: (nx,), (R, nx) or (R, K, nx). controls: (R, K, n, 4) or, for R = 1,
    (K, n, 4) — then the outputs keep the leading R = 1 axis.
    """
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
    if backend == "auto":
        backend = default_backend(kw.get("dtype", "float32"))
    if backend == "native":
        from .native import NativeRollout

        return NativeRollout.cached(bm, **kw)(x0, controls)
    from .mjx_backend import MjxRollout

    if backend == "mjx-warp":
        kw = {**kw, "impl": "warp"}
    return MjxRollout.cached(bm, **kw)(x0, controls)
