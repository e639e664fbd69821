"""The warehouse report: ``report.md`` and the pictures people look at first.

* ``timeline.png`` — the robots' phases over simulated time (planning,
  waiting for an operator, executing a knot; an order still running when
  the run stopped in a lighter colour), the operators' busy
  stretches below them, order boundaries as thin lines (the first 40
  robots and 10 operators of a larger fleet; the title says so);
* ``successes.png`` — cumulative fulfilled and failed orders over simulated time;
* ``times.png`` — histograms of each order's total, planning and human time.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..optim.phases import FAILURE_MEANINGS, FAILURES
from ..optim.requests import final_attempts
from ..scene.controls import KNOT_DT

COLOURS = {"planning": "#1f77b4", "unfinished": "#aec7e8", "waiting": "#ff7f0e", "executing": "#2ca02c"}
LABELS = {"unfinished": "planning, order unfinished when the run stopped"}   # the legend's words where not the key
UNDER = ("planning", "unfinished")   # drawn first, the other phases over them
THESIS_44 = {  # Table 4.4: 6 robots, 50 orders, one person, 180 s per order
    "or-hitl-adaptive": "37/50 successes, optimisation 94.7 ± 15.1 s, human 5.5 ± 1.0 s",
    "autonomous": "16/50 successes, optimisation 149.7 ± 15.9 s",
}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def phase_spans(events: list[dict], knot_s: float = KNOT_DT) -> dict[int, list[tuple[float, float, str]]]:
    """Per robot, (start s, end s, phase) stretches of simulated time.

    Executing: each logged knot (``knot_s`` long; a back-off knot too); waiting:
    from a request until its answer (queued + response), or until its bidding window
    closed for a refused PGF bid; planning: the rest of
    each order, from its start to its end; unfinished: an order the log has no outcome of, from its start to
    where its robot was when the run last stopped (``stopped``; the latest such event of the order). An order a
    resume restarted is drawn from its last attempt only (`final_attempts`).
    """
    events = final_attempts(events)
    spans: dict[int, list[tuple[float, float, str]]] = {}
    done = {e["order"] for e in events if e["type"] == "outcome"}
    stopped = {e["order"]: e for e in events if e["type"] == "stopped" and e["order"] not in done}
    for e in stopped.values():
        spans.setdefault(e["robot"], []).append((e["start_s"], e["t_s"], "unfinished"))
    for e in events:
        r = e.get("robot")
        if e["type"] == "knot":
            spans.setdefault(r, []).append((e["t_s"], e["t_s"] + knot_s, "executing"))
        elif e["type"] == "answer" and "t_s" in e:
            spans.setdefault(r, []).append((e["t_s"] - e["human_s"] - e["queued_s"], e["t_s"], "waiting"))
        elif e["type"] == "refused":   # PGF: a bid that waited for its window and lost
            spans.setdefault(r, []).append((e["close_s"] - e["waited_s"], e["close_s"], "waiting"))
        elif e["type"] == "outcome":
            spans.setdefault(r, []).append((e["start_s"], e["end_s"], "planning"))
    # planning underneath, the rest drawn over it
    return {r: sorted(v, key=lambda s: (s[2] not in UNDER, s[0])) for r, v in spans.items()}


MAX_ROBOT_ROWS = 40      # timeline.png draws at most this many robots ...
MAX_OPERATOR_ROWS = 10   # ... and operators (the lowest ids); its title says how many of how many


def timeline(events: list[dict], path: Path, operators: int, who: str = "simulated") -> tuple[list[int], int]:
    """Draw timeline.png; returns the robots it shows (ids) and how many operators (0 … n - 1)."""
    plt = _plt()
    spans = phase_spans(events)
    robots = sorted(spans)[:MAX_ROBOT_ROWS]
    n_robots = len(spans)
    shown_ops = min(operators, MAX_OPERATOR_ROWS)
    row = {r: i for i, r in enumerate(robots)}
    booked = [e for e in events if e["type"] == "operator" and e["operator"] < shown_ops]
    outs = [e for e in events if e["type"] == "outcome" and e["robot"] in row]
    rows = len(robots) + shown_ops
    fig, ax = plt.subplots(figsize=(10, 1.2 + 0.28 * rows))
    for r in robots:   # one collection per robot and phase: a fleet of thousands of knots draws in seconds
        for ph, colour in COLOURS.items():
            xs = [(a, b - a) for a, b, p in spans[r] if p == ph]
            if xs:
                ax.broken_barh(xs, (row[r] - 0.4, 0.8), facecolors=colour, linewidth=0)
    if outs:
        ax.vlines([e["end_s"] for e in outs], [row[e["robot"]] - 0.45 for e in outs],
                  [row[e["robot"]] + 0.45 for e in outs], colors=["k" if e["success"] else "#d62728" for e in outs],
                  lw=0.8)
    for h in range(shown_ops):
        xs = [(e["start_s"], e["end_s"] - e["start_s"]) for e in booked if e["operator"] == h]
        if xs:
            ax.broken_barh(xs, (len(robots) + h - 0.4, 0.8), facecolors="#9467bd", linewidth=0)
    ax.set_yticks(range(rows), [f"robot {r}" for r in robots] + [f"operator {h}" for h in range(shown_ops)],
                  fontsize=7 if rows > 20 else 9)
    ax.set_ylim(rows - 0.5, -0.5)
    ax.autoscale(axis="x")
    ax.set_xlabel("simulated time (s)")
    cut = ([f"robots {robots[0]}–{robots[-1]} of {n_robots}"] if len(robots) < n_robots else []) + (
        [f"operators 0–{shown_ops - 1} of {operators}"] if shown_ops < operators else [])
    shown = "\nshowing " + ", ".join(cut) if cut else ""
    ax.set_title(f"Warehouse timeline (operator {who}); order ends: black = fulfilled, red = failed{shown}")
    from matplotlib.patches import Patch

    drawn = {p for r in robots for _, _, p in spans[r]}
    handles = [Patch(color=c, label=LABELS.get(p, p)) for p, c in COLOURS.items() if p != "unfinished" or p in drawn] + [
        Patch(color="#9467bd", label="operator helping")]
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    fig.legend(handles=handles, loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return robots, shown_ops


def successes(events: list[dict], path: Path, who: str = "simulated") -> None:
    plt = _plt()
    outs = sorted((e for e in events if e["type"] == "outcome"), key=lambda e: e["end_s"])
    t = [e["end_s"] for e in outs]
    ok = np.cumsum([bool(e["success"]) for e in outs])
    bad = np.cumsum([not e["success"] for e in outs])
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.step(t, ok, where="post", label="fulfilled", color="#2ca02c")
    ax.step(t, bad, where="post", label="failed", color="#d62728")
    ax.set_xlabel("simulated time (s)")
    ax.set_ylabel("orders")
    ax.set_title(f"Orders over simulated time (operator {who})")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def times(events: list[dict], path: Path, who: str = "simulated") -> None:
    plt = _plt()
    outs = [e for e in events if e["type"] == "outcome"]
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.4))
    for ax, key, title in zip(axes, ("total_time_s", "planning_time_s", "human_time_s"),
                              ("total per order", "planning (wall, charged)", f"human ({'measured' if who == 'a person' else 'simulated'})")):
        xs = np.asarray([e[key] for e in outs], float)
        lo, hi = (float(xs.min()), float(xs.max())) if len(xs) else (0.0, 0.0)
        # times equal but for rounding (a planning clock charges every order the same sums) give numpy no
        # finite bins: widen such a range to ±0.5 s around them, as numpy does for exactly equal values
        span = (lo - 0.5, hi + 0.5) if hi - lo < 1e-9 * max(1.0, abs(hi)) else None
        ax.hist(xs, bins=min(20, max(3, len(xs) // 2)), range=span, color="#1f77b4")
        ax.set_title(title)
        ax.set_xlabel("s")
    axes[0].set_ylabel("orders")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _f(x, d=2):
    return "—" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{d}f}"


def write_report(cfg, summary: dict, events: list[dict], out: Path) -> None:
    out = Path(out)
    who = "a person" if cfg.operator == "console" else "simulated"
    timeline(events, out / "timeline.png", cfg.operators, who)
    successes(events, out / "successes.png", who)
    times(events, out / "times.png", who)
    s = summary
    thesis = THESIS_44.get(cfg.planner, "—") if (cfg.preset, cfg.robots, cfg.orders) == ("ch4", 6, 50) else "—"
    lines = [
        f"# Warehouse: {cfg.robots} robots, {cfg.orders} `{cfg.preset}` orders, planner `{cfg.planner}`",
        "",
        (f"**The operator was a person at the console** (allocator `{cfg.allocator}`); their times are measured. Seed"
         if cfg.operator == "console" else
         f"**The operator{'s are' if cfg.operators > 1 else ' is'} simulated** ({cfg.operators}, allocator `{cfg.allocator}`); "
         f"no person took part. Seed")
        + f" {cfg.seed}, time limit {cfg.time_limit:g} s per order, world noise {cfg.world_noise:g} m/s, "
        f"world `{cfg.world}`, backend `{cfg.backend}`"
        + (", robots plan on while their requests queue (`--plan-while-queued`)." if cfg.plan_while_queued else "."),
        "",
        "Time: planning is "
        + (f"{cfg.planning_clock_s:g} s (simulated) per batched iteration" if cfg.planning_clock_s
           else "measured wall time") + " (each batched iteration charged to every robot in it); human response, "
        "queueing and execution are simulated.",
        "",
        "| metric | value |",
        "|---|---:|",
        f"| orders finished | {s['orders']} |",
        f"| fulfilled | {s['successes']} ({_f(100 * s['success_rate'], 1)} %) |",
        f"| failures ({' / '.join(FAILURES[1:])}) | " + " / ".join(str(s["failures"][k]) for k in FAILURES[1:]) + " |",
        f"| optimisation time per order, s (mean ± 95 % CI) | {_f(s['optimisation_time_s']['mean'])} ± {_f(s['optimisation_time_s']['ci95'])} |",
        f"| human time per order, s (mean ± 95 % CI) | {_f(s['human_time_per_order_s']['mean'])} ± {_f(s['human_time_per_order_s']['ci95'])} |",
        f"| total time per order, s (mean ± 95 % CI) | {_f(s['total_time_s']['mean'])} ± {_f(s['total_time_s']['ci95'])} |",
        f"| robots' time queued for an operator, s (sum) | {_f(s['queued_time_s'])} |",
        *([f"| requests queued while their robots planned on, s (sum; withdrawn requests) | "
           f"{_f(s.get('queued_planning_s', 0.0))} ({s.get('withdrawn', 0)}) |"] if cfg.plan_while_queued else []),
        f"| answered requests for help (mean iteration) | {s['requests']} ({_f(s['request_iteration_mean'], 1)}) |",
        f"| operator utilisation | {_f(100 * s['operator_utilisation'], 1)} % |",
        f"| orders per simulated hour | {_f(s['orders_per_sim_hour'], 1)} |",
        f"| ROHE ({s['rohe_definition']}) | {_f(s['rohe'])} |",
        f"| thesis Table 4.4 (one person, 6 robots, 50 orders) | {thesis} |",
        "",
        "Failures (`rtcjax.optim.phases.FAILURES`): " + "; ".join(f"*{k}*, {v}" for k, v in FAILURE_MEANINGS.items()) + ".",
        "",
        "![timeline](timeline.png)",
        "",
        "![successes](successes.png)",
        "",
        "![times](times.png)",
        "",
    ]
    (out / "report.md").write_text("\n".join(lines))


__all__ = ["write_report", "timeline", "successes", "times", "phase_spans"]
