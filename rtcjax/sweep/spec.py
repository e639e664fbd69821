"""A sweep spec (TOML): the grid of warehouse or solve runs, expanded into cells with stable keys.

```toml
kind = "warehouse"          # or "solve"
name = "ch4_warehouse"      # the report's title (default: the file's stem)
backend = "native"          # auto, native, mjx, mjx-warp
# warehouse only: allocator = "fcfs", predictor = "ckpt/" (planner pgf), world = "planar",
#   teams = "even" or "SIZExCOUNT,…" (each operator team serves its own robots; `rtc warehouse --teams`)

[grid]                      # every axis a value or a list; the cells are their product
planners = ["or-hitl-adaptive", "autonomous", "or-hitl-fixed:5"]   # name[:help_after s]
presets = ["ch4"]           # solve: or scenes = ["scenes/", "a.json"] (folders of scene JSON, files)
robots = [2, 6]             # warehouse: fleet size R
orders = [50]               # warehouse: orders N (≥ R)
operators = [1]             # warehouse: simulated operators H
noises = [0.0, 0.02]        # world velocity-noise std (m/s)
seeds = [0, 1]
time_limits = [180.0]       # s per order (warehouse) or scene (solve)

[resources]                 # per cell: a Ray task's declared resources and retries
cpus = 1
gpus = 0
retries = 3
```

Relative paths (scenes, predictor) are read from the spec file's folder. A cell's key is the
first 16 hex digits of the SHA-256 of its canonical configuration (sorted JSON; a scene file
enters by its name and content, a predictor folder by its checkpoints' meta.json), so it names
the same run on every machine and in every order of the grid. Bad specs raise `SpecError` with one line naming the field.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path

KINDS = ("warehouse", "solve")
TOP = {"kind", "name", "backend", "allocator", "predictor", "world", "teams", "costs", "grid", "resources"}
WAREHOUSE_ONLY_TOP = {"allocator", "predictor", "teams", "costs"}
GRID = {"planners", "presets", "scenes", "robots", "orders", "operators", "noises", "seeds", "time_limits"}
WAREHOUSE_ONLY_GRID = {"robots", "orders", "operators"}
RESOURCES = {"cpus": 1.0, "gpus": 0.0, "retries": 3}
WORDS = {"int": "an integer", "number": "a number", "str": "a string"}


class SpecError(ValueError):
    """A sweep spec that cannot run; the message is one line naming the field."""


@dataclass(frozen=True)
class Resources:
    """What each cell declares to Ray: CPUs and GPUs (fractions allowed) and retries after a worker dies."""

    cpus: float = 1.0
    gpus: float = 0.0
    retries: int = 3


@dataclass(frozen=True)
class Cell:
    """One run of the grid: ``config`` is what runs it (JSON-able), ``key`` its stable name.

    The key hashes ``config`` with each path replaced by what it points to (``paths``: a scene file by its
    name and content, a predictor folder by its checkpoints' meta.json), so it is the same on every machine.
    """

    kind: str
    config: dict
    label: str
    paths: dict = field(default_factory=dict)
    key: str = field(init=False)

    def __post_init__(self):
        object.__setattr__(self, "key", cell_key(self.kind, {**self.config, **self.paths}))

    def to_json(self) -> dict:
        return {"key": self.key, "kind": self.kind, "label": self.label, "config": self.config}


@dataclass(frozen=True)
class Spec:
    kind: str
    name: str
    cells: tuple[Cell, ...]
    resources: Resources
    source: str          # the TOML text as given

    def identity(self) -> dict:
        """What makes two specs the same sweep: the kind and the cells (resources may differ between parts)."""
        return {"kind": self.kind, "cells": sorted(c.key for c in self.cells)}

    def to_json(self) -> dict:
        return {"schema": 1, "kind": self.kind, "name": self.name, "resources": asdict(self.resources),
                "cells": [c.to_json() for c in self.cells]}


# WarehouseConfig fields added after sweeps were first run, with their defaults: left out of a cell's config
# (and so of its key) at the default, so a sweep begun before a field existed resumes as the same sweep
ADDED_DEFAULTS = {"gate_minima": False, "plan_while_queued": False, "help_at": 6, "max_help": None,
                  "teams": (), "costs": "ch4"}


def cell_key(kind: str, config: dict) -> str:
    text = json.dumps({"kind": kind, **config}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _list(grid: dict, name: str, default):
    v = grid.get(name, default)
    vs = v if isinstance(v, list) else [v]
    if not vs:
        raise SpecError(f"grid.{name}: empty list")
    return vs


def _typed(vs: list, name: str, want: str) -> list:
    """Check every value of axis ``name`` is a ``want`` ("int", "number", "str") and none repeats."""
    ok = {"int": lambda v: isinstance(v, int), "number": lambda v: isinstance(v, (int, float)) and math.isfinite(v),
          "str": lambda v: isinstance(v, str)}[want]
    for v in vs:
        if isinstance(v, bool) or not ok(v):
            raise SpecError(f"grid.{name}: expected {WORDS[want]}, got {v!r}")
    out = [float(v) for v in vs] if want == "number" else list(vs)
    if len(set(out)) != len(out):
        raise SpecError(f"grid.{name}: {next(v for v in out if out.count(v) > 1)!r} is listed twice")
    return out


def _planner(text: str) -> tuple[str, float | None]:
    """``name[:help_after]`` (as experiments/ch4_warehouse.py writes Fixed 5) → (name, help_after or None)."""
    from ..optim.planners import PLANNERS

    name, colon, z = text.partition(":")
    if name not in PLANNERS:
        raise SpecError(f"grid.planners: unknown planner {name!r}; choose one of {', '.join(PLANNERS)}")
    if not colon:
        return name, None
    if name != "or-hitl-fixed":
        raise SpecError(f"grid.planners: {text!r}: only or-hitl-fixed takes ':help_after' (seconds)")
    try:
        help_after = float(z)
    except ValueError:
        raise SpecError(f"grid.planners: {text!r}: the part after ':' is help_after in seconds") from None
    if not (help_after > 0 and math.isfinite(help_after)):
        raise SpecError(f"grid.planners: {text!r}: help_after must be a positive number of seconds")
    return name, help_after


def _scene_files(entries: list, base: Path) -> list[Path]:
    files = []
    for e in entries:
        p = (base / e).resolve()
        if p.is_dir():
            found = sorted(p.glob("*.json"))
            if not found:
                raise SpecError(f"grid.scenes: folder {e!r} holds no .json scene files")
            files += found
        elif p.is_file():
            files.append(p)
        else:
            raise SpecError(f"grid.scenes: {e!r} is neither a scene file nor a folder")
    return files


def parse(text: str, base: Path = Path("."), name: str = "sweep") -> Spec:
    """Validate the TOML ``text`` (relative paths from ``base``) and expand its grid into cells."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise SpecError(f"not TOML ({e})") from None
    bad = sorted(set(raw) - TOP)
    if bad:
        raise SpecError(f"unknown field {bad[0]!r}; known: {', '.join(sorted(TOP))}")
    kind = raw.get("kind")
    if kind not in KINDS:
        raise SpecError(f"kind: expected one of {', '.join(KINDS)}, got {kind!r}")
    for k in ("name", "backend", "allocator", "predictor", "world", "teams", "costs"):
        if k in raw and not isinstance(raw[k], str):
            raise SpecError(f"{k}: expected a string, got {raw[k]!r}")
    if kind == "solve" and WAREHOUSE_ONLY_TOP & set(raw):
        raise SpecError(f"{sorted(WAREHOUSE_ONLY_TOP & set(raw))[0]}: only a warehouse sweep takes it")
    from ..dynamics import BACKENDS

    backend = raw.get("backend", "auto")
    if backend not in BACKENDS:
        raise SpecError(f"backend: unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
    grid = raw.get("grid")
    if not isinstance(grid, dict):
        raise SpecError("grid: missing (a [grid] table of the axes)")
    bad = sorted(set(grid) - GRID)
    if bad:
        raise SpecError(f"grid.{bad[0]}: unknown field; known: {', '.join(sorted(GRID))}")
    if kind == "solve" and WAREHOUSE_ONLY_GRID & set(grid):
        raise SpecError(f"grid.{sorted(WAREHOUSE_ONLY_GRID & set(grid))[0]}: only a warehouse sweep takes it")
    if "presets" in grid and "scenes" in grid:
        raise SpecError("grid: give presets or scenes, not both")
    if kind == "warehouse" and "scenes" in grid:
        raise SpecError("grid.scenes: a warehouse draws its orders from presets (grid.presets)")
    if "planners" not in grid:
        raise SpecError("grid.planners: missing")
    res = _resources(raw.get("resources", {}))
    base = Path(base)
    planners = [_planner(p) for p in _typed(_list(grid, "planners", None), "planners", "str")]
    seeds = _typed(_list(grid, "seeds", 0), "seeds", "int")
    if any(s < 0 for s in seeds):
        raise SpecError(f"grid.seeds: seeds must be non-negative integers, got {min(seeds)}")
    noises = _typed(_list(grid, "noises", 0.0), "noises", "number")
    limits = _typed(_list(grid, "time_limits", 180.0), "time_limits", "number")
    world = raw.get("world", "planar")
    build = _warehouse_cells if kind == "warehouse" else _solve_cells
    cells = build(raw, grid, base, backend, world, planners, seeds, noises, limits)
    if not cells:
        raise SpecError("grid: no cells")
    seen: dict[str, Cell] = {}
    for c in cells:
        if c.key in seen:
            raise SpecError(f"grid: {c.label!r} is listed twice (a scene named twice?)")
        seen[c.key] = c
    return Spec(kind, raw.get("name", name), tuple(cells), res, text)


def _resources(r) -> Resources:
    if not isinstance(r, dict):
        raise SpecError("resources: expected a table")
    bad = sorted(set(r) - set(RESOURCES))
    if bad:
        raise SpecError(f"resources.{bad[0]}: unknown field; known: {', '.join(RESOURCES)}")
    for k, v in r.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
            raise SpecError(f"resources.{k}: expected a non-negative number, got {v!r}")
    if "retries" in r and not isinstance(r["retries"], int):
        raise SpecError(f"resources.retries: expected an integer, got {r['retries']!r}")
    return Resources(cpus=float(r.get("cpus", 1.0)), gpus=float(r.get("gpus", 0.0)), retries=int(r.get("retries", 3)))


def _warehouse_cells(raw, grid, base, backend, world, planners, seeds, noises, limits) -> list[Cell]:
    from ..fleet.warehouse import WarehouseConfig, WarehouseError, parse_teams

    presets = _typed(_list(grid, "presets", "ch4"), "presets", "str")
    robots = _typed(_list(grid, "robots", 6), "robots", "int")
    orders = _typed(_list(grid, "orders", 50), "orders", "int")
    operators = _typed(_list(grid, "operators", 1), "operators", "int")
    predictor, digest = raw.get("predictor"), None
    if predictor is not None:
        predictor = str((base / predictor).resolve())
        if any(p == "pgf" for p, _ in planners):
            digest = _check_predictor(predictor, raw["predictor"], raw.get("costs", "ch4"))
    elif any(p == "pgf" for p, _ in planners):
        raise SpecError("predictor: planner pgf needs predictor = \"DIR\" (a folder written by rtc train)")
    cells = []
    for (planner, help_after), preset, r, n, h, noise, seed, limit in itertools.product(
            planners, presets, robots, orders, operators, noises, seeds, limits):
        try:
            cfg = WarehouseConfig(robots=r, orders=n, preset=preset, seed=seed, planner=planner, operators=h,
                                  allocator=raw.get("allocator", "fcfs"), time_limit=limit,
                                  help_after=help_after or 20.0, world_noise=noise, world=world, backend=backend,
                                  predictor=predictor if planner == "pgf" else None,
                                  teams=parse_teams(raw.get("teams"), r, h), costs=raw.get("costs", "ch4"))
        except WarehouseError as e:
            raise SpecError(str(e).replace("--", "")) from None
        conf = asdict(cfg)
        for k, v in ADDED_DEFAULTS.items():   # fields added later keep the keys of sweeps begun before them
            if conf.get(k) == v:
                del conf[k]
        label = f"{planner_label(conf)} {preset} R{r} N{n} H{h} noise {noise:g} seed {seed} limit {limit:g}"
        cells.append(Cell("warehouse", conf, label, {"predictor": digest} if planner == "pgf" else {}))
    return cells


def _check_predictor(path: str, given: str, costs: str = "ch4") -> str:
    """Load the predictors in ``path`` (refusing a folder rtc train did not write, or trained on other ``costs``
    than the sweep plans with); returns their digest."""
    from ..predict.train import Gain, PredictorError

    try:
        Gain(Path(path), costs=costs, user="this sweep")
    except PredictorError as e:
        raise SpecError(f"predictor {given!r}: {e}") from None
    h = hashlib.sha256()
    for kind in ("auto", "human"):
        h.update((Path(path) / kind / "meta.json").read_bytes())
    return h.hexdigest()


def _solve_cells(raw, grid, base, backend, world, planners, seeds, noises, limits) -> list[Cell]:
    from ..scene import SceneError, load
    from ..scene.random import PRESETS

    if any(p == "pgf" for p, _ in planners):
        raise SpecError("grid.planners: planner pgf allocates an operator over a fleet: use a warehouse sweep")
    if world not in ("planar", "3d"):
        raise SpecError(f"world: must be planar or 3d, got {world!r}")
    if any(t <= 0 or not math.isfinite(t) for t in limits):
        raise SpecError("grid.time_limits: must be positive numbers of seconds")
    if any(x < 0 or not math.isfinite(x) for x in noises):
        raise SpecError("grid.noises: must be non-negative numbers (m/s)")
    if "scenes" in grid:
        sources = []
        for p in _scene_files(_typed(_list(grid, "scenes", None), "scenes", "str"), base):
            try:
                load(p)
            except SceneError as e:
                raise SpecError(f"grid.scenes: {e}") from None
            sources.append({"preset": None, "scene": str(p), "scene_sha256": hashlib.sha256(p.read_bytes()).hexdigest()})
    else:
        sources = []
        for preset in _typed(_list(grid, "presets", "ch4"), "presets", "str"):
            if preset not in PRESETS:
                raise SpecError(f"grid.presets: unknown preset {preset!r}; choose one of {', '.join(PRESETS)}")
            sources.append({"preset": preset, "scene": None, "scene_sha256": None})
    cells = []
    for (planner, help_after), src, noise, seed, limit in itertools.product(planners, sources, noises, seeds, limits):
        cfg = {"planner": planner, "help_after": help_after or 20.0, **src, "seed": seed, "world_noise": noise,
               "time_limit": limit, "world": world, "backend": backend}
        where = src["preset"] or Path(src["scene"]).name
        paths = {"scene": Path(src["scene"]).name} if src["scene"] else {}     # the key: name and content, not where
        cells.append(Cell("solve", cfg, f"{planner_label(cfg)} {where} noise {noise:g} seed {seed} limit {limit:g}", paths))
    return cells


def planner_label(config: dict) -> str:
    """A cell's planner as a spec writes it: ``or-hitl-fixed:5`` for Fixed 5 (help after 5 s), else the name."""
    if config["planner"] == "or-hitl-fixed":
        return f"{config['planner']}:{config['help_after']:g}"
    return config["planner"]


def load_spec(path: Path) -> Spec:
    """Read and validate the spec file ``path``."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise SpecError(f"{path}: cannot read ({e.strerror or e})") from None
    except UnicodeDecodeError:
        raise SpecError(f"{path}: not a text file") from None
    try:
        return parse(text, path.parent, path.stem)
    except SpecError as e:
        raise SpecError(f"{path}: {e}") from None


__all__ = ["Cell", "Spec", "SpecError", "Resources", "parse", "load_spec", "cell_key", "planner_label"]
