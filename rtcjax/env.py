"""Process settings from ``RTC_*`` environment variables: one reader, one wording of its error.

Benchmarks' knobs that are not part of any run's configuration (they change how fast, not what is computed):
RTC_MIN_BUCKET and RTC_BUCKET_RATIO (`rtcjax.optim.batch`), RTC_SWITCH_INTERVAL_S (`rtcjax.fleet.prefetch`).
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
