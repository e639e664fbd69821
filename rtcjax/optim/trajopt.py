"""Stochastic trajectory optimisation (thesis Algorithm 5), batched over R robots × K samples.

State in, state out. `propose` (pure, `jax.random` key explicit) draws K noisy
copies of every robot's current trajectory; the batched core rolls them out
(the one side effect, in `iterate`); `select` (pure) keeps the best:

* ``greedy`` (the thesis's rule): the lowest-cost sample replaces the current
  trajectory if it costs less.
* ``mppi``: the mean moves to the cost-weighted average of the samples
  (temperature ``lam`` in cost units); the best trajectory seen so far is kept
  separately, so success is judged on a trajectory that was rolled out.

``keep_current`` puts the current mean in as sample 0 (no noise), so an
iteration never loses the trajectory it started from.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, NamedTuple

import numpy as np

from ..scene.build import V_MAX, W_MAX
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

    mean: np.ndarray
    mean_cost: np.ndarray
    best: np.ndarray
    cost: np.ndarray
    breakdown: C.Breakdown
    success: np.ndarray
    iteration: np.ndarray


def clamp(u, xp=np):
    """Controls clipped to the velocity limits and the gripper range."""
    from ..scene.controls import clip_controls

    return clip_controls(u, xp)


def propose(key, mean, cfg: OptConfig):
    """(R, K, n, 4) noisy copies of ``mean`` (R, n, 4); the gripper channel is not perturbed."""
    import jax
    import jax.numpy as jnp

    R, n, _ = mean.shape
    std = jnp.asarray([cfg.noise_lin, cfg.noise_lin, cfg.noise_ang, 0.0])
    eps = jax.random.normal(key, (R, cfg.k, n, 4)) * std
    if cfg.keep_current:
        eps = eps.at[:, 0].set(0.0)
    return clamp(np.asarray(mean, np.float64)[:, None] + np.asarray(eps, np.float64))


def _pick(bd: C.Breakdown, idx) -> C.Breakdown:
    r = np.arange(len(idx))
    return C.Breakdown(*(np.asarray(t)[r, idx] for t in bd))


def select(state: OptState, cand, bd: C.Breakdown, ok, cfg: OptConfig, active=None) -> OptState:
    """New state from candidates ``cand`` (R, K, n, 4) with costs ``bd`` and success ``ok`` (R, K).

    ``active`` (R,) bool: robots to update (others keep their state).
    """
    R = cand.shape[0]
    active = np.ones(R, bool) if active is None else np.asarray(active)
    total = np.asarray(bd.total)
    ok = np.asarray(ok)
    r = np.arange(R)
    i = np.argmin(total, axis=1)
    c_min = total[r, i]
    # best: prefer a successful sample, then the lowest cost
    j = np.argmin(np.where(ok, total - 1e12, total), axis=1)
    c_j, ok_j = total[r, j], ok[r, j]
    better = active & ((ok_j & ~state.success) | ((ok_j == state.success) & (c_j < state.cost)))
    best = np.where(better[:, None, None], cand[r, j], state.best)
    cost = np.where(better, c_j, state.cost)
    succ = np.where(better, ok_j, state.success)
    picked = _pick(bd, j)
    brk = C.Breakdown(*(np.where(better, p, s) for p, s in zip(picked, state.breakdown)))
    if cfg.update == "greedy":
        move = active & (c_min < state.mean_cost)
        mean = np.where(move[:, None, None], cand[r, i], state.mean)
        mean_cost = np.where(move, c_min, state.mean_cost)
    else:
        finite = np.isfinite(total)
        base = np.where(np.isfinite(c_min), c_min, 0.0)[:, None]
        w = np.where(finite, np.exp(-(total - base) / cfg.lam), 0.0)
        w = w / np.maximum(w.sum(axis=1, keepdims=True), 1e-300)
        avg = np.einsum("rk,rknd->rnd", w, cand)
        mean = np.where(active[:, None, None], clamp(avg), state.mean)
        mean_cost = np.where(active, total[:, 0] if cfg.keep_current else c_min, state.mean_cost)
    it = state.iteration + active.astype(int)
    return OptState(mean, mean_cost, best, cost, brk, succ, it)


Evaluator = Callable[[np.ndarray], tuple]


def make_evaluator(bm, x0, task: C.Task, cost_cfg: C.CostConfig, backend: str = "auto", horizon: int | None = None) -> Evaluator:
    """``controls (R, K, n, 4) -> (Rollout, Breakdown, success (R, K))`` from states x0 (R, nx).

    ``horizon`` h: judge costs and success at knot h instead of the last.
    """
    from ..dynamics import rollout

    def evaluate(u):
        ro = rollout(bm, x0, u, backend=backend)
        if horizon is not None:
            ro = C.truncate(ro, horizon)
        bd = C.breakdown(ro, task, cost_cfg)
        return ro, bd, C.success(ro, task, bd, cost_cfg)

    return evaluate


def init(evaluate: Evaluator, controls) -> OptState:
    """Roll out each robot's initial trajectory (R, n, 4) once; the state it starts from."""
    u = clamp(np.asarray(controls, float))
    ro, bd, ok = evaluate(u[:, None])
    bd1 = C.Breakdown(*(np.asarray(t)[:, 0] for t in bd))
    R = u.shape[0]
    return OptState(u, bd1.total.copy(), u.copy(), bd1.total.copy(), bd1, np.asarray(ok)[:, 0].copy(), np.zeros(R, int))


def iterate(state: OptState, key, evaluate: Evaluator, cfg: OptConfig, active=None) -> OptState:
    """One iteration: propose around the mean, roll out all R × K samples in one call, select."""
    cand = propose(key, state.mean, cfg)
    _, bd, ok = evaluate(cand)
    return select(state, cand, bd, ok, cfg, active)


def restart(state: OptState, key, evaluate: Evaluator, controls, scale: float, robots, cfg: OptConfig = OptConfig()) -> OptState:
    """Move the mean of ``robots`` (R,) bool to ``controls`` (R, n, 4) perturbed with cfg's std × scale.

    The perturbed trajectories are rolled out (one call); the best so far is
    kept, and replaced only if a restart beats it.
    """
    import jax

    robots = np.asarray(robots)
    std = np.array([cfg.noise_lin, cfg.noise_lin, cfg.noise_ang, 0.0]) * scale
    u = clamp(np.asarray(controls) + np.asarray(jax.random.normal(key, np.shape(controls))) * std)
    _, bd, ok = evaluate(u[:, None])
    tot = np.asarray(bd.total)[:, 0]
    mean = np.where(robots[:, None, None], u, state.mean)
    mean_cost = np.where(robots, tot, state.mean_cost)
    moved = state._replace(mean=mean, mean_cost=mean_cost)
    # let the restart samples compete for "best" like any other sample
    return select(moved, u[:, None], bd, ok, OptConfig(update="greedy"), active=robots)._replace(
        mean=mean, mean_cost=mean_cost, iteration=state.iteration
    )


__all__ = ["OptConfig", "OptState", "clamp", "propose", "select", "make_evaluator", "init", "iterate", "restart"]
