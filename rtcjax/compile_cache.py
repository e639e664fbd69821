"""JAX's persistent compilation cache, on by default.

The cache lives in ``$RTCJAX_CACHE_DIR`` (default ``~/.cache/rtcjax/jax``);
set ``RTCJAX_CACHE_DIR=off`` to disable it. A second run of the same shapes
then loads compiled executables instead of recompiling.
"""

from __future__ import annotations

import os
from pathlib import Path

_enabled: str | None = None


def cache_dir() -> str | None:
    value = os.environ.get("RTCJAX_CACHE_DIR", str(Path.home() / ".cache" / "rtcjax" / "jax"))
    return None if value.lower() in ("", "off", "0", "none") else value


def enable_compilation_cache() -> str | None:
    """Point JAX at the cache folder (idempotent); returns the folder or None."""
    global _enabled
    path = cache_dir()
    if path is None or _enabled == path:
        return path
    import jax

    Path(path).mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", path)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    _enabled = path
    return path
