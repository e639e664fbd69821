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

# Why an order failed (index 0: it did not). "optimisation": the iteration cap
# was reached without a feasible plan; "execution": the time ran out after part
# of a plan was executed; "timeout": before any; "unstable": the world's
# simulation diverged.
FAILURES = (None, "optimisation", "execution", "timeout", "unstable")

# Why a robot asks for help (index 0: it does not); "gain": PGF, the predicted gain of help beat the threshold;
# "sampled": or-hitl-sampled (φ_human data), help at a randomly drawn iteration.
REASONS = (None, "local-minimum", "timeout", "gain", "sampled")

__all__ = ["Phase", "PHASES", "FAILURES", "REASONS"]
