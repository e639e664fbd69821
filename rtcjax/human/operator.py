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
    """

    robot: int
    scene: Scene
    reason: str = "local-minimum"
    plan: tuple = field(default_factory=tuple)
    message: str | None = None


@runtime_checkable
class Operator(Protocol):
    simulated: bool

    async def ask(self, request: HelpRequest) -> HighLevelAction:
        """Answer a help request with an action (the goal object = reach now)."""
        ...

    def report(self, robot: int, action: HighLevelAction, outcome: str) -> None:
        """Tell the operator what became of an action ("done", "failed: …")."""
        ...


__all__ = ["HelpRequest", "Operator"]
