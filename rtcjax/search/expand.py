"""What every batched tree search shares: one expansion step (B nodes, one propagation call), the
search loop with its termination, and the `SearchResult`.

A planner is a `select` hook: ``select(key, tree, it) -> (parents (B,) node ids, targets (B, 5)
features or None, directed (bool))``; `search` owns the propagation, the tree, the goal test and
the clock (as hydrax's base class owns the rollout). ``directed`` expansions draw ``m`` controls
per node and keep the valid result nearest its target (OMPL's directed control sampler); the
others draw one uniform control.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import jax
import numpy as np

from . import tree as T
from .problem import ControlSampler, DirectedControlSampler, Problem, Status, Termination

# Why a search failed (None: it did not)
FAILURES = (None, "time", "tree-full", "iterations", "start-invalid")


@dataclass
class SearchResult:
    """The outcome of one search. controls (T, 4) and states (T+1, nx) along the solution (the best
    node's path on failure: ``goal_distance`` says how far it got); times are wall seconds."""

    solved: bool
    failure: str | None
    controls: np.ndarray
    states: np.ndarray
    tree_size: int
    propagations: int
    iterations: int
    planning_time_s: float
    goal_distance: float
    planner: str = ""
    tree: T.Tree | None = field(default=None, repr=False)
    restarts: int = 0          # fresh trees started after the first (``restart``); tree_size is the last one's
    last_tree: int = 1         # the schedule index j of the last tree (``first_tree`` + restarts)

    def summary(self) -> dict:
        return {"solved": self.solved, "failure": self.failure, "tree_size": self.tree_size, "propagations": self.propagations,
                "iterations": self.iterations, "planning_time_s": self.planning_time_s, "goal_distance": self.goal_distance,
                "solution_length": int(len(self.controls)), "restarts": self.restarts}


class Expansion:
    """The outcome of one `expand`: ids (B,) new node per row (−1: none), progress (B,) bool the new
    node is nearer the goal than its parent, solved node id or −1, overflowed."""

    def __init__(self, ids, progress, solved_node, overflow):
        self.ids, self.progress, self.solved_node, self.overflow = ids, progress, solved_node, overflow


def expand(problem: Problem, tree: T.Tree, key, parents, targets=None, m: int = 1) -> tuple[T.Tree, Expansion]:
    """Expand ``parents`` (B,) with one propagation call of B·m (state, control) pairs.

    targets (B, 5) features: keep, per row, the valid outcome of m random controls nearest its
    target; without targets m is 1 (a uniform control). Valid outcomes join the tree.
    """
    parents = np.asarray(parents, np.int64)
    B = len(parents)
    m = m if targets is not None else 1
    if targets is not None:
        u = DirectedControlSampler(problem.controls, m).candidates(key, B, tree.features[parents], targets,
                                                                   problem.propagator.duration)   # (B, m, 4)
    else:
        u = ControlSampler(problem.controls).sample(key, B)[:, None]
    x = np.repeat(tree.states[parents], m, axis=0)
    out = problem.propagator(x, u.reshape(B * m, 4))
    feats = problem.metric.features(problem.bm, out.states).reshape(B, m, -1)
    valid = out.valid.reshape(B, m)
    # the goal test and distance of every outcome, once: all B·m propagations are at hand
    gd_all = np.asarray(problem.goal.distance(out.robot, out.objects)).reshape(B, m)
    sat_all = np.asarray(problem.goal.satisfied(out.robot, out.objects)).reshape(B, m)
    if targets is not None and m > 1:
        d = np.asarray(problem.metric.distance(feats, np.asarray(targets)[:, None, :], np))
        best = DirectedControlSampler.pick(d, valid)
        # a candidate that lands in the goal region wins its row, whatever its target (OMPL's directed
        # sampler tests only the one it keeps)
        goal_hit = sat_all & valid
        hit_rows = goal_hit.any(axis=1)
        best = np.where(hit_rows, np.argmin(np.where(goal_hit, gd_all, np.inf), axis=1), best)
    else:
        best = np.zeros(B, np.int64)
    rows = np.arange(B)
    pick = rows * m + best
    keep = valid[rows, best]
    gd = gd_all[rows, best]
    tree, ids, overflow = T.add(tree, out.states[pick], parents, u.reshape(B * m, 4)[pick], feats[rows, best], gd, keep)
    sat = sat_all[rows, best] & (ids >= 0)
    solved_node = int(ids[np.nonzero(sat)[0][np.argmin(gd[sat])]]) if sat.any() else -1
    progress = (ids >= 0) & (gd < tree.goal_dist[parents])
    return tree, Expansion(ids, progress, solved_node, overflow)


def check_restart(restart, who: str = "search") -> None:
    """Refuse a restart unit that is not a whole number of iterations ≥ 0 (0: one tree)."""
    if isinstance(restart, bool) or not isinstance(restart, int) or restart < 0:
        raise ValueError(f"{who}: restart must be a whole number of iterations ≥ 0 (0: never), got {restart!r}")


def luby(i: int) -> int:
    """The ``i``-th term (i ≥ 1) of Luby, Sinclair and Zuckerman's universal restart sequence
    1, 1, 2, 1, 1, 2, 4, 1, 1, 2, 1, 1, 2, 4, 8, … (within a log factor of the best fixed restart
    length for any run-time distribution, unknown in advance)."""
    if i < 1:
        raise ValueError(f"luby: i must be at least 1, got {i}")
    while True:
        k = 1
        while (1 << k) - 1 < i:
            k += 1
        if i == (1 << k) - 1:
            return 1 << (k - 1)
        i -= (1 << (k - 1)) - 1


def search(problem: Problem, select: Callable, capacity: int, key, term: Termination, m: int = 1, planner: str = "",
           on_expand: Callable | None = None, warm_up: bool = True, restart: int = 0,
           on_restart: Callable | None = None, first_tree: int = 1) -> SearchResult:
    """Run a batched tree search until ``term`` or a solution; see the module doc for ``select``.

    ``on_expand(tree, parents, expansion)`` lets a planner keep its own statistics (KPIECE's cells).
    ``warm_up``: run one uncounted iteration on a scratch tree first (compiles; its propagations
    are not counted and its time is not planning time).
    ``restart`` > 0: the j-th tree grows for at most ``restart`` · luby(j) iterations (or until it is full),
    then the search starts a fresh tree from the start state (``on_restart()`` resets a planner's own
    statistics); ``term`` reads the whole search's time and iterations. A kinodynamic tree that has not
    found the goal in its first few dozen iterations seldom does: of 100 RRT reaches (B 16, m 4) from the
    start of ch3 scenes 0–9, 73 were solved within 19 iterations (median 13) and 5 not in 400, so restarts
    cut the long tail (resampled from those runs, Luby ×24 needs 24 iterations on average against 175).
    0: one tree (OMPL), whose filling ends the search ("tree-full").
    ``first_tree``: the schedule index j of the first tree (default 1). A search asked again for the same
    problem after one that ended unsolved may pass that one's ``last_tree`` to go on with the schedule where it
    stopped (a fresh tree of the interrupted tree's length), instead of from its short first trees again.
    """
    prop = problem.propagator
    r0, o0 = problem.robot_objects(problem.start)
    root_gd = float(problem.goal.distance(r0[None], o0[None])[0])
    check_restart(restart)
    if isinstance(first_tree, bool) or not isinstance(first_tree, int) or first_tree < 1:
        raise ValueError(f"search: first_tree must be a whole number ≥ 1, got {first_tree!r}")
    j1 = first_tree

    def fresh():
        return T.empty(capacity, problem.start, problem.metric.features(problem.bm, problem.start), root_gd)

    if warm_up:   # one throwaway iteration compiles the JAX parts of this shape before the clock starts
        n_warm = prop.count
        k_sel, k_exp = jax.random.split(jax.random.key(0))
        parents, targets, directed = select(k_sel, fresh(), 0)
        expand(problem, fresh(), k_exp, parents, targets if directed else None, m)
        prop.count = n_warm
    n0 = prop.count
    t0 = problem.clock()
    tree = fresh()
    if not prop.check(problem.start[None])[0]:
        return _result(problem, tree, -1, "start-invalid", 0, t0, n0, planner, j=j1, j1=j1)
    if problem.goal.satisfied(r0[None], o0[None])[0]:
        return _result(problem, tree, 0, None, 0, t0, n0, planner, j=j1, j1=j1)
    it, j, tree_it, best = 0, j1, 0, None   # best: (goal distance, controls, states) of the trees dropped so far
    while True:
        st = Status(problem.clock() - t0, False, it)
        if term(st):
            failure = "iterations" if _iter_only(term, st) else "time"
            return _result(problem, tree, -1, failure, it, t0, n0, planner, best, j, j1)
        key, k_sel, k_exp = jax.random.split(key, 3)
        parents, targets, directed = select(k_sel, tree, tree_it)
        tree, ex = expand(problem, tree, k_exp, parents, targets if directed else None, m)
        it += 1
        tree_it += 1
        if on_expand is not None:
            on_expand(tree, np.asarray(parents), ex)
        if ex.solved_node >= 0:
            return _result(problem, tree, ex.solved_node, None, it, t0, n0, planner, j=j, j1=j1)
        full = ex.overflow or tree.full
        if restart and (full or tree_it >= restart * luby(j)):
            node = int(np.argmin(tree.goal_dist[: tree.size]))
            if best is None or tree.goal_dist[node] < best[0]:
                best = (float(tree.goal_dist[node]), *T.path(tree, node))
            tree, tree_it, j = fresh(), 0, j + 1
            if on_restart is not None:
                on_restart()
        elif full:
            return _result(problem, tree, -1, "tree-full", it, t0, n0, planner, j=j, j1=j1)


def _iter_only(term: Termination, st: Status) -> bool:
    """True when ``term`` stops at ``st`` even with no time elapsed (an iteration cap, not the clock)."""
    return term(st._replace(elapsed_s=0.0))


def _result(problem: Problem, tree: T.Tree, node: int, failure, it: int, t0: float, n0: int, planner: str,
            best=None, j: int = 1, j1: int = 1) -> SearchResult:
    """The solution (or, unsolved, the path nearest the goal of this tree and the dropped ones ``best``);
    ``j``: the last tree's schedule index, ``j1``: the first's."""
    solved = node >= 0 and failure is None
    if not solved:
        node = int(np.argmin(tree.goal_dist[: tree.size]))
    controls, states = T.path(tree, node)
    gd = float(tree.goal_dist[node])
    if not solved and best is not None and best[0] < gd:
        gd, controls, states = best
    return SearchResult(solved, failure, controls, states, tree.size, problem.propagator.count - n0, it,
                        problem.clock() - t0, gd, planner, tree, j - j1, j)


__all__ = ["FAILURES", "SearchResult", "Expansion", "expand", "check_restart", "luby", "search"]
