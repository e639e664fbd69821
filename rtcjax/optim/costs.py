"""Cost terms of the thesis (ch. 4, eqs. 4.1–4.3; ch. 5's blocker term), pure and jittable.

Every function takes arrays shaped as in `rtcjax.dynamics.Rollout` — R robots,
K samples, n knots, N object slots — numpy or JAX arrays, and computes with
``jax.numpy`` (so it traces under ``jit``; eager calls return JAX arrays).
Distances are metres, forces newtons, costs unitless. A per-robot ``horizon``
h (R,) int judges costs and success at knot h (1 … n) instead of the last:
the terms that count per knot count only knots up to h.

A `Task` says, per robot, what the cost asks for: reach the goal slot, or push
an object slot to a target point (a human's high-level action).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from ..scene.gripper import ee_point
from ..scene.se2 import wrap_angle


@dataclass(frozen=True)
class CostConfig:
    """Weights, thresholds and success tests (defaults: thesis chapter 4)."""

    w_goal: float = 2000.0          # per metre of end-effector → goal distance at the final knot
    w_heading: float = 0.09         # metres of distance per radian of heading error
    reach_tol: float = 0.057        # m: ee–goal distance under which the heading term is dropped and the goal test may pass
    w_push: float = 2000.0          # per metre of pushed object → target distance at the final knot
    push_tol_cylinder: float = 0.10  # m: push success radius for cylinders
    push_tol_box: float = 0.05      # m: push success radius for boxes
    w_outside: float = 300.0        # per object per knot outside the shelf region
    outside_margin_x: float = 0.015  # m: region is x_min … x_max − margin
    outside_margin_y: float = 0.025  # m: region is y_min + margin … y_max − margin
    w_force: float = 50.0           # per object per knot whose max contact force exceeds the threshold
    force_threshold: float = 60.0   # N
    w_static: float = 300.0         # per knot in which the gripper touches a wall
    w_blocker: float = 0.0          # per non-goal object in the hand at the final knot (ch. 5: 450)
    success_threshold: float = 70.0  # total cost under which a trajectory counts as feasible

    @classmethod
    def preset(cls, name: str) -> "CostConfig":   # the names: COST_PRESETS
        """'ch4' (default values) or 'ch5' (thesis chapter 5, its numbers as written).

        With this gripper 'ch5' is far harder than the thesis's chapter 5 reads: feasible needs total ≤ 20 at
        4000 per metre, the end-effector point within 5 mm of the goal's centre (a goal of radius 0.03 m resting on
        the palm sits 35 mm short of it) and no contact over 40 N (the object sensors count the gripper's contacts too).
        16 ch5 scenes, native, 100 iterations: 0 solved against 15 with 'ch4' (benchmarks/RESULTS.md Session 45).
        """
        if name == "ch4":
            return cls()
        if name == "ch5":
            return cls(w_goal=4000.0, reach_tol=0.06, w_force=30.0, force_threshold=40.0, w_blocker=450.0, success_threshold=20.0)
        raise ValueError(f"unknown cost preset {name!r}; choose {' or '.join(COST_PRESETS)}")

    def with_(self, **kw) -> "CostConfig":
        return replace(self, **kw)


COST_PRESETS = ("ch4", "ch5")   # `CostConfig.preset` names


class Task(NamedTuple):
    """What each robot's cost asks for (a pytree of (R, …) arrays).

    goal_slot: (R,) int, the goal object's slot.
    push_slot: (R,) int, slot of the object to push, or −1 to reach the goal.
    target: (R, 2) push target (m); ignored when reaching.
    push_tol: (R,) push success radius (m).
    region: (R, 4) shelf region x_lo, x_hi, y_lo, y_hi for the outside term (m).
    mask: (R, N) bool, slots holding real objects (parked padding is never costed).
    """

    goal_slot: np.ndarray
    push_slot: np.ndarray
    target: np.ndarray
    push_tol: np.ndarray
    region: np.ndarray
    mask: np.ndarray


class Breakdown(NamedTuple):
    """Per-term costs, each (R, K); ``total`` is their sum."""

    reach: np.ndarray
    push: np.ndarray
    outside: np.ndarray
    force: np.ndarray
    static: np.ndarray
    blocker: np.ndarray
    total: np.ndarray


TERMS = ("reach", "push", "outside", "force", "static", "blocker")


def shelf_region(scene, cfg: CostConfig) -> tuple[float, float, float, float]:
    s = scene.shelf
    return (s.x_min, s.x_max - cfg.outside_margin_x, s.y_min + cfg.outside_margin_y, s.y_max - cfg.outside_margin_y)


def reach_task(bm, cfg: CostConfig = CostConfig()) -> Task:
    """The autonomous task for every robot of a `BatchModel`: reach its goal."""
    R = bm.R
    return Task(
        goal_slot=np.asarray(bm.goal_slot, np.int32),
        push_slot=np.full(R, -1, np.int32),
        target=np.zeros((R, 2)),
        push_tol=np.full(R, cfg.push_tol_cylinder),
        region=np.array([shelf_region(s, cfg) for s in bm.scenes]),
        mask=np.asarray(bm.mask),
    )


def with_push(task: Task, robot: int, slot: int, target, tol: float) -> Task:
    """``task`` with robot ``robot`` pushing ``slot`` to ``target`` (x, y)."""
    push, tgt, ptol = task.push_slot.copy(), task.target.copy(), task.push_tol.copy()
    push[robot], tgt[robot], ptol[robot] = slot, np.asarray(target, float), tol
    return task._replace(push_slot=push, target=tgt, push_tol=ptol)


def with_reach(task: Task, robot: int) -> Task:
    push = task.push_slot.copy()
    push[robot] = -1
    return task._replace(push_slot=push)


def _take(a, idx):
    """a (R, K, ..., N) → (R, K, ...) at per-robot slot idx (R,)."""
    a = jnp.asarray(a)
    idx = jnp.clip(jnp.asarray(idx), 0, a.shape[-1] - 1)
    shape = (a.shape[0],) + (1,) * (a.ndim - 1)
    return jnp.take_along_axis(a, jnp.reshape(idx, shape), axis=-1)[..., 0]


def at_knot(a, h):
    """a (R, K, n+1, ...) → (R, K, ...) at per-robot knot h (R,) int."""
    a = jnp.asarray(a)
    idx = jnp.reshape(jnp.asarray(h), (a.shape[0], 1, 1) + (1,) * (a.ndim - 3))
    return jnp.take_along_axis(a, idx, axis=2)[:, :, 0]


def reach_distance(robot_final, goal_xy, cfg: CostConfig):
    """(…) reach distance d: ee → goal centre, plus w_heading · heading error while d ≥ reach_tol.

    robot_final (…, 3) base poses; goal_xy (…, 2).
    """
    ee = ee_point(robot_final, jnp)
    d = jnp.hypot(goal_xy[..., 0] - ee[..., 0], goal_xy[..., 1] - ee[..., 1])
    bearing = jnp.arctan2(goal_xy[..., 1] - robot_final[..., 1], goal_xy[..., 0] - robot_final[..., 0])
    err = jnp.abs(wrap_angle(bearing - robot_final[..., 2], jnp))
    return jnp.where(d < cfg.reach_tol, d, d + cfg.w_heading * err)


def goal_reached(robot_final, objects_final, in_hand_final, goal_slot, cfg: CostConfig):
    """(R, K) bool: the goal object sits between the fingers, ee within reach_tol of it."""
    robot_final = jnp.asarray(robot_final)
    gx = _take(objects_final[..., 0], goal_slot)
    gy = _take(objects_final[..., 1], goal_slot)
    ee = ee_point(robot_final, jnp)
    near = jnp.hypot(gx - ee[..., 0], gy - ee[..., 1]) < cfg.reach_tol
    return near & _take(in_hand_final, goal_slot)


def push_distance(objects_final, task: Task):
    """(R, K) distance (m) of each robot's push object to its target at the final knot."""
    tgt = jnp.asarray(task.target)
    px = _take(objects_final[..., 0], task.push_slot) - tgt[:, None, 0]
    py = _take(objects_final[..., 1], task.push_slot) - tgt[:, None, 1]
    return jnp.hypot(px, py)


def _finals(ro, horizon):
    """(robot, objects, in_hand) at each robot's horizon knot (the last if None)."""
    if horizon is None:
        return jnp.asarray(ro.robot)[:, :, -1], jnp.asarray(ro.objects)[:, :, -1], jnp.asarray(ro.in_hand)[:, :, -1]
    return at_knot(ro.robot, horizon), at_knot(ro.objects, horizon), at_knot(ro.in_hand, horizon)


def breakdown(ro, task: Task, cfg: CostConfig, horizon=None) -> Breakdown:
    """Per-term costs (R, K) of a batch of rollouts ``ro`` (a `Rollout`) under ``task``.

    horizon: None (judge at the last knot) or (R,) int knots 1 … n.
    """
    objects = jnp.asarray(ro.objects)
    n = objects.shape[2] - 1
    task_mask = jnp.asarray(task.mask)
    mask = task_mask[:, None, None, :]  # (R, 1, 1, N)
    fin_rob, fin_obj, fin_hand = _finals(ro, horizon)
    pushing = jnp.asarray(task.push_slot) >= 0  # (R,)
    # (R, 1, n) intervals 0 … n−1 that count: those before the horizon
    h = jnp.full(objects.shape[0], n) if horizon is None else jnp.asarray(horizon)
    counted = (jnp.arange(n)[None, :] < h[:, None])[:, None, :]

    gxy = jnp.stack([_take(fin_obj[..., 0], task.goal_slot), _take(fin_obj[..., 1], task.goal_slot)], -1)
    reach = cfg.w_goal * reach_distance(fin_rob, gxy, cfg)

    push = cfg.w_push * push_distance(fin_obj, task)

    reg = jnp.asarray(task.region)[:, None, None, None, :]
    ox, oy = objects[:, :, 1:, :, 0], objects[:, :, 1:, :, 1]
    out = (ox < reg[..., 0]) | (ox > reg[..., 1]) | (oy < reg[..., 2]) | (oy > reg[..., 3])
    outside = cfg.w_outside * jnp.sum(out & mask & counted[..., None], axis=(-1, -2))

    hard = (jnp.asarray(ro.contact_force) > cfg.force_threshold) & mask & counted[..., None]
    force = cfg.w_force * jnp.sum(hard, axis=(-1, -2))

    static = cfg.w_static * jnp.sum(jnp.asarray(ro.robot_static_contact) & counted, axis=-1)

    goal_onehot = jnp.arange(objects.shape[-2])[None, :] == jnp.asarray(task.goal_slot)[:, None]  # (R, N)
    others = fin_hand & task_mask[:, None, :] & ~goal_onehot[:, None, :]
    blocker = cfg.w_blocker * jnp.sum(others, axis=-1)

    reach = jnp.where(pushing[:, None], 0.0, reach)
    push = jnp.where(pushing[:, None], push, 0.0)
    total = reach + push + outside + force + static + blocker
    unstable = jnp.asarray(ro.unstable)
    total = jnp.where(unstable | ~jnp.isfinite(total), jnp.inf, total)
    return Breakdown(reach, push, outside * 1.0, force * 1.0, static * 1.0, blocker * 1.0, total)


def success(ro, task: Task, bd: Breakdown, cfg: CostConfig, horizon=None):
    """(R, K) bool: the trajectory is feasible and ends in its task's goal test.

    Reach: total ≤ success_threshold and the goal is in the hand.
    Push: the object ends within push_tol of the target and the shared
    penalties (outside, force, static, blocker) total ≤ success_threshold.
    """
    fin_rob, fin_obj, fin_hand = _finals(ro, horizon)
    reached = goal_reached(fin_rob, fin_obj, fin_hand, task.goal_slot, cfg)
    ok_reach = (bd.total <= cfg.success_threshold) & reached
    penalties = bd.outside + bd.force + bd.static + bd.blocker
    ok_push = (push_distance(fin_obj, task) <= jnp.asarray(task.push_tol)[:, None]) & (penalties <= cfg.success_threshold)
    ok = jnp.where(jnp.asarray(task.push_slot)[:, None] >= 0, ok_push, ok_reach)
    return ok & ~jnp.asarray(ro.unstable)


__all__ = ["COST_PRESETS", 
    "CostConfig",
    "Task",
    "Breakdown",
    "TERMS",
    "reach_task",
    "with_push",
    "with_reach",
    "reach_distance",
    "goal_reached",
    "breakdown",
    "success",
    "shelf_region",
    "at_knot",
    "push_distance",
]
