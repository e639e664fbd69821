"""Batched kinodynamic RRT (OMPL's ``control::RRT``): every iteration samples B target states (goal
states with probability ``goal_bias``), finds each one's nearest tree node in one JAX call, and
extends all B nodes toward their targets in one propagation call (best of ``m`` random controls).

Thesis ch. 3 goal bias: 0.1 reaching, 0.5–0.6 pushing and approaching.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import numpy as np

from . import tree as T
from .expand import SearchResult, check_restart, search
from .problem import Problem, Termination


@dataclass(frozen=True)
class RRTConfig:
    batch: int = 64          # nodes expanded per iteration (B)
    m: int = 4               # random controls tried per node (directed control sampler); B·m per call
    capacity: int = 4096     # tree slots (C); a full tree is a failure
    goal_bias: float = 0.1   # share of targets drawn from the goal region
    restart: int = 0         # iterations: the j-th tree grows restart·luby(j) iterations, then a fresh one (0: one tree)

    def __post_init__(self):
        if self.batch < 1 or self.m < 1:
            raise ValueError(f"RRT: batch and m must be at least 1, got {self.batch}, {self.m}")
        if self.capacity < self.batch + 1:
            raise ValueError(f"RRT: capacity {self.capacity} must exceed the batch {self.batch}")
        if not 0.0 <= self.goal_bias <= 1.0:
            raise ValueError(f"RRT: goal_bias must be in [0, 1], got {self.goal_bias}")
        check_restart(self.restart, "RRT")


def selector(problem: Problem, cfg: RRTConfig):
    """The RRT `select` hook: (key, tree, it) -> (nearest nodes (B,), targets (B, 5), directed)."""
    r0, o0 = problem.robot_objects(problem.start)

    def select(key, tree: T.Tree, it: int):
        k_s, k_g, k_b = jax.random.split(key, 3)
        B = cfg.batch
        targets = problem.sampler.sample(k_s, B)
        goal = problem.goal.sample(k_g, B, r0, o0)
        use_goal = np.asarray(jax.random.uniform(k_b, (B,))) < cfg.goal_bias
        targets = np.where(use_goal[:, None], goal, targets)
        return T.nearest(tree, targets, problem.metric), targets, True

    return select


def plan(problem: Problem, cfg: RRTConfig, key, term: Termination, first_tree: int = 1) -> SearchResult:
    """Search until ``term`` or a solution; identical keys give identical trees (``first_tree``: `expand.search`)."""
    return search(problem, selector(problem, cfg), cfg.capacity, key, term, cfg.m, "rrt", restart=cfg.restart,
                  first_tree=first_tree)


__all__ = ["RRTConfig", "selector", "plan"]
