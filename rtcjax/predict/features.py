"""Features and targets of the Predictive Guided Framework (thesis §5.4), from warehouse event logs.

Per robot, order and planner iteration i: x = [number of objects, (c_d, c_f, c_b) at
iterations i−2, i−1, i] (reach, contact-force and blocker cost of the best trajectory),
10 numbers; the target is the total cost ``horizon`` (10) iterations later:

* φ_auto — from iterations no human input touched (autonomous runs);
* φ_human — at iteration i where a human input was given (the iteration of a request an operator
  answered, `rtcjax.optim.requests`; a PGF bid that lost its window or a withdrawn request is none), the total
  cost ``horizon`` iterations after it.

Costs are those of the **goal task** (reaching the goal object; the thesis's c_d, c_f, c_b
of the RTC problem): the iterations a robot spends planning a human input's push (event
``task`` "push") carry the push task's own costs and are not on that scale, so features
come from goal-task iterations only, and the target is the goal task's total at its last
iteration at or before i + ``horizon`` — iterations spent pushing count as time in which
the goal cost did not move (a help whose push takes all 10 iterations gains nothing).
An order that succeeded before iteration i + ``horizon`` has the total of its last goal
iteration (its feasible plan) as the target: the optimisation ended there. Without this
the rows would keep only the problems still unsolved 10 iterations on, and a help that
solves a problem at once (what φ_human must learn) would never be seen. Logs written
before the ``task`` field existed: an iteration with a push cost or no reach cost is a push.

Rows are built per (run, order) in iteration order — the iteration number read from the
event, never the order lines happen to come in (the thesis's code fed its history
through a ring buffer out of order) — and carry the (run, order) group they came from,
so a split by group puts no problem in both training and validation.
"""

from __future__ import annotations

from typing import Collection, NamedTuple

import numpy as np

from ..optim.requests import final_attempts, request_endings

SCHEMA_VERSION = 1
HORIZON = 10
TERMS = ("reach", "force", "blocker")   # c_d, c_f, c_b
FEATURES = ("n_objects",) + tuple(f"{t}[i-{k}]" if k else f"{t}[i]" for k in (2, 1, 0) for t in TERMS)
NOW = slice(FEATURES.index("reach[i]"), FEATURES.index("blocker[i]") + 1)   # the columns c_d, c_f, c_b at i


class Dataset(NamedTuple):
    """x: (M, 10) features; y: (M,) total cost ``horizon`` iterations later; groups: (M,) problem ids."""

    x: np.ndarray
    y: np.ndarray
    groups: np.ndarray


def _goal(e: dict) -> bool:
    """Whether an iteration event planned the goal task (not a human input's push)."""
    task = e.get("task")
    return task == "goal" if task is not None else not (float(e["push"]) > 0 or float(e["reach"]) == 0)


def _series(events: list[dict], run: int):
    """({(run, order): {iteration: event}} of the goal-task iterations, {(run, order): last iteration of any task})."""
    out: dict[tuple[int, int], dict[int, dict]] = {}
    last: dict[tuple[int, int], int] = {}
    for e in events:
        if e["type"] == "iteration":
            key, i = (run, e["order"]), int(e["iteration"])
            last[key] = max(last.get(key, i), i)
            if _goal(e):
                out.setdefault(key, {})[i] = e
    return out, last


def _row(s: dict[int, dict], i: int) -> list[float]:
    return [float(s[i]["n_objects"])] + [float(s[j][t]) for j in (i - 2, i - 1, i) for t in TERMS]


def build(runs: list[list[dict]], horizon: int = HORIZON, human: bool = False, reasons: Collection[str] | None = None,
          stuck_only: bool = False) -> Dataset:
    """The φ_auto (``human=False``) or φ_human dataset of the event logs ``runs`` (one list of events a run).

    ``reasons``: φ_human from the helps of requests with these reasons only ("local-minimum", "sampled", …; None:
    all). ``stuck_only``: φ_auto rows only at the iterations where the planner found itself at a local minimum (the
    event's ``stuck``; it restarts there), the state in which OR-HITL asks, to set beside help given there."""
    xs, ys, gs = [], [], []
    for run, events in enumerate(runs):
        events = final_attempts(events)   # an order a resume restarted: its last attempt only
        series, seen = _series(events, run)
        solved = {(run, e["order"]) for e in events if e["type"] == "outcome" and e.get("success")}
        helped, asked = {}, {}   # helps given (requests an operator answered); requests not refused
        for e, end in request_endings(events):
            if end != "refused":
                asked.setdefault((run, e["order"]), []).append(int(e["iteration"]))
            if end == "answered" and (reasons is None or e.get("reason") in reasons):
                helped.setdefault((run, e["order"]), []).append(int(e["iteration"]))
        for key, s in series.items():
            gid = hash(key) & 0x7FFFFFFF
            marks, near = helped.get(key, []), asked.get(key, [])
            last, end = max(s), seen[key]

            def target(i):   # the goal total ``horizon`` iterations on; an order solved before then: its last total
                if key in solved and i + horizon > last:
                    return float(s[last]["total"])
                if end < i + horizon:   # the log stops before then (time ran out, or it failed)
                    return None
                return float(s[max(j for j in s if j <= i + horizon)]["total"])

            ok = lambda i: all(j in s for j in (i - 2, i - 1, i)) and target(i) is not None  # noqa: E731
            if human:
                points = [i for i in marks if ok(i)]
            else:   # autonomous stretches only: no request (unless refused) between i − 2 and i + horizon
                points = [i for i in sorted(s) if ok(i) and (s[i].get("stuck") or not stuck_only)
                          and not any(i - 2 <= m <= i + horizon for m in near)]
            for i in points:
                xs.append(_row(s, i))
                ys.append(target(i))
                gs.append(gid)
    if not xs:
        return Dataset(np.zeros((0, len(FEATURES))), np.zeros(0), np.zeros(0, np.int64))
    return Dataset(np.asarray(xs), np.asarray(ys), np.asarray(gs, np.int64))


def split(ds: Dataset, fraction: float = 0.2, seed: int = 0) -> tuple[Dataset, Dataset]:
    """(train, validation): ``fraction`` of the problems (groups), never rows of one problem on both sides."""
    groups = np.unique(ds.groups)
    rng = np.random.default_rng(seed)
    val = set(rng.choice(groups, size=max(1, int(round(fraction * len(groups)))), replace=False).tolist()) if len(groups) > 1 else set()
    m = np.isin(ds.groups, list(val))
    return Dataset(ds.x[~m], ds.y[~m], ds.groups[~m]), Dataset(ds.x[m], ds.y[m], ds.groups[m])


__all__ = ["SCHEMA_VERSION", "HORIZON", "TERMS", "FEATURES", "NOW", "Dataset", "build", "split"]
