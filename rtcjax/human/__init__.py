"""Human input: high-level actions, who gives them (operators), and how they are checked."""

from ..optim.subgoal import ActionError, HighLevelAction, validate_action
from .operator import HelpRequest, Operator

__all__ = ["ActionError", "HighLevelAction", "validate_action", "HelpRequest", "Operator"]
