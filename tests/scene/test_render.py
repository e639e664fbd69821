"""Top-down rendering: PNG/SVG files, the goal highlight, animated GIFs."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from PIL import Image

from rtcjax.scene.random import random_scene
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


def test_gif_has_t_frames(tmp_path, scene):
    T = 5
    poses = np.array([[o.x, o.y, o.yaw] for o in scene.objects])
    op = np.repeat(poses[None], T, axis=0)
    op[:, scene.goal_index, 0] += np.linspace(0.0, -0.02, T)
    rp = np.stack([np.linspace(0.0, 0.05, T), np.zeros(T), np.zeros(T)], axis=1)
    p = tmp_path / "roll.gif"
    render_frames_gif(scene, rp, op, np.linspace(0.0, 1.0, T), p, fps=10)
    with Image.open(p) as im:
        assert im.format == "GIF"
        assert im.n_frames == T
        sizes = set()
        for k in range(T):
            im.seek(k)
            sizes.add(im.size)
        assert len(sizes) == 1


def test_gif_static_rollout_keeps_frames(tmp_path, scene):
    # Nothing moves: Pillow must still keep every frame (not merge identical ones).
    T = 3
    poses = np.array([[o.x, o.y, o.yaw] for o in scene.objects])
    p = tmp_path / "still.gif"
    render_frames_gif(scene, np.zeros((T, 3)), np.repeat(poses[None], T, 0), np.zeros(T), p)
    with Image.open(p) as im:
        assert im.n_frames == T


def test_gif_shape_errors(tmp_path, scene):
    n = len(scene.objects)
    with pytest.raises(ValueError, match="object_poses"):
        render_frames_gif(scene, np.zeros((2, 3)), np.zeros((3, n, 3)), np.zeros(2), tmp_path / "x.gif")
    with pytest.raises(ValueError, match="openings"):
        render_frames_gif(scene, np.zeros((2, 3)), np.zeros((2, n, 3)), np.zeros(3), tmp_path / "x.gif")
