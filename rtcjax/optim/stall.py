"""When is an optimisation stuck? Pure rules over cost histories (thesis §4.4.6–4.4.7).

* Local minimum (Adaptive): |c_prev − c_cur| < ``flat`` or c_cur − c_prev > ``jump``
  for ``consecutive`` iterations in a row.
* Fixed z: ``elapsed ≥ z`` seconds without success.

A later issue asks a human when these fire; the autonomous planner restarts.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np


@dataclass(frozen=True)
class StallConfig:
    flat: float = 50.0       # cost change under which an iteration counts as flat
    jump: float = 1000.0     # cost rise above which an iteration counts as a jump
    consecutive: int = 2     # flat/jump iterations in a row that make a local minimum


class StallState(NamedTuple):
    """prev: (R,) cost at the previous iteration; count: (R,) flat/jump iterations in a row."""

    prev: np.ndarray
    count: np.ndarray


def stall_init(cost) -> StallState:
    c = np.asarray(cost, float)
    return StallState(c.copy(), np.zeros(c.shape, int))


def stall_update(state: StallState, cost, cfg: StallConfig = StallConfig()) -> tuple[StallState, np.ndarray]:
    """Feed this iteration's costs (R,); returns the new state and (R,) bool "at a local minimum"."""
    c = np.asarray(cost, float)
    both_inf = ~np.isfinite(c) & ~np.isfinite(state.prev)
    with np.errstate(invalid="ignore"):
        delta = np.where(both_inf, 0.0, c - state.prev)
    stuck = (np.abs(delta) < cfg.flat) | (delta > cfg.jump)
    count = np.where(stuck, state.count + 1, 0)
    return StallState(c.copy(), count), count >= cfg.consecutive


def local_minimum(history, cfg: StallConfig = StallConfig()) -> bool:
    """Whether a 1-D cost history (oldest first) ends at a local minimum."""
    h = list(history)
    if len(h) < 2:
        return False
    st = stall_init([h[0]])
    hit = False
    for c in h[1:]:
        st, s = stall_update(st, [c], cfg)
        hit = bool(s[0])
    return hit


def timed_out(elapsed_s: float, limit_s: float) -> bool:
    """Fixed-z rule: ``elapsed_s`` seconds without success reached ``limit_s``."""
    return elapsed_s >= limit_s


__all__ = ["StallConfig", "StallState", "stall_init", "stall_update", "local_minimum", "timed_out"]
