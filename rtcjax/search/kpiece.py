"""Batched KPIECE (OMPL's ``control::KPIECE1``) over the projection on the gripper's (x, y, yaw).

Nodes fall in grid cells of ``cell`` (0.05 m, and 0.05 rad in yaw: thesis ch. 3). A cell is
exterior when fewer than 2·3 of its axis neighbours hold nodes; exterior cells get
``border_fraction`` (0.9) of the selection mass. Within each part a cell's importance is its
score / ((1 + selections) · (1 + neighbours)), shared evenly by its nodes; a cell's score is the
product of its nodes' factors: ×``good`` (0.9) after an expansion that got nearer the goal,
×``bad`` (0.45) after one that did not (OMPL's defaults). Every iteration draws B nodes by these
weights (the ``goal_bias`` share are the nodes nearest the goal, OMPL's best-motion bias),
applies a uniform random control to each, and propagates all B in one call. The cell statistics
are one jit-compiled JAX program per capacity.

Left out of OMPL's importance: its log(creation iteration) factor and the per-cell coverage; the
within-cell choice is uniform (OMPL favours recent motions).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from . import tree as T
from .expand import SearchResult, check_restart, search
from .problem import Problem, Termination, projection

_OFF = (512, 512, 64)           # cell index offsets: x, y in ±512 cells, yaw in ±64
_MUL = (1024 * 128, 128, 1)     # key = Σ (index + offset) · mul


@dataclass(frozen=True)
class KPIECEConfig:
    batch: int = 256               # nodes expanded per iteration (B)
    capacity: int = 8192           # tree slots (C); a full tree is a failure
    cell: tuple[float, float, float] = (0.05, 0.05, 0.05)   # m, m, rad
    border_fraction: float = 0.9   # selection mass of exterior cells
    goal_bias: float = 0.05        # share of the B expansions from the nodes nearest the goal
    good: float = 0.9              # cell score factor after progress
    bad: float = 0.45              # … after none
    restart: int = 0               # iterations: the j-th tree grows restart·luby(j) iterations, then a fresh one (0: one tree)

    def __post_init__(self):
        if self.batch < 1 or self.capacity < self.batch + 1:
            raise ValueError(f"KPIECE: need batch ≥ 1 and capacity > batch, got {self.batch}, {self.capacity}")
        if min(self.cell) <= 0:
            raise ValueError(f"KPIECE: cell sizes must be positive, got {self.cell}")
        for name in ("border_fraction", "goal_bias", "good", "bad"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"KPIECE: {name} must be in [0, 1], got {getattr(self, name)}")
        check_restart(self.restart, "KPIECE")


def cell_keys(proj, cell, xp=jnp):
    """(…) int32 grid-cell key of projections (…, 3)."""
    idx = xp.floor(proj / xp.asarray(cell)).astype(xp.int32)
    return sum((idx[..., i] + _OFF[i]) * _MUL[i] for i in range(3))


@functools.lru_cache(maxsize=None)
def _weights_fn(cell: tuple, border: float):
    """jit: (proj (C, 3), size, selections (C,), logscore (C,)) -> (weights (C,), exterior (C,), keys (C,))."""

    @jax.jit
    def weights(proj, size, sel, logscore):
        C = proj.shape[0]
        used = jnp.arange(C) < size
        keys = jnp.where(used, cell_keys(proj, cell), jnp.iinfo(jnp.int32).max)
        order = jnp.argsort(keys)
        sk = keys[order]

        def count(k):
            return jnp.searchsorted(sk, k, side="right") - jnp.searchsorted(sk, k, side="left")

        lo, hi = jnp.searchsorted(sk, keys, side="left"), jnp.searchsorted(sk, keys, side="right")

        def cell_sum(v):
            cs = jnp.concatenate([jnp.zeros(1, v.dtype), jnp.cumsum(v[order])])
            return cs[hi] - cs[lo]

        n = hi - lo
        sel_c, score_c = cell_sum(sel), jnp.exp(cell_sum(logscore))
        nbrs = sum((count(keys + d * m) > 0).astype(jnp.int32) for m in _MUL for d in (-1, 1))
        exterior = nbrs < 6
        w = jnp.where(used, score_c / ((1.0 + sel_c) * (1.0 + nbrs) * n), 0.0)
        w_ext, w_int = jnp.where(exterior, w, 0.0), jnp.where(exterior, 0.0, w)
        s_ext, s_int = w_ext.sum(), w_int.sum()
        f_ext = jnp.where(s_int > 0, jnp.where(s_ext > 0, border, 0.0), 1.0)
        p = f_ext * w_ext / jnp.maximum(s_ext, 1e-30) + (1.0 - f_ext) * w_int / jnp.maximum(s_int, 1e-30)
        return p / p.sum(), exterior & used, keys

    return weights


class Cells:
    """KPIECE's per-node statistics (selections, log score) and the cell weights over them."""

    def __init__(self, cfg: KPIECEConfig):
        self.cfg = cfg
        self.sel = np.zeros(cfg.capacity)
        self.logscore = np.zeros(cfg.capacity)
        self._fn = _weights_fn(tuple(map(float, cfg.cell)), float(cfg.border_fraction))

    def weights(self, tree: T.Tree):
        """(weights (C,), exterior (C,) bool, keys (C,)) for the tree's nodes."""
        p, ext, keys = self._fn(jnp.asarray(projection(tree.features), jnp.float32), jnp.int32(tree.size),
                                jnp.asarray(self.sel, jnp.float32), jnp.asarray(self.logscore, jnp.float32))
        p = np.asarray(p, np.float64)
        return p / p.sum(), np.asarray(ext), np.asarray(keys)

    def reset(self) -> None:
        """Forget every node's statistics (a fresh tree)."""
        self.sel[:] = 0.0
        self.logscore[:] = 0.0

    def update(self, tree: T.Tree, parents, ex) -> None:
        np.add.at(self.sel, parents, 1.0)
        np.add.at(self.logscore, parents, np.where(ex.progress, math.log(self.cfg.good), math.log(self.cfg.bad)))


def selector(problem: Problem, cfg: KPIECEConfig, cells: Cells):
    """The KPIECE `select` hook: B nodes drawn by cell weight (the nearest-to-goal for the goal-bias share)."""
    n_goal = int(round(cfg.goal_bias * cfg.batch))

    def select(key, tree: T.Tree, it: int):
        p, _, _ = cells.weights(tree)
        rng = np.random.default_rng(np.asarray(jax.random.key_data(key)).ravel())
        nodes = rng.choice(tree.capacity, size=cfg.batch - n_goal, p=p)
        if n_goal:
            best = np.argsort(tree.goal_dist[: tree.size], kind="stable")[:n_goal]
            nodes = np.concatenate([nodes, np.resize(best, n_goal)])
        return nodes, None, False

    return select


def plan(problem: Problem, cfg: KPIECEConfig, key, term: Termination, first_tree: int = 1) -> SearchResult:
    """Search until ``term`` or a solution; identical keys give identical trees (``first_tree``: `expand.search`)."""
    cells = Cells(cfg)
    return search(problem, selector(problem, cfg, cells), cfg.capacity, key, term, 1, "kpiece", on_expand=cells.update,
                  restart=cfg.restart, on_restart=cells.reset, first_tree=first_tree)


__all__ = ["KPIECEConfig", "Cells", "cell_keys", "selector", "plan"]
