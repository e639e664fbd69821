"""The tree-search planners of thesis chapter 3 behind ``rtc solve``: ``rrt``, ``kpiece``,
``grtc-heuristic``, ``grtc-hitl`` (and ``namo``), each planned and executed in a `World` and
reported as a `SolveResult` with the search's own counts added (`SearchSolveResult`).

Reproducibility: the search key is the seed's key folded with the scene's order id
(`order_id`), the world noise and the heuristic are seeded with (seed, order id), as for the
trajectory-optimisation planners.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import jax
import numpy as np

from ..scene.spec import Scene
from ..search import SEARCH_PLANNERS
from ..search import grtc as G
from .solve import SolveResult, order_id


@dataclass
class SearchSolveResult(SolveResult):
    """A `SolveResult` (same fields) plus the search's counts: tree nodes and propagations summed over
    its searches, the searches run, the pushes that were planned and executed, the time spent
    producing high-level actions (s; the heuristic's wall time or the operator's response time),
    the low-level planner, and how long each control is held (s)."""

    tree_nodes: int = 0
    propagations: int = 0
    searches: int = 0
    successful_actions: int = 0
    guidance_time_s: float = 0.0
    low_level: str = "rrt"
    control_duration_s: float = 1.0
    force_limit: float | None = None


def solve_search(scene: Scene, planner: str, time_limit: float = 300.0, seed: int = 0, backend: str = "native",
                 operator=None, world_noise: float = 0.0, cfg: G.GRTCConfig | None = None, low_level: str = "rrt",
                 log: Callable[[str], None] | None = None, world_real: str = "planar", mismatch=None,
                 force_limit: float | None = None, batch: int | None = None) -> SearchSolveResult:
    """Plan and execute ``scene`` with the tree-search ``planner`` (see `SEARCH_PLANNERS`).

    ``operator`` answers ``grtc-hitl`` (a `SimulatedOperator` or a person's `Operator`);
    ``low_level``: the GRTC planners' searches, rrt (thesis) or kpiece; ``force_limit`` (N): chapter 4's
    contact-force limit as a further validity test (off in the thesis's chapter 3; report such runs apart);
    ``batch``: nodes each search expands an iteration (`grtc.scaled`; None: the CPU defaults).
    """
    from ..dynamics.rollout import default_backend

    if planner not in SEARCH_PLANNERS:
        raise ValueError(f"unknown search planner {planner!r}; choose one of {', '.join(SEARCH_PLANNERS)}")
    if planner == "grtc-hitl" and operator is None:
        raise ValueError("planner grtc-hitl needs an operator")
    backend = default_backend() if backend == "auto" else backend
    order = order_id(scene)
    base = {"t_overall": time_limit, "planner": {"kpiece": "kpiece", "rrt": "rrt"}.get(planner, low_level),
            "force_limit": force_limit}
    cfg = G.GRTCConfig(**{**(cfg or G.GRTCConfig()).__dict__, **base})
    if batch is not None:
        cfg = G.scaled(cfg, batch)
    key = jax.random.fold_in(jax.random.key(seed), order)
    kw = dict(backend=backend, world_noise=world_noise, seed=[seed, order], log=log, world_real=world_real, mismatch=mismatch)
    source = None
    if planner in ("rrt", "kpiece"):
        out = G.solve_unguided(scene, cfg, key, **kw)
    elif planner == "grtc-heuristic":
        source = G.HeuristicSource(np.random.default_rng([seed, order, 7919]), backend="native")
        out = G.solve_grtc(scene, source, cfg, key, **kw)
    elif planner == "grtc-hitl":
        source = G.OperatorSource(operator, order=order)
        out = G.solve_grtc(scene, source, cfg, key, **kw)
    else:
        from ..search.namo import solve_namo

        out = solve_namo(scene, cfg, key, rng=np.random.default_rng([seed, order, 7919]), **kw)
    human = out.guidance_time_s if source is not None and source.label != "heuristic" else 0.0
    return SearchSolveResult(
        success=out.success, failure=out.failure, planning_time_s=out.planning_time_s,
        execution_time_s=out.execution_time_s, total_time_s=out.planning_time_s + out.guidance_time_s + out.execution_time_s,
        iterations=out.iterations, replanning_iterations=0, restarts=0, cost={}, controls=list(out.controls),
        planner=planner, backend=backend, seed=seed, world_noise=world_noise, human_time_s=human,
        human_inputs=out.actions, failed_inputs=out.failed_actions, operator=None if source is None else source.label,
        robot_poses=out.robot_poses, object_poses=out.object_poses, openings=out.openings,
        tree_nodes=out.tree_nodes, propagations=out.propagations, searches=out.searches,
        successful_actions=out.successful_actions, guidance_time_s=out.guidance_time_s, low_level=cfg.planner,
        control_duration_s=float(out.control_duration_s), force_limit=force_limit,
    )


__all__ = ["SEARCH_PLANNERS", "SearchSolveResult", "solve_search"]
