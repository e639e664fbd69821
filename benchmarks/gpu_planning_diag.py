#!/usr/bin/env python3
"""Why does the planner fail on mjx-warp on a GPU? (issue 10, section 3; numbers, not a test)

For ``random_scene("ch5", 7)`` and a ch4 scene, the planner's first batch is
rolled out on ``native`` (the reference: the world the plans execute in) and on
variants of ``mjx-warp`` (and ``mjx``): the straight-line reach
(`rtcjax.optim.initial.reach`) as sample 0 plus 15 noisy samples
(`rtcjax.optim.trajopt.ask`, the planner's first iteration). Printed per
variant:

* the per-term cost breakdown (`rtcjax.optim.costs.breakdown`) of the reach and
  the best / median total of the 15 samples, under the scene's cost preset;
* the per-knot max object-position difference from native (m);
* the largest contact-force difference from native, force-term flags, wall
  (static-contact) flags and unstable flags;

and one markdown table with every variant, then the hardware.

Variants (``--variants``, comma-separated; those not available here are skipped):

  native              the reference (float64 MuJoCo C)
  warp                MjxRollout(impl="warp") as the planner runs it (MJX's default CUDA-graph mode)
  warp-again          the same compiled call after calls of other shapes (K = 1, K = 16): stale state?
  warp-c256           contact pools of 256 a world instead of 48
  warp-graph-jax      Warp's step not captured by Warp (graph_mode JAX, what MJX uses on a CPU)
  warp-graph-none     no CUDA graph at all
  warp-graph-staged   graph_mode WARP_STAGED
  warp-k1             each of the 16 samples alone, in 16 calls of one world
  warp-k4096          the 16 samples tiled to 4096 worlds (first 16 compared)
  warp-highest        warp under jax_default_matmul_precision='highest'
  mjx                 MJX's JAX code (float32)
  mjx-highest         MJX's JAX code under jax_default_matmul_precision='highest'

and, with ``--onestep N``, one engine step from N contact states of native's
first batch on mjx-warp and mjx: how far apart the engines step from the same
state (the planar model's line search decides it, benchmarks/RESULTS.md session 9).

  python benchmarks/gpu_planning_diag.py [--variants ...] [--scenes ch5:7,ch4:3] [--onestep 512] [--deadline 300]
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import sys
import time

import numpy as np

ALL = ("native", "warp", "warp-again", "warp-c256", "warp-graph-jax", "warp-graph-none", "warp-graph-staged", "warp-k1",
       "warp-k4096", "warp-highest", "mjx", "mjx-highest")


def first_batch(preset: str, seed: int, k: int = 16):
    """(bm, x0 (1, nx), controls (1, k, 8, 4)): the reach as sample 0 and k − 1 noisy copies, as the planner draws them."""
    import numpy as np

    from rtcjax.dynamics import make_batch_model
    from rtcjax.fleet.solve import order_id
    from rtcjax.optim import initial
    from rtcjax.optim.trajopt import OptConfig, OptState, ask, robot_keys
    from rtcjax.scene.random import random_scene

    bm = make_batch_model(random_scene(preset, seed))
    x0 = bm.initial_state()
    goal = int(bm.goal_slot[0])
    u0 = initial.reach(bm.robot_pose(x0[0]), bm.object_poses(x0[0])[goal, :2], 8, bm.knot_dt)
    keys = robot_keys(seed, [order_id(bm.scenes[0])])
    cand, _ = ask(keys, OptState(np.asarray(u0[None], np.float32), *([None] * 6)), OptConfig(k=k), np.ones(1, bool))
    return bm, x0, np.asarray(cand, np.float64)


def make_variant(name: str, bm, x0, u):
    """A function () -> Rollout for variant ``name`` (building it compiles nothing yet)."""
    import jax

    from rtcjax.dynamics import rollout
    from rtcjax.dynamics.mjx_backend import MjxRollout

    if name == "native":
        return lambda: rollout(bm, x0, u, backend="native")
    if name == "mjx":
        f = MjxRollout(bm, impl="jax")
        return lambda: f(x0, u)
    if name in ("mjx-highest", "warp-highest"):
        f = MjxRollout(bm, impl="jax" if name == "mjx-highest" else "warp")

        def run():
            with jax.default_matmul_precision("highest"):
                return f(x0, u)

        return run
    if name == "warp":
        f = MjxRollout(bm, impl="warp")
        return lambda: f(x0, u)
    if name == "warp-again":
        f = MjxRollout(bm, impl="warp")

        def run():
            f(x0, u)                               # K = 16
            f(x0, u[:, :1])                        # K = 1 (the planner's init and restarts)
            f(x0, u[:, ::-1])                      # K = 16, other controls
            return f(x0, u)                        # the first call again
        return run
    if name == "warp-c256":
        f = MjxRollout(bm, impl="warp", warp_contacts=256)
        return lambda: f(x0, u)
    if name.startswith("warp-graph-"):
        mode = {"jax": "jax", "none": "none", "staged": "warp_staged"}[name.split("-")[-1]]
        f = MjxRollout(bm, impl="warp", warp_graph=mode)
        return lambda: f(x0, u)
    if name == "warp-k1":
        f = MjxRollout(bm, impl="warp")

        def run():
            parts = [f(x0, u[:, i:i + 1]) for i in range(u.shape[1])]
            return type(parts[0])(*(np.concatenate([getattr(p, fld) for p in parts], axis=1) for fld in parts[0]._fields))
        return run
    if name == "warp-k4096":
        f = MjxRollout(bm, impl="warp")
        K = u.shape[1]
        big = np.tile(u, (1, -(-4096 // K), 1, 1))[:, :4096]

        def run():
            r = f(x0, big)
            return type(r)(*(np.asarray(a)[:, :K] for a in r))
        return run
    raise ValueError(f"unknown variant {name!r}")


def available(name: str) -> bool:
    if name == "native":
        return True
    if name.startswith("warp"):
        from rtcjax.dynamics.mjx_backend import warp_available

        return warp_available()
    return True


def compare(ref, r, bm, task, cfg):
    from rtcjax.optim import costs as C

    bd = C.breakdown(r, task, cfg)
    ok = C.success(r, task, bd, cfg)
    mask = bm.mask[0]
    dpos = np.linalg.norm(r.objects[0, :, 1:, :, :2] - ref.objects[0, :, 1:, :, :2], axis=-1)[..., mask]  # (K, n, N)
    drob = np.linalg.norm(r.robot[0, :, 1:, :2] - ref.robot[0, :, 1:, :2], axis=-1)  # (K, n)
    df = np.abs(r.contact_force[0] - ref.contact_force[0])[..., mask]
    return dict(
        bd=bd, ok=ok,
        knot_dpos=dpos.max(axis=(0, 2)),           # (n,) max over samples and objects
        sample_dpos=dpos.max(axis=(1, 2)),         # (K,)
        drob=drob.max(),
        df_max=df.max(),
        fmax_obj=r.contact_force[0].max(axis=(0, 1))[mask],
        hard=int((r.contact_force[0][..., mask] > cfg.force_threshold).sum()),
        static=int(np.asarray(r.robot_static_contact[0]).sum()),
        unstable=int(np.asarray(r.unstable[0]).sum()),
    )


def fmt_bd(bd, k: int = 0) -> str:
    from rtcjax.optim import costs as C

    parts = [f"{t} {float(np.asarray(getattr(bd, t))[0, k]):.0f}" for t in C.TERMS if float(np.asarray(getattr(bd, t))[0, k]) > 0]
    return f"total {float(np.asarray(bd.total)[0, k]):.1f}" + (" (" + ", ".join(parts) + ")" if parts else "")


def onestep(preset: str, seed: int, n: int, backends=("warp", "mjx")):
    """One engine step from the same native states, on each backend: how far apart do the engines step?

    States: every engine step of the planner's first batch on native where some object is in contact
    (n of them, evenly spaced); each backend takes one step from each (one call of n worlds)."""

    from rtcjax.dynamics import make_batch_model, rollout
    from rtcjax.dynamics.native import step_states
    from rtcjax.scene.physics import DEFAULT_TIMESTEP
    from rtcjax.scene.random import random_scene

    bm, x0, u = first_batch(preset, seed)
    bm1 = make_batch_model(random_scene(preset, seed), knot_dt=DEFAULT_TIMESTEP)
    steps = np.repeat(u, bm.steps_per_knot, axis=2)
    nat = rollout(bm1, x0, steps, backend="native")
    states = step_states(bm1, x0[0], steps[0])
    ks, ts = np.nonzero(nat.contact_force[0].max(axis=-1) > 1.0)
    ncontact = len(ks)
    pick = np.linspace(0, len(ks) - 1, n).astype(int)
    ks, ts = ks[pick], ts[pick]
    xs, us = states[ks, ts][None], steps[0, ks, ts][None, :, None]
    ref = rollout(bm1, xs, us, backend="native")
    rows = []
    for b in backends:
        if not available(b):
            continue
        r = rollout(bm1, xs, us, backend={"warp": "mjx-warp"}.get(b, b))
        obj = np.abs(r.objects[0, :, 1, :, :2] - ref.objects[0, :, 1, :, :2]).max(axis=(-1, -2))
        q = np.abs(r.final_state[0, :, : bm.nq] - ref.final_state[0, :, : bm.nq]).max(axis=-1)
        rows.append((f"{preset}:{seed}", b, ncontact, n, np.median(obj), np.percentile(obj, 99), obj.max(), np.percentile(q, 99), q.max(),
                     int(np.asarray(r.unstable).sum())))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--variants", default=",".join(ALL))
    ap.add_argument("--scenes", default="ch5:7,ch4:3", help="preset:seed,... (cost preset = scene preset)")
    ap.add_argument("--samples", type=int, default=16, help="reach + samples-1 noisy copies")
    ap.add_argument("--deadline", type=float, default=1e9, help="seconds: no new variant starts after this")
    ap.add_argument("--json", default=None, help="write the table's rows here (rewritten after each variant)")
    ap.add_argument("--onestep", type=int, default=0, help="also: one engine step from this many contact states of "
                    "native's first batch, on mjx-warp and mjx (0: skip)")
    ap.add_argument("--onestep-backends", default="warp,mjx")
    args = ap.parse_args()

    from rtcjax.bench.rollout import hardware
    from rtcjax.optim import costs as C

    t_start = time.perf_counter()
    hw = hardware()
    print(f"hardware: {hw['cpu']} ({hw['cores']} cores); JAX device {hw['jax_device']}; mujoco {hw['mujoco']}, jax {hw['jax']}, "
          f"python {hw['python']}", flush=True)
    if args.onestep:
        print("\n### One engine step from the same native state (contact steps of the first batch)\n")
        print("| scene | backend | contact steps | sampled | objects Δ median (m) | p99 | max | all coordinates Δ p99 | max | unstable |")
        print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
        for spec in args.scenes.split(","):
            if time.perf_counter() - t_start > args.deadline:
                print(f"(onestep {spec}: skipped, deadline)")
                continue
            preset, seed = spec.split(":")
            try:
                for row in onestep(preset, int(seed), args.onestep, tuple(args.onestep_backends.split(","))):
                    print("| {} | {} | {} | {} | {:.1e} | {:.1e} | {:.1e} | {:.1e} | {:.1e} | {} |".format(*row), flush=True)
            except Exception as e:
                print(f"(onestep {spec}: FAILED {type(e).__name__}: {str(e)[:200]})", flush=True)
    variants = [v for v in args.variants.split(",") if v]
    rows = []
    for spec in args.scenes.split(","):
        preset, seed = spec.split(":")
        cfg = C.CostConfig.preset("ch5" if preset == "ch5" else "ch4")
        bm, x0, u = first_batch(preset, int(seed), args.samples)
        task = C.reach_task(bm, cfg)
        print(f"\n## {preset} seed {seed}: {len(bm.scenes[0].objects)} objects, nv {bm.nv}, cost preset "
              f"{'ch5' if preset == 'ch5' else 'ch4'}; sample 0 = the reach, {u.shape[1] - 1} noisy samples", flush=True)
        ref = None
        for name in ["native"] + [v for v in variants if v != "native"]:
            if time.perf_counter() - t_start > args.deadline:
                print(f"- {name}: skipped (deadline)", flush=True)
                continue
            if not available(name):
                print(f"- {name}: not available here", flush=True)
                continue
            try:
                fn = make_variant(name, bm, x0, u)
                t0 = time.perf_counter()
                r = fn()
                t1 = time.perf_counter()
                r2 = fn() if name not in ("native", "warp-again", "warp-k1") else r
                t2 = time.perf_counter()
            except Exception as e:  # keep going: one broken variant must not hide the others
                print(f"- {name}: FAILED {type(e).__name__}: {str(e)[:300]}", flush=True)
                gc.collect()
                continue
            if ref is None:
                ref = r
            c = compare(ref, r, bm, task, cfg)
            rep = np.abs(np.asarray(r2.objects) - np.asarray(r.objects)).max()
            tot = np.asarray(c["bd"].total)[0]
            print(f"- {name}: first call {t1 - t0:.2f} s, second {t2 - t1:.2f} s (second-call Δ {rep:.1e} m)\n"
                  f"  reach: {fmt_bd(c['bd'], 0)}; samples: best {np.min(tot):.1f}, median {np.median(tot):.1f}, "
                  f"feasible {int(np.asarray(c['ok'])[0].sum())}/{len(tot)}\n"
                  f"  per-knot max object Δ vs native (m): {' '.join(f'{v:.1e}' for v in c['knot_dpos'])}\n"
                  f"  per-sample max object Δ (m): {' '.join(f'{v:.0e}' for v in c['sample_dpos'])}\n"
                  f"  robot Δ max {c['drob']:.1e} m; contact-force Δ max {c['df_max']:.1f} N; force flags {c['hard']}, "
                  f"static flags {c['static']}, unstable {c['unstable']}\n"
                  f"  max contact force per object (N): {' '.join(f'{v:.0f}' for v in c['fmax_obj'])}", flush=True)
            rows.append((f"{preset}:{seed}", name, fmt_bd(c["bd"], 0), np.min(tot), np.median(tot), int(np.asarray(c["ok"])[0].sum()),
                         len(tot), c["knot_dpos"].max(), c["drob"], c["df_max"], c["hard"], c["static"], c["unstable"], t1 - t0))
            if args.json:
                import json

                keys = ("scene", "variant", "reach", "best", "median", "feasible", "samples", "object_dmax", "robot_dmax",
                        "force_dmax", "force_flags", "static_flags", "unstable", "first_call_s")
                with open(args.json, "w") as f:
                    json.dump([{k: (v if isinstance(v, str) else float(v)) for k, v in zip(keys, row)} for row in rows], f, indent=1)
            del fn
            gc.collect()
    print("\n| scene | variant | reach cost (terms) | best of samples | median | feasible | object Δ max (m) | robot Δ max (m) "
          "| force Δ max (N) | force flags | static flags | unstable | first call s |")
    print("|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for s, name, reach, best, med, ok, k, dpos, drob, df, hard, st, un, t in rows:
        print(f"| {s} | {name} | {reach} | {best:.1f} | {med:.1f} | {ok}/{k} | {dpos:.1e} | {drob:.1e} | {df:.1f} | {hard} | {st} "
              f"| {un} | {t:.2f} |")
    print(f"\nhardware: {hw['cpu']} ({hw['cores']} cores); JAX device {hw['jax_device']}; mujoco {hw['mujoco']}, jax {hw['jax']}")
    sys.stdout.flush()


if __name__ == "__main__":
    with contextlib.suppress(KeyboardInterrupt):
        main()
