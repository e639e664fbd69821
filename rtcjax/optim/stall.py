"""When is an optimisation stuck? Pure rules over cost histories (thesis §4.4.6–4.4.7).

* Local minimum (Adaptive): |c_prev − c_cur| < ``flat`` or c_cur − c_prev > ``jump``
  for ``consecutive`` iterations in a row.
* Fixed z: ``elapsed ≥ z`` seconds without success.

Pure and jittable (``jax.numpy``); the planner step asks a human when these
fire (OR-HITL), the autonomous planner restarts.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import jax.numpy as jnp


@dataclass(frozen=True)
class StallConfig:
    flat: float = 50.0       # cost change under which an iteration counts as flat
    jump: float = 1000.0     # cost rise above which an iteration counts as a jump
    consecutive: int = 2     # flat/jump iterations in a row that make a local minimum


class StallState(NamedTuple):
    """prev: (R,) cost at the previous iteration; count: (R,) flat/jump iterations in a row."""

    prev: jnp.ndarray
    count: jnp.ndarray


def stall_init(cost, robots=None, state: StallState | None = None) -> StallState:
    """A fresh history at ``cost`` (R,); with ``robots`` (R,) bool only those restart, the others keep ``state``."""
    c = jnp.asarray(cost, jnp.float32)
    new = StallState(c, jnp.zeros(c.shape, jnp.int32))
    if robots is None or state is None:
        return new
    m = jnp.asarray(robots)
    return StallState(jnp.where(m, new.prev, state.prev), jnp.where(m, new.count, state.count))


def stall_update(state: StallState, cost, cfg: StallConfig = StallConfig(), active=None) -> tuple[StallState, jnp.ndarray]:
    """Feed this iteration's costs (R,); returns the new state and (R,) bool "at a local minimum".

    Robots outside ``active`` (R,) bool keep their history and are never stuck.
    """
    c = jnp.asarray(cost, jnp.float32)
    both_inf = ~jnp.isfinite(c) & ~jnp.isfinite(state.prev)
    delta = jnp.where(both_inf, 0.0, c - jnp.where(both_inf, 0.0, state.prev))
    stuck = (jnp.abs(delta) < cfg.flat) | (delta > cfg.jump)
    count = jnp.where(stuck, state.count + 1, 0)
    if active is not None:
        a = jnp.asarray(active)
        c, count = jnp.where(a, c, state.prev), jnp.where(a, count, state.count)
        return StallState(c, count), a & (count >= cfg.consecutive)
    return StallState(c, count), count >= cfg.consecutive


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
