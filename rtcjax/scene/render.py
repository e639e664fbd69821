"""Top-down pictures of a scene (matplotlib, Agg; never opens a window).

The world x axis (forward, into the shelf) points right, y points up, so the
picture is the scene seen from above with equal aspect, in metres.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle as CirclePatch
from matplotlib.patches import Polygon, Rectangle

from . import gripper
from .geometry import Circle, Rect, bounds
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


def _extent(scene: Scene, robot: tuple[float, float, float], opening: float, trail) -> tuple[float, float, float, float]:
    """(x_min, x_max, y_min, y_max) of everything drawn, with a margin."""
    boxes = [bounds(w) for w in scene.shelf.walls().values()]
    boxes += [bounds(o.footprint()) for o in scene.objects]
    boxes += [bounds(f) for f in gripper.footprint(*robot, opening=opening)]
    x, y, yaw = robot
    boxes.append((x, x, y, y))
    ee = gripper.ee_point(np.array([x, y, yaw], float))
    boxes.append((ee[0], ee[0], ee[1], ee[1]))
    if trail is not None and len(trail):
        t = np.asarray(trail, float)
        boxes.append((t[:, 0].min(), t[:, 0].max(), t[:, 1].min(), t[:, 1].max()))
    b = np.asarray(boxes, float)
    return b[:, 0].min() - _MARGIN, b[:, 1].max() + _MARGIN, b[:, 2].min() - _MARGIN, b[:, 3].max() + _MARGIN


def _new_figure(extent) -> Figure:
    w, h = extent[1] - extent[0], extent[3] - extent[2]
    width = 7.0
    height = min(max((width - 0.8) * h / max(w, 1e-6), 2.5), 10.0) + 0.9  # room for labels and title
    fig = Figure(figsize=(width, height), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def render_scene(
    scene: Scene,
    path=None,
    ax=None,
    robot_pose=None,
    object_poses=None,
    opening: float = 0.0,
    title: str | None = None,
    trail=None,
) -> Figure:
    """Draw ``scene`` from above and return the matplotlib Figure.

    ``robot_pose`` (x, y, yaw) or a RobotPose defaults to the scene's start pose;
    ``object_poses`` (N × 3) replaces the objects' poses; ``opening`` is the
    finger opening 0 (closed) … 1 (open); ``trail`` is a (T, 3) sequence of robot
    poses drawn as a line. Saves to ``path`` when given (format from the
    extension, e.g. .png, .svg, .pdf). Draws into ``ax`` when given.
    """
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
    opening = float(opening)
    extent = _extent(scene, robot, opening, trail)

    if ax is None:
        fig = _new_figure(extent)
        ax = fig.add_subplot(1, 1, 1)
    else:
        fig = ax.figure

    s = scene.shelf
    # Shelf floor, walls and the open front edge.
    ax.add_patch(Rectangle((s.x_min, s.y_min), s.x_max - s.x_min, s.y_max - s.y_min, facecolor=FLOOR_COLOR,
                           edgecolor="none", zorder=0))
    for w in s.walls().values():
        ax.add_patch(_rect_polygon(w, facecolor=WALL_COLOR, edgecolor="#505050", linewidth=0.8, zorder=1))
    ax.plot([s.x_min, s.x_min], [s.y_min, s.y_max], linestyle="--", color="#a0a0a0", linewidth=0.8, zorder=1)

    # Objects.
    for o in scene.objects:
        is_goal = o.name == scene.goal
        style = dict(
            facecolor=GOAL_COLOR if is_goal else OBJECT_COLOR,
            edgecolor=GOAL_EDGE if is_goal else OBJECT_EDGE,
            linewidth=2.5 if is_goal else 1.0,
            zorder=4 if is_goal else 3,
        )
        fp = o.footprint()
        if isinstance(fp, Circle):
            ax.add_patch(CirclePatch((fp.x, fp.y), fp.r, **style))
        else:
            ax.add_patch(_rect_polygon(fp, **style))
        ax.text(o.x, o.y, o.name, ha="center", va="center", fontsize=7, zorder=5,
                fontweight="bold" if is_goal else "normal")

    # Trail of robot poses.
    if trail is not None and len(trail):
        ax.plot(trail[:, 0], trail[:, 1], color=TRAIL_COLOR, linewidth=1.2, zorder=6, label="robot trail")

    # Gripper: palm + fingers, base marker and end-effector point.
    x, y, yaw = robot
    for part in gripper.footprint(x, y, yaw, opening=opening):
        ax.add_patch(_rect_polygon(part, facecolor=GRIPPER_COLOR, edgecolor="black", linewidth=0.6, alpha=0.85,
                                   zorder=7))
    ee_x, ee_y = gripper.ee_point(np.array([x, y, yaw], float))
    ax.plot([x, ee_x], [y, ee_y], color=GRIPPER_COLOR, linewidth=0.8, zorder=7)
    ax.plot([x], [y], marker="s", markersize=4, color=GRIPPER_COLOR, zorder=8)
    ax.plot([ee_x], [ee_y], marker="o", markersize=5, color=EE_COLOR, zorder=8)

    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x (m), forward")
    ax.set_ylabel("y (m)")
    ax.grid(True, linewidth=0.3, alpha=0.5)
    if title is not None:
        ax.set_title(title)

    if path is not None:
        fig.savefig(Path(path), dpi=fig.dpi)
    return fig


def render_frames_gif(scene: Scene, robot_poses, object_poses, openings, path, fps: float = 8) -> Path:
    """Write an animated GIF of a rollout: frame t shows ``robot_poses[t]`` (T × 3),
    ``object_poses[t]`` (T × N × 3) and ``openings[t]`` (T), with the trail so far.
    Returns the path written."""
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
    if not fps > 0:
        raise ValueError(f"fps: must be positive, got {fps!r}")

    # One fixed view for all frames, so the picture does not jump.
    boxes = [_extent(scene.with_poses(op[t]), tuple(rp[t]), float(gp[t]), None) for t in range(T)]
    b = np.asarray(boxes)
    view = (b[:, 0].min(), b[:, 1].max(), b[:, 2].min(), b[:, 3].max())

    fig = _new_figure(view)
    frames = []
    for t in range(T):
        fig.clear()
        ax = fig.add_subplot(1, 1, 1)
        render_scene(scene, ax=ax, robot_pose=rp[t], object_poses=op[t], opening=gp[t],
                     title=f"frame {t + 1}/{T}", trail=rp[: t + 1])
        ax.set_xlim(view[0], view[1])
        ax.set_ylim(view[2], view[3])
        fig.canvas.draw()
        rgba = np.asarray(fig.canvas.buffer_rgba())
        frames.append(Image.fromarray(rgba[..., :3].copy()))
    path = Path(path)
    frames[0].save(path, format="GIF", save_all=True, append_images=frames[1:], duration=max(1, round(1000 / fps)),
                   loop=0)
    return path
