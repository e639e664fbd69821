"""The planners, as policy values in one registry (in the style of mujoco_playground's ``load``).

A planner is one `PlannerConfig` (hyper-parameters, validated) whose name
picks a `Policy`: whether it replans online, when it asks for help, who
answers, and whether it restarts at repeated local minima. Every caller (the
CLI, experiments, tests, the fleet) builds planners with `load`.

  ``autonomous``         optimise until feasible, execute the first control,
                         drop it, pad with a goal-directed control, re-check
                         the rest on the observed state, re-optimise if needed.
  ``ol-autonomous``      optimise until feasible, execute the whole trajectory,
                         re-optimise (from a fresh reach) only at its end.
  ``or-hitl-adaptive``   online; at a local minimum ask the operator for a
                         high-level action (thesis OR-HITL Adaptive).
  ``or-hitl-fixed``      online; ask after ``help_after`` s of planning
                         without success (Fixed z).
  ``adaptive-heuristic`` as Adaptive, the straight-line heuristic answering.
  ``or-hitl-sampled``    as Adaptive, and besides at every iteration with probability
                         ``sample_help`` (the φ_human training data of ch. 5: help at
                         sampled iterations, not only at local minima).
  ``or-hitl-early``      as Adaptive, and besides once, at iteration ``help_at`` of the
                         goal task of an order with no help yet (beyond the thesis: how
                         much an early help is worth, whatever decides to ask; PGF's
                         mean first request came at iteration 6 in the thesis).
  ``pgf``                the Predictive Guided Framework (thesis ch. 5): every
                         iteration each planning robot's predicted gain of help
                         (φ_auto − φ_human, one batched call) is its bid; it asks
                         when the gain exceeds ``bid_threshold`` or at a local
                         minimum; a bid opens (or joins) a ``bid_window`` s window in
                         simulated time whose highest bid wins the operator; the
                         others plan on (`rtcjax.fleet.bidding`). With ``gate_minima``
                         (beyond the thesis) a robot reaching for the goal bids at a
                         local minimum only when its gain exceeds the threshold too, and
                         otherwise restarts as ``autonomous`` does: the predictor also
                         decides when help is *not* worth the operator's time.

Beyond the thesis's protocol, ``plan_while_queued`` (any planner that asks):
a robot whose request waits for a busy operator (or in a PGF bidding window)
keeps optimising as ``autonomous`` does, restarts included, and withdraws its
request when it finds a feasible plan first; the operator's answer, once
taken, is the only time it stands still. The queue then costs an order
nothing but the help it may come too late to give.
"""

from __future__ import annotations

from dataclasses import MISSING, dataclass, field, fields, replace
from typing import Callable

import numpy as np

from ..scene.controls import N_KNOTS
from . import costs as C
from .stall import StallConfig
from .trajopt import OptConfig


@dataclass(frozen=True)
class Policy:
    """What distinguishes the planners: replanning, asking, answering, restarting."""

    online: bool = True            # replan after every executed knot (False: execute whole plans)
    ask: str | None = None         # None | "local-minimum" | "timeout" | "gain" | "sampled" | "early": when to ask
    answerer: str | None = None    # None | "operator" | "heuristic": who answers
    restarts: bool = True          # restart after repeated local minima (how: PlannerConfig.restart_*)


@dataclass(frozen=True)
class PlannerConfig:
    planner: str = "autonomous"
    time_limit: float = 180.0          # s, planning (wall) + human + execution (simulated)
    max_iterations: int | None = None  # optimiser iterations before failure = "optimisation"
    cost: C.CostConfig = field(default_factory=C.CostConfig)
    opt: OptConfig = field(default_factory=OptConfig)
    stall: StallConfig = field(default_factory=StallConfig)
    restart_scale: float = 3.0         # noise multiple for a restart after a local minimum
    restart_patience: int = 4          # local minima in a row before a restart
    restart_growth: float = 1.0        # the order's i-th restart (i = 0, 1, …) perturbs with restart_scale ×
                                       # restart_growth**i, at most restart_scale_max (1: a constant multiple)
    restart_scale_max: float = 12.0    # cap of a growing restart's noise multiple
    restart_fresh_every: int = 1       # every m-th restart of an order starts from the task's straight-line
                                       # trajectory from the robot's current state (perturbed as a restart), the
                                       # others from the best so far (0: always the best, as before Session 44;
                                       # the thesis has no restarts). benchmarks/cpu_restarts.md: 1 fails least
    help_after: float = 20.0           # s of planning without success before or-hitl-fixed asks (Fixed z)
    ask_min_iterations: int = 10       # Adaptive: iterations of the current phase before a local minimum may ask
    n_knots: int = N_KNOTS             # knots per trajectory (0.375 s each: 3 s)
    bid_threshold: float = 1.0         # PGF: a robot bids for help when its predicted gain exceeds this (cost units)
    bid_window: float = 2.0            # PGF: s (simulated) a bidding window stays open after its first bid (thesis: 2 s)
    sample_help: float = 0.1           # or-hitl-sampled: probability of asking at each iteration
    help_at: int = 6                   # or-hitl-early: the goal-task iteration of the one early request (≥ 1)
    gate_minima: bool = False          # pgf: at a local minimum (goal task) bid only above bid_threshold, else restart
    plan_while_queued: bool = False    # a robot that asked plans on (as autonomous, restarts too) until an operator
                                       # takes its request; a feasible plan found meanwhile withdraws the request
    max_help: int | None = None        # human inputs an order may get (None: no cap, as the thesis); once it has them the
                                       # robot asks no more: it restarts at local minima as autonomous does and drops
                                       # a push it is stuck on for its goal (beyond the thesis; Session 41)

    def __post_init__(self):
        if self.planner not in PLANNERS:
            raise ValueError(f"unknown planner {self.planner!r}; choose one of {', '.join(PLANNERS)}")
        if not (self.time_limit > 0 and np.isfinite(self.time_limit)):
            raise ValueError(f"time limit must be a positive number of seconds, got {self.time_limit}")
        if self.max_iterations is not None and self.max_iterations < 0:
            raise ValueError(f"max_iterations must be non-negative, got {self.max_iterations}")
        if not (self.bid_window >= 0 and np.isfinite(self.bid_window)):
            raise ValueError(f"bid_window must be a non-negative number of seconds, got {self.bid_window}")
        if not 0.0 <= self.sample_help <= 1.0:
            raise ValueError(f"sample_help must be a probability in [0, 1], got {self.sample_help}")
        if self.max_help is not None and (isinstance(self.max_help, bool) or not isinstance(self.max_help, int)
                                          or self.max_help < 0):
            raise ValueError(f"max_help must be a whole number of human inputs ≥ 0 or None, got {self.max_help!r}")
        if not (self.restart_growth >= 1.0 and np.isfinite(self.restart_growth)):
            raise ValueError(f"restart_growth must be a finite factor ≥ 1, got {self.restart_growth}")
        if not (self.restart_scale_max >= self.restart_scale and np.isfinite(self.restart_scale_max)):
            raise ValueError(f"restart_scale_max must be finite and ≥ restart_scale ({self.restart_scale}), "
                             f"got {self.restart_scale_max}")
        if isinstance(self.restart_fresh_every, bool) or not isinstance(self.restart_fresh_every, int) \
                or self.restart_fresh_every < 0:
            raise ValueError(f"restart_fresh_every must be a whole number ≥ 0 (0: never), got {self.restart_fresh_every!r}")
        if self.help_at < 1:
            raise ValueError(f"help_at must be an iteration ≥ 1, got {self.help_at}")
        if self.n_knots < 2:   # a push's first knots reach the pre-push pose, the rest push (initial.push)
            raise ValueError(f"n_knots must be at least 2 (a push needs a knot to its pre-push pose and one to push), "
                             f"got {self.n_knots}")

    @property
    def policy(self) -> Policy:
        return PLANNERS[self.planner][0](self)


def _policy(**kw) -> Callable[[PlannerConfig], Policy]:
    return lambda cfg: Policy(**kw)


# name -> (policy factory, default config overrides)
PLANNERS: dict[str, tuple[Callable[[PlannerConfig], Policy], dict]] = {
    "autonomous": (_policy(), {}),
    "ol-autonomous": (_policy(online=False), {}),
    "or-hitl-adaptive": (_policy(ask="local-minimum", answerer="operator", restarts=False), {}),
    "or-hitl-fixed": (_policy(ask="timeout", answerer="operator", restarts=False), {}),
    "adaptive-heuristic": (_policy(ask="local-minimum", answerer="heuristic", restarts=False), {}),
    # thesis ch. 5's φ_human data: help at sampled iterations (and at local minima, as Adaptive)
    "or-hitl-sampled": (_policy(ask="sampled", answerer="operator", restarts=False), {}),
    # beyond the thesis: one early request at iteration help_at (and at local minima, as Adaptive)
    "or-hitl-early": (_policy(ask="early", answerer="operator", restarts=False), {}),
    # thesis ch. 5: bid when φ_auto − φ_human > threshold, or at a local minimum; needs a predictor (Fleet.gain)
    # (gate_minima: a local minimum bids only above the threshold too, and restarts otherwise)
    "pgf": (lambda cfg: Policy(ask="gain", answerer="operator", restarts=cfg.gate_minima), {}),
}


def default_config(name: str) -> PlannerConfig:
    """The registered default configuration of planner ``name``."""
    if name not in PLANNERS:
        raise ValueError(f"unknown planner {name!r}; choose one of {', '.join(PLANNERS)}")
    return PlannerConfig(planner=name, **PLANNERS[name][1])


def load(name: str, overrides: dict | None = None) -> PlannerConfig:
    """Planner ``name`` with ``overrides`` of its default config (unknown keys are an error)."""
    cfg = default_config(name)
    overrides = dict(overrides or {})
    known = {f.name for f in fields(PlannerConfig)} - {"planner"}
    bad = sorted(set(overrides) - known)
    if bad:
        raise ValueError(f"planner {name}: unknown setting {bad[0]!r}; known: {', '.join(sorted(known))}")
    return replace(cfg, **overrides)


def parse_settings(pairs) -> dict:
    """``["key=value", …]`` → overrides for `load`: each value read as its `PlannerConfig` field's type
    (int, float, bool: true/false, None: none); an unknown key, a nested setting or a bad value is a ValueError."""
    types = {f.name: type(f.default) for f in fields(PlannerConfig)
             if f.name != "planner" and f.default is not MISSING}   # not the nested cost, opt, stall configs
    out: dict = {}
    for pair in pairs or ():
        key, eq, val = str(pair).partition("=")
        key, val = key.strip(), val.strip()
        if not eq or not key:
            raise ValueError(f"planner setting {pair!r} is not KEY=VALUE")
        if key not in types:
            raise ValueError(f"unknown planner setting {key!r}; known: {', '.join(sorted(types))}")
        kind = types[key]
        try:
            if val.lower() == "none":
                v = None
            elif kind is bool:
                if val.lower() not in ("true", "false"):
                    raise ValueError
                v = val.lower() == "true"
            elif kind is int or (kind is type(None) and val.lstrip("-").isdigit()):
                v = int(val)
            else:
                v = float(val)
        except ValueError:
            raise ValueError(f"planner setting {key}: {val!r} is not a {kind.__name__}") from None
        out[key] = v
    return out


__all__ = ["Policy", "PlannerConfig", "PLANNERS", "default_config", "load", "parse_settings"]
