"""What a thread busy in Python costs a call the main thread waits in: an mjx-warp rollout beside the raw engine.

A fleet's worker (`rtcjax.fleet.prefetch.Ahead`) builds the next orders in Python while the main thread waits in a
call. Each time the waiting call needs the GIL back it may wait up to Python's switch interval (5 ms). The raw
engine (`NativeRollout`: `mujoco.rollout`'s threads, numpy between its chunks) needs it a few times a call. mjx-warp
needs it at every Python callback: Warp's FFI calls back into Python for each engine step, and on a CPU for each
kernel launch. This is why `rtcjax.fleet.solve.FleetRun.on_wait` is not called around an mjx-warp fleet's step
(`STEP_RUNS_PYTHON`). On a machine with few cores the spinning thread also takes a core from the engine's threads.

Prints, per engine, the median wall seconds of one call of R robots × K samples × n knots alone and beside one
thread spinning in Python, their ratio, and the extra milliseconds per engine step.

Engine ``worlds``: one knot of R executing worlds (`rtcjax.dynamics.worlds.WorldBatch.step`, noiseless) alone,
beside a thread spinning through the whole call, and beside one that spins only inside the engine's call
(``WorldBatch.step(engine=...)``, as `rtcjax.fleet.solve.FleetRun` lets its worker run): the last column.

    python benchmarks/gil_waits.py [--robots 1] [--samples 4] [--knots 3] [--repeats 5] [--engines mjx-warp,native]
        [--switch-ms 5,0.5] [--json out.json]

``--switch-ms``: one row per engine and Python switch interval (ms; default: the interpreter's, 5), the interval
under which the fleet's worker may build beside mjx-warp's calls (RTC_SWITCH_INTERVAL_S, `rtcjax.fleet.prefetch`).

Exit status: 0 done, 2 bad arguments.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time

import numpy as np

from rtcjax.bench.rollout import hardware
from rtcjax.dynamics import make_batch_model
from rtcjax.scene.random import random_scene

ENGINES = ("mjx-warp", "native", "worlds")


def _rollout(engine: str, bm):
    if engine == "mjx-warp":
        from rtcjax.dynamics.mjx_backend import MjxRollout

        return MjxRollout(bm, impl="warp")
    from rtcjax.dynamics.native import NativeRollout

    return NativeRollout(bm)


def _spin(stop: threading.Event, go: threading.Event | None = None) -> None:
    while not stop.is_set():
        if go is not None:
            go.wait(0.01)
            if not go.is_set():
                continue
        sum(i * i for i in range(1000))   # pure Python: holds the GIL but for the switch interval


def _beside(timed, go: threading.Event | None = None) -> float:
    """``timed()`` with a spinning thread beside it (spinning while ``go`` is set, if given)."""
    stop = threading.Event()
    spinner = threading.Thread(target=_spin, args=(stop, go), daemon=True)
    spinner.start()
    try:
        return timed()
    finally:
        stop.set()
        spinner.join()


def measure_worlds(robots: int, repeats: int) -> dict:
    """One knot of ``robots`` noiseless ch4 worlds: median s alone, beside a spinner, beside one let run only inside
    the engine's call."""
    import contextlib

    from rtcjax.dynamics.world import World
    from rtcjax.dynamics.worlds import WorldBatch

    bm = make_batch_model([random_scene("ch4", s) for s in range(robots)])
    ws = [World(bm, robot=r, seed=[0, r]) for r in range(robots)]
    wb, u = WorldBatch(), [np.array([0.02, 0.0, 0.0, 0.0])] * robots
    go = threading.Event()

    @contextlib.contextmanager
    def engine():
        go.set()
        try:
            yield
        finally:
            go.clear()

    def timed(hook=None) -> float:
        ts = []
        for _ in range(repeats):
            t = time.perf_counter()
            wb.step(ws, u, engine=hook)
            ts.append(time.perf_counter() - t)
        return float(np.median(ts))

    timed()   # the batch's first build
    alone = timed()
    beside = _beside(timed)
    inside = _beside(lambda: timed(engine), go)
    return {"engine": "worlds", "steps": bm.steps_per_knot, "alone_s": alone, "beside_s": beside,
            "ratio": beside / alone, "engine_only_s": inside}


def measure(engine: str, robots: int, samples: int, knots: int, repeats: int) -> dict:
    """Median seconds of one call alone and beside a spinning Python thread (the first, compiling call not timed)."""
    bm = make_batch_model([random_scene("ch4", s) for s in range(robots)])
    f = _rollout(engine, bm)
    x0 = np.repeat(bm.initial_state()[:, None], samples, axis=1)
    u = np.zeros((robots, samples, knots, 4))
    u[..., 0] = 0.05   # forward, into the clutter
    f(x0, u)

    def timed() -> float:
        ts = []
        for _ in range(repeats):
            t = time.perf_counter()
            f(x0, u)
            ts.append(time.perf_counter() - t)
        return float(np.median(ts))

    alone = timed()
    beside = _beside(timed)
    return {"engine": engine, "steps": knots * bm.steps_per_knot, "alone_s": alone, "beside_s": beside,
            "ratio": beside / alone}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=1)
    ap.add_argument("--samples", type=int, default=4)
    ap.add_argument("--knots", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--engines", default=",".join(ENGINES))
    ap.add_argument("--switch-ms", default=None)
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    engines = [e for e in a.engines.split(",") if e]
    bad = [e for e in engines if e not in ENGINES]
    try:
        switches = [float(x) for x in a.switch_ms.split(",")] if a.switch_ms else [sys.getswitchinterval() * 1e3]
    except ValueError:
        switches = [-1.0]
    if bad or not engines or min(a.robots, a.samples, a.knots, a.repeats) < 1 or min(switches) <= 0:
        print(f"gil_waits: engines must be among {', '.join(ENGINES)}, every count ≥ 1 and every --switch-ms above 0",
              file=sys.stderr)
        return 2
    hw = hardware()
    print(f"hardware: {hw['cpu']} ({hw['cores']} cores); JAX device {hw.get('jax_device', '?')}; "
          f"{a.robots} robot(s) × {a.samples} samples × {a.knots} knots of ch4 (worlds: one knot of each robot's world), "
          f"median of {a.repeats}\n")
    print("| engine | switch interval, ms | engine steps a call | alone, s | beside a Python-busy thread, s | × "
          "| extra ms / engine step | beside, inside the engine's call only, s |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    rows, old = [], sys.getswitchinterval()
    for e in engines:
        for sw in switches:
            sys.setswitchinterval(sw / 1e3)
            try:
                r = (measure_worlds(a.robots, a.repeats) if e == "worlds"
                     else measure(e, a.robots, a.samples, a.knots, a.repeats))
            finally:
                sys.setswitchinterval(old)
            r["switch_ms"] = sw
            rows.append(r)
            extra = 1e3 * (r["beside_s"] - r["alone_s"]) / r["steps"]
            inside = f"{r['engine_only_s']:.3f}" if "engine_only_s" in r else "—"
            print(f"| {e} | {sw:g} | {r['steps']} | {r['alone_s']:.3f} | {r['beside_s']:.3f} | {r['ratio']:.2f} "
                  f"| {extra:.2f} | {inside} |", flush=True)
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"hardware": hw, "rows": rows}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
