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
from ..search import GUIDED_PLANNERS, SEARCH_PLANNERS
from ..search import grtc as G
from .solve import SolveResult, order_id


@dataclass
class SearchSolveResult(SolveResult):
    """A `SolveResult` (same fields) plus the search's counts: tree nodes and propagations summed over
    its searches, the searches run, the pushes that were planned and executed, the time spent
    producing high-level actions (s; the heuristic's wall time or the operator's response time),
    the low-level planner, how long each control is held (s), and for a simulated operator the failed
    pushes of one object after which it gives up on it (0: never; None: no simulated operator)."""

    tree_nodes: int = 0
    propagations: int = 0
    searches: int = 0
    successful_actions: int = 0
    guidance_time_s: float = 0.0
    low_level: str = "rrt"
    control_duration_s: float = 1.0
    force_limit: float | None = None
    try_reach_s: float = 0.0
    reach_s: float = 0.0
    operator_give_up: int | None = None
    restart: int = 0          # iterations: the reach search's Luby restart unit (0: one tree, as OMPL)


def search_config(planner: str, time_limit: float, cfg: G.GRTCConfig | None = None, low_level: str = "rrt",
                  force_limit: float | None = None, batch: int | None = None,
                  try_reach_s: float | None = None, reach_s: float | None = None,
                  restart: int | None = None) -> G.GRTCConfig:
    """The `GRTCConfig` ``rtc solve --planner planner`` runs with (see `solve_search`); ``try_reach_s`` and
    ``reach_s`` None keep ``cfg``'s (default 0: the thesis's Algorithm 1); ``restart`` (iterations) sets the reach
    search's restart unit, RRT's and KPIECE's (None: ``cfg``'s, RRT 24 and KPIECE 0; 0: one tree, as OMPL)."""
    base = {"t_overall": time_limit, "planner": {"kpiece": "kpiece", "rrt": "rrt"}.get(planner, low_level),
            "force_limit": force_limit}
    for name, value in (("try_reach_s", try_reach_s), ("reach_s", reach_s)):
        if value is not None:
            if not (value >= 0 and value < float("inf")):
                raise ValueError(f"{name} must be a non-negative number of seconds, got {value}")
            base[name] = float(value)
    cfg = cfg or G.GRTCConfig()
    if restart is not None:   # RRTConfig and KPIECEConfig refuse a bad value (`expand.check_restart`)
        base["reach"] = G.rrt.RRTConfig(**{**cfg.reach.__dict__, "restart": restart})
        base["kpiece"] = G.kpiece.KPIECEConfig(**{**cfg.kpiece.__dict__, "restart": restart})
    cfg = G.GRTCConfig(**{**cfg.__dict__, **base})
    return G.scaled(cfg, batch) if batch is not None else cfg


def search_runner(scene: Scene, cfg: G.GRTCConfig, seed: int = 0, backend: str = "native", world_noise: float = 0.0,
                  log: Callable[[str], None] | None = None, world_real: str = "planar", mismatch=None) -> G.Runner:
    """The `grtc.Runner` of one ``rtc solve`` run: search key fold_in(key(seed), order id), world seeded (seed, order id)."""
    order = order_id(scene)
    key = jax.random.fold_in(jax.random.key(seed), order)
    return G.Runner(scene, cfg, key, backend=backend, world_noise=world_noise, seed=[seed, order], log=log,
                    world_real=world_real, mismatch=mismatch)


def search_result(out: G.Outcome, planner: str, cfg: G.GRTCConfig, backend: str, seed: int, world_noise: float,
                  operator: str | None, force_limit: float | None = None,
                  operator_give_up: int | None = None) -> SearchSolveResult:
    """The `SearchSolveResult` of an `Outcome`; ``operator``: the action source's label (None: no source).
    ``total_time_s`` = planning + guidance + waiting for the operator (``queued_time_s``) + execution."""
    human = out.guidance_time_s if operator not in (None, "heuristic") else 0.0
    return SearchSolveResult(
        success=out.success, failure=out.failure, planning_time_s=out.planning_time_s,
        execution_time_s=out.execution_time_s,
        total_time_s=out.planning_time_s + out.guidance_time_s + out.waiting_time_s + out.execution_time_s,
        iterations=out.iterations, replanning_iterations=0, restarts=0, cost={}, controls=list(out.controls),
        planner=planner, backend=backend, seed=seed, world_noise=world_noise, human_time_s=human,
        queued_time_s=out.waiting_time_s,
        human_inputs=out.actions, failed_inputs=out.failed_actions, operator=operator,
        robot_poses=out.robot_poses, object_poses=out.object_poses, openings=out.openings,
        tree_nodes=out.tree_nodes, propagations=out.propagations, searches=out.searches,
        successful_actions=out.successful_actions, guidance_time_s=out.guidance_time_s, low_level=cfg.planner,
        control_duration_s=float(out.control_duration_s), force_limit=force_limit,
        try_reach_s=cfg.try_reach_s if planner in GUIDED_PLANNERS else 0.0,
        reach_s=cfg.reach_s if planner in GUIDED_PLANNERS and cfg.try_reach_s > 0 else 0.0, operator_give_up=operator_give_up,
        restart=cfg.kpiece.restart if cfg.planner == "kpiece" else cfg.reach.restart,
    )


def solve_search(scene: Scene, planner: str, time_limit: float = 300.0, seed: int = 0, backend: str = "native",
                 operator=None, world_noise: float = 0.0, cfg: G.GRTCConfig | None = None, low_level: str = "rrt",
                 log: Callable[[str], None] | None = None, world_real: str = "planar", mismatch=None,
                 force_limit: float | None = None, batch: int | None = None,
                 try_reach_s: float | None = None, reach_s: float | None = None,
                 restart: int | None = None) -> SearchSolveResult:
    """Plan and execute ``scene`` with the tree-search ``planner`` (see `SEARCH_PLANNERS`).

    ``operator`` answers ``grtc-hitl`` (a `SimulatedOperator` or a person's `Operator`);
    ``low_level``: the GRTC planners' searches, rrt (thesis) or kpiece; ``force_limit`` (N): chapter 4's
    contact-force limit as a further validity test (off in the thesis's chapter 3; report such runs apart);
    ``batch``: nodes each search expands an iteration (`grtc.scaled`; None: the CPU defaults);
    ``try_reach_s``: the GRTC planners first plan the reach alone for this long whenever the state is
    new and ask only when it fails (`GRTCConfig.try_reach_s`; None: ``cfg``'s, 0 by default); ``reach_s``:
    with it, a reach the source names is planned for at most this long before the next action is asked for
    (`GRTCConfig.reach_s`; None: ``cfg``'s, 0 by default: until the time limit); ``restart``: the reach
    search's restart unit in iterations (`search_config`; None: ``cfg``'s).
    """
    from ..dynamics.rollout import default_backend

    if planner not in SEARCH_PLANNERS:
        raise ValueError(f"unknown search planner {planner!r}; choose one of {', '.join(SEARCH_PLANNERS)}")
    if planner == "grtc-hitl" and operator is None:
        raise ValueError("planner grtc-hitl needs an operator")
    backend = default_backend() if backend == "auto" else backend
    order = order_id(scene)
    cfg = search_config(planner, time_limit, cfg, low_level, force_limit, batch, try_reach_s, reach_s, restart)
    run = search_runner(scene, cfg, seed, backend, world_noise, log, world_real, mismatch)
    source = None
    if planner in ("rrt", "kpiece"):
        out = run.reach()
    elif planner in ("grtc-heuristic", "grtc-hitl"):
        if planner == "grtc-heuristic":
            source = G.HeuristicSource(np.random.default_rng([seed, order, 7919]), backend="native")
        else:
            source = G.OperatorSource(operator, order=order)
        out = G.drive(G.grtc_steps(run, lambda a, outcome: G._report(source, a, outcome)),
                      lambda ask: G.Reply(*source.next(ask.scene, ask.x, ask.message)))
    else:
        from ..search.namo import NamoSource

        source = NamoSource(np.random.default_rng([seed, order, 7919]))
        out = G.drive(G.grtc_steps(run), lambda ask: G.Reply(*source.next(ask.scene, ask.x, ask.message)))
        source = None   # NAMO's plans are the planner's own: no guidance source is reported
    give_up = None
    if planner == "grtc-hitl" and getattr(operator, "simulated", False):
        give_up = getattr(operator, "give_up", None) or 0
    return search_result(out, planner, cfg, backend, seed, world_noise, None if source is None else source.label,
                         force_limit, give_up)


__all__ = ["SEARCH_PLANNERS", "SearchSolveResult", "search_config", "search_runner", "search_result", "solve_search"]
