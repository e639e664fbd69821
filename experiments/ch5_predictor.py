#!/usr/bin/env python3
"""Thesis Fig. 5.3: the φ_auto and φ_human predictors, RMSE on held-out ch5 scenes, predicted vs actual.

Data (resumable warehouse runs, `rtcjax.fleet.training.generate`): ``--auto`` fresh random ``ch5``
orders planned autonomously (φ_auto) and ``--human`` orders of ``or-hitl-sampled``, where **the
simulated operator** answers at sampled iterations and at local minima (φ_human). Each dataset is
split by problem: ``--test-fraction`` of the problems are held out (never seen by training or early
stopping); training (flax + optax, orbax checkpoints in ``OUT/ckpt/{auto,human}``: the folder
``rtc warehouse --planner pgf --predictor`` takes) splits the rest 80/20 for early stopping.
Writes ``results/ch5_predictor.md``, ``ch5_predictor_scatter.png``, ``ch5_predictor_learning.png``.

  python experiments/ch5_predictor.py [--auto 150] [--human 60] [--time-limit 30] [--planning-clock 0.2]
      [--robots 16] [--epochs 300] [--seed 0] [--backend native] [--costs ch4|ch5] [--out results/ch5_predictor]

Thesis scale: --auto 4000 --human 1500 (on a many-core host or a GPU: --backend auto).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from rtcjax.bench.rollout import hardware
from rtcjax.optim.costs import COST_PRESETS
from rtcjax.fleet.training import THESIS_RMSE, generate, generation_walls, plot_learning, plot_scatter
from rtcjax.predict.evaluate import current_total, measured_gain
from rtcjax.predict.features import HORIZON, build, split
from rtcjax.predict.model import ModelConfig
from rtcjax.predict.train import Predictor, TrainConfig, train
from rtcjax.sweep.results import hardware_line


def _machines(ms: list) -> str:
    """The machines the parts logged, in words (a part from before machines were logged: 'not logged')."""
    return " and ".join(f"{m['cpu']} ({m['cores']} cores), JAX {m['jax_device']}" if m else "a machine not logged"
                        for m in ms) or "no timed part"


def gain_table(events: dict, horizons: list[int], bins: int = 5, at_minima: bool = False,
               built: dict | None = None) -> list[str]:
    """Markdown rows: per horizon, the measured gain (`rtcjax.predict.evaluate.measured_gain`) by bin of the
    helped rows' current total cost. ``at_minima``: help asked at local minima only, against the autonomous rows
    where the planner was stuck (and restarted). ``built``: {kind: dataset} already built at the default horizon
    (`features.HORIZON`) from all rows, used instead of building it again."""
    lines = []
    for H in horizons:
        known = built if (built and H == HORIZON and not at_minima) else {}
        auto = known["auto"] if "auto" in known else build([events["auto"]], horizon=H, stuck_only=at_minima)
        human = known["human"] if "human" in known else build([events["human"]], horizon=H, human=True,
                                                              reasons={"local-minimum"} if at_minima else None)
        g = measured_gain(auto, human, bins)
        cells = " | ".join("–" if b["gain"] is None else f"{b['gain']:+.1f} ({b['lo']:.0f}–{b['hi']:.0f})" for b in g) \
            or " | ".join(["–"] * bins)   # no helped row at this horizon
        lines.append(f"| {H} | {len(auto.y)} / {len(human.y)} | {cells} |")
    return lines


def rmse(a, b) -> float:
    return float(np.sqrt(np.mean((np.asarray(a) - np.asarray(b)) ** 2))) if len(b) else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--auto", type=int, default=150, help="ch5 orders for φ_auto (thesis 4000)")
    ap.add_argument("--human", type=int, default=60, help="ch5 orders for φ_human (thesis 1500)")
    ap.add_argument("--robots", type=int, default=16)
    ap.add_argument("--time-limit", type=float, default=30.0)
    ap.add_argument("--planning-clock", type=float, default=0.2, help="simulated s per batched planning call (0: wall time)")
    ap.add_argument("--sample-help", type=float, default=0.1)
    ap.add_argument("--epochs", type=int, default=300)
    ap.add_argument("--test-fraction", type=float, default=0.2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--backend", default="native")
    ap.add_argument("--preset", default="ch5", help="scene preset of the generated orders (rtcjax.scene.random.PRESETS)")
    ap.add_argument("--costs", default="ch4", choices=COST_PRESETS, help="the data's planner cost weights (ch5: the "
                    "thesis's ch. 5, with the blocker term; must be those the data was generated with)")
    ap.add_argument("--out", type=Path, default=Path("results/ch5_predictor"))
    ap.add_argument("--report", type=Path, default=Path("results/ch5_predictor.md"))
    ap.add_argument("--gain-horizons", default="10,30,50", help="horizons (iterations) of the measured-gain table")
    args = ap.parse_args()
    clock = args.planning_clock or None
    horizons = [int(h) for h in args.gain_horizons.split(",") if h.strip()]
    if not horizons or min(horizons) < 1:
        ap.error(f"--gain-horizons must list iterations ≥ 1, got {args.gain_horizons!r}")

    t0 = time.perf_counter()
    data, gen_s = {}, {}
    for kind, n in (("auto", args.auto), ("human", args.human)):
        t = time.perf_counter()
        events = generate(args.out, kind, n, args.seed, args.robots, args.time_limit, args.backend,
                          progress=lambda c, kind=kind: print(f"φ_{kind}: {c['orders']}/{c['total']} orders", flush=True),
                          preset=args.preset, planning_clock_s=clock, sample_help=args.sample_help,
                          hardware=hardware(), costs=args.costs)
        gen_s[kind] = time.perf_counter() - t
        data[kind] = (build([events], human=(kind == "human")), events)
    # what each kind's data cost, over all its parts (a part may have run on another machine, e.g. a GPU's)
    walls = {kind: generation_walls(args.out / "data" / kind, events) for kind, (_, events) in data.items()}
    ckpt = args.out / "ckpt"
    rows, scatter, metas = {}, {}, {}
    for kind, (ds, events) in data.items():
        trval, test = split(ds, args.test_fraction, args.seed + 1000)    # held-out problems
        meta = train(trval, ckpt, kind, ModelConfig(dropout=0.1 if kind == "human" else 0.0),
                     TrainConfig(epochs=args.epochs, seed=args.seed), costs=args.costs,
                     progress=lambda e, a, b, kind=kind: print(f"φ_{kind} epoch {e}: train {a:.1f} val {b:.1f}", flush=True)
                     if e % 25 == 0 else None)
        p = Predictor(ckpt / kind)
        pred = p(test.x)
        tr_y = trval.y
        rows[kind] = {
            "problems": {"all": int(len(np.unique(ds.groups))), "test": int(len(np.unique(test.groups)))},
            "rows": {"train+val": int(len(trval.y)), "test": int(len(test.y))},
            "rmse_test": rmse(pred, test.y), "rmse_val": meta["rmse_val"], "rmse_train": meta["rmse_train"],
            # baselines on the same test rows: the training mean; the current total (cost at i stays)
            "rmse_mean": rmse(np.full(len(test.y), tr_y.mean()), test.y),
            "rmse_persist": rmse(current_total(test), test.y),
            "target_std": float(test.y.std()) if len(test.y) else float("nan"),
            "epochs_run": meta["epochs_run"], "gen_wall_s": gen_s[kind], "generation": walls[kind],
            "orders": sum(e["type"] == "outcome" for e in events),
            "successes": sum(e["type"] == "outcome" and bool(e["success"]) for e in events),
            "requests": sum(e["type"] == "request" for e in events),
        }
        scatter[kind] = (pred, test.y, rows[kind]["rmse_test"])
        metas[kind] = meta
        print(f"φ_{kind}: test RMSE {rows[kind]['rmse_test']:.1f} on {len(test.y)} rows (thesis {THESIS_RMSE[kind]})", flush=True)
    args.report.parent.mkdir(parents=True, exist_ok=True)
    scatter_png, learning_png = f"{args.report.stem}_scatter.png", f"{args.report.stem}_learning.png"
    plot_scatter(args.report.parent, scatter, scatter_png, split="held-out test")
    plot_learning(args.report.parent, metas, learning_png)
    # the gain the PGF planner would bid with, on the held-out φ_auto rows (its deployment distribution)
    _, test_auto = split(data["auto"][0], args.test_fraction, args.seed + 1000)
    from rtcjax.predict.train import Gain

    gain = Gain(ckpt)(test_auto.x)
    summary = {"rows": rows, "thesis_rmse": THESIS_RMSE, "gain_on_test_auto_rows": {
        "mean": float(gain.mean()), "median": float(np.median(gain)), "above_1": float((gain > 1.0).mean())},
        "args": {k: str(v) for k, v in vars(args).items()}, "wall_s": time.perf_counter() - t0}
    (args.out / "summary.json").write_text(json.dumps(summary, indent=1))
    a, h = rows["auto"], rows["human"]
    lines = [
        f"# Chapter 5 predictors (thesis Fig. 5.3): φ_auto and φ_human on held-out {args.preset} scenes",
        "",
        f"**{'Thesis' if args.auto >= 4000 and args.human >= 1500 else 'Reduced'} scale**: {args.auto} autonomous + {args.human} human-guided `{args.preset}` orders (thesis: 4 000 + 1 500), "
        f"{args.robots} robots per generating fleet, {args.time_limit:g} s per order, planning clock "
        + (f"{clock:g} s (simulated) per batched planning call" if clock else "measured wall time")
        + f". **The operator is simulated** (`or-hitl-sampled`: it answers at sampled iterations, p = {args.sample_help:g} "
        "per iteration, and at local minima); no person took part. Each dataset is split by problem: "
        f"{100 * args.test_fraction:.0f} % of the problems are held out as the test set below; the rest is split 80/20 "
        "for early stopping (validation). Features and targets as the thesis: [n_obj, (c_d, c_f, c_b) at i−2, i−1, i] → "
        "total cost 10 iterations later (an order solved before then: its final cost); the networks learn the change "
        "from the current total (`ModelConfig.residual`). "
        + ("**Cost weights: the thesis's chapter 5** (`--costs ch5`: w_g 4000, forces over 40 N, the blocker term "
           "c_b)." if args.costs == "ch5" else "Cost weights: chapter 4's (`--costs ch4`; its c_b is 0)."),
        "",
        f"Hardware of this run: {hardware_line()}. Its wall: {summary['wall_s']:.0f} s (generation in it: φ_auto "
        f"{a['gen_wall_s']:.0f} s, φ_human {h['gen_wall_s']:.0f} s).",
        "",
        "What the data cost, over all its parts (`data/<kind>/parts.jsonl`): " + "; ".join(
            f"φ_{k} {r['generation']['orders']} orders in {'≥ ' if r['generation']['wall_s_is_lower_bound'] else ''}"
            f"{r['generation']['wall_s']:.0f} wall s over {r['generation']['parts']} part(s), on "
            f"{_machines(r['generation']['machines'])}" for k, r in rows.items()) + ".",
        "",
        "| model | problems (test) | rows train+val / test | test RMSE | validation RMSE | thesis RMSE | baseline: train mean "
        "| baseline: cost stays | test target std | epochs |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for kind, r in rows.items():
        lines.append(f"| φ_{kind} | {r['problems']['all']} ({r['problems']['test']}) | {r['rows']['train+val']} / "
                     f"{r['rows']['test']} | **{r['rmse_test']:.1f}** | {r['rmse_val']:.1f} | {THESIS_RMSE[kind]} "
                     f"| {r['rmse_mean']:.1f} | {r['rmse_persist']:.1f} | {r['target_std']:.1f} | {r['epochs_run']} |")
    g = summary["gain_on_test_auto_rows"]
    lines += [
        "",
        f"Data runs: φ_auto {a['successes']}/{a['orders']} orders solved; φ_human {h['successes']}/{h['orders']} solved "
        f"with {h['requests']} answered requests.",
        f"Predicted gain φ_auto − φ_human on the held-out φ_auto rows: mean {g['mean']:.1f}, median {g['median']:.1f}; "
        f"{100 * g['above_1']:.0f} % above the bid threshold 1.0.",
        "",
        "**The gain measured in the data** (no model; `rtcjax.predict.evaluate`): the mean cost change over the "
        "horizon of the autonomous rows minus that of the helped rows, from the same current total cost (quintiles of "
        "the helped rows' costs, in brackets). Positive: help lowered the cost more than autonomy did from there. "
        "Help came at local minima and sampled iterations, so the helped rows are a selection, not a counterfactual.",
        "",
        "| horizon (iterations) | rows auto / helped | " + " | ".join(f"gain, cost quintile {q + 1}" for q in range(5)) + " |",
        "|---:|---:|" + "---:|" * 5,
        *gain_table({k: ev for k, (_, ev) in data.items()}, horizons, built={k: ds for k, (ds, _) in data.items()}),
        "",
        "The same **at local minima only**: help the robot asked for at a local minimum (OR-HITL's and PGF's case) "
        "against the autonomous rows where the planner was stuck, and restarted.",
        "",
        "| horizon (iterations) | rows auto (stuck) / helped (local minimum) | "
        + " | ".join(f"gain, cost quintile {q + 1}" for q in range(5)) + " |",
        "|---:|---:|" + "---:|" * 5,
        *gain_table({k: ev for k, (_, ev) in data.items()}, horizons, at_minima=True),
        "",
        f"![predicted vs actual]({scatter_png})",
        "",
        f"![learning curves]({learning_png})",
        "",
        f"Checkpoints: `{ckpt}` (orbax; `rtc warehouse --planner pgf --predictor {ckpt}`). The thesis's RMSEs are on its "
        "own validation split (80/20), of a cost scale that differs from ours; compare them with the baselines beside.",
        "",
        "Thesis scale (a many-core host; `--backend auto` on a GPU):",
        "",
        "```",
        "python experiments/ch5_predictor.py --auto 4000 --human 1500 --robots 64 --time-limit 60 --planning-clock 0.2 "
        "--epochs 500 --out results/ch5_predictor_full --report results/ch5_predictor_full.md",
        "```",
    ]
    args.report.write_text("\n".join(lines) + "\n")
    print(f"wrote {args.report}")


if __name__ == "__main__":
    main()
