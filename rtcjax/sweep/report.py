"""`rtc sweep report`: the finished cells of a sweep pooled over seeds, as tables with 95 % CIs and plots.

Rows group the cells that differ only in their seed (and, for solve sweeps, their scene);
per-order quantities (success, optimisation, human and total time) pool every order of the
group; per-run quantities (orders per simulated hour, ROHE) average the group's cells. The
CIs are normal 95 % intervals of the mean (`results.ci95`); "—" where a group has one value.

Writes into the sweep folder: ``report.md``, ``report.json`` (the rows), and for warehouse
sweeps ``success_vs_robots.png`` and ``time_vs_robots.png`` (per planner, against fleet size:
the thesis's Fig. 5.5), for solve sweeps ``success_vs_noise.png`` and ``time_vs_noise.png``.
"""

from __future__ import annotations

import json
import math
import statistics
from pathlib import Path

from ..fleet.report import THESIS_44
from .results import ci95
from .spec import planner_label
from .store import Store, SweepError, write_atomic

THESIS_41 = {  # Table 4.1: 10 objects, no noise (success, planning s, human s)
    "or-hitl-adaptive": "96.6 %, 31.0 s, human 2.5 s", "or-hitl-fixed:5": "90.0 %, 38.1 s, human 9.6 s",
    "or-hitl-fixed:20": "93.3 %, 44.2 s, human 7.0 s", "autonomous": "74.6 %, 79.8 s", "adaptive-heuristic": "82.5 %, 86.4 s",
}
THESIS_42 = {  # Table 4.2: world noise, of 60 scenes (success, total s)
    "or-hitl-adaptive": "58/60, 62 s", "autonomous": "35/60, 118 s", "ol-autonomous": "23/60, 121 s",
}
FIG_55 = ("Fig. 5.5: PGF vs OR-HITL Adaptive, 1–30 robots, one operator — PGF fulfils more orders up to 20 robots, "
          "equal at 30; PGF asks at iteration 6 on average, OR-HITL at 25")


def _stats(xs: list[float]) -> dict:
    xs = [x for x in xs if x is not None and not (isinstance(x, float) and math.isnan(x))]
    return {"mean": statistics.fmean(xs) if xs else float("nan"), "ci95": ci95(xs), "n": len(xs)}


def group_key(r: dict) -> tuple:
    c = r["config"]
    if r["kind"] == "warehouse":
        return (c["preset"], planner_label(c), c["robots"], c["orders"], c["operators"], c["world_noise"], c["time_limit"])
    return (c["preset"] or "scene files", planner_label(c), c["world_noise"], c["time_limit"])


def aggregate(results: list[dict]) -> list[dict]:
    """One row per group of cells that differ only in seed (or scene); sorted by the group's fields."""
    groups: dict[tuple, list[dict]] = {}
    for r in results:
        groups.setdefault(group_key(r), []).append(r)
    rows = []
    for key in sorted(groups, key=lambda k: tuple(str(x) if isinstance(x, str) else x for x in k)):
        rs = sorted(groups[key], key=lambda r: r["key"])
        orders = [o for r in rs for o in r["orders"]]
        succ = [1.0 if o["success"] else 0.0 for o in orders]
        kind = rs[0]["kind"]
        row = {"kind": kind, "cells": len(rs), "keys": [r["key"] for r in rs], "orders": len(orders),
               "successes": int(sum(succ)), "success_pct": _pct(_stats(succ)),
               "optimisation_s": _stats([o["planning_time_s"] for o in orders]),
               "human_s": _stats([o["human_time_s"] for o in orders]),
               "total_s": _stats([o["total_time_s"] for o in orders]),
               "first_help_iteration": _stats([o["first_help_iteration"] for o in orders]),
               "wall_s": sum(r["wall_s_last_attempt"] for r in rs)}
        if kind == "warehouse":
            row.update(dict(zip(("preset", "planner", "robots", "orders_per_cell", "operators", "noise", "time_limit"), key)))
            row["orders_per_sim_hour"] = _stats([r["summary"]["orders_per_sim_hour"] for r in rs])
            row["rohe"] = _stats([r["summary"]["rohe"] for r in rs])
            row["requests_per_order"] = sum(r["summary"]["requests"] for r in rs) / max(1, len(orders))
        else:
            row.update(dict(zip(("scenes", "planner", "noise", "time_limit"), key)))
        rows.append(row)
    return rows


def _pct(s: dict) -> dict:
    return {"mean": 100 * s["mean"], "ci95": 100 * s["ci95"], "n": s["n"]}


def _ci(s: dict, d: int = 1) -> str:
    if math.isnan(s["mean"]):
        return "—"
    return f"{s['mean']:.{d}f}" + ("" if math.isnan(s["ci95"]) else f" ± {s['ci95']:.{d}f}")


def write_report(out: Path) -> dict:
    """Aggregate the sweep in ``out`` and write report.md, report.json and the PNGs there; returns what it wrote."""
    store = Store(out)
    spec = store.spec_json()
    if spec is None:
        raise SweepError(f"{out} holds no sweep (no spec.json)")
    results = list(store.results().values())
    if not results:
        raise SweepError(f"{out}: no finished cells yet")
    rows = aggregate(results)
    kind = spec["kind"]
    n_cells = len(spec["cells"])
    hardware = sorted({r["hardware"] for r in results})
    lines = [f"# Sweep `{spec['name']}` ({kind})", "",
             f"{len(results)} of {n_cells} cells finished" + ("" if len(results) == n_cells else
                                                              " — **incomplete**: `rtc sweep run SPEC --out DIR --resume` runs the rest") + ".",
             "", "Hardware: " + "; ".join(hardware) + ".", "",
             "**Operators are simulated** (rtcjax.human.simulated), never a person. Planning (optimisation) time is "
             "measured wall time; human, queueing and execution time are simulated. ± is the 95 % CI of the mean "
             "(per order, pooled over the seeds of a row; orders/h and ROHE: over its cells).", ""]
    pngs = []
    if kind == "warehouse":
        lines += _warehouse_tables(rows)
        pngs = _plots(rows, "robots", "fleet size (robots)", out, "Fig. 5.5")
    else:
        lines += _solve_tables(rows)
        pngs = _plots(rows, "noise", "world noise σ (m/s)", out, "Tables 4.1–4.2")
    lines += ["", *[f"![{p}]({p})" for p in pngs], ""]
    write_atomic(Path(out) / "report.md", "\n".join(lines))
    write_atomic(Path(out) / "report.json", json.dumps({"name": spec["name"], "kind": kind, "cells": n_cells,
                                                       "finished": len(results), "rows": rows}, indent=1))
    return {"rows": rows, "finished": len(results), "cells": n_cells, "files": ["report.md", "report.json", *pngs]}


def _warehouse_tables(rows: list[dict]) -> list[str]:
    lines = ["## Planners (mirrors thesis Table 4.4: 6 robots, 50 orders, one operator, 180 s an order)", "",
             "| preset | planner | robots | orders/cell | operators | noise σ | limit s | cells | fulfilled | success % "
             "| optimisation s / order | human s / order | total s / order | first help at iteration | requests / order "
             "| orders / sim. hour | ROHE | thesis (Table 4.4) |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    for r in rows:
        thesis = THESIS_44.get(r["planner"], "—") if (r["preset"], r["robots"], r["orders_per_cell"], r["operators"],
                                                       r["noise"]) == ("ch4", 6, 50, 1, 0.0) else "—"
        lines.append(
            f"| {r['preset']} | {r['planner']} | {r['robots']} | {r['orders_per_cell']} | {r['operators']} | {r['noise']:g} "
            f"| {r['time_limit']:g} | {r['cells']} | {r['successes']}/{r['orders']} | {_ci(r['success_pct'])} "
            f"| {_ci(r['optimisation_s'], 2)} | {_ci(r['human_s'], 2)} | {_ci(r['total_s'], 2)} "
            f"| {_ci(r['first_help_iteration'])} | {r['requests_per_order']:.2f} | {_ci(r['orders_per_sim_hour'], 0)} "
            f"| {_ci(r['rohe'], 2)} | {thesis} |")
    lines += ["", f"## Success and time against fleet size, per planner (mirrors thesis {FIG_55})", "",
              "| planner | preset | noise σ | robots | success % | total s / order | optimisation s / order | first help at iteration |",
              "|---|---|---:|---:|---:|---:|---:|---:|"]
    for r in sorted(rows, key=lambda r: (r["planner"], r["preset"], r["noise"], r["robots"])):
        lines.append(f"| {r['planner']} | {r['preset']} | {r['noise']:g} | {r['robots']} | {_ci(r['success_pct'])} "
                     f"| {_ci(r['total_s'], 2)} | {_ci(r['optimisation_s'], 2)} | {_ci(r['first_help_iteration'])} |")
    return lines


def _solve_tables(rows: list[dict]) -> list[str]:
    lines = ["## Planners × world noise (mirrors thesis Table 4.1 without noise and Table 4.2 with noise 0.02 m/s)", "",
             "| scenes | planner | noise σ | limit s | runs | solved | success % | planning s | human s | total s "
             "| first help at iteration | thesis |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    for r in rows:
        thesis = "—"
        if r["scenes"] == "ch4":
            thesis = (f"Table 4.1: {THESIS_41[r['planner']]}" if r["noise"] == 0 and r["planner"] in THESIS_41 else
                      f"Table 4.2: {THESIS_42[r['planner']]}" if r["noise"] > 0 and r["planner"] in THESIS_42 else "—")
        lines.append(f"| {r['scenes']} | {r['planner']} | {r['noise']:g} | {r['time_limit']:g} | {r['orders']} "
                     f"| {r['successes']}/{r['orders']} | {_ci(r['success_pct'])} | {_ci(r['optimisation_s'], 2)} "
                     f"| {_ci(r['human_s'], 2)} | {_ci(r['total_s'], 2)} | {_ci(r['first_help_iteration'])} | {thesis} |")
    return lines


def _plots(rows: list[dict], x: str, xlabel: str, out: Path, mirrors: str) -> list[str]:
    """Success % and total time per order (± 95 % CI) against ``x``, one line per planner (and preset, noise, …)."""
    from ..fleet.report import _plt

    plt = _plt()
    fixed = [k for k in ("preset", "scenes", "noise", "robots", "operators", "orders_per_cell", "time_limit")
             if k != x and k in rows[0]]
    series: dict[str, list[dict]] = {}
    for r in rows:
        varying = [f"{k} {r[k]:g}" if isinstance(r[k], float) else f"{k} {r[k]}" for k in fixed
                   if len({str(q[k]) for q in rows}) > 1]
        series.setdefault(" ".join([r["planner"], *varying]), []).append(r)
    names = []
    for metric, ylabel, fname in (("success_pct", "success (%)", f"success_vs_{x}.png"),
                                  ("total_s", "total time per order (s)", f"time_vs_{x}.png")):
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        for label, rs in sorted(series.items()):
            rs = sorted(rs, key=lambda r: r[x])
            ci = [0.0 if math.isnan(r[metric]["ci95"]) else r[metric]["ci95"] for r in rs]
            ax.errorbar([r[x] for r in rs], [r[metric]["mean"] for r in rs], yerr=ci, marker="o", capsize=3, label=label)
        ax.set_xticks(sorted({r[x] for r in rows}))
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_title(f"{ylabel.split(' (')[0]} against {xlabel.split(' (')[0]} (cf. thesis {mirrors})", fontsize=10)
        if metric == "success_pct":
            ax.set_ylim(-5, 105)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        tmp = Path(out) / f".{fname}.tmp.png"
        fig.savefig(tmp, dpi=110)
        plt.close(fig)
        tmp.replace(Path(out) / fname)
        names.append(fname)
    return names


__all__ = ["aggregate", "write_report", "group_key"]
