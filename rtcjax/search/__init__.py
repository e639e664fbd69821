"""rtcjax.search: the thesis's chapter-3 planners as batched-propagation tree search.

`space` (state, propagator, validity), `problem` (the OMPL split as values), `tree`, `expand`
(the shared search loop), `rrt`, `kpiece`, `grtc` (Algorithm 1, its action sources, the
unguided baselines), `namo`. The names ``rtc solve --planner`` takes: `SEARCH_PLANNERS`; of them,
the ones that run GRTC's loop (Algorithm 1, the planners ``--try-reach`` changes): `GUIDED_PLANNERS`.
"""

SEARCH_PLANNERS = ("rrt", "kpiece", "grtc-heuristic", "grtc-hitl", "namo")
GUIDED_PLANNERS = ("grtc-heuristic", "grtc-hitl", "namo")

__all__ = ["SEARCH_PLANNERS", "GUIDED_PLANNERS"]
