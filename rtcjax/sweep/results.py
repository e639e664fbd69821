"""Resumable sweeps: one CSV row per finished run, appended and fsynced, so a killed sweep keeps what it did."""

from __future__ import annotations

import csv
import math
import os
import statistics
from pathlib import Path


def ci95(xs) -> float:
    """Half-width of a normal 95 % confidence interval of the mean."""
    xs = list(xs)
    if len(xs) < 2:
        return float("nan")
    return 1.96 * statistics.stdev(xs) / math.sqrt(len(xs))


def exact_mcnemar(b: int, c: int) -> float:
    """Exact two-sided McNemar p-value of b and c discordant pairs (binomial, p = ½; 1 when there are none)."""
    n = b + c
    if n == 0:
        return 1.0
    return min(1.0, 2 * sum(math.comb(n, k) for k in range(min(b, c) + 1)) / 2 ** n)


def mean_sd(xs) -> str:
    """"μ ± σ" of ``xs`` to one decimal (the thesis tables' form); "–" when empty, σ 0 for one value."""
    xs = list(xs)
    if not xs:
        return "–"
    sd = statistics.stdev(xs) if len(xs) > 1 else 0.0
    return f"{statistics.mean(xs):.1f} ± {sd:.1f}"


def hardware_line() -> str:
    from ..bench.rollout import hardware

    hw = hardware()
    return f"{hw['cpu']}, {hw['cores']} cores; JAX device {hw['jax_device']}; mujoco {hw['mujoco']}, jax {hw['jax']}"


def read_rows(path: Path, defaults: dict | None = None) -> list[dict]:
    """The rows of the CSV ``path``, with ``defaults`` filling the columns its header lacks (fields added since it
    was written; a value missing from a row that has the column stays missing)."""
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        added = {k: v for k, v in (defaults or {}).items() if k not in (reader.fieldnames or [])}
        return [{**r, **added} for r in reader]


class Sweep:
    """Rows keyed by (planner, noise, seed); rows already in ``path`` are skipped on a rerun.
    ``defaults``: the values of fields added since the file was written (a column its header lacks)."""

    def __init__(self, path: Path, fields: list[str], defaults: dict | None = None):
        self.path, self.fields = Path(path), fields
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.done: dict[tuple, dict] = {}
        if self.path.exists():
            good = []
            for r in read_rows(self.path, defaults):
                try:  # a row cut short by a kill has missing fields: drop it, it is run again
                    if any(r.get(k) is None for k in self.fields) or None in r or r["success"] not in ("True", "False"):
                        raise ValueError
                    self.done[self.key(r)] = r
                    good.append(r)
                except (ValueError, KeyError):
                    continue
            tmp = self.path.with_suffix(".tmp")
            with open(tmp, "w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=self.fields, extrasaction="ignore")
                w.writeheader()
                w.writerows(good)
            os.replace(tmp, self.path)

    @staticmethod
    def key(r) -> tuple:
        return (str(r["planner"]), float(r["noise"]), int(r["seed"]))

    def __enter__(self) -> "Sweep":
        fresh = not self.path.exists()
        self._f = open(self.path, "a", newline="")
        self._w = csv.DictWriter(self._f, fieldnames=self.fields)
        if fresh:
            self._w.writeheader()
        return self

    def __exit__(self, *exc) -> None:
        self._f.close()

    def has(self, planner: str, noise: float, seed: int) -> bool:
        return (planner, float(noise), int(seed)) in self.done

    def add(self, row: dict) -> None:
        self._w.writerow(row)
        self._f.flush()
        os.fsync(self._f.fileno())
        self.done[self.key(row)] = {k: str(v) for k, v in row.items()}

    def rows(self) -> list[dict]:
        return list(self.done.values())


def run_grid(sweep: Sweep, preset: str, scenes: int, noises: str, planners: str, one) -> None:
    """Run ``one(scene, bm, planner, noise, seed) -> (row, line)`` for every missing (seed, noise, planner); print each line."""
    import time

    from ..dynamics import make_batch_model
    from ..scene.random import random_scene

    with sweep:
        for seed in range(scenes):
            scene = random_scene(preset, seed)
            bm = make_batch_model(scene)
            for noise in (float(x) for x in noises.split(",")):
                for planner in planners.split(","):
                    if sweep.has(planner, noise, seed):
                        continue
                    t = time.perf_counter()
                    row, line = one(scene, bm, planner, noise, seed)
                    sweep.add(row)
                    print(f"seed {seed:3d} {planner:18s} noise {noise:<5g} {line}  ({time.perf_counter() - t:.1f} s wall)", flush=True)


def result_row(planner: str, noise: float, seed: int, r) -> tuple[dict, str]:
    """The CSV fields every sweep records of a `SolveResult`, and its progress-line start."""
    row = {"planner": planner, "noise": noise, "seed": seed, "success": r.success, "failure": r.failure or "",
           "planning_time_s": f"{r.planning_time_s:.3f}", "execution_time_s": f"{r.execution_time_s:.3f}",
           "total_time_s": f"{r.total_time_s:.3f}", "iterations": r.iterations}
    return row, f"{'ok  ' if r.success else 'FAIL'} {r.failure or '':12s} plan {r.planning_time_s:6.2f} s"


def write_summary(md: str, path: Path) -> None:
    import sys

    Path(path).write_text(md)
    sys.stdout.write("\n" + md)
