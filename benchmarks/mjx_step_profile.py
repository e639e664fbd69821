#!/usr/bin/env python3
"""Where an MJX step's time goes, and what the solver settings cost.

For a 10- and a 20-object shelf at one batch size, times ``jit(vmap(scan of
mjx.step))`` under variants of the model, named by ``+``-joined tokens:

* ``default``          — the model as rtcjax builds it (Newton, 8 iterations,
  8 line-search, MJX keeps the closest ``MJX_MAX_CONTACTS`` contacts),
* ``nocap``            — every candidate contact kept (MJX's default),
* ``mcpK``             — keep the closest K contacts (the ``max_contact_points`` numeric),
* ``iterN`` / ``lsN``  — N solver / line-search iterations (``iterN`` alone sets both),
* ``cg``               — the CG solver instead of Newton,
* ``planes`` / ``boxwalls`` / ``spheres`` / ``capgrip`` — collision geoms (see `Shapes`):
  walls as planes or box slabs, cylinders as spheres, the gripper as capsules;
  ``fast`` = planes + spheres + capsules,
* ``no-sensor``        — sensors off (the per-object contact-force and wall sensors),
* ``no-contact``       — contacts (and sensors) disabled: collision detection and
  contact constraints skipped; no-sensor − no-contact ≈ what contacts cost,
* ``no-constraint``    — all constraints (and sensors) off: what is left is
  smooth dynamics and kinematics.
* ``warp``             — MJX's Warp implementation (needs warp-lang), a pool of
  ``WARP_CONTACTS`` contacts a world; ``xlagraph`` adds XLA's
  ``xla_gpu_graph_min_graph_size=1`` (as MJX's own Warp speed test; GPU only).

Also reports the collision-pair count after contype/affinity filtering and
the candidate contacts MJX carries each step (each becomes 4 constraint rows
of a pyramidal cone), and the accuracy cost of a variant: the mean final
object-position difference to the first variant over the batch (m), for a
push-into-clutter control.

  python benchmarks/mjx_step_profile.py [--batch 4096] [--steps 50] [--objects 10,20]
"""

from __future__ import annotations

import argparse
import gc
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=4096)
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--objects", default="10,20")
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()

    import jax
    import jax.numpy as jnp
    import mujoco

    from rtcjax.bench.rollout import PRESET_FOR, hardware
    from rtcjax.dynamics import make_batch_model
    from rtcjax.dynamics.mjx_backend import WARP_CONTACTS, _quiet_import_mjx, _warp_model, warp_data
    from rtcjax.dynamics.types import to_ctrl
    from rtcjax.scene.build import MJX_MAX_CONTACTS, build_model
    from rtcjax.scene.shapes import DEFAULT_SHAPES, Shapes
    from rtcjax.scene.random import random_scene
    from mujoco.mjx._src.collision_driver import make_condim

    mjx = _quiet_import_mjx()
    hw = hardware()
    print(f"hardware: {hw['cpu']} ({hw['cores']} cores); JAX device {hw['jax_device']}; mujoco {hw['mujoco']}, jax {hw['jax']}")
    B, S = args.batch, args.steps
    print(f"\nbatch {B}, {S} steps per call, float32\n")
    print("| objects | variant | collision pairs | contacts / step | ms / call | steps/s | µs / step (batch) | share of first | mean Δ obj pos vs first (m) |")
    print("|---:|---|---:|---:|---:|---:|---:|---:|---:|")
    for n_obj in (int(s) for s in args.objects.split(",")):
        scene = random_scene(PRESET_FOR.get(n_obj, "ch5"), 0, n_objects=n_obj)
        bm = make_batch_model(scene)
        base = bm.model
        x0 = bm.initial_state()[0]
        rng = np.random.default_rng(0)
        u = np.zeros((B, 4))
        u[:, 0] = 0.2 + rng.normal(0, 0.04, B)
        u[:, 1] = rng.normal(0, 0.04, B)
        ctrl = jnp.asarray(to_ctrl(u[:, None])[:, 0], jnp.float32)

        def variant(name):
            tokens = name.split("+")
            cap = next((t for t in tokens if t == "nocap" or t.startswith("mcp")), None)
            fast = "fast" in tokens
            shapes = Shapes(
                walls="box" if "boxwalls" in tokens else "plane" if fast or "planes" in tokens else DEFAULT_SHAPES.walls,
                cylinders="sphere" if fast or "spheres" in tokens else DEFAULT_SHAPES.cylinders,
                gripper="capsule" if fast or "capgrip" in tokens else DEFAULT_SHAPES.gripper,
            )
            if cap is None and shapes == DEFAULT_SHAPES:
                m = _copy(base)
            else:
                mc = MJX_MAX_CONTACTS if cap is None else None if cap == "nocap" else int(cap[3:])
                m = build_model(scene, bm.layout, bm.timestep, max_contacts=mc, shapes=shapes)
            o = m.opt
            for t in tokens:
                if t.startswith("iter"):
                    o.iterations = o.ls_iterations = int(t[4:])
                elif t.startswith("ls"):
                    o.ls_iterations = int(t[2:])
                elif t == "cg":
                    o.solver = mujoco.mjtSolver.mjSOL_CG
                elif t == "no-sensor":
                    o.disableflags |= mujoco.mjtDisableBit.mjDSBL_SENSOR
                elif t == "no-contact":  # contact sensors need contacts: sensors off too
                    o.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT | mujoco.mjtDisableBit.mjDSBL_SENSOR
                elif t == "no-constraint":
                    o.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT | mujoco.mjtDisableBit.mjDSBL_SENSOR
                elif t not in ("default", "nocap", "fast", "planes", "boxwalls", "spheres", "capgrip", "warp", "xlagraph") \
                        and not t.startswith("mcp"):
                    raise SystemExit(f"unknown variant token {t!r}")
            return m

        ref_pos = None
        base_time = None
        for name in args.variants.split(","):
            gc.collect()  # old Warp stream wrappers die here, not mid-capture (see mjx_backend.warp_transient)
            try:
                m = variant(name)
                warp = "warp" in name.split("+")
                ncon, npair = len(make_condim(m)), _pair_count(m)
                mx = _warp_model(mjx, m) if warp else mjx.put_model(m)
                if warp:
                    ncon = f"pool {WARP_CONTACTS}"

                def new_data(mx=mx, m=m, warp=warp):
                    if warp:
                        return warp_data(mjx, m, WARP_CONTACTS, B)
                    return mjx.make_data(mx)

                def run(ctrl, mx=mx, new_data=new_data):
                    def one(c):
                        d = new_data()
                        d = d.replace(qpos=jnp.asarray(x0[: bm.nq], jnp.float32), ctrl=c)

                        def body(d, _):
                            return mjx.step(mx, d), None

                        d, _ = jax.lax.scan(body, d, None, length=S)
                        return d.qpos

                    return jax.vmap(one)(ctrl)

                opts = {"xla_gpu_graph_min_graph_size": 1} if "xlagraph" in name.split("+") else None
                fn = jax.jit(run, compiler_options=opts)
                t = time.perf_counter()
                q = np.asarray(fn(ctrl))
                comp = time.perf_counter() - t
                times = []
                for _ in range(args.repeats):
                    t = time.perf_counter()
                    jax.block_until_ready(fn(ctrl))
                    times.append(time.perf_counter() - t)
                sec = float(np.median(times))
                if ref_pos is None:
                    ref_pos, base_time = q[:, bm.idx.obj_qpos][..., :2], sec
                err = float(np.abs(q[:, bm.idx.obj_qpos][..., :2] - ref_pos).max(axis=-1).mean())
                print(
                    f"| {n_obj} | {name} | {npair} | {ncon} | {sec*1e3:.1f} | {B*S/sec:,.0f} | {sec/S*1e6:.1f} | {sec/base_time:.2f} | {err:.2e} |"
                    f"  <!-- compile {comp:.1f} s -->",
                    flush=True,
                )
            except Exception as e:  # one failed variant leaves the rest of the table
                msg = str(e).strip().splitlines()[-1][:120] if str(e).strip() else type(e).__name__
                print(f"| {n_obj} | {name} | failed: {msg} |", flush=True)


VARIANTS = ("nocap", "default", "mcp24", "default+cg", "default+iter4", "no-contact", "no-constraint")


def _copy(m):
    import copy

    return copy.copy(m)


def _pair_count(m) -> int:
    """Geom pairs that pass contype/conaffinity filtering and are not in one body."""
    n = 0
    for i in range(m.ngeom):
        for j in range(i + 1, m.ngeom):
            if m.geom_bodyid[i] == m.geom_bodyid[j]:
                continue
            if (m.geom_contype[i] & m.geom_conaffinity[j]) or (m.geom_contype[j] & m.geom_conaffinity[i]):
                n += 1
    return n


if __name__ == "__main__":
    main()
