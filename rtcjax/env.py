"""Process settings from ``RTC_*`` environment variables that are numbers in a range: one reader, one wording of
its error.

Benchmarks' knobs that are not part of any run's configuration (they change how fast, not what is computed):
RTC_BUCKET_RATIO (`rtcjax.optim.batch.bucket_ratio`) and RTC_SWITCH_INTERVAL_S
(`rtcjax.fleet.prefetch.switch_interval`), numbers; RTC_MIN_BUCKET (`rtcjax.optim.batch.gpu_min_bucket`) and
RTC_BUILD_PROCS (`rtcjax.fleet.prefetch.build_procs`), whole numbers. RTC_WARP_GRAPH, a name, is read where it is
used (`rtcjax.dynamics.mjx_backend`).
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


def env_whole(name: str, default: int | None, low: int, high: int | None, what: str) -> int | None:
    """The environment variable ``name`` as a whole number (digits only) in [``low``, ``high``] (``high`` None: no
    upper bound); ``default`` when unset. Anything else raises one line, as `env_number`."""
    v = os.environ.get(name)
    if v is None:
        return default
    if not v.isdigit() or int(v) < low or (high is not None and int(v) > high):
        raise ValueError(f"{name} must be {what}, got {v!r}")
    return int(v)


__all__ = ["env_number", "env_whole"]
