"""Top-down pictures of a scene (matplotlib, Agg; never opens a window).

The world x axis (forward, into the shelf) points right, y points up, so the
picture is the scene seen from above with equal aspect, in metres. A legend
below the plot names the marks: the robot's base trail, its base and
end-effector point, faint outlines where moved objects started, and faint
trails of sampled rollouts when given.
"""

from __future__ import annotations

from pathlib import Path

import math

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle as CirclePatch
from matplotlib.patches import Patch, Polygon, Rectangle

from . import gripper
from .controls import KNOT_DT
from .geometry import Circle, Rect, bounds
from .se2 import wrap_angle
from .spec import RobotPose, Scene

GOAL_COLOR = "#ffd700"         # gold
GOAL_EDGE = "#b8860b"          # dark goldenrod
OBJECT_COLOR = "#87b5e0"
OBJECT_EDGE = "#2f5d8a"
WALL_COLOR = "#808080"
FLOOR_COLOR = "#f2efe6"
GRIPPER_COLOR = "#404040"
EE_COLOR = "#d62728"
TRAIL_COLOR = "#9467bd"
START_ALPHA = 0.45             # outlines where moved objects started
SAMPLE_ALPHA = 0.18            # trails of sampled rollouts

_MARGIN = 0.05  # m around the drawn content


def _rect_polygon(r: Rect, **kw) -> Polygon:
    return Polygon(r.corners(), closed=True, **kw)


def _as_pose(p) -> tuple[float, float, float]:
    if isinstance(p, RobotPose):
        return p.x, p.y, p.yaw
    a = np.asarray(p, dtype=float).reshape(-1)
    if a.shape != (3,):
        raise ValueError(f"robot_pose: expected (x, y, yaw), got shape {np.shape(p)}")
    return float(a[0]), float(a[1]), float(a[2])


def _extent(scene: Scene, robot: tuple[float, float, float], opening: float, trail,
            starts: Scene | None = None) -> tuple[float, float, float, float]:
    """(x_min, x_max, y_min, y_max) of everything drawn, with a margin."""
    boxes = [bounds(w) for w in scene.shelf.walls().values()]
    if starts is not None:
        boxes += [bounds(o.footprint()) for o in starts.objects]
    boxes += [bounds(o.footprint()) for o in scene.objects]
    boxes += [bounds(f) for f in gripper.footprint(*robot, opening=opening)]
    x, y, yaw = robot
    boxes.append((x, x, y, y))
    ee = gripper.ee_point(np.array([x, y, yaw], float))
    boxes.append((ee[0], ee[0], ee[1], ee[1]))
    if trail is not None and len(trail):
        t = np.asarray(trail, float).reshape(-1, 3)
        boxes.append((t[:, 0].min(), t[:, 0].max(), t[:, 1].min(), t[:, 1].max()))
    b = np.asarray(boxes, float)
    return b[:, 0].min() - _MARGIN, b[:, 1].max() + _MARGIN, b[:, 2].min() - _MARGIN, b[:, 3].max() + _MARGIN


def _new_figure(extent, dpi: int = 100) -> Figure:
    w, h = extent[1] - extent[0], extent[3] - extent[2]
    width = 7.0
    height = min(max((width - 0.8) * h / max(w, 1e-6), 2.5), 10.0) + 1.3  # room for labels, title and legend
    fig = Figure(figsize=(width, height), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _points_per_metre(ax, extent) -> float:
    """Approximate drawing scale (points per metre) of ``ax`` showing ``extent`` at equal aspect."""
    fig = ax.figure
    pos = ax.get_position()
    w_pt = pos.width * fig.get_figwidth() * 72.0
    h_pt = pos.height * fig.get_figheight() * 72.0
    return min(w_pt / max(extent[1] - extent[0], 1e-6), h_pt / max(extent[3] - extent[2], 1e-6))


def _label(ax, o, fp, ppm: float, ee, is_goal: bool) -> None:
    """Name ``o`` inside its footprint, small enough to fit, and just above or below the end-effector dot
    when the dot would cover it."""
    inner = fp.r if isinstance(fp, Circle) else min(fp.hx, fp.hy)  # m: half the narrowest width
    size = float(np.clip(2.0 * inner * ppm * 0.8 / (0.62 * max(len(o.name), 1)), 3.5, 7.0))
    half_w, half_h = 0.31 * size * len(o.name) / ppm, 0.5 * size / ppm  # m
    dot = 4.0 / ppm  # m: the dot's radius with its rim
    x, y = o.x, o.y
    if abs(x - ee[0]) < half_w + dot and abs(y - ee[1]) < half_h + dot:
        y = ee[1] + (1.0 if y >= ee[1] else -1.0) * (half_h + dot)
    ax.text(x, y, o.name, ha="center", va="center", fontsize=size, zorder=5,
            fontweight="bold" if is_goal else "normal")


def _draw_footprint(ax, fp, **style) -> None:
    if isinstance(fp, Circle):
        ax.add_patch(CirclePatch((fp.x, fp.y), fp.r, **style))
    else:
        ax.add_patch(_rect_polygon(fp, **style))


def render_scene(
    scene: Scene,
    path=None,
    ax=None,
    robot_pose=None,
    object_poses=None,
    opening: float = 0.0,
    title: str | None = None,
    trail=None,
    samples=None,
    show_start: bool = True,
    legend: bool = True,
) -> Figure:
    """Draw ``scene`` from above and return the matplotlib Figure.

    ``robot_pose`` (x, y, yaw) or a RobotPose defaults to the scene's start pose;
    ``object_poses`` (N × 3) replaces the objects' poses, and with ``show_start``
    faint dashed outlines mark where the moved ones started (the scene's poses);
    ``opening`` is the finger opening 0 (closed) … 1 (open); ``trail`` is a
    (T, 3) sequence of robot base poses drawn as a line; ``samples`` (K, T, 3)
    base poses of sampled rollouts are drawn as faint trails behind it.
    ``legend`` adds a key below the plot. Saves to ``path`` when given (format
    from the extension, e.g. .png, .svg, .pdf). Draws into ``ax`` when given.
    """
    start = scene
    if object_poses is not None:
        op = np.asarray(object_poses, dtype=float)
        if op.shape != (len(scene.objects), 3):
            raise ValueError(f"object_poses: expected shape ({len(scene.objects)}, 3), got {op.shape}")
        scene = scene.with_poses(op)
    robot = _as_pose(scene.robot if robot_pose is None else robot_pose)
    if trail is not None:
        trail = np.asarray(trail, dtype=float)
        if trail.ndim != 2 or trail.shape[1] != 3:
            raise ValueError(f"trail: expected shape (T, 3), got {trail.shape}")
    if samples is not None:
        samples = np.asarray(samples, dtype=float)
        if samples.ndim != 3 or samples.shape[2] != 3:
            raise ValueError(f"samples: expected shape (K, T, 3), got {samples.shape}")
    opening = float(opening)
    moved = []
    if object_poses is not None and show_start:
        moved = [a for a, b in zip(start.objects, scene.objects)
                 if math.hypot(a.x - b.x, a.y - b.y) > 1e-3 or abs(wrap_angle(a.yaw - b.yaw, math)) > 1e-2]
    both = np.concatenate([t for t in (trail, samples) if t is not None], axis=None) if (
        trail is not None or samples is not None) else None
    extent = _extent(scene, robot, opening, both, start if moved else None)

    own = ax is None
    if own:
        fig = _new_figure(extent)
        ax = fig.add_subplot(1, 1, 1)
    else:
        fig = ax.figure
    ppm = _points_per_metre(ax, extent)

    s = scene.shelf
    # Shelf floor, walls and the open front edge.
    ax.add_patch(Rectangle((s.x_min, s.y_min), s.x_max - s.x_min, s.y_max - s.y_min, facecolor=FLOOR_COLOR,
                           edgecolor="none", zorder=0))
    for w in s.walls().values():
        ax.add_patch(_rect_polygon(w, facecolor=WALL_COLOR, edgecolor="#505050", linewidth=0.8, zorder=1))
    ax.plot([s.x_min, s.x_min], [s.y_min, s.y_max], linestyle="--", color="#a0a0a0", linewidth=0.8, zorder=1)

    # Where moved objects started: faint dashed outlines under everything else.
    for o in moved:
        edge = GOAL_EDGE if o.name == scene.goal else OBJECT_EDGE
        _draw_footprint(ax, o.footprint(), facecolor="none", edgecolor=edge,
                        linewidth=0.9, linestyle="--", alpha=START_ALPHA, zorder=2, gid="start-outline")

    # Objects.
    x, y, yaw = robot
    ee = gripper.ee_point(np.array([x, y, yaw], float))
    for o in scene.objects:
        is_goal = o.name == scene.goal
        fp = o.footprint()
        _draw_footprint(ax, fp, facecolor=GOAL_COLOR if is_goal else OBJECT_COLOR,
                        edgecolor=GOAL_EDGE if is_goal else OBJECT_EDGE, linewidth=2.5 if is_goal else 1.0,
                        zorder=4 if is_goal else 3)
        _label(ax, o, fp, ppm, ee, is_goal)

    # Sampled rollouts, faint, then the trail of robot poses.
    if samples is not None:
        for k in range(len(samples)):
            ax.plot(samples[k, :, 0], samples[k, :, 1], color=TRAIL_COLOR, linewidth=0.7, alpha=SAMPLE_ALPHA,
                    zorder=6, gid="sample-trail")
    if trail is not None and len(trail):
        ax.plot(trail[:, 0], trail[:, 1], color=TRAIL_COLOR, linewidth=1.4, zorder=6, label="robot trail")

    # Gripper: palm + fingers, base marker and end-effector point.
    for part in gripper.footprint(x, y, yaw, opening=opening):
        ax.add_patch(_rect_polygon(part, facecolor=GRIPPER_COLOR, edgecolor="black", linewidth=0.6, alpha=0.85,
                                   zorder=7))
    ax.plot([x, ee[0]], [y, ee[1]], color=GRIPPER_COLOR, linewidth=0.8, zorder=7)
    ax.plot([x], [y], marker="s", markersize=4, color=GRIPPER_COLOR, zorder=8)
    ax.plot([ee[0]], [ee[1]], marker="o", markersize=5, color=EE_COLOR, markeredgecolor="white",
            markeredgewidth=0.6, zorder=9)

    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x (m), forward")
    ax.set_ylabel("y (m)")
    ax.grid(True, linewidth=0.3, alpha=0.5)
    if title is not None:
        ax.set_title(title, fontsize=10)
    if legend:
        h = _legend_handles(trail=trail is not None and len(trail) > 0, samples=0 if samples is None else len(samples),
                            moved=bool(moved), goal=scene.goal in scene.names)
        if own:  # the layout engine keeps room for it below the plot
            fig.legend(handles=h, loc="outside lower center", ncols=min(len(h), 3), **_LEGEND_STYLE)
        else:
            ax.legend(handles=h, loc="upper center", bbox_to_anchor=(0.5, 0.0), borderaxespad=5.0,
                      ncols=min(len(h), 3), **_LEGEND_STYLE)

    if path is not None:
        fig.savefig(Path(path), dpi=fig.dpi)
    return fig


_LEGEND_STYLE = dict(fontsize=7, frameon=False, handlelength=1.6, columnspacing=1.2)


def _legend_handles(trail: bool, samples: int, moved: bool, goal: bool = True) -> list:
    """Legend entries for the marks drawn."""
    h = [Line2D([], [], marker="s", markersize=4, color=GRIPPER_COLOR, linestyle="none", label="robot base"),
         Line2D([], [], marker="o", markersize=5, color=EE_COLOR, linestyle="none", label="end-effector point")]
    if goal:
        h.append(Patch(facecolor=GOAL_COLOR, edgecolor=GOAL_EDGE, linewidth=1.5, label="goal"))
    if trail:
        h.append(Line2D([], [], color=TRAIL_COLOR, linewidth=1.4, label="base trail"))
    if samples:
        h.append(Line2D([], [], color=TRAIL_COLOR, linewidth=0.7, alpha=0.4, label=f"sampled rollouts ({samples})"))
    if moved:
        h.append(Patch(facecolor="none", edgecolor=OBJECT_EDGE, linestyle="--", alpha=0.7,
                       label="where objects started"))
    return h


def _interpolate(rp: np.ndarray, op: np.ndarray, gp: np.ndarray, m: int):
    """Poses between knots: ``m`` frames per knot interval, positions and openings linear, angles through the
    shorter way round. Returns (robot (F, 3), objects (F, N, 3), openings (F,), knot time (F,)), F = (T−1)·m + 1."""
    T = len(rp)
    s = np.arange((T - 1) * m + 1) / m           # knot time of each frame
    k = np.minimum(np.floor(s).astype(int), T - 2) if T > 1 else np.zeros(1, int)
    f = (s - k) if T > 1 else np.zeros(1)

    def lerp(a):
        if T == 1:
            return a[:1].copy()
        lo, hi = a[k], a[k + 1]
        d = hi - lo
        angles = a.ndim >= 2 and a.shape[-1] == 3
        if angles:
            d[..., 2] = wrap_angle(d[..., 2])
        out = lo + f.reshape((-1,) + (1,) * (a.ndim - 1)) * d
        if angles:
            out[..., 2] = wrap_angle(out[..., 2])
        return out

    return lerp(rp), lerp(op), lerp(gp), s


def render_frames_gif(
    scene: Scene,
    robot_poses,
    object_poses,
    openings,
    path,
    knot_dt: float = KNOT_DT,
    speed: float = 1.0,
    frames_per_knot: int = 4,
    title: str | None = None,
    outcome: str | None = None,
    hold_s: float = 1.5,
) -> Path:
    """Write an animated GIF of executed knots: ``robot_poses`` (T × 3), ``object_poses`` (T × N × 3) and
    ``openings`` (T) at knots ``knot_dt`` s apart (default 0.375 s).

    Plays at ``speed`` × real time (1 = real time) with ``frames_per_knot`` frames per knot, poses
    interpolated linearly between knots (angles the shorter way round), the base trail so far and faint
    outlines where moved objects started. Each frame's title holds ``title`` (e.g. the planner),
    ``outcome`` (e.g. "success") and the time since the first knot; the last frame stays ``hold_s`` s.
    Frame durations are whole 10 ms (GIF's unit), rounded so their sum keeps time. Returns the path written.
    """
    from PIL import Image

    rp = np.asarray(robot_poses, dtype=float)
    op = np.asarray(object_poses, dtype=float)
    gp = np.asarray(openings, dtype=float).reshape(-1)
    n = len(scene.objects)
    if rp.ndim != 2 or rp.shape[1] != 3 or len(rp) == 0:
        raise ValueError(f"robot_poses: expected shape (T, 3) with T >= 1, got {rp.shape}")
    T = len(rp)
    if op.shape != (T, n, 3):
        raise ValueError(f"object_poses: expected shape ({T}, {n}, 3), got {op.shape}")
    if gp.shape != (T,):
        raise ValueError(f"openings: expected shape ({T},), got {gp.shape}")
    for name, v in (("knot_dt", knot_dt), ("speed", speed)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{name}: must be a positive number, got {v!r}")
    if isinstance(frames_per_knot, bool) or not isinstance(frames_per_knot, (int, np.integer)) or frames_per_knot < 1:
        raise ValueError(f"frames_per_knot: must be a positive integer, got {frames_per_knot!r}")
    if not (isinstance(hold_s, (int, float)) and hold_s >= 0):
        raise ValueError(f"hold_s: must be a non-negative number, got {hold_s!r}")

    rf, of, gf, kt = _interpolate(rp, op, gp, int(frames_per_knot))
    F = len(rf)
    total = (T - 1) * knot_dt
    # One fixed view for all frames, so the picture does not jump.
    b = np.asarray([_extent(scene.with_poses(of[i]), tuple(rf[i]), float(gf[i]), None, scene) for i in range(F)])
    view = (b[:, 0].min(), b[:, 1].max(), b[:, 2].min(), b[:, 3].max())
    head = " — ".join(p for p in (title, outcome) if p)
    pace = "" if speed == 1 else f" (played at {speed:g}× speed)"

    fig = _new_figure(view, dpi=90)
    ax = fig.add_subplot(1, 1, 1)
    fig.legend(handles=_legend_handles(trail=True, samples=0, moved=True, goal=scene.goal in scene.names),
               loc="outside lower center", ncols=3,
               **_LEGEND_STYLE)
    frames = []
    for i in range(F):
        if i == 1:
            fig.set_layout_engine("none")  # keep the first frame's layout: same place every frame, and faster
        ax.clear()
        clock = f"t = {kt[i] * knot_dt:.2f} s of {total:.2f} s{pace}"
        render_scene(scene, ax=ax, robot_pose=rf[i], object_poses=of[i], opening=gf[i],
                     title=f"{head}\n{clock}" if head else clock, trail=rf[: i + 1], legend=False)
        ax.set_xlim(view[0], view[1])
        ax.set_ylim(view[2], view[3])
        fig.canvas.draw()
        rgba = np.asarray(fig.canvas.buffer_rgba())
        frames.append(Image.fromarray(rgba[..., :3].copy()))
    # Frame i starts at i·dt; durations in whole 10 ms whose running sum stays on that clock.
    step_ms = 1000.0 * knot_dt / frames_per_knot / speed
    edges = np.round(np.arange(F) * step_ms / 10.0).astype(int) * 10
    durations = [max(10, int(d)) for d in np.diff(edges)] + [max(10, int(round(hold_s * 100)) * 10)]
    path = Path(path)
    frames[0].save(path, format="GIF", save_all=True, append_images=frames[1:], duration=durations, loop=0,
                   disposal=1)
    return path
