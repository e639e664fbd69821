"""Rollout throughput: rtcjax backends beside the raw MuJoCo engine, in one run.

For each scene size and batch size B, times one call that rolls out B
trajectories of n knots (``n * steps_per_knot`` engine steps each):

* ``native``  — `rtcjax` native backend (mujoco.batch + per-knot reductions),
* ``mjx``     — `rtcjax` MJX backend (jit + vmap on JAX's default device),
* ``raw-batch``   — peer: `mujoco.batch.Batch.rollout` of the exported model,
  all steps in one call, recording only qpos;
* ``raw-rollout`` — peer: `mujoco.rollout.rollout` of the exported model on
  one MjData per thread (records full state and sensordata, as it always does).

Numbers: wall seconds per call (median of repeats after a warm-up), engine
steps/s, rollouts/s, per-step latency (call time / steps per rollout) and, for
mjx, the compile time of the first call.
"""

from __future__ import annotations

import os
import platform
import statistics
import tempfile
import time
from dataclasses import asdict, dataclass

import numpy as np

from ..dynamics import BACKENDS, make_batch_model, rollout
from ..scene.build import export_xml
from ..scene.random import random_scene
from ..scene.shapes import DEFAULT_SHAPES, Shapes

PRESET_FOR = {10: "ch4", 20: "ch5"}
BATCHES = (1, 15, 120, 480, 4096, 16384)
# rtcjax's backends (``rollout(backend=…)``) and the raw engine as their peer
ENGINES = ("native", "mjx", "mjx-warp", "raw-batch", "raw-rollout")


@dataclass
class Row:
    objects: int
    batch: int
    engine: str
    seconds: float
    steps_per_s: float
    rollouts_per_s: float
    step_latency_us: float
    compile_s: float | None
    repeats: int


def hardware() -> dict:
    import jax

    try:
        dev = jax.devices()[0]
        jax_dev = f"{dev.platform} ({getattr(dev, 'device_kind', '')})"
    except Exception as e:  # pragma: no cover
        jax_dev = f"unavailable: {e}"
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    import mujoco

    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "jax_device": jax_dev,
        "mujoco": mujoco.__version__,
        "jax": jax.__version__,
        "python": platform.python_version(),
    }


def _controls(rng, B, n):
    u = np.zeros((B, n, 4))
    u[..., 0] = 0.12 + rng.normal(0, 0.04, (B, n))
    u[..., 1] = rng.normal(0, 0.04, (B, n))
    u[..., 2] = rng.normal(0, 0.04, (B, n))
    u[..., 3] = (np.arange(n) >= n // 2)[None, :]
    return u


def _time(fn, repeats: int, budget_s: float) -> tuple[float, int]:
    times = []
    t_all = time.perf_counter()
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
        if time.perf_counter() - t_all > budget_s:
            break
    return statistics.median(times), len(times)


def run(
    objects=(10, 20),
    batches=BATCHES,
    engines=("native", "mjx", "raw-batch", "raw-rollout"),
    knots: int = 8,
    repeats: int = 3,
    max_seconds: float = 30.0,
    seed: int = 0,
    log=print,
    shapes: Shapes = DEFAULT_SHAPES,
    on_row=None,
) -> list[Row]:
    """Measure every (objects, batch, engine); skip a config predicted to take > max_seconds.

    on_row(rows): called with the rows so far after each one is measured (see `write_json`).
    """
    import mujoco
    from mujoco import rollout as mjrollout
    from mujoco import batch as mjbatch

    rows: list[Row] = []
    rng = np.random.default_rng(seed)
    for n_obj in objects:
        scene = random_scene(PRESET_FOR.get(n_obj, "ch5"), seed, n_objects=n_obj)
        bm = make_batch_model(scene, shapes=shapes)
        S = bm.steps_per_knot
        steps = knots * S
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "scene.xml")
            export_xml(scene, path, timestep=bm.timestep, shapes=bm.shapes)
            raw_model = mujoco.MjModel.from_xml_path(path)
        x0 = bm.initial_state()[0]
        nthread = os.cpu_count() or 1
        datas = [mujoco.MjData(raw_model) for _ in range(nthread)]
        d0 = mujoco.MjData(raw_model)
        mujoco.mj_resetDataKeyframe(raw_model, d0, 0)
        full_spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        state0 = np.empty(mujoco.mj_stateSize(raw_model, full_spec))
        mujoco.mj_getState(raw_model, d0, state0, full_spec)
        per_rollout: dict[str, float] = {}
        for B in batches:
            u = _controls(rng, B, knots)
            ctrl_steps = np.repeat(np.concatenate([u[..., :3], u[..., 3:], u[..., 3:]], -1), S, axis=1)
            for eng in engines:
                est = per_rollout.get(eng, 0.0) * B
                if est > max_seconds:
                    log(f"skip {eng:11s} N={n_obj:2d} B={B:6d}: predicted {est:.0f} s > {max_seconds:.0f} s")
                    continue
                compile_s = None
                if eng in BACKENDS:
                    fn = lambda eng=eng: rollout(bm, x0, u[None], backend=eng)  # noqa: E731
                    t = time.perf_counter()
                    out = fn()
                    if eng.startswith("mjx"):
                        np.asarray(out.robot)
                        compile_s = time.perf_counter() - t
                elif eng == "raw-batch":
                    b = mjbatch.Batch(raw_model, nsim=B, nthread=0)

                    def fn(b=b, ctrl=np.ascontiguousarray(ctrl_steps)):
                        b.reset(keyframe=0)
                        b.rollout(nstep=steps, control=ctrl, record=("qpos",))

                    fn()
                else:
                    init = np.repeat(state0[None], B, axis=0)

                    def fn(init=init, ctrl=np.ascontiguousarray(ctrl_steps)):
                        mjrollout.rollout(raw_model, datas, init, ctrl)

                    fn()
                sec, reps = _time(fn, repeats, max_seconds)
                per_rollout[eng] = sec / B
                row = Row(n_obj, B, eng, sec, B * steps / sec, B / sec, sec / steps * 1e6, compile_s, reps)
                rows.append(row)
                if on_row is not None:
                    on_row(rows)
                log(
                    f"{eng:11s} N={n_obj:2d} B={B:6d}: {sec*1e3:10.1f} ms  {row.steps_per_s:12.0f} steps/s"
                    f"  {row.rollouts_per_s:10.1f} rollouts/s" + (f"  compile {compile_s:.1f} s" if compile_s else "")
                )
        mjrollout.shutdown_persistent_pool()
    return rows


def table(rows: list[Row]) -> str:
    """Markdown table of the rows, with each engine's speed relative to raw-batch."""
    peer = {(r.objects, r.batch): r.steps_per_s for r in rows if r.engine == "raw-batch"}
    lines = [
        "| objects | batch | engine | ms / call | steps/s | rollouts/s | µs / step (batch) | vs raw-batch | compile s |",
        "|---:|---:|---|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        rel = peer.get((r.objects, r.batch))
        lines.append(
            f"| {r.objects} | {r.batch} | {r.engine} | {r.seconds*1e3:.1f} | {r.steps_per_s:,.0f} | {r.rollouts_per_s:,.1f} "
            f"| {r.step_latency_us:.1f} | {'' if rel is None else f'{r.steps_per_s/rel:.2f}×'} "
            f"| {'' if r.compile_s is None else f'{r.compile_s:.1f}'} |"
        )
    return "\n".join(lines)


def as_json(rows: list[Row], hw: dict | None = None) -> dict:
    """The rows and the hardware (``hw``, else measured now) as one JSON-ready dict."""
    return {"hardware": hw or hardware(), "rows": [asdict(r) for r in rows]}


def write_json(path, rows: list[Row], hw: dict | None = None) -> None:
    """Write `as_json` to ``path`` atomically (a temporary file, then a rename), so a
    run killed between rows leaves every finished row in a valid file."""
    import json

    tmp = f"{path}.tmp"
    with open(tmp, "w") as f:
        json.dump(as_json(rows, hw), f, indent=1)
    os.replace(tmp, path)
