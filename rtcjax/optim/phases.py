"""The phases a planning robot goes through, and the outcomes it can end in (one home for both).

    PLANNING ──feasible──► EXECUTING ──knot done──► PLANNING (re-check, replan)
       │  ▲                    │ push reached its target
       │  └──answer── WAITING  └──► BACKING_OFF ──► PLANNING (reach)
       └── stuck, asks ──┘     goal reached ──► DONE;  time limit, unstable ──► FAILED
"""

from __future__ import annotations

from enum import IntEnum


class Phase(IntEnum):
    PLANNING = 0
    EXECUTING = 1
    BACKING_OFF = 2
    WAITING = 3
    DONE = 4
    FAILED = 5

    @property
    def label(self) -> str:
        """The name people read (console, logs): "planning", "backing-off", …"""
        return self.name.lower().replace("_", "-")


PHASES = tuple(p.label for p in Phase)

# Why an order failed, and what each reason means (the warehouse report prints these).
FAILURE_MEANINGS = {
    "optimisation": "the iteration cap was reached without a feasible plan",
    "execution": "the order's time ran out while the robot executed a plan or after it had executed one (a plan "
                 "that did not reach the goal in the world, or a human input's push)",
    "timeout": "it ran out before any plan was executed",
    "unstable": "the world's simulation diverged",
}
FAILURES = (None, *FAILURE_MEANINGS)   # index 0: it did not fail

# Why a robot asks for help (index 0: it does not); "gain": PGF, the predicted gain of help beat the threshold;
# "sampled": or-hitl-sampled (φ_human data), help at a randomly drawn iteration; "early": or-hitl-early, once at
# a fixed iteration of the goal task.
REASONS = (None, "local-minimum", "timeout", "gain", "sampled", "early")

__all__ = ["Phase", "PHASES", "FAILURES", "FAILURE_MEANINGS", "REASONS"]
