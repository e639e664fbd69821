"""Fixed-capacity search trees and the batched nearest-neighbour query.

A `Tree` holds up to C nodes: full states (C, nx) float64 on the host (the propagator's exact
states), parent (C,) int32 (−1 for the root), the control (C, 4) that led to each node, its
metric features (C, 5), depth and goal distance. Its size never passes C: `add` keeps what fits
and reports whether nodes were dropped, so a full tree ends a search with a clear failure.

`nearest` is one jit-compiled JAX program per (C, B): B queries against all C slots, the
unused ones masked — so a search compiles once per capacity.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .problem import N_FEATURES, Metric


class Tree(NamedTuple):
    states: np.ndarray     # (C, nx) float64
    parent: np.ndarray     # (C,) int32, −1 at the root and in unused slots
    control: np.ndarray    # (C, 4) control from the parent
    features: np.ndarray   # (C, 5) metric features
    depth: np.ndarray      # (C,) int32 controls from the root
    goal_dist: np.ndarray  # (C,) goal distance (m), inf in unused slots
    size: int

    @property
    def capacity(self) -> int:
        return len(self.parent)

    @property
    def full(self) -> bool:
        return self.size >= self.capacity


def empty(capacity: int, root_state, root_features, root_goal_dist: float) -> Tree:
    """A tree of ``capacity`` slots holding only the root."""
    if capacity < 2:
        raise ValueError(f"tree capacity must be at least 2, got {capacity}")
    root_state = np.asarray(root_state, float)
    states = np.zeros((capacity, len(root_state)))
    states[0] = root_state
    feats = np.zeros((capacity, N_FEATURES))
    feats[0] = root_features
    dist = np.full(capacity, np.inf)
    dist[0] = root_goal_dist
    return Tree(states, np.full(capacity, -1, np.int32), np.zeros((capacity, 4)), feats, np.zeros(capacity, np.int32), dist, 1)


def add(tree: Tree, states, parents, controls, features, goal_dist, keep) -> tuple[Tree, np.ndarray, bool]:
    """Append the ``keep`` rows (B,) bool; returns (tree, their node ids (B,) −1 where not added, overflowed).

    The arrays are updated in place (the tree's slots are preallocated); rows past the capacity are dropped.
    """
    keep = np.asarray(keep, bool)
    rows = np.nonzero(keep)[0]
    room = tree.capacity - tree.size
    overflow = len(rows) > room
    rows = rows[:room]
    ids = np.full(len(keep), -1, np.int64)
    new = np.arange(tree.size, tree.size + len(rows))
    ids[rows] = new
    tree.states[new] = np.asarray(states)[rows]
    tree.parent[new] = np.asarray(parents)[rows]
    tree.control[new] = np.asarray(controls)[rows]
    tree.features[new] = np.asarray(features)[rows]
    tree.depth[new] = tree.depth[np.asarray(parents)[rows]] + 1
    tree.goal_dist[new] = np.asarray(goal_dist)[rows]
    return tree._replace(size=tree.size + len(rows)), ids, bool(overflow)


def path(tree: Tree, node: int) -> tuple[np.ndarray, np.ndarray]:
    """(controls (T, 4), states (T+1, nx)) from the root to ``node``."""
    chain = []
    n = int(node)
    while n >= 0:
        chain.append(n)
        n = int(tree.parent[n])
    chain.reverse()
    return tree.control[chain[1:]].copy(), tree.states[chain].copy()


@functools.lru_cache(maxsize=None)
def _nearest_fn(metric: Metric):
    @jax.jit
    def nearest(feats, size, queries):
        d = metric.distance(queries[:, None, :], feats[None, :, :])           # (B, C)
        d = jnp.where(jnp.arange(feats.shape[0])[None, :] < size, d, jnp.inf)
        return jnp.argmin(d, axis=1)

    return nearest


def nearest(tree: Tree, queries, metric: Metric) -> np.ndarray:
    """(B,) id of the tree node nearest each query feature (B, 5) under ``metric`` (one JAX call)."""
    fn = _nearest_fn(dataclasses.replace(metric, slot=-1))   # the slot only shapes the features: one compile
    return np.asarray(fn(jnp.asarray(tree.features, jnp.float32), jnp.int32(tree.size), jnp.asarray(queries, jnp.float32)))


__all__ = ["Tree", "empty", "add", "path", "nearest"]
