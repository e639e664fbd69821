"""The OMPL split as values: control space and samplers, state sampler, goals, metric, projection,
termination conditions, and the `Problem` that bundles them with a `Propagator`.

Shapes: B states or controls per batch, N object slots, nx state size. Controls (B, 4):
(vx m/s, vy m/s, ω rad/s, open 0…1), each held the propagator's duration. Samplers take an
explicit ``jax.random`` key and return numpy arrays (the planners' host side feeds them to the
propagator). Features (…, 5) are what the metric compares: gripper base (x, y, yaw) and the
(x, y) of one tracked object slot (the pushed object; zeros when none is tracked).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..dynamics.model import BatchModel
from ..dynamics.types import in_hand
from ..optim import costs as C
from ..optim.initial import STOP_SHORT, base_for_ee
from ..scene.se2 import wrap_angle
from .space import Propagator

N_FEATURES = 5


# -- controls -------------------------------------------------------------------------------
@dataclass(frozen=True)
class ControlSpace:
    """Box of controls: |vx|, |vy| ≤ ``v_max`` m/s, |ω| ≤ ``w_max`` rad/s; the fingers fixed at ``opening``."""

    v_max: float
    w_max: float
    opening: float

    @classmethod
    def reach(cls) -> "ControlSpace":
        """Thesis ch. 3 reaching: ≤ 0.05 per axis, fingers open."""
        return cls(0.05, 0.05, 1.0)

    @classmethod
    def push(cls) -> "ControlSpace":
        """Thesis ch. 3 pushing and approaching: ≤ 0.1 per axis, fingers closed."""
        return cls(0.1, 0.1, 0.0)

    @property
    def high(self) -> np.ndarray:
        return np.array([self.v_max, self.v_max, self.w_max])

    def clip(self, u) -> np.ndarray:
        u = np.asarray(u, float).copy()
        u[..., :3] = np.clip(u[..., :3], -self.high, self.high)
        u[..., 3] = self.opening
        return u


@dataclass(frozen=True)
class ControlSampler:
    """Uniform controls in the box (OMPL's ``ControlSampler``)."""

    space: ControlSpace

    def sample(self, key, B: int) -> np.ndarray:
        v = np.asarray(jax.random.uniform(key, (B, 3), minval=-1.0, maxval=1.0)) * self.space.high
        return np.concatenate([v, np.full((B, 1), self.space.opening)], axis=-1)


@dataclass(frozen=True)
class DirectedControlSampler:
    """Best of ``m`` random controls toward a target (OMPL's ``SimpleDirectedControlSampler``).

    `candidates` draws the (B·m) controls; the planner propagates them with its B nodes in one
    call and keeps, per node, the valid result nearest its target (`pick`).
    """

    space: ControlSpace
    m: int = 4
    steer: bool = True    # candidate 0 is the clipped control that would reach the target in free space

    def __post_init__(self):
        if self.m < 1:
            raise ValueError(f"directed control sampler: m must be at least 1, got {self.m}")

    def candidates(self, key, B: int, start=None, target=None, duration: float = 1.0) -> np.ndarray:
        """(B, m, 4) random controls; with ``steer`` and start/target features (B, 5), the first one
        is the free-space steering control (Δx/T, Δy/T, Δyaw/T), clipped to the box."""
        u = ControlSampler(self.space).sample(key, B * self.m).reshape(B, self.m, 4)
        if self.steer and start is not None and target is not None:
            a, b = np.asarray(start, float), np.asarray(target, float)
            v = np.stack([b[:, 0] - a[:, 0], b[:, 1] - a[:, 1], wrap_angle(b[:, 2] - a[:, 2])], -1) / duration
            u[:, 0] = self.space.clip(np.concatenate([v, np.zeros((B, 1))], -1))
        return u

    @staticmethod
    def pick(dist, valid) -> np.ndarray:
        """(B,) index of the best candidate: the nearest valid one (dist, valid: (B, m))."""
        return np.argmin(np.where(valid, dist, np.inf), axis=1)


# -- the metric and the projection ---------------------------------------------------------
@dataclass(frozen=True)
class Metric:
    """d = |Δ gripper xy| + w_yaw·|Δyaw| + w_obj·|Δ tracked object xy| (metres)."""

    w_yaw: float = 0.1
    w_obj: float = 0.0
    slot: int = -1           # tracked object slot, −1: none

    def features(self, bm: BatchModel, x) -> np.ndarray:
        """(…, 5) features of states x (…, nx)."""
        x = np.asarray(x, float)
        rob = x[..., bm.idx.robot_qpos]
        obj = x[..., bm.idx.obj_qpos[self.slot, :2]] if self.slot >= 0 else np.zeros(x.shape[:-1] + (2,))
        return np.concatenate([rob, obj], axis=-1)

    def distance(self, a, b, xp=jnp):
        """(…) distance between features a and b (…, 5), broadcasting."""
        dxy = xp.hypot(a[..., 0] - b[..., 0], a[..., 1] - b[..., 1])
        dyaw = xp.abs(wrap_angle(a[..., 2] - b[..., 2], xp))
        dobj = xp.hypot(a[..., 3] - b[..., 3], a[..., 4] - b[..., 4])
        return dxy + self.w_yaw * dyaw + self.w_obj * dobj


def projection(robot, xp=np):
    """(…, 3) KPIECE's projection of base poses (…, 3): the gripper's (x, y, yaw)."""
    return xp.asarray(robot)[..., :3]


# -- state sampling -------------------------------------------------------------------------
@dataclass(frozen=True)
class StateSampler:
    """Uniform features: gripper (x, y) in ``box`` (x_lo, x_hi, y_lo, y_hi) and yaw in ±``yaw_max``;
    the tracked object (if any) uniform in ``object_box``."""

    box: tuple[float, float, float, float]
    yaw_max: float = math.pi / 2
    object_box: tuple[float, float, float, float] | None = None

    @classmethod
    def for_scene(cls, bm: BatchModel, x0, tracked: bool = False) -> "StateSampler":
        """The shelf interior and the gripper's start, behind; the tracked object within the shelf."""
        s = bm.scenes[0].shelf
        rx = float(np.asarray(x0)[bm.idx.robot_qpos[0]])
        box = (min(rx, s.x_min) - 0.05, s.x_max, s.y_min, s.y_max)
        return cls(box, object_box=(s.x_min, s.x_max, s.y_min, s.y_max) if tracked else None)

    def sample(self, key, B: int) -> np.ndarray:
        u = np.asarray(jax.random.uniform(key, (B, 5)))
        lo = np.array([self.box[0], self.box[2], -self.yaw_max, 0.0, 0.0])
        hi = np.array([self.box[1], self.box[3], self.yaw_max, 0.0, 0.0])
        if self.object_box is not None:
            lo[3:], hi[3:] = [self.object_box[0], self.object_box[2]], [self.object_box[1], self.object_box[3]]
        return lo + u * (hi - lo)


# -- goals ----------------------------------------------------------------------------------
class Goal:
    """A goal region (OMPL's ``GoalSampleableRegion``): ``satisfied`` and ``distance`` of B propagated
    outcomes (robot (B, 3), objects (B, N, 3)), ``sample`` of B goal features (B, 5)."""

    def satisfied(self, robot, objects) -> np.ndarray:
        raise NotImplementedError

    def distance(self, robot, objects) -> np.ndarray:
        raise NotImplementedError

    def sample(self, key, B: int, robot, objects) -> np.ndarray:
        raise NotImplementedError


# the cost's goal test and reach distance, compiled once per shape (eager they dispatch op by op)
_reached = jax.jit(C.goal_reached, static_argnums=4)
_reach_distance = jax.jit(C.reach_distance, static_argnums=2)


@dataclass(frozen=True)
class ReachGoal(Goal):
    """The goal object between the open fingers, the ee within ``cost.reach_tol`` of it (`costs.goal_reached`)."""

    slot: int
    cost: C.CostConfig = C.CostConfig()
    yaw_spread: float = 0.2     # rad: goal samples' yaw spans the robot's yaw … the bearing to the goal, widened by this

    def satisfied(self, robot, objects):
        robot, objects = np.asarray(robot), np.asarray(objects)
        hand = in_hand(robot, objects)
        return np.asarray(_reached(robot[None], objects[None], hand[None], np.array([self.slot]), self.cost))[0]

    def distance(self, robot, objects):
        g = np.asarray(objects)[..., self.slot, :2]
        return np.asarray(_reach_distance(robot, g, self.cost))

    def sample(self, key, B, robot, objects):
        g = np.asarray(objects)[self.slot, :2]
        bearing = robot[2] + wrap_angle(math.atan2(g[1] - robot[1], g[0] - robot[0]) - robot[2], math)
        lo, hi = min(robot[2], bearing) - self.yaw_spread, max(robot[2], bearing) + self.yaw_spread
        yaw = np.asarray(jax.random.uniform(key, (B,), minval=lo, maxval=hi))
        d = np.stack([np.cos(yaw), np.sin(yaw)], -1)
        out = np.zeros((B, N_FEATURES))
        for i in range(B):
            out[i, :3] = base_for_ee(g - STOP_SHORT * d[i], yaw[i])
        return out


@dataclass(frozen=True)
class PushGoal(Goal):
    """Object ``slot`` within ``tol`` m of ``target`` (thesis ch. 3: 0.1 m)."""

    slot: int
    target: tuple[float, float]
    tol: float = 0.1
    behind: float = 0.085         # m: goal samples put the ee this far behind the target on the push line
                                  # (a 0.03 m cylinder's approach distance), the gripper keeping its yaw

    def satisfied(self, robot, objects):
        return self.distance(robot, objects) <= self.tol

    def distance(self, robot, objects):
        o = np.asarray(objects)[..., self.slot, :2]
        return np.hypot(o[..., 0] - self.target[0], o[..., 1] - self.target[1])

    def sample(self, key, B, robot, objects):
        o, t = np.asarray(objects)[self.slot, :2], np.asarray(self.target, float)
        line = t - o
        d = line / max(float(np.hypot(*line)), 1e-9)
        yaw = float(robot[2])
        jitter = np.asarray(jax.random.uniform(key, (B, 2), minval=-1.0, maxval=1.0)) * self.tol
        out = np.zeros((B, N_FEATURES))
        out[:, :3] = base_for_ee(t - self.behind * d, yaw)
        out[:, 3:] = t + jitter
        out[:, :2] += jitter
        return out


@dataclass(frozen=True)
class PoseGoal(Goal):
    """The gripper base within ``tol_xy`` m and ``tol_yaw`` rad of any of ``poses`` (k, 3)."""

    poses: tuple
    tol_xy: float = 0.02
    tol_yaw: float = 0.15

    def _err(self, robot):
        p = np.asarray(self.poses, float)[None]                        # (1, k, 3)
        r = np.asarray(robot, float)[..., None, :]                     # (B, 1, 3)
        dxy = np.hypot(*(r[..., :2] - p[..., :2]).transpose(2, 0, 1))  # (B, k)
        dyaw = np.abs(wrap_angle(r[..., 2] - p[..., 2]))
        return dxy, dyaw

    def satisfied(self, robot, objects):
        dxy, dyaw = self._err(robot)
        return np.any((dxy <= self.tol_xy) & (dyaw <= self.tol_yaw), axis=-1)

    def distance(self, robot, objects):
        dxy, dyaw = self._err(robot)
        return np.min(dxy + 0.1 * dyaw, axis=-1)

    def sample(self, key, B, robot, objects):
        p = np.asarray(self.poses, float)
        i = np.asarray(jax.random.randint(key, (B,), 0, len(p)))
        out = np.zeros((B, N_FEATURES))
        out[:, :3] = p[i]
        return out


# -- termination ----------------------------------------------------------------------------
class Status(NamedTuple):
    """What a termination condition reads: wall seconds since the start, solved, iterations."""

    elapsed_s: float
    solved: bool
    iterations: int


Termination = Callable[[Status], bool]


def time_limit(seconds: float) -> Termination:
    """Stop after ``seconds`` of wall time (OMPL's ``timedPlannerTerminationCondition``)."""
    if not (seconds > 0 and math.isfinite(seconds)):
        raise ValueError(f"time limit must be a positive number of seconds, got {seconds}")
    return lambda s: s.elapsed_s >= seconds


def solved() -> Termination:
    """Stop at the first solution (OMPL's ``exactSolnPlannerTerminationCondition``)."""
    return lambda s: s.solved


def iterations(n: int) -> Termination:
    """Stop after ``n`` iterations."""
    return lambda s: s.iterations >= n


def any_of(*conds: Termination) -> Termination:
    """Stop when any of ``conds`` says so (OMPL's ``plannerOrTerminationCondition``)."""
    return lambda s: any(c(s) for c in conds)


# -- the problem ----------------------------------------------------------------------------
@dataclass
class Problem:
    """One planning query: start state, goal, control space, propagator, metric and state sampler.

    ``clock`` measures planning time (wall seconds).
    """

    propagator: Propagator
    start: np.ndarray
    goal: Goal
    controls: ControlSpace
    metric: Metric = Metric()
    sampler: StateSampler | None = None
    clock: Callable[[], float] = field(default=time.perf_counter)

    def __post_init__(self):
        self.start = np.asarray(self.start, float)
        bm = self.bm
        if self.start.shape != (bm.nx,):
            raise ValueError(f"start state must be ({bm.nx},), got {self.start.shape}")
        if self.sampler is None:
            self.sampler = StateSampler.for_scene(bm, self.start, tracked=self.metric.slot >= 0)

    @property
    def bm(self) -> BatchModel:
        return self.propagator.bm

    def robot_objects(self, x):
        """(robot (…, 3), objects (…, N, 3)) of states (…, nx)."""
        x = np.asarray(x)
        return x[..., self.bm.idx.robot_qpos], x[..., self.bm.idx.obj_qpos]


def reach_problem(propagator: Propagator, start, cost: C.CostConfig = C.CostConfig(), **kw) -> Problem:
    """Reach the scene's goal object from ``start`` with the reaching control space."""
    bm = propagator.bm
    return Problem(propagator, start, ReachGoal(int(bm.goal_slot[0]), cost), ControlSpace.reach(), **kw)


def push_problem(propagator: Propagator, start, slot: int, target, tol: float = 0.1, **kw) -> Problem:
    """Push object ``slot`` to within ``tol`` of ``target`` with the pushing control space."""
    return Problem(propagator, start, PushGoal(int(slot), tuple(map(float, target)), tol), ControlSpace.push(),
                   metric=Metric(w_obj=1.0, slot=int(slot)), **kw)


def pose_problem(propagator: Propagator, start, poses, tol_xy: float = 0.02, tol_yaw: float = 0.15, **kw) -> Problem:
    """Bring the gripper to any of ``poses`` (k, 3) with the pushing control space (GRTC's approach)."""
    return Problem(propagator, start, PoseGoal(tuple(map(tuple, np.asarray(poses, float))), tol_xy, tol_yaw),
                   ControlSpace.push(), **kw)


__all__ = ["ControlSpace", "ControlSampler", "DirectedControlSampler", "Metric", "projection", "StateSampler", "Goal",
           "ReachGoal", "PushGoal", "PoseGoal", "Status", "Termination", "time_limit", "solved", "iterations", "any_of",
           "Problem", "reach_problem", "push_problem", "pose_problem", "N_FEATURES"]
