"""Top-down rendering: PNG/SVG files, the goal highlight, legend, start outlines, sampled trails, real-time GIFs."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from PIL import Image

from rtcjax.scene.random import random_scene
import rtcjax.scene.render as render
from rtcjax.scene import gripper
from rtcjax.scene.controls import KNOT_DT
from rtcjax.scene.render import GOAL_COLOR, OBJECT_COLOR, render_frames_gif, render_scene


def _rgb255(color) -> np.ndarray:
    return np.round(np.array(to_rgb(color)) * 255).astype(int)


def _pixels(path) -> np.ndarray:
    return np.asarray(Image.open(path).convert("RGB")).astype(int)


def _has_color(px: np.ndarray, color, tol: int = 2) -> bool:
    return bool((np.abs(px - _rgb255(color)).max(axis=-1) <= tol).any())


@pytest.fixture(scope="module")
def scene():
    return random_scene("ch4-boxes", 1)


def test_png_written(tmp_path, scene):
    p = tmp_path / "scene.png"
    fig = render_scene(scene, p, title="ch4-boxes")
    assert isinstance(fig, Figure)
    assert p.stat().st_size > 1000
    px = _pixels(p)
    assert px.ndim == 3 and px.shape[0] > 100 and px.shape[1] > 100
    assert len(np.unique(px.reshape(-1, 3), axis=0)) > 10  # not one colour
    assert _has_color(px, GOAL_COLOR)
    assert _has_color(px, OBJECT_COLOR)


def test_goal_colour_follows_goal(tmp_path, scene):
    # Without a goal among the drawn objects the gold disappears: the check above is not vacuous.
    from dataclasses import replace

    others = replace(scene, goal="nobody")  # render does not validate
    p = tmp_path / "nogoal.png"
    render_scene(others, p)
    assert not _has_color(_pixels(p), GOAL_COLOR)


def test_object_poses_override(tmp_path, scene):
    poses = np.array([[o.x, o.y, o.yaw] for o in scene.objects])
    g = scene.goal_index
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    render_scene(scene, a)
    moved = poses.copy()
    moved[g, 1] = -moved[g, 1] + 0.01
    render_scene(scene, b, object_poses=moved)
    assert not np.array_equal(_pixels(a), _pixels(b))
    with pytest.raises(ValueError, match="object_poses"):
        render_scene(scene, object_poses=poses[:-1])


def test_robot_trail_and_axes(scene):
    trail = np.array([[0.0, 0.0, 0.0], [0.05, 0.03, 0.1], [0.1, 0.0, 0.0]])
    fig = render_scene(scene, robot_pose=(0.1, 0.0, 0.0), opening=1.0, trail=trail, title="t")
    (ax,) = fig.axes
    assert ax.get_title() == "t"
    assert "x (m)" in ax.get_xlabel() and "y (m)" in ax.get_ylabel()
    assert ax.get_aspect() == 1.0
    lines = [ln for ln in ax.lines if len(ln.get_xdata()) == len(trail)]
    assert any(np.allclose(ln.get_xdata(), trail[:, 0]) for ln in lines)
    texts = {t.get_text() for t in ax.texts}
    assert set(scene.names) <= texts


def test_draw_into_given_axes(scene):
    fig = Figure()
    ax = fig.add_subplot(1, 2, 2)
    assert render_scene(scene, ax=ax) is fig
    assert len(ax.patches) >= len(scene.objects) + 3 + 3  # objects, walls, gripper parts


def test_other_formats(tmp_path, scene):
    p = tmp_path / "scene.svg"
    render_scene(scene, p)
    assert "<svg" in p.read_text()[:2000]


def _gif_durations(p) -> list[int]:
    with Image.open(p) as im:
        assert im.format == "GIF"
        out, sizes = [], set()
        for k in range(im.n_frames):
            im.seek(k)
            out.append(im.info["duration"])
            sizes.add(im.size)
        assert len(sizes) == 1
    return out


def _knots(scene, T):
    poses = np.array([[o.x, o.y, o.yaw] for o in scene.objects])
    op = np.repeat(poses[None], T, axis=0)
    op[:, scene.goal_index, 0] += np.linspace(0.0, -0.02, T)
    rp = np.stack([np.linspace(0.0, 0.05, T), np.zeros(T), np.zeros(T)], axis=1)
    return rp, op


def test_gif_plays_in_real_time(tmp_path, scene):
    """T knots 0.375 s apart: (T − 1) · 4 + 1 frames whose durations add up to the motion, then a hold."""
    T = 5
    rp, op = _knots(scene, T)
    p = tmp_path / "roll.gif"
    render_frames_gif(scene, rp, op, np.linspace(0.0, 1.0, T), p)
    d = _gif_durations(p)
    assert len(d) == (T - 1) * 4 + 1
    assert sum(d[:-1]) == round((T - 1) * KNOT_DT * 1000)  # 1.5 s of motion plays in 1.5 s
    assert d[-1] == 1500 and all(80 <= x <= 100 for x in d[:-1])


def test_gif_speed_and_frames_per_knot(tmp_path, scene):
    T = 3
    rp, op = _knots(scene, T)
    p = tmp_path / "fast.gif"
    render_frames_gif(scene, rp, op, np.zeros(T), p, speed=2.0, frames_per_knot=3, hold_s=0.5)
    d = _gif_durations(p)
    assert len(d) == (T - 1) * 3 + 1
    assert sum(d[:-1]) == pytest.approx((T - 1) * KNOT_DT * 1000 / 2, abs=10)
    assert d[-1] == 500
    with pytest.raises(ValueError, match="speed"):
        render_frames_gif(scene, rp, op, np.zeros(T), p, speed=0.0)
    with pytest.raises(ValueError, match="frames_per_knot"):
        render_frames_gif(scene, rp, op, np.zeros(T), p, frames_per_knot=0)


def test_gif_titles_carry_time_planner_and_outcome(tmp_path, scene, monkeypatch):
    titles = []
    real = render.render_scene

    def spy(*a, **kw):
        titles.append(kw["title"])
        return real(*a, **kw)

    monkeypatch.setattr(render, "render_scene", spy)
    T = 3
    rp, op = _knots(scene, T)
    render_frames_gif(scene, rp, op, np.zeros(T), tmp_path / "t.gif", title="autonomous", outcome="success")
    assert len(titles) == (T - 1) * 4 + 1
    assert titles[0] == "autonomous — success\nt = 0.00 s of 0.75 s"
    assert titles[-1].endswith("t = 0.75 s of 0.75 s")
    assert "t = 0.09 s" in titles[1]
    titles.clear()
    render_frames_gif(scene, rp, op, np.zeros(T), tmp_path / "u.gif", speed=2)  # old call, no title
    assert titles[0] == "t = 0.00 s of 0.75 s (played at 2× speed)"


def test_interpolation_between_knots():
    rp = np.array([[0.0, 0.0, 3.0], [0.1, 0.2, -3.0]])  # yaw crosses ±π: the short way round
    op = np.array([[[0.5, 0.0, 0.0]], [[0.6, 0.0, 1.0]]])
    r, o, g, t = render._interpolate(rp, op, np.array([0.0, 1.0]), 4)
    np.testing.assert_allclose(t, [0, 0.25, 0.5, 0.75, 1.0])
    np.testing.assert_allclose(r[2, :2], [0.05, 0.1])
    assert abs(abs(r[2, 2]) - np.pi) < 1e-9  # halfway between 3 and −3 through π, not 0
    np.testing.assert_allclose(o[1, 0], [0.525, 0.0, 0.25])
    np.testing.assert_allclose(g, [0, 0.25, 0.5, 0.75, 1.0])
    np.testing.assert_allclose(r[-1], rp[-1])


def test_gif_static_rollout_keeps_frames(tmp_path, scene):
    # Nothing moves: Pillow must still keep every frame (not merge identical ones).
    T = 3
    poses = np.array([[o.x, o.y, o.yaw] for o in scene.objects])
    p = tmp_path / "still.gif"
    render_frames_gif(scene, np.zeros((T, 3)), np.repeat(poses[None], T, 0), np.zeros(T), p)
    with Image.open(p) as im:
        assert im.n_frames == (T - 1) * 4 + 1


def _legend_texts(fig) -> set[str]:
    legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    return {t.get_text() for lg in legends for t in lg.get_texts()}


def test_legend_start_outlines_and_samples(tmp_path, scene):
    poses = np.array([[o.x, o.y, o.yaw] for o in scene.objects])
    fig = render_scene(scene)
    assert {"robot base", "end-effector point", "goal"} <= _legend_texts(fig)
    assert "where objects started" not in _legend_texts(fig)
    moved = poses.copy()
    moved[scene.goal_index, 0] -= 0.03
    moved[1, 2] += 0.5
    trail = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]])
    samples = trail[None] + np.linspace(-0.02, 0.02, 7)[:, None, None] * [0, 1, 0]
    p = tmp_path / "moved.png"
    fig = render_scene(scene, p, object_poses=moved, trail=trail, samples=samples)
    texts = _legend_texts(fig)
    assert {"base trail", "end-effector point", "robot base", "where objects started", "sampled rollouts (7)"} <= texts
    (ax,) = fig.axes
    outlines = [a for a in ax.patches if a.get_gid() == "start-outline"]
    assert len(outlines) == 2  # the two moved objects, not the others
    assert all(a.get_facecolor()[3] == 0.0 and a.get_linestyle() == "--" for a in outlines)
    assert len([ln for ln in ax.lines if ln.get_gid() == "sample-trail"]) == 7
    with pytest.raises(ValueError, match="samples"):
        render_scene(scene, samples=trail)


def test_labels_fit_and_leave_the_end_effector_dot(scene):
    g = scene.objects[scene.goal_index]
    pose = (g.x - gripper.EE_OFFSET, g.y, 0.0)  # end-effector point on the goal's centre
    fig = render_scene(scene, robot_pose=pose, opening=1.0)
    (ax,) = fig.axes
    fig.canvas.draw()
    to_px = ax.transData.transform
    label = next(t for t in ax.texts if t.get_text() == g.name)
    lx, ly = label.get_position()
    assert (lx, ly) != (g.x, g.y) and np.hypot(lx - g.x, ly - g.y) < g.radius  # moved, still inside the goal
    box = label.get_window_extent()
    dot = to_px([g.x, g.y])
    assert not (box.x0 <= dot[0] <= box.x1 and box.y0 <= dot[1] <= box.y1)
    for t in ax.texts:  # every name fits inside its object
        o = next(o for o in scene.objects if o.name == t.get_text())
        inner = o.size[0] if o.shape == "cylinder" else min(o.size[:2])
        w = t.get_window_extent().width
        scale = to_px([1.0, 0.0])[0] - to_px([0.0, 0.0])[0]  # px per m
        assert w < 2 * inner * scale, o.name


def test_gif_shape_errors(tmp_path, scene):
    n = len(scene.objects)
    with pytest.raises(ValueError, match="object_poses"):
        render_frames_gif(scene, np.zeros((2, 3)), np.zeros((3, n, 3)), np.zeros(2), tmp_path / "x.gif")
    with pytest.raises(ValueError, match="openings"):
        render_frames_gif(scene, np.zeros((2, 3)), np.zeros((2, n, 3)), np.zeros(3), tmp_path / "x.gif")
