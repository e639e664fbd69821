"""The high-level action now lives in `rtcjax.optim.subgoal` (the planner's layer, below `human`).

This name stays only for `optim/replan.py` and `console/state.py`, both being rewritten
on another branch; new code imports `rtcjax.optim.subgoal` (or `rtcjax.human`).
"""

from ..optim.subgoal import ActionError, HighLevelAction, validate_action

__all__ = ["ActionError", "HighLevelAction", "validate_action"]
