"""Fleets at the edge: robots with their Worlds, operators and clocks, driven by the pure planning step.

`solve_fleet` plans and executes R scenes as one fleet (one batched call per
iteration); `solve` does one scene.
"""

from .solve import SolveResult, order_id, solve, solve_fleet

__all__ = ["SolveResult", "order_id", "solve", "solve_fleet"]
