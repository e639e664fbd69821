"""Process settings from ``RTC_*`` environment variables that are numbers in a range: one reader, one wording of
its error.

Benchmarks' knobs that are not part of any run's configuration (they change how fast, not what is computed):
RTC_BUCKET_RATIO (`rtcjax.optim.batch.bucket_ratio`), RTC_SWITCH_INTERVAL_S
(`rtcjax.fleet.prefetch.switch_interval`) and RTC_BUILD_PROCS, a whole number (`rtcjax.fleet.prefetch.build_procs`).
RTC_MIN_BUCKET, a whole number, and RTC_WARP_GRAPH, a name, are read where they are used
(`rtcjax.optim.batch.gpu_min_bucket`, `rtcjax.dynamics.mjx_backend`).
"""

from __future__ import annotations

import os


def env_number(name: str, default: float | None, low: float, high: float, what: str) -> float | None:
    """The environment variable ``name`` as a number in (``low``, ``high``]; ``default`` when unset.

    Anything else raises one line: ``ValueError("{name} must be {what}, got '…'")``.
    """
    v = os.environ.get(name)
    if v is None:
        return default
    try:
        x = float(v)
    except ValueError:
        x = float("nan")
    if not low < x <= high:
        raise ValueError(f"{name} must be {what}, got {v!r}")
    return x


__all__ = ["env_number"]
