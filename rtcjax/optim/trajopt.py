"""Stochastic trajectory optimisation (thesis Algorithm 5) as pure ask/tell over R robots × K samples.

In the style of evosax/optax: hyper-parameters (`OptConfig`) apart from the
state (`OptState`, a pytree of (R, …) arrays), every function pure and
jittable, randomness from one `jax.random` key per robot, passed explicitly.

* `ask` draws K noisy copies of every robot's current trajectory (the
  current one kept as sample 0) and advances each robot's key;
* the caller rolls them out in the batched core and prices them
  (`rtcjax.optim.costs`);
* `tell` keeps the best: ``greedy`` (the thesis's rule: the lowest-cost
  sample replaces the current trajectory if it costs less) or ``mppi`` (the
  mean moves to the cost-weighted average of the samples, temperature ``lam``
  in cost units, the best rolled-out trajectory kept apart).

An ``active`` (R,) mask says which robots take part: the others keep their
state and their key, so a robot's sequence of random draws depends only on
its own key, never on which other robots share the batch.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp

from ..scene.controls import clip_controls
from . import costs as C


@dataclass(frozen=True)
class OptConfig:
    """k samples per robot; Gaussian noise std per control (m/s, rad/s)."""

    k: int = 15
    noise_lin: float = 0.04
    noise_ang: float = 0.04
    update: str = "greedy"        # "greedy" | "mppi"
    keep_current: bool = True
    lam: float = 30.0             # MPPI temperature (cost units)

    def __post_init__(self):
        if self.update not in ("greedy", "mppi"):
            raise ValueError(f"unknown update {self.update!r}; choose greedy or mppi")
        if self.k < 1:
            raise ValueError("k must be ≥ 1")

    @property
    def std(self):
        """(4,) noise std of (vx, vy, ω, open); the gripper channel is never perturbed."""
        return jnp.asarray([self.noise_lin, self.noise_lin, self.noise_ang, 0.0])


class OptState(NamedTuple):
    """Per-robot optimiser state (arrays with a leading R axis).

    mean: (R, n, 4) trajectory the next samples are drawn around.
    mean_cost: (R,) its cost (greedy: rolled out; mppi: the sample-0 cost,
      i.e. the previous mean's) — what stall detection watches.
    best: (R, n, 4) lowest-cost trajectory rolled out so far (a restart moves
      the mean, never loses the best).
    cost: (R,) its total cost; breakdown: `Breakdown` of (R,) arrays.
    success: (R,) bool, ``best`` passes the success test.
    iteration: (R,) int, iterations done.
    """

    mean: jax.Array
    mean_cost: jax.Array
    best: jax.Array
    cost: jax.Array
    breakdown: C.Breakdown
    success: jax.Array
    iteration: jax.Array


def clamp(u):
    """Controls (…, 4) clipped to the velocity limits and the gripper range (float32 JAX arrays)."""
    return clip_controls(jnp.asarray(u, jnp.float32), jnp)


def robot_keys(seed: int, order_ids) -> jax.Array:
    """(R, 2) per-robot keys: the run seed's key folded with each robot's order id."""
    return _fold_ids(jax.random.PRNGKey(seed), jnp.asarray(order_ids, jnp.uint32))


_fold_ids = jax.jit(jax.vmap(jax.random.fold_in, in_axes=(None, 0)))   # one call, not a trace per fleet refill


def split_keys(keys, active):
    """(new keys, subkeys) (R, 2) each: robots in ``active`` advance their key, the others keep it."""
    pair = jax.vmap(jax.random.split)(keys)
    return jnp.where(jnp.asarray(active)[:, None], pair[:, 0], keys), pair[:, 1]


def ask(keys, state: OptState, cfg: OptConfig, active):
    """(candidates (R, K, n, 4), new keys): K noisy copies of each robot's mean."""
    keys, sub = split_keys(keys, active)
    n = state.mean.shape[1]
    eps = jax.vmap(lambda k: jax.random.normal(k, (cfg.k, n, 4)))(sub) * cfg.std
    if cfg.keep_current:
        eps = eps.at[:, 0].set(0.0)
    return clamp(state.mean[:, None] + eps), keys


def start(controls, bd: C.Breakdown, ok, robots=None, state: OptState | None = None) -> OptState:
    """The state of robots starting from ``controls`` (R, n, 4), rolled out once as (R, 1) with ``bd``, ``ok``.

    ``robots`` (R,) bool picks who starts afresh; the others keep ``state``.
    """
    u = clamp(controls)
    bd1 = C.Breakdown(*(jnp.asarray(t)[:, 0] for t in bd))
    R = u.shape[0]
    new = OptState(u, bd1.total, u, bd1.total, bd1, jnp.asarray(ok)[:, 0], jnp.zeros(R, jnp.int32))
    if state is None or robots is None:
        return new
    return _where(jnp.asarray(robots), new, state)


def _where(mask, a, b):
    """Pytree select along the leading robot axis."""
    return jax.tree_util.tree_map(lambda x, y: jnp.where(mask.reshape((-1,) + (1,) * (x.ndim - 1)), x, y), a, b)


def _pick(bd: C.Breakdown, idx) -> C.Breakdown:
    r = jnp.arange(idx.shape[0])
    return C.Breakdown(*(jnp.asarray(t)[r, idx] for t in bd))


def tell(state: OptState, cand, bd: C.Breakdown, ok, cfg: OptConfig, active) -> OptState:
    """New state from candidates ``cand`` (R, K, n, 4) with costs ``bd`` and success ``ok`` (R, K)."""
    active = jnp.asarray(active)
    total, ok = jnp.asarray(bd.total), jnp.asarray(ok)
    r = jnp.arange(cand.shape[0])
    i = jnp.argmin(total, axis=1)
    c_min = total[r, i]
    # best: prefer a successful sample, then the lowest cost
    j = jnp.argmin(jnp.where(ok, total - 1e12, total), axis=1)
    c_j, ok_j = total[r, j], ok[r, j]
    better = active & ((ok_j & ~state.success) | ((ok_j == state.success) & (c_j < state.cost)))
    best = jnp.where(better[:, None, None], cand[r, j], state.best)
    cost = jnp.where(better, c_j, state.cost)
    succ = jnp.where(better, ok_j, state.success)
    brk = C.Breakdown(*(jnp.where(better, p, s) for p, s in zip(_pick(bd, j), state.breakdown)))
    if cfg.update == "greedy":
        move = active & (c_min < state.mean_cost)
        mean = jnp.where(move[:, None, None], cand[r, i], state.mean)
        mean_cost = jnp.where(move, c_min, state.mean_cost)
    else:
        finite = jnp.isfinite(total)
        base = jnp.where(jnp.isfinite(c_min), c_min, 0.0)[:, None]
        w = jnp.where(finite, jnp.exp(-(total - base) / cfg.lam), 0.0)
        w = w / jnp.maximum(w.sum(axis=1, keepdims=True), 1e-30)
        avg = jnp.einsum("rk,rknd->rnd", w, cand)
        mean = jnp.where(active[:, None, None], clamp(avg), state.mean)
        mean_cost = jnp.where(active, total[:, 0] if cfg.keep_current else c_min, state.mean_cost)
    it = state.iteration + active.astype(jnp.int32)
    return OptState(mean, mean_cost, best, cost, brk, succ, it)


def perturb(keys, controls, scale, cfg: OptConfig, robots):
    """(controls (R, n, 4) perturbed with cfg's std × ``scale`` (a number, or (R,) one a robot), new keys):
    a restart's new means."""
    keys, sub = split_keys(keys, robots)
    eps = jax.vmap(lambda k: jax.random.normal(k, controls.shape[1:]))(sub) * cfg.std
    scale = jnp.asarray(scale, jnp.float32)
    eps = eps * (scale[:, None, None] if scale.ndim else scale)
    return clamp(controls + eps), keys


def restart(state: OptState, u, bd: C.Breakdown, ok, robots) -> OptState:
    """Move the mean of ``robots`` (R,) bool to ``u`` (R, n, 4), rolled out as (R, 1) with ``bd``, ``ok``.

    The best so far is kept, and replaced only if a restart beats it.
    """
    robots = jnp.asarray(robots)
    tot = jnp.asarray(bd.total)[:, 0]
    mean = jnp.where(robots[:, None, None], u, state.mean)
    mean_cost = jnp.where(robots, tot, state.mean_cost)
    moved = state._replace(mean=mean, mean_cost=mean_cost)
    # the restart samples compete for "best" like any other sample
    sel = tell(moved, u[:, None], bd, ok, OptConfig(update="greedy"), robots)
    return sel._replace(mean=mean, mean_cost=mean_cost, iteration=state.iteration)


__all__ = ["OptConfig", "OptState", "clamp", "robot_keys", "split_keys", "ask", "start", "tell", "perturb", "restart"]
