"""The warehouse: R robots fulfil N orders one after another while H operators help (thesis §4.5.5).

Orders: order i is the random scene of ``preset`` seeded with (seed, i); a robot
that finishes one (success or failure) takes the next unassigned order. Every
order has the per-problem limit (default 180 s) counting planning, waiting for
and receiving help, and execution, as the thesis did.

The clock (simulated time, per robot): each robot has its own timeline. An
order's time is its planning compute — every batched iteration's measured wall
time charged in full to each robot that took part (the robot waited that long
for its plan; robots in one call overlap, so the fleet's wall time is far below
the sum) — plus the operator's response time (simulated for a simulated
operator), plus the time the request queued for a free operator, plus the
simulated execution (knots × 0.375 s). The order starts on its robot's
timeline where the robot's previous order ended. Operators are a pool in the
same simulated time (`OperatorPool`): a request made at time t that takes d s
is served by the operator free soonest, from max(t, free); requests of one
step are served in the order the allocator gives (`fcfs`: first come, first
served — the thesis's OR-HITL rule; the predictor issue's PGF allocator plugs
in the same way). With operator teams (``teams``) the pool splits: each
operator serves only its own team's robots, and each team bids and queues on
its own, as independent fleets that share the batched calls.

Event log (``events.jsonl`` in the run folder, schema `SCHEMA`): one JSON
object a line, appended and fsynced after every step; fields ``v`` (schema),
``type`` and, per type:

* ``iteration`` robot, order, iteration, n_objects, task ("goal" or "push"), reach, push, outside, force,
  static, blocker, total (the best trajectory's cost terms of that task), mean_cost, stuck,
  planning_s;
* ``request`` robot, order, reason (one of `rtcjax.optim.phases.REASONS`), iteration, t_s (the robot's simulated time), gain;
* ``answer`` robot, order, human_s, queued_s, t_s (when it arrived), action (or
  null), inputs, failed;
* ``withdrawn`` robot, order, iteration (of the request), reason ("solved": a feasible plan came first,
  "finished": the order ended), t_s: with ``plan_while_queued``, a request that no operator took;
* ``granted`` / ``refused`` (PGF) robot, order, iteration, waited_s, close_s: a
  bidding window closed; the highest bid (``granted``, with ``bidders``) asks the
  operator, the others plan on (a refused bid is a ``request`` never answered);
* ``operator`` operator, robot, start_s, end_s (a booked stretch of help);
* ``knot`` robot, order, t_s (its start), control [vx, vy, ω, open];
* ``outcome`` robot, order, start_s, end_s and the `SolveResult` fields;
* ``stopped`` robot, order, start_s, t_s (the robot's simulated time then): the robot was mid-order when its part
  ended (``--part-s``) or the run stopped on an error;
* ``part`` part (0 for a run's first part, then 1, 2, … for each resume), orders_done (finished before it): a
  part began. Its unfinished orders start again from scratch, so the events an order has in earlier parts are an
  aborted attempt: `rtcjax.optim.requests.final_attempts` drops them (the metrics, the report and the predictor's
  features read an order's last attempt only).

A killed run resumes from its log (``resume=True``): finished orders are kept,
never re-run; unfinished ones start again from scratch, each on its robot from the simulated time it began
there (`resume_slots`), so a resume keeps the run's timeline.
"""

from __future__ import annotations

import functools
import gzip
import json
import math
import os
import shutil
import statistics
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from ..dynamics.sharding import DeviceError, device_count, parse_devices
from ..optim import step as S
from ..optim.costs import COST_PRESETS, CostConfig
from ..optim.phases import FAILURES
from ..optim.planners import PLANNERS, load
from ..optim.requests import final_attempts, request_endings
from ..scene.build import build_model
from ..scene.random import PRESETS, random_scene
from .prefetch import Ahead, Builds, build_procs, switch_interval
from .solve import FleetRun, OperatorPool, Order, fcfs, highest_gain

SCHEMA = 1
ALLOCATORS = {"fcfs": fcfs, "pgf": highest_gain}


class WarehouseError(ValueError):
    """A warehouse run that cannot start (bad configuration, a run folder of another configuration)."""


class WarehouseStopped(RuntimeError):
    """A run that an error stopped part-way (a GPU fault, an engine error): ``summary`` is what was finished,
    written to the run folder like a part's (``complete`` false, ``stopped_by`` the error's first line);
    ``--resume`` continues it. The error itself is the ``__cause__``."""

    def __init__(self, summary: dict):
        super().__init__(summary["stopped_by"])
        self.summary = summary


@dataclass(frozen=True)
class WarehouseConfig:
    robots: int = 6
    orders: int = 50
    preset: str = "ch4"
    seed: int = 0
    planner: str = "or-hitl-adaptive"
    operators: int = 1
    operator: str = "simulated"
    allocator: str = "fcfs"
    time_limit: float = 180.0
    help_after: float = 20.0          # or-hitl-fixed: planning seconds without success before asking
    world_noise: float = 0.0
    world: str = "planar"
    mass_scale: float = 1.0
    friction_scale: float = 1.0
    backend: str = "auto"
    predictor: str | None = None      # planner pgf: the folder `rtc train` wrote (auto/ and human/)
    devices: int | str = 1            # local devices the robot axis is split over: N or "all" (mjx, mjx-warp)
    planning_clock_s: float | None = None   # s charged per batched planning call (None: measured wall time)
    bid_threshold: float = 1.0        # pgf: bid when the predicted gain exceeds this (cost units)
    bid_window: float = 2.0           # pgf: s a bidding window stays open (simulated time)
    sample_help: float = 0.1          # or-hitl-sampled: probability of asking at each iteration
    help_at: int = 6                  # or-hitl-early: the goal-task iteration of the one early request
    gate_minima: bool = False         # pgf: a local minimum bids only above bid_threshold too, else restarts
    plan_while_queued: bool = False   # a robot whose request queues plans on until an operator takes it
    max_help: int | None = None       # human inputs an order may get, then it plans on as autonomous (None: no cap)
    costs: str = "ch4"                # the planner's cost weights: ch4, or ch5 (thesis ch. 5: w_g 4000, forces over
                                      # 40 N, the blocker term c_b = 450 an object in the hand, feasible at ≤ 20);
                                      # a run folder written before the option planned with ch4
    teams: tuple = ()                 # robots per operator team, in robot-id order (H sizes summing to R): operator h
                                      # serves its team's robots only, H independent fleets of one operator side by
                                      # side in one batched fleet (`parse_teams`); (): every operator serves every robot

    def __post_init__(self):
        if self.planner not in PLANNERS:
            raise WarehouseError(f"unknown planner {self.planner!r}; choose one of {', '.join(PLANNERS)}")
        if self.preset not in PRESETS:
            raise WarehouseError(f"unknown preset {self.preset!r}; choose one of {', '.join(PRESETS)}")
        if self.planner == "pgf" and not self.predictor:
            raise WarehouseError("--planner pgf needs --predictor DIR (a folder written by rtc train)")
        if self.costs not in COST_PRESETS:
            raise WarehouseError(f"unknown cost preset {self.costs!r}; choose one of {', '.join(COST_PRESETS)}")
        if self.allocator not in ALLOCATORS:
            raise WarehouseError(f"unknown allocator {self.allocator!r}; choose one of {', '.join(ALLOCATORS)}")
        if self.operator not in ("simulated", "console"):
            raise WarehouseError(f"unknown operator {self.operator!r}; choose simulated or console (a person)")
        if self.operator == "console" and self.plan_while_queued:
            raise WarehouseError("--plan-while-queued: requests are queued in simulated time, for simulated operators only")
        if self.operator == "console" and self.operators != 1:
            raise WarehouseError("--operator console: one person at the console (--operators 1)")
        if self.robots < 1:
            raise WarehouseError(f"--robots must be at least 1, got {self.robots}")
        if self.orders < self.robots:
            raise WarehouseError(f"--orders ({self.orders}) must be at least --robots ({self.robots})")
        if self.operators < 1:
            raise WarehouseError(f"--operators must be at least 1, got {self.operators}")
        try:   # a list, from a config.json
            object.__setattr__(self, "teams", tuple(int(x) for x in self.teams))
        except (TypeError, ValueError):
            raise WarehouseError(f"--teams: need robots per operator team as whole numbers, got {self.teams!r}") from None
        if self.teams and (len(self.teams) != self.operators or sum(self.teams) != self.robots or min(self.teams) < 1):
            raise WarehouseError(f"--teams: need {self.operators} teams (one an operator) of at least one robot, "
                                 f"{self.robots} robots in all; got {len(self.teams)} teams of {sum(self.teams)}")
        if self.seed < 0:
            raise WarehouseError(f"--seed must be a non-negative integer, got {self.seed}")
        if not (self.time_limit > 0 and math.isfinite(self.time_limit)):
            raise WarehouseError(f"--time-limit must be a positive number of seconds, got {self.time_limit}")
        if not (self.help_after > 0 and math.isfinite(self.help_after)):
            raise WarehouseError(f"--help-after must be a positive number of seconds, got {self.help_after}")
        if not (self.world_noise >= 0 and math.isfinite(self.world_noise)):
            raise WarehouseError(f"--world-noise must be a non-negative number (m/s), got {self.world_noise}")
        if self.planning_clock_s is not None and not (self.planning_clock_s > 0 and math.isfinite(self.planning_clock_s)):
            raise WarehouseError(f"--planning-clock must be a positive number of seconds, got {self.planning_clock_s}")
        if not (math.isfinite(self.bid_threshold) and self.bid_window >= 0 and math.isfinite(self.bid_window)):
            raise WarehouseError(f"--bid-threshold must be finite and --bid-window non-negative, got {self.bid_threshold}, "
                                 f"{self.bid_window}")
        if not 0.0 <= self.sample_help <= 1.0:
            raise WarehouseError(f"--sample-help must be a probability in [0, 1], got {self.sample_help}")
        if self.max_help is not None and (isinstance(self.max_help, bool) or not isinstance(self.max_help, int)
                                          or self.max_help < 0):
            raise WarehouseError(f"--max-help must be a whole number of human inputs ≥ 0, got {self.max_help!r}")
        if self.help_at < 1:
            raise WarehouseError(f"--help-at must be an iteration ≥ 1, got {self.help_at}")
        if self.world not in ("planar", "3d"):
            raise WarehouseError(f"--world must be planar or 3d, got {self.world!r}")
        try:
            object.__setattr__(self, "devices", parse_devices(self.devices))
        except DeviceError as e:
            raise WarehouseError(str(e)) from None
        if self.backend == "native" and self.devices not in (1, "all"):   # "all" of one device is fine: checked at the run
            raise WarehouseError(f"--devices {self.devices} needs backend mjx or mjx-warp (native runs on the host's threads)")

    def team_of(self) -> np.ndarray | None:
        """Each robot id's operator team (R ints; None: one pool serves every robot)."""
        if not self.teams:
            return None
        return np.searchsorted(np.cumsum(self.teams), np.arange(self.robots), side="right")

    def same_run(self, other: "WarehouseConfig") -> bool:
        """Whether ``other`` continues this run (the backend and the devices may differ)."""
        return _run_fields(self) == _run_fields(other)


def parse_teams(spec: str | None, robots: int, operators: int) -> tuple:
    """``--teams``: "even" (R/H robots an operator) or "SxG[,SxG…]" (G teams of S robots each, in robot-id order);
    None or "": () (one pool). Raises `WarehouseError` for anything else."""
    if not spec:
        return ()
    if operators < 1:
        raise WarehouseError(f"--operators must be at least 1, got {operators}")
    if spec == "even":
        if robots % operators:
            raise WarehouseError(f"--teams even: the {robots} robots do not split evenly over {operators} operators")
        return (robots // operators,) * operators
    out = []
    for item in spec.split(","):
        size, x, count = item.strip().partition("x")
        if not (x and size.isdigit() and count.isdigit()):
            raise WarehouseError(f"--teams: {item.strip()!r} is not SIZExCOUNT (e.g. 5x60: 60 teams of 5 robots)")
        out += [int(size)] * int(count)
    return tuple(out)


def _run_fields(cfg: WarehouseConfig) -> dict:
    """What defines a run's results: everything but where it computes (backend, devices)."""
    d = asdict(cfg)
    d.pop("backend"), d.pop("devices")
    return d


def planner_config(cfg: WarehouseConfig, settings: dict | None = None):
    """The `PlannerConfig` every robot of warehouse ``cfg`` plans with (``settings``: more `PlannerConfig` fields)."""
    return load(cfg.planner, {"time_limit": cfg.time_limit, "help_after": cfg.help_after,
                              "cost": CostConfig.preset(cfg.costs),
                              "bid_threshold": cfg.bid_threshold, "bid_window": cfg.bid_window,
                              "sample_help": cfg.sample_help, "help_at": cfg.help_at, "gate_minima": cfg.gate_minima,
                              "plan_while_queued": cfg.plan_while_queued, "max_help": cfg.max_help, **(settings or {})})


def call_clock(step_s: float) -> Callable[[], float]:
    """A planning clock in simulated time: every reading advances ``step_s`` seconds.

    The step reads the clock before and after each batched call and charges the
    difference to every robot in it, so each call costs ``step_s`` whatever the machine's load or the fleet's size: the fleet
    behaves as if every robot had its own processor (the thesis ran ≤ 30 robots on
    96 vCPUs), and runs on a shared CPU compare planners fairly.
    """
    n = [0]

    def clock() -> float:
        n[0] += 1
        return n[0] * step_s

    return clock


def order_scene(preset: str, seed: int, i: int):
    """Order i's scene: the random ``preset`` scene seeded with (seed, i)."""
    return random_scene(preset, int(np.random.SeedSequence([seed, i]).generate_state(1)[0]))


def order_model(preset: str, seed: int, layout, timestep: float, shapes, i: int):
    """Order i's scene and its MuJoCo model in a fleet's ``layout`` (what `Builds` makes in a worker process)."""
    sc = order_scene(preset, seed, i)
    return sc, build_model(sc, layout, timestep, shapes=shapes)


class EventLog:
    """Append-only JSON lines, flushed and fsynced on `sync` (after each fleet step).

    A finished run's log may be archived as ``events.jsonl.gz`` (`archive`; results kept in git): `read`
    reads either, and opening an archived log to append (a resumed run) restores the plain file first.
    """

    def __init__(self, path: Path):
        self.path = Path(path)
        if not self.path.exists() and _gz(self.path).exists():
            _move(_gz(self.path), self.path, gzip.open, open)
        self._f = open(self.path, "a", encoding="utf-8")
        self._dirty = False

    @staticmethod
    def archive(path: Path) -> Path:
        """Compress the log ``path`` to ``path.gz`` (atomically; the plain file is removed); returns the archive.

        Refused (`WarehouseError`) while a run holds its folder's lock (it is still appending to the log), and
        when there is no plain log at ``path`` (none written, or archived already); nothing is changed then.
        """
        path = Path(path)
        if not path.is_file():
            raise WarehouseError(f"{path}: no event log to archive"
                                 + (f" (it is archived already: {_gz(path)})" if _gz(path).exists() else ""))
        lock = _lock(path.parent)
        try:
            return _move(path, _gz(path), open, lambda p, mode: gzip.open(p, mode, compresslevel=9))
        finally:
            lock.close()

    def write(self, type_: str, **fields) -> None:
        self._f.write(json.dumps({"v": SCHEMA, "type": type_, **fields}, default=_plain) + "\n")
        self._dirty = True

    def sync(self) -> None:
        if self._dirty:
            self._f.flush()
            os.fsync(self._f.fileno())
            self._dirty = False

    def close(self) -> None:
        self.sync()
        self._f.close()

    @staticmethod
    def read(path: Path) -> list[dict]:
        """Every complete event of ``path`` (a line cut short by a kill is dropped)."""
        out = []
        path = Path(path)
        src = _stored(path)
        if src is None:
            return out
        try:
            with open(src, encoding="utf-8") if src == path else gzip.open(src, "rt", encoding="utf-8") as f:
                for line in f:
                    try:
                        ev = json.loads(line)
                    except json.JSONDecodeError:
                        continue
                    if ev.get("v") != SCHEMA:
                        raise WarehouseError(f"{src}: event schema {ev.get('v')!r}, this rtcjax reads {SCHEMA}")
                    out.append(ev)
        except (EOFError, gzip.BadGzipFile, UnicodeDecodeError) as e:
            raise WarehouseError(f"{src}: not a readable event log ({e})") from None
        return out


def _gz(path: Path) -> Path:
    return path.with_name(path.name + ".gz")


def _move(src: Path, dst: Path, read, write) -> Path:
    """Rewrite ``src`` as ``dst`` through the openers ``read``/``write`` (plain ``open`` or ``gzip.open``),
    atomically (a temporary file, then a rename), then remove ``src``; returns ``dst``."""
    tmp = dst.with_name(f".{dst.name}.tmp")
    with read(src, "rb") as a, write(tmp, "wb") as b:
        shutil.copyfileobj(a, b)
    os.replace(tmp, dst)
    src.unlink()
    return dst


def _stored(path: Path) -> Path | None:
    """The file holding the log ``path``: the plain file, else its archive (`EventLog.archive`), else None."""
    return path if path.exists() else _gz(path) if _gz(path).exists() else None


def _plain(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if hasattr(o, "to_json"):
        return o.to_json()
    raise TypeError(f"not JSON: {type(o).__name__}")


def _lock(out: Path):
    """An exclusive lock on the run folder for this process (two runs into one folder would log orders twice)."""
    import fcntl

    f = open(out / ".lock", "a")
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        f.close()
        raise WarehouseError(f"{out}: another process is running this warehouse") from None
    return f


def _prepare(cfg: WarehouseConfig, out: Path, resume: bool) -> list[dict]:
    """Check the run folder; returns the events of earlier parts (resume)."""
    out = Path(out)
    conf = out / "config.json"
    if resume:
        if not conf.exists():
            raise WarehouseError(f"--resume: {out} holds no warehouse run (no config.json)")
        try:
            old = WarehouseConfig(**json.loads(conf.read_text()))
        except (ValueError, TypeError) as e:
            raise WarehouseError(f"--resume: {conf} is not a warehouse configuration ({e})") from None
        if not old.same_run(cfg):
            diff = [k for k, v in _run_fields(cfg).items() if _run_fields(old)[k] != v]
            raise WarehouseError(f"--resume: {out} belongs to another run ({', '.join(diff)} differ)")
        return EventLog.read(out / "events.jsonl")
    if conf.exists() or _stored(out / "events.jsonl") is not None:
        raise WarehouseError(f"{out} already holds a warehouse run; pass --resume to continue it, or another --out")
    try:
        out.mkdir(parents=True, exist_ok=True)
        tmp = out / ".config.json.tmp"
        tmp.write_text(json.dumps(asdict(cfg), indent=1))
        os.replace(tmp, conf)
    except OSError as e:
        raise WarehouseError(f"{out}: cannot write ({e.strerror or e})") from None
    return []


def resume_slots(robots: int, R: int, pending: list[int], events: list[dict]) -> tuple[list[int], list[int], np.ndarray]:
    """The fleet's R robots of a run (or a resumed run): (robot ids, first orders, each one's start s, simulated).

    A fresh run: robots 0 … R−1 take the first R orders at 0 s. A resume (``events``: the earlier parts' log)
    gives each order that was under way when the run stopped back to its robot, from the simulated time it began
    there (the end of that robot's last finished order), so a resumed run's timeline is the uninterrupted one's,
    not a new shift begun after it; the other slots go to the robots free earliest, with the next orders."""
    ends: dict[int, float] = {}
    for ev in events:
        if ev["type"] == "outcome":
            ends[ev["robot"]] = max(ends.get(ev["robot"], 0.0), ev["end_s"])
    todo = set(pending)
    on: dict[int, int] = {}   # pending order → the robot it was last seen on (its iterations, requests, knots, stop)
    for ev in events:
        if ev.get("order") in todo and ev.get("robot") is not None:
            on[ev["order"]] = int(ev["robot"])
    busy: dict[int, int] = {}   # robot → its order under way (a robot seen on two: the later one)
    for o, r in on.items():
        if r < robots:
            busy[r] = o
    taken = sorted(busy)[:R]
    idle = sorted((r for r in range(robots) if r not in busy), key=lambda r: (ends.get(r, 0.0), r))
    ids = sorted(taken + idle[:R - len(taken)])
    started = {busy[r] for r in taken}
    rest = iter(i for i in pending if i not in started)
    first = [busy[r] if r in busy else next(rest) for r in ids]
    return ids, first, np.array([ends.get(r, 0.0) for r in ids])


def run_warehouse(cfg: WarehouseConfig, out: Path, resume: bool = False, log: Callable[[str], None] | None = None,
                  progress: Callable[[dict], None] | None = None, clock: Callable[[], float] = time.perf_counter,
                  person=None, part_s: float | None = None, planner_settings: dict | None = None) -> dict:
    """Run (or resume) the warehouse ``cfg`` into the folder ``out``; returns the summary (also in summary.json).

    ``part_s``: stop after this many wall seconds (at the end of a fleet step) and write the summary of what is
    finished so far, with ``complete`` false; ``resume=True`` continues (orders unfinished at the stop start again).
    Long runs go in parts this way (a GPU call of at most 10 minutes each).

    ``person``: with ``cfg.operator == "console"``, the started `ConsoleOperator` (or any `Operator` that is not
    simulated) who answers every robot's requests; the page shows each robot's phase, order, iteration, cost
    and scene, and the queue in the allocator's order (if the person has ``update``, ``progress`` and
    ``set_allocator``). A person's times are measured wall time, never booked in simulated time.
    ``planner_settings``: more `PlannerConfig` settings (e.g. ``{"n_knots": 2}`` for a cheap test fleet); they
    are not part of ``cfg`` (a resumed run must pass the same) and the summary records them.
    """
    if cfg.operator == "console" and person is None:
        raise WarehouseError("--operator console needs the console (rtc warehouse starts it)")
    from ..dynamics.rollout import default_backend

    try:   # before anything is written
        devices = device_count(cfg.devices, default_backend() if cfg.backend == "auto" else cfg.backend)
    except DeviceError as e:
        raise WarehouseError(str(e)) from None

    gain = None
    if cfg.planner == "pgf":   # before anything is written
        from ..predict.train import Gain, PredictorError

        try:
            gain = Gain(Path(cfg.predictor), costs=cfg.costs, user="this warehouse")
        except PredictorError as e:
            raise WarehouseError(f"--predictor: {e}") from None
    if cfg.planning_clock_s is not None:
        clock = call_clock(cfg.planning_clock_s)
    try:
        switch = switch_interval()
        build_procs(cfg.orders)   # a bad RTC_BUILD_PROCS is refused before anything is written
    except ValueError as e:
        raise WarehouseError(str(e)) from None
    out = Path(out)
    events = _prepare(cfg, out, resume)
    lock = _lock(out)
    try:
        return _run(cfg, out, resume, events, progress, clock, person, gain, dict(planner_settings or {}), part_s, devices,
                    switch)
    finally:
        lock.close()


def _run(cfg, out, resume, events, progress, clock, person, gain, settings, part_s=None, devices=1,
         switch=None) -> dict:
    from ..dynamics.world import Mismatch
    from ..human.simulated import SimulatedOperator
    from ..scene.layout import Layout

    finished = {ev["order"]: ev for ev in events if ev["type"] == "outcome"}
    pending = [i for i in range(cfg.orders) if i not in finished]
    procs = build_procs(len(pending))   # by default none for a resume with few orders left to build
    t_wall = time.perf_counter()
    work = {"rollouts": 0, "steps": 0, "call_s": 0.0, "calls": 0, "worlds_run": 0, "warp": None, "buckets": None,
            "wall_s": None, "built_in_place": None}
    done_at: list[float] = []   # wall s (from t_wall) of the first and the latest order finished in this part
    spent_at: list[float] = []  # wall s (from t_wall) when the part's last order went to a robot
    failed: Exception | None = None   # what stopped the fleet part-way, if anything
    if pending:
        R = min(cfg.robots, len(pending))
        ids, first, base = resume_slots(cfg.robots, R, pending, events)
        begun = set(first)
        queue = [i for i in pending if i not in begun]
        if cfg.preset == "ch4-boxes":   # the fleet's layout covers its first scenes
            layout = Layout.covering([order_scene(cfg.preset, cfg.seed, i) for i in first])
        else:
            layout = Layout.of(order_scene(cfg.preset, cfg.seed, first[0]))
        planner = planner_config(cfg, settings)
        allocator = highest_gain if cfg.planner == "pgf" else ALLOCATORS[cfg.allocator]
        mm = Mismatch(cfg.mass_scale, cfg.friction_scale) if (cfg.mass_scale, cfg.friction_scale) != (1.0, 1.0) else None
        operator = None
        if planner.policy.answerer == "operator":
            operator = person if cfg.operator == "console" else SimulatedOperator(seed=cfg.seed, backend="native")
        on_update = None
        show_progress = cfg.operator == "console" and hasattr(person, "progress")
        if cfg.operator == "console" and hasattr(person, "update"):
            def on_update(r, phase, scene, plan):
                if show_progress:   # a console for fleets: the row names the order too (r: the robot's id)
                    person.update(r, phase, scene, plan, order=int(run.orders[slot_of[r]]))
                else:
                    person.update(r, phase, scene, plan)
        if cfg.operator == "console" and hasattr(person, "set_allocator"):
            person.set_allocator(allocator)   # the page's queue in the order this run serves requests
        elog = EventLog(out / "events.jsonl")
        elog.write("part", part=sum(e["type"] == "part" for e in events), orders_done=len(finished))
        pool = OperatorPool(cfg.operators, len(cfg.teams) or 1)
        team = None if not cfg.teams else cfg.team_of()[ids]   # by robot id: a resume keeps each robot's team
        slot_of = {rid: k for k, rid in enumerate(ids)}
        pool.on_book = lambda h, start, end, r: elog.write("operator", operator=h, robot=ids[r], start_s=start, end_s=end)
        counts = {"orders": len(finished), "successes": sum(bool(e["success"]) for e in finished.values()),
                  "total": cfg.orders}
        run = None
        last = [None]
        # every order's scene and model, the fleet's first ones too, in worker processes (RTC_BUILD_PROCS), in the
        # fleet's layout and the model defaults (its batch model is built with them below)
        from ..dynamics.model import make_batch_model
        from ..scene.physics import DEFAULT_TIMESTEP
        from ..scene.shapes import DEFAULT_SHAPES

        builds = Builds(functools.partial(order_model, cfg.preset, cfg.seed, layout, DEFAULT_TIMESTEP, DEFAULT_SHAPES),
                        procs)

        def on_finish(r, res):
            start = float(run.base_s[r])
            d = res.to_json()
            elog.write("outcome", robot=ids[r], order=int(run.orders[r]), start_s=start, end_s=start + res.total_time_s, **d)
            counts["orders"] += 1
            counts["successes"] += bool(res.success)
            now = time.perf_counter() - t_wall
            done_at[:] = [now, now] if not done_at else [done_at[0], now]

        def on_effect(run_, e):
            r = getattr(e, "robot", None)
            o, rid = (int(run_.orders[r]), ids[r]) if r is not None else (None, None)
            if isinstance(e, S.Iterated):
                elog.write("iteration", robot=rid, order=o, iteration=e.iteration, mean_cost=e.mean_cost, stuck=e.stuck,
                           planning_s=e.planning_s, n_objects=len(run_.bm.scenes[r].objects), task=e.task, **e.breakdown)
            elif isinstance(e, S.Ask):
                elog.write("request", robot=rid, order=o, reason=e.reason, iteration=e.iteration, t_s=run_.now_s(r), gain=e.gain)
            elif isinstance(e, S.Withdraw):
                elog.write("withdrawn", robot=rid, order=o, iteration=run_.asked_iteration.get(r), reason=e.reason,
                           t_s=run_.now_s(r))
            elif isinstance(e, S.Execute):
                elog.write("knot", robot=rid, order=o, t_s=run_.now_s(r), control=np.asarray(e.control, float).round(6).tolist())

        def on_answer(r, action, human_s, queued_s, inputs, failed):
            elog.write("answer", robot=ids[r], order=int(run.orders[r]), human_s=human_s, queued_s=queued_s,
                       t_s=run.asked_at.get(r, 0.0) + queued_s + human_s,
                       action=None if action is None else action.to_json(), inputs=inputs, failed=failed)

        def refill(done):
            new = {}
            for r in done:
                if queue:
                    i = queue.pop(0)
                    new[r] = ahead.take(i)
                    if not queue:
                        spent_at.append(time.perf_counter() - t_wall)
            want(queue[:ahead.limit])   # the next orders' scenes, models and Worlds, built while the fleet steps
            elog.sync()
            if progress is not None and counts != last[0]:
                progress(dict(counts))
                last[0] = dict(counts)
            return new

        try:
            builds.submit(first + queue[:max(8, R // 4)])
            built = builds.get_all(first)
            scenes = [sc for sc, _ in built]
            bm = make_batch_model(scenes, layout, DEFAULT_TIMESTEP, shapes=DEFAULT_SHAPES, models=[m for _, m in built])
            del built
            run = FleetRun(scenes, planner, cfg.backend, cfg.seed, cfg.world_noise, cfg.world, mm, log=None, clock=clock,
                           bm=bm, operator=operator, orders=first, robot_ids=ids, pool=pool,
                           allocator=allocator, team=team,
                           on_finish=on_finish, on_effect=on_effect, on_update=on_update, gain=gain,
                           on_progress=person.progress if show_progress else None, devices=devices)
        except BaseException:
            builds.close()
            raise
        run.base_s[:] = base
        if not queue:   # every order went to the fleet's first robots
            spent_at.append(time.perf_counter() - t_wall)

        def order_ahead(i):   # order i: its scene, its model in the fleet's layout (`Builds`) and its World
            sc, m = builds.get(i)
            return Order(sc, i, m, run.world_for(sc, m, i))

        # about two steps' worth of refills ahead (a step refills ~10 % of a ch4 fleet)
        ahead = Ahead(order_ahead, limit=max(8, R // 4))

        def want(keys):
            builds.submit(keys)
            ahead.want(keys)

        want(queue[:ahead.limit])

        def on_window(w):   # PGF: a bidding window closed
            its = run.fs.robots.iterations
            for r in w.losers:   # iteration: the bid's; close_iteration: the robot's when the window closed
                elog.write("refused", robot=ids[r], order=int(run.orders[r]), iteration=int(run.asked_iteration[r]),
                           close_iteration=int(its[r]), waited_s=w.waits[r], close_s=w.close_s)
            elog.write("granted", robot=ids[w.winner], order=int(run.orders[w.winner]),
                       iteration=int(run.asked_iteration[w.winner]), close_iteration=int(its[w.winner]),
                       waited_s=w.waits[w.winner], close_s=w.close_s, bidders=len(w.waits))

        run.on_answer, run.after_step, run.on_window = on_answer, elog.sync, on_window
        # the worker builds while the main thread waits in calls that need no Python, not beside its host work nor
        # beside Warp's callbacks (`Ahead`, `FleetRun.on_wait`)
        ahead.pause()
        run.on_wait = lambda waiting: ahead.resume() if waiting else ahead.pause()
        stop = None if part_s is None else (lambda: time.perf_counter() - t_wall >= part_s)
        old_switch = sys.getswitchinterval()
        if switch is not None:   # RTC_SWITCH_INTERVAL_S: the worker builds beside Warp's callbacks too
            sys.setswitchinterval(switch)
            run.wait_beside_callbacks = True
        try:
            run.run(refill, stop)
        except WarehouseError:   # bad input found on the way: one line, exit 2, as before the run
            raise
        except Exception as e:   # the finished orders are in the log: summarise them as a part, then stop
            failed = e
        finally:
            sys.setswitchinterval(old_switch)
            ahead.close()
            builds.close()
            work["built_in_place"] = builds.in_place
            for r in np.nonzero(S.active(run.fs))[0]:   # mid-order when the part ended: where each robot got to
                elog.write("stopped", robot=ids[r], order=int(run.orders[r]), start_s=float(run.base_s[r]),
                           t_s=run.now_s(int(r)))
            elog.close()
            work.update(run.work())
        if progress is not None:
            progress(dict(counts))
    wall = time.perf_counter() - t_wall
    events = EventLog.read(out / "events.jsonl")
    summary = summarise(cfg, events, wall, resumed=resume)
    summary.update(rollouts_last_part=work["rollouts"], fleet_steps_last_part=work["steps"], devices_last_part=devices,
                   switch_interval_s_last_part=switch,   # RTC_SWITCH_INTERVAL_S (None: unset)
                   # RTC_BUILD_PROCS, and how many orders' scenes and models were built in this process all the same
                   build_procs_last_part=procs, built_in_place_last_part=work["built_in_place"],
                   # wall s inside the batched rollout calls (the rest: the host's execution, refills, bookkeeping)
                   call_s_last_part=work["call_s"], calls_last_part=work["calls"], worlds_run_last_part=work["worlds_run"],
                   warp_last_part=work["warp"],   # mjx-warp: its contact pool and graph mode at the part's end
                   buckets_last_part=work["buckets"],   # JAX backends: the world counts a fused call ran at
                   wall_s_by_part_last_part=work["wall_s"],   # where the wall went (`rtcjax.fleet.solve.WALL_PARTS`)
                   orders_last_part=summary["orders"] - len(finished),
                   # warm-up (compiles, Warp's kernel build) and the rate after it, for throughput comparisons
                   first_order_wall_s_last_part=done_at[0] if done_at else None,
                   orders_per_wall_s_after_first_last_part=((summary["orders"] - len(finished) - 1) / (done_at[1] - done_at[0])
                                                            if done_at and done_at[1] > done_at[0] else None),
                   # when the queue ran dry (None: not in this part): the rest of the part is the last orders' tail
                   queue_spent_wall_s_last_part=spent_at[0] if spent_at else None,
                   complete=failed is None and summary["orders"] == cfg.orders)
    if failed is not None:
        first = (str(failed).strip().splitlines() or [""])[0]
        summary["stopped_by"] = f"{type(failed).__name__}: {first}"[:500]
    if settings:
        summary["planner_settings"] = {k: v if isinstance(v, (int, float, str, bool)) else repr(v) for k, v in settings.items()}
    _publish(cfg, summary, events, out)
    if failed is not None:
        raise WarehouseStopped(summary) from failed
    return summary


def _publish(cfg: WarehouseConfig, summary: dict, events: list[dict], out: Path) -> None:
    """Write ``summary`` to out/summary.json atomically, then the report and its pictures."""
    from .report import write_report

    tmp = out / ".summary.json.tmp"
    tmp.write_text(json.dumps(summary, indent=1))
    os.replace(tmp, out / "summary.json")
    write_report(cfg, summary, events, out)


def resummarise(out: Path) -> tuple[dict, dict]:
    """Re-derive the finished run ``out``'s summary.json and report from its event log, after a change to how
    metrics are read from events (what the run measured as it ran — its wall time, rollouts, fleet steps, devices
    and planner settings — is kept). Returns (old summary, new summary); refused while a run holds the folder."""
    out = Path(out)
    try:
        cfg = WarehouseConfig(**json.loads((out / "config.json").read_text()))
        old = json.loads((out / "summary.json").read_text())
    except (OSError, ValueError, TypeError) as e:
        raise WarehouseError(f"{out}: no finished warehouse run to summarise ({e})") from None
    stale = not (out / ".lock").exists()   # an archived run folder kept in git has none: leave none behind
    lock = _lock(out)
    try:
        events = EventLog.read(out / "events.jsonl")
        new = summarise(cfg, events, old["wall_s_last_part"], old.get("resumed", False))
        new.update({k: v for k, v in old.items() if k not in new})
        if json.dumps(new, sort_keys=True) != json.dumps(old, sort_keys=True):   # as stored: NaN equals NaN
            _publish(cfg, new, events, out)
    finally:
        lock.close()
        if stale:
            (out / ".lock").unlink(missing_ok=True)
    return old, new


def ci95(xs) -> float:
    """Half-width of the normal 95 % confidence interval of the mean."""
    xs = list(xs)
    return 1.96 * statistics.stdev(xs) / math.sqrt(len(xs)) if len(xs) > 1 else float("nan")


def rohe(successes: int, human_s: float) -> float:
    """Return on human effort: successes per minute of human time, plus one minute.

    After Fleet-DAgger (Hoque et al., CoRL 2022), which defines ROHE as the
    fleet's return divided by (1 + the human effort); here the return is the
    number of orders fulfilled and the effort the human time in minutes.
    """
    return successes / (1.0 + human_s / 60.0)


def summarise(cfg: WarehouseConfig, events: list[dict], wall_s: float, resumed: bool = False) -> dict:
    """The run's metrics from its event log (every part of a resumed run)."""
    events = final_attempts(events)   # an order's aborted attempts (restarted by a resume) are not counted
    outs = sorted((e for e in events if e["type"] == "outcome"), key=lambda e: e["order"])
    n = len(outs)
    succ = sum(bool(e["success"]) for e in outs)
    human = sum(e["human_time_s"] for e in outs)
    ends = request_endings(events)
    bids = [e for e, _ in ends]
    reqs = [e for e, end in ends if end == "answered"]   # requests an operator answered
    booked = [e for e in events if e["type"] == "operator"]
    makespan = max((e["end_s"] for e in outs), default=0.0)
    busy = sum(e["end_s"] - e["start_s"] for e in booked)

    def stats(key):
        xs = [float(e[key]) for e in outs]
        return {"mean": statistics.fmean(xs) if xs else float("nan"), "ci95": ci95(xs),
                "median": statistics.median(xs) if xs else float("nan")}

    return {
        "config": asdict(cfg),
        "operator_kind": "person" if cfg.operator == "console" else "simulated",
        "orders": n,
        "successes": succ,
        "success_rate": succ / n if n else float("nan"),
        "failures": {f: sum(e["failure"] == f for e in outs) for f in FAILURES[1:]},
        "optimisation_time_s": stats("planning_time_s"),
        "human_time_s": human,
        "human_time_per_order_s": stats("human_time_s"),
        "queued_time_s": sum(e.get("queued_time_s", 0.0) for e in outs),
        "queued_planning_s": sum(e.get("queued_planning_s", 0.0) for e in outs),
        "withdrawn": sum(end == "withdrawn" for _, end in ends),
        "mean_total_time_s": stats("total_time_s")["mean"],
        "total_time_s": stats("total_time_s"),
        "makespan_s": makespan,
        "orders_per_sim_hour": n / makespan * 3600.0 if makespan > 0 else float("nan"),
        "operator_utilisation": busy / (cfg.operators * makespan) if makespan > 0 else float("nan"),
        "requests": len(reqs),
        "bids": len(bids),
        "request_iteration_mean": statistics.fmean(e["iteration"] for e in reqs) if reqs else float("nan"),
        "first_help_iteration_mean": statistics.fmean(helped) if (helped := [e["first_help_iteration"] for e in outs
                                                                               if e.get("first_help_iteration") is not None])
        else float("nan"),
        "rohe": rohe(succ, human),
        "rohe_definition": "successes / (1 + human minutes) (after Fleet-DAgger's return on human effort)",
        "wall_s_last_part": wall_s,
        "resumed": resumed,
    }


__all__ = ["planner_config", "SCHEMA", "WarehouseConfig", "WarehouseError", "WarehouseStopped", "EventLog", "order_scene", "run_warehouse", "summarise",
           "resummarise", "rohe",
           "ALLOCATORS"]
