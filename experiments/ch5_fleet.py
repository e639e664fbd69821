#!/usr/bin/env python3
"""Thesis Fig. 5.5: PGF vs OR-HITL (Adaptive) with one operator as the fleet grows; then 100 robots.

Every (planner, robots, operators) cell is one resumable `rtc warehouse` run
(`rtcjax.fleet.warehouse`) into ``results/warehouse/<preset>fleet-<planner>-R<robots>-H<ops>-N<orders>/``
on the same ``--orders`` fresh ``--preset`` orders (default ``ch5``) (order i is the scene of (seed, i)), so the planners
are compared order by order. **The operator is simulated**. PGF uses the predictors of
``--predictor`` (``experiments/ch5_predictor.py`` writes them) with the thesis's 2 s bidding
window in simulated time and bid threshold 1.0. Planning time: ``--planning-clock`` simulated
seconds per batched planning call (every robot as if on its own processor, as the thesis's
96-vCPU host; 0: measured wall time). Writes ``results/<name>.md`` and ``results/<name>.png``
after every run (a killed sweep continues where it stopped).

  python experiments/ch5_fleet.py --predictor results/ch5_predictor/ckpt [--sizes 1,5,10,20] [--orders 40]
      [--big 100:1,100:10] [--big-orders 100] [--time-limit 30] [--planning-clock 0.2] [--seed 500]

``--help-at 3,6`` (beyond the thesis) adds ``or-hitl-early`` cells: each robot asks once at that goal-task iteration
(and at local minima, as OR-HITL), whatever a predictor would say: what an early help is worth at best
(folders end in ``-k<iteration>``).

``--plan-while-queued`` (beyond the thesis): a robot whose request waits for the busy operator plans on and
withdraws the request if it solves first (run folders end in ``-pq``; the autonomous cell is shared).

``--teams`` runs every one-operator size s of ``--sizes`` as G_s = ⌈orders / (s · team-orders)⌉ fleets of s robots and
one operator each, all of them side by side in one batched warehouse a planner (`rtc warehouse --teams`; each robot
takes ``--team-orders`` orders, default one, every fleet starting together; folders end in ``-t``), and tabulates each
size from its fleets' robots: the thesis's 1 500 orders for each of five sizes in two runs of ~7 500 robots.

Thesis scale: --sizes 1,5,10,20,30 --orders 1500 --big 100:1,100:10,1000:1,1000:100 --big-orders 1500 --time-limit 180.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
from pathlib import Path

import numpy as np

from rtcjax.fleet.warehouse import EventLog, WarehouseConfig, ci95, run_warehouse, summarise
from rtcjax.optim.costs import COST_PRESETS
from rtcjax.sweep.results import exact_mcnemar, hardware_line

PLANNERS = ("pgf", "or-hitl-adaptive")
LABEL = {"pgf": "PGF", "or-hitl-adaptive": "OR-HITL (Adaptive)", "autonomous": "Autonomous (no help; context)"}
EARLY = "or-hitl-early"
HELP_AT = WarehouseConfig.help_at   # the planners that do not ask early run at the configuration's default
THESIS_ASK = {"pgf": 6, "or-hitl-adaptive": 25}   # mean iteration of asking (thesis §5.6.4)
THESIS_TREND = "PGF better on planning time and success from 1 to 20 robots, equal at 30 (Fig. 5.5; numbers only in the figure)"


VARIANTS: dict = {}   # planner key "pgf<tag>" -> (bid threshold, gated minima) (--pgf-variants)


def label(p: str) -> str:
    if p in LABEL:
        return LABEL[p]
    if p.startswith(EARLY):
        return f"OR-HITL + one early ask at iteration {p.removeprefix(EARLY + '-k')}"
    thr, gated = VARIANTS[p]
    return f"PGF (bid threshold {thr:g}" + (", gated minima)" if gated else ")")


def wilson(k: int, n: int) -> tuple[float, float]:
    """95 % Wilson interval of a success rate k/n."""
    if n == 0:
        return float("nan"), float("nan")
    z, p = 1.96, k / n
    c = (p + z * z / (2 * n)) / (1 + z * z / n)
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return c - h, c + h


def run_cell(args, planner: str, robots: int, ops: int, orders: int, tag: str = "", threshold: float | None = None,
             gated: bool = False, help_at: int = HELP_AT, teams: tuple = ()):
    """(summary, {order: outcome}) of one warehouse cell, run or resumed as needed (None, None: --only-finished and
    not finished). The autonomous planner asks no one: its one-operator run serves every operator count.
    ``teams``: robots per operator team (`WarehouseConfig.teams`; (): one pool)."""
    if planner == "autonomous":
        ops, teams = 1, ()
    pq = args.plan_while_queued and planner != "autonomous"
    cap = args.max_help if planner != "autonomous" else None   # the autonomous planner asks no one
    cfg = WarehouseConfig(robots=robots, orders=orders, preset=args.preset, seed=args.seed, planner=planner, operators=ops,
                          time_limit=args.time_limit, backend=args.backend,
                          predictor=str(args.predictor) if planner == "pgf" else None,
                          planning_clock_s=args.planning_clock or None,
                          bid_threshold=args.bid_threshold if threshold is None else threshold, gate_minima=gated,
                          plan_while_queued=pq, help_at=help_at, max_help=cap, teams=teams, costs=args.costs)
    folder = (args.out / "warehouse"
              / f"{args.preset}fleet-{planner}-R{robots}-H{ops}-N{orders}{'-t' if teams else ''}{tag}{'-pq' if pq else ''}"
                 f"{'' if cap is None else f'-m{cap}'}{'' if args.costs == 'ch4' else '-c' + args.costs}{args.tag}")
    sfile = folder / "summary.json"
    done = sfile.exists() and json.loads(sfile.read_text())["orders"] == orders
    if not done and args.only_finished:
        return None, None
    s = json.loads(sfile.read_text()) if done else run_warehouse(cfg, folder, resume=(folder / "config.json").exists())
    outs = {e["order"]: e for e in EventLog.read(folder / "events.jsonl") if e["type"] == "outcome"}
    s["folder"] = str(folder)
    return s, outs


def team_sizes(args, sizes: list[int]) -> tuple:
    """``--teams``: robots per operator team, G_s teams of each size s in turn (robot ids in that order)."""
    return tuple(x for r in sizes for x in [r] * math.ceil(args.orders / (r * args.team_orders)))


def split_by_size(summary: dict, teams: tuple) -> dict:
    """``--teams``: {size: (summary, outcomes)} of the robots in fleets of each size (a one-pool run, the autonomous
    planner's, is split by the same robot ids), summarised from the run's events as `summarise` does the run's."""
    folder = Path(summary["folder"])
    cfg = WarehouseConfig(**json.loads((folder / "config.json").read_text()))
    size = np.repeat(teams, teams)   # robot id -> the size of its team
    events = EventLog.read(folder / "events.jsonl")
    out = {}
    for r in sorted(set(teams)):
        mine = set(np.nonzero(size == r)[0].tolist())
        ev = [e for e in events if e.get("robot") in mine]
        s = summarise(cfg, ev, summary["wall_s_last_part"])
        s["folder"], s["run"] = f"{folder} (robots in fleets of {r})", str(folder)
        out[r] = (s, {e["order"]: e for e in ev if e["type"] == "outcome"})
    return out


def mcnemar(a: dict, b: dict) -> tuple[int, int, float]:
    """Orders only a solved, only b solved, and the exact two-sided McNemar p-value of that split."""
    both = sorted(set(a) & set(b))
    x = sum(bool(a[o]["success"]) and not b[o]["success"] for o in both)
    y = sum(bool(b[o]["success"]) and not a[o]["success"] for o in both)
    return x, y, exact_mcnemar(x, y)


def paired(a: dict, b: dict, key: str) -> tuple[float, float]:
    """Mean and 95 % CI half-width of a[key] − b[key] over the orders both finished."""
    d = [float(a[o][key]) - float(b[o][key]) for o in sorted(set(a) & set(b))]
    return (statistics.fmean(d) if d else float("nan")), ci95(d)


def judge(who: str, plan: str, b: int, c: int, pval: float) -> str:
    """The verdict on planner ``who`` against OR-HITL: planning time "lower"/"higher"/"n.s." (paired CI), orders only
    it solved ``b``, only OR-HITL ``c``, McNemar ``pval``. Better: no worse on either, better on one; worse: the
    reverse; mixed: better on one, worse on the other."""
    t = {"lower": 1, "higher": -1}.get(plan, 0)
    s = (1 if b > c else -1) if pval < 0.05 and b != c else 0
    if t == s == 0:
        return "no significant difference"
    return f"{who} better" if min(t, s) >= 0 else f"{who} worse" if max(t, s) <= 0 else "mixed"


def scale(args) -> str:
    """What ran, in words: orders per fleet size of the sweep and per --big cell ("Reduced scale" below 1 500)."""
    sizes = [x for x in args.sizes.split(",") if x.strip()]
    big = [x for x in args.big.split(",") if x]
    parts = ([f"{args.orders} per fleet size of {', '.join(sizes)} robots"] if sizes else []) + \
        ([f"{args.big_orders} (at least one a robot) per cell of {', '.join(big)} robots:operators"] if big else [])
    small = (sizes and args.orders < 1500) or (big and args.big_orders < 1500)
    return ("Reduced scale: " if small else "Thesis scale: ") + "; ".join(parts)


def write(args, cells: dict) -> None:
    keys = sorted({(r, h) for (_, r, h) in cells}, key=lambda k: (k[0], k[1]))
    lines = [
        "# PGF vs OR-HITL as the fleet grows, one operator (thesis Fig. 5.5)",
        "",
        f"**{scale(args)}** `{args.preset}` orders (the same orders for every size and planner; thesis: 1 500 per size), "
        f"{args.time_limit:g} s per order, seed {args.seed}. Planning time: "
        + (f"**{args.planning_clock:g} s (simulated) per batched planning call**, charged to every robot in it: each "
           "robot as if on its own processor (the thesis ran on 96 vCPUs), so results do not depend on this machine's load"
           if args.planning_clock else "measured wall time")
        + ". **The operator is simulated** (privileged look-ahead, lognormal response time, median 2.5 s, booked in "
        f"simulated time). PGF: predictors `{args.predictor}`, bid threshold {args.bid_threshold:g}, 2 s bidding window in "
        "simulated time (`rtcjax.fleet.bidding`); OR-HITL: asks at local minima, first come first served. Costs: "
        + ("**the thesis's chapter-5 weights** (`--costs ch5`: w_g 4000, forces over 40 N, the blocker term c_b, "
           "feasible at ≤ 20)." if args.costs == "ch5" else "chapter 4's weights (no blocker term, so the features' "
           "c_b is 0; `--costs ch5` gives chapter 5's).")
        + (f" **Each one-operator size s ran as G = ⌈{args.orders} / (s · {args.team_orders})⌉ fleets of s robots and one "
           f"operator each, all sizes side by side in one batched warehouse a planner** (`--teams`): {args.team_orders} "
           "order(s) a robot, every fleet starting together, each fleet's robots queueing and bidding for their own "
           "operator only; a size's row is its fleets' robots (its orders differ from the other sizes'; the planners "
           "share them), its wall the whole run's." if args.teams else "")
        + (" **Robots plan on while their requests queue** (`--plan-while-queued`, beyond the thesis): a request "
           "costs its order no queue; the queued column gives, in brackets, the seconds requests queued while their "
           "robots planned on." if args.plan_while_queued else "")
        + (f" **At most {args.max_help} human inputs an order** (`--max-help`, beyond the thesis): then its robot "
           "asks no more, restarts as autonomous does and gives up a push it is stuck on." if args.max_help is not None
           else ""),
        "",
        f"Hardware: {args.hardware or hardware_line()}.",
        "",
        "| robots | operators | planner | success (95 % CI) | planning s / order (95 % CI) | total s / order | human s / order "
        "| queued s / order | answered requests | bids | mean iteration of answered requests | first help at iteration "
        "| thesis: asks at | wall s |",
        "|---:|---:|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    kinds = sorted({p for (p, _, _) in cells}, key=lambda p: (p == "or-hitl-adaptive", p))
    for r, h in keys:
        for p in kinds:
            if (p, r, h) not in cells:
                continue
            s, outs = cells[(p, r, h)]
            lo, hi = wilson(s["successes"], s["orders"])
            o = s["optimisation_time_s"]
            q = statistics.fmean(e["queued_time_s"] for e in outs.values()) if outs else float("nan")
            qp = statistics.fmean(e.get("queued_planning_s", 0.0) for e in outs.values()) if outs else float("nan")
            qs = f"{q:.1f} ({qp:.1f})" if args.plan_while_queued else f"{q:.1f}"
            lines.append(
                f"| {r} | {h} | {label(p)} | {s['successes']}/{s['orders']} ({100 * lo:.0f}–{100 * hi:.0f} %) "
                f"| {o['mean']:.1f} ± {o['ci95']:.1f} | {s['mean_total_time_s']:.1f} | {s['human_time_per_order_s']['mean']:.1f} "
                f"| {qs} | {s['requests']} | {s.get('bids', s['requests'])} | {s['request_iteration_mean']:.1f} "
                f"| {s.get('first_help_iteration_mean', float('nan')):.1f} | {THESIS_ASK.get(p[:3] if p.startswith('pgf') else p, '—')} "
                f"| {s['wall_s_last_part']:.0f} |")
    lines += ["", "## Does PGF beat OR-HITL? (paired by order: PGF − OR-HITL; other planners likewise)", "",
              "| robots | operators | planner | planning s Δ (95 % CI) | total s Δ (95 % CI) | successes (it vs OR-HITL) | verdict "
              "(paired: planning Δ CI; successes: exact McNemar on the orders only one solved) |",
              "|---:|---:|---|---|---|---|---|"]
    for (r, h), pk in ((k, p) for k in keys for p in kinds if p != "or-hitl-adaptive"):
        if (pk, r, h) not in cells or ("or-hitl-adaptive", r, h) not in cells:
            continue
        (sp, op), (so, oo) = cells[(pk, r, h)], cells[("or-hitl-adaptive", r, h)]
        dp, cp = paired(op, oo, "planning_time_s")
        dt, ct = paired(op, oo, "total_time_s")
        plan = "lower" if dp + cp < 0 else "higher" if dp - cp > 0 else "n.s."
        b, c, pval = mcnemar(op, oo)
        succ = (f"{'more' if b > c else 'fewer' if c > b else 'equal'} (only it {b}, OR-only {c}, exact p {'< 0.001' if pval < 0.001 else f'= {pval:.3f}'})")
        who = "PGF" if pk.startswith("pgf") else label(pk)
        verdict = f"{judge(who, plan, b, c, pval)}: planning {plan}; successes {succ}"
        lines.append(f"| {r} | {h} | {label(pk)} | {dp:+.1f} ± {cp:.1f} | {dt:+.1f} ± {ct:.1f} | {sp['successes']} vs {so['successes']} "
                     f"| {verdict} |")
    lines += ["", f"Thesis: {THESIS_TREND}; PGF asked at iteration 6 on average, OR-HITL at 25.", "",
              f"![PGF vs OR-HITL]({args.name}.png)", "",
              "Runs: " + ", ".join(f"`{f}`" for f in dict.fromkeys(s.get("run", s["folder"]) for s, _ in cells.values())),
              "", "Thesis scale (a 16-core host, predictors trained at thesis scale):", "", "```",
              "python experiments/ch5_fleet.py --predictor results/ch5_predictor_full/ckpt --sizes 1,5,10,20,30 --orders 1500 "
              "--big 100:1,100:10,1000:1,1000:100 --big-orders 1500 --time-limit 180 --planning-clock 0.2 --name ch5_fleet_full",
              "```"]
    (args.out / f"{args.name}.md").write_text("\n".join(lines) + "\n")
    plot(args, cells)


def plot(args, cells: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    kinds = sorted({p for (p, _, _) in cells}, key=lambda p: (p == "or-hitl-adaptive", p))
    for p, colour in zip(kinds, ("tab:blue", "tab:green", "tab:purple", "tab:red")):
        if p == "or-hitl-adaptive":
            colour = "tab:orange"
        # x: robots per operator; one operator's cells joined by a line, cells of several operators (--big R:H)
        # as open squares named R:H
        cell = sorted((r / h, r, h, s) for (q, r, h), (s, _) in cells.items() if q == p)
        if p == "autonomous":   # it asks no one: its one run serves every operator count (a line if it is alone)
            cell = [c for c in cell if c[2] == 1]
            if len(cell) == 1:
                _, r, _, s = cell[0]
                axes[0].axhline(s["optimisation_time_s"]["mean"], color=colour, ls=":", label=f"{label(p)}, {r} robots")
                axes[1].axhline(100 * s["success_rate"], color=colour, ls=":", label=f"{label(p)}, {r} robots")
                continue
        if not cell:
            continue
        one = [(x, s) for x, _, h, s in cell if h == 1]
        for ax, y, band in (   # per panel: the value and its 95 % band (None: no band)
                (axes[0], lambda s: s["optimisation_time_s"]["mean"],
                 lambda s: (lambda m, c: (m - c, m + c))(s["optimisation_time_s"]["mean"],
                                                         np.nan_to_num(s["optimisation_time_s"]["ci95"]))),
                (axes[1], lambda s: 100 * s["success_rate"],
                 lambda s: tuple(100 * np.array(wilson(s["successes"], s["orders"])))),
                (axes[2], lambda s: s["request_iteration_mean"], None)):
            if ax is axes[2] and p == "autonomous":   # it asks no one
                continue
            name = label(p) if ax is not axes[2] else f"{label(p)} (ours)"
            if one:
                x = np.array([x for x, _ in one])
                ax.plot(x, [y(s) for _, s in one], "o-", color=colour, label=name)
                if band is not None:
                    lo, hi = np.array([band(s) for _, s in one]).T
                    ax.fill_between(x, lo, hi, color=colour, alpha=0.2)
            for x, r, h, s in cell:
                if h == 1:
                    continue
                lo, hi = band(s) if band is not None else (y(s), y(s))
                ax.errorbar([x], [y(s)], yerr=[[y(s) - lo], [hi - y(s)]], fmt="s", mfc="none", color=colour,
                            label=None if one else name)
                ax.annotate(f"{r}:{h}", (x, y(s)), textcoords="offset points", xytext=(5, 4), fontsize=7, color=colour)
        if p in THESIS_ASK:
            axes[2].axhline(THESIS_ASK[p], color=colour, ls="--", lw=1, label=f"{label(p)} (thesis: {THESIS_ASK[p]})")
    xs = [r / h for (_, r, h) in cells]
    if xs and max(xs) / min(xs) > 50:
        for ax in axes:
            ax.set_xscale("log")
    axes[0].set(xlabel="robots per operator", ylabel="planning time per order (s)", title="Planning time, 95 % CI")
    axes[1].set(xlabel="robots per operator", ylabel="success (%)", title="Success, 95 % CI (Wilson)")
    axes[2].set(xlabel="robots per operator", ylabel="iteration", title="Mean iteration of answered requests")
    for ax in axes:
        ax.legend(fontsize=8)
    n = ", ".join(([f"{args.orders} {args.preset} orders per one-operator size"] if args.sizes else []) +
                  ([f"{args.big_orders} per R:H cell"] if args.big else []))
    fig.suptitle(f"PGF vs OR-HITL, simulated operator, {n} (thesis Fig. 5.5: PGF better up to 20 robots, equal at 30)",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(args.out / f"{args.name}.png", dpi=110)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--predictor", type=Path, required=True)
    ap.add_argument("--sizes", default="1,5,10,20", help="fleet sizes of one operator each (\"\": none, --big only)")
    ap.add_argument("--orders", type=int, default=40)
    ap.add_argument("--big", default="", help="R:H pairs after the sweep, e.g. 100:1,100:10")
    ap.add_argument("--big-orders", type=int, default=100)
    ap.add_argument("--planners", default=",".join(PLANNERS))
    ap.add_argument("--time-limit", type=float, default=30.0)
    ap.add_argument("--planning-clock", type=float, default=0.2)
    ap.add_argument("--bid-threshold", type=float, default=1.0)
    ap.add_argument("--seed", type=int, default=500)
    ap.add_argument("--backend", default="native")
    ap.add_argument("--tag", default="", help="suffix of every run folder")
    ap.add_argument("--pgf-variants", default="", help="TAG:THRESHOLD[:gated] items: PGF runs with another bid threshold, "
                    "e.g. -t90:-16.2 (folders end in TAG); ':gated': local minima bid only above it too, and restart "
                    "otherwise (--gate-minima)")
    ap.add_argument("--help-at", default="", help="K[,K…]: or-hitl-early cells, one ask at goal-task iteration K "
                    "(beyond the thesis; folders end in -kK)")
    ap.add_argument("--only-finished", action="store_true", help="run nothing: tabulate the cells already finished")
    ap.add_argument("--hardware", default="", help="the report's hardware line (default: this machine's; with "
                    "--only-finished, say where the cells ran)")
    ap.add_argument("--out", type=Path, default=Path("results"))
    ap.add_argument("--preset", default="ch5", help="scene preset of the orders (rtcjax.scene.random.PRESETS); the "
                    "predictor must have been trained on it")
    ap.add_argument("--name", default="ch5_fleet")
    ap.add_argument("--max-help", type=int, default=None, help="human inputs an order may get, for every asking planner "
                    "(beyond the thesis; run folders end in -mN)")
    ap.add_argument("--teams", action="store_true", help="run every --sizes s as ceil(orders/(s*team-orders)) fleets of "
                    "s robots and one operator each, all side by side in one batched warehouse a planner (folders end in -t)")
    ap.add_argument("--team-orders", type=int, default=1, help="--teams: orders each robot takes in turn")
    ap.add_argument("--plan-while-queued", action="store_true", help="robots plan on while their requests queue "
                    "(beyond the thesis; run folders end in -pq)")
    ap.add_argument("--costs", default="ch4", choices=COST_PRESETS, help="the planner's cost weights (ch5: the "
                    "thesis's ch. 5, with the blocker term; --predictor must be trained on the same; folders end in -cch5)")
    args = ap.parse_args()
    cells = {}
    # (robots, operators, orders, teams): --teams: every size's fleets in one run (teams: robots per operator)
    sizes = [int(r) for r in args.sizes.split(",") if r.strip()]   # --sizes "": the --big cells only
    if args.teams and sizes:
        teams = team_sizes(args, sizes)
        plan = [(sum(teams), len(teams), sum(teams) * args.team_orders, teams)]
    else:
        plan = [(r, 1, args.orders, ()) for r in sizes]
    plan += [(int(r), int(h), max(args.big_orders, int(r)), ()) for r, h in (x.split(":") for x in args.big.split(",") if x)]
    runs = [(p, "", None, False, HELP_AT) for p in args.planners.split(",")]
    runs += [(EARLY, f"-k{int(k)}", None, False, int(k)) for k in filter(None, args.help_at.split(","))]
    for spec in filter(None, args.pgf_variants.split(",")):
        gated = spec.endswith(":gated")
        tag, _, thr = spec.removesuffix(":gated").rpartition(":")
        VARIANTS["pgf" + tag] = (float(thr), gated)
        runs.append(("pgf", tag, float(thr), gated, HELP_AT))
    for r, h, n, teams in plan:
        for p, tag, thr, gated, k in runs:
            s, outs = run_cell(args, p, r, h, n, tag, thr, gated, k, teams=teams)
            if s is None:
                continue
            p = p + tag
            if teams:
                cells.update({(p, size, 1): c for size, c in split_by_size(s, teams).items()})
            else:
                cells[(p, r, h)] = (s, outs)
            print(f"{p:18s} R={r:4d} H={h:3d}: {s['successes']}/{s['orders']}, planning {s['optimisation_time_s']['mean']:.1f} s, "
                  f"asks at {s['request_iteration_mean']:.1f}, wall {s['wall_s_last_part']:.0f} s", flush=True)
            write(args, cells)
    print(f"wrote {args.out / (args.name + '.md')}")


if __name__ == "__main__":
    main()
