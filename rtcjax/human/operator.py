"""Who gives high-level actions: the `Operator` protocol.

A planner that needs help sends a `HelpRequest` (which robot, a snapshot of
its scene, why it asks, what happened to the last action) and awaits an
answer; the fleet keeps planning other robots meanwhile, so `ask` is a
coroutine. Operators: `SimulatedOperator` (experiments, tests; always
labelled simulated) and the browser console's operator (a person).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

from ..scene.spec import Scene
from ..optim.subgoal import HighLevelAction


@dataclass(frozen=True)
class HelpRequest:
    """robot: robot id; scene: its current scene (world poses); reason: "local-minimum" | "timeout" | "retry".

    plan: (n+1, 2) end-effector points of the robot's current best plan (m), for display.
    message: feedback on the previous action (e.g. "push of o3 failed"), or None.
    t_s, gain: what an allocator orders requests by — the robot's simulated time when it asked (s; None:
    unknown, e.g. a request made by hand) and its PGF bid (predicted gain of help, cost units; 0 otherwise).
    """

    robot: int
    scene: Scene
    reason: str = "local-minimum"
    plan: tuple = field(default_factory=tuple)
    message: str | None = None
    order: int = 0   # the problem's order id (a simulated operator seeds its answers for the problem with it)
    t_s: float | None = None
    gain: float = 0.0


SOURCES = ("person", "simulated", "heuristic")


@dataclass(frozen=True)
class Answer:
    """An operator's reply: the action, how long it took (s) and who gave it.

    ``response_s`` is simulated for a simulated operator and measured (wall
    time) for a person; ``source`` is one of `SOURCES`.
    """

    action: HighLevelAction
    response_s: float
    source: str

    def __post_init__(self):
        if self.source not in SOURCES:
            raise ValueError(f"source: expected one of {', '.join(SOURCES)}, got {self.source!r}")


@runtime_checkable
class Operator(Protocol):
    simulated: bool

    async def ask(self, request: HelpRequest) -> Answer:
        """Answer a help request with an action (the goal object = reach now)."""
        ...

    def report(self, robot: int, action: HighLevelAction, outcome: str) -> None:
        """Tell the operator what became of an action ("done", "failed: …")."""
        ...


__all__ = ["Answer", "HelpRequest", "Operator", "SOURCES"]
