"""Human input: high-level actions, who gives them (operators), and how they are checked."""

from ..optim.subgoal import ActionError, HighLevelAction, validate_action
from .operator import Answer, HelpRequest, Operator

__all__ = ["ActionError", "HighLevelAction", "validate_action", "Answer", "HelpRequest", "Operator"]
