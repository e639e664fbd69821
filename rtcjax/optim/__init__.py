"""Costs, the stochastic trajectory optimiser, stall detection and online replanning (thesis ch. 4)."""
