"""Random scene presets: determinism, counts, placement rules, bounded failure."""

from __future__ import annotations

import math
import re
import time

import pytest

from rtcjax.scene import SceneError, Shelf, from_dict, gripper, load, save, validate
from rtcjax.scene.geometry import bounds, separation
from rtcjax.scene.random import CLEARANCE, FRONT_MARGIN, PRESETS, random_scene
from rtcjax.scene.spec import MAX_OBJECTS

SEEDS = range(8)
COUNTS = {"ch4": 10, "ch4-boxes": 10, "ch5": 20, "ch3": 10, "heavy": 10, "heavy-corner": 10}


def test_presets_listed():
    assert set(PRESETS) == set(COUNTS)


@pytest.mark.parametrize("preset", PRESETS)
def test_same_seed_same_scene(preset):
    a, b = random_scene(preset, 123), random_scene(preset, 123)
    assert a.to_dict() == b.to_dict()
    assert a == b


@pytest.mark.parametrize("preset", PRESETS)
def test_different_seeds_differ(preset):
    dicts = [random_scene(preset, s).to_dict() for s in SEEDS]
    for i in range(len(dicts)):
        for j in range(i):
            assert dicts[i] != dicts[j]


@pytest.mark.parametrize("preset", PRESETS)
def test_counts_and_names(preset):
    s = random_scene(preset, 0)
    n = COUNTS[preset]
    assert len(s.objects) == n
    assert s.goal == "goal" and s.objects[0].name == "goal"
    assert s.names == ["goal"] + [f"o{i}" for i in range(1, n)]


@pytest.mark.parametrize("preset", PRESETS)
@pytest.mark.parametrize("n", [1, 2, 5])
def test_n_objects_override(preset, n):
    s = random_scene(preset, 7, n_objects=n)
    assert len(s.objects) == n
    validate(s)


def _check_placement(s):
    """Clearances the randomiser promises, stricter than validate's."""
    eps = 1e-9
    sh = s.shelf
    walls = sh.walls()
    robot = [p for o in (0.0, 1.0) for p in gripper.footprint(s.robot.x, s.robot.y, s.robot.yaw, opening=o)]
    fps = [o.footprint() for o in s.objects]
    for i, (o, fp) in enumerate(zip(s.objects, fps)):
        assert sh.x_min < o.x < sh.x_max and sh.y_min < o.y < sh.y_max
        assert bounds(fp)[0] >= sh.x_min + FRONT_MARGIN - eps, o.name
        for w in walls.values():
            assert separation(fp, w) >= CLEARANCE - eps, o.name
        for part in robot:
            assert separation(fp, part) >= CLEARANCE - eps, o.name
        for j in range(i):
            assert separation(fp, fps[j]) >= CLEARANCE - eps, (o.name, s.objects[j].name)


@pytest.mark.parametrize("preset", PRESETS)
def test_every_result_is_valid(preset):
    for seed in SEEDS:
        s = random_scene(preset, seed)
        assert validate(s) is s
        assert from_dict(s.to_dict()) == s
        _check_placement(s)


def test_round_trip_through_file(tmp_path):
    s = random_scene("ch4-boxes", 5)
    save(s, tmp_path / "s.json")
    assert load(tmp_path / "s.json").to_dict() == s.to_dict()


def test_ch4_goal_and_neighbourhood():
    for seed in SEEDS:
        s = random_scene("ch4", seed)
        assert s.shelf == Shelf()
        assert (s.robot.x, s.robot.y, s.robot.yaw) == (0.0, 0.0, 0.0)
        g = s.objects[s.goal_index]
        assert 0.38 <= g.x <= 0.56 and -0.25 <= g.y <= 0.25
        for o in s.objects:
            assert o.shape == "cylinder" and o.size == (0.03, 0.05)
            assert o.mass == 1.0 and o.friction == 0.3
            assert math.hypot(o.x - g.x, o.y - g.y) <= 0.30 + 1e-12


def test_ch4_boxes():
    for seed in SEEDS:
        s = random_scene("ch4-boxes", seed)
        g = s.objects[s.goal_index]
        assert g.shape == "cylinder" and 0.38 <= g.x <= 0.56 and -0.25 <= g.y <= 0.25
        boxes = [o for o in s.objects if o.shape == "box"]
        assert len(boxes) == 3
        assert all(o.name != "goal" for o in boxes)
        for b in boxes:
            assert b.size == (0.04, 0.07, 0.05) and b.mass == 2.0 and b.friction == 0.5
        assert len({round(b.yaw, 6) for b in boxes}) == 3  # random yaw
        assert all(-math.pi <= b.yaw <= math.pi for b in boxes)
        for o in s.objects:
            assert math.hypot(o.x - g.x, o.y - g.y) <= 0.30 + 1e-12
    # Which objects are boxes varies with the seed.
    picks = {tuple(o.name for o in random_scene("ch4-boxes", seed).objects if o.shape == "box") for seed in SEEDS}
    assert len(picks) > 1


def test_ch4_boxes_few_objects():
    s = random_scene("ch4-boxes", 0, n_objects=3)
    assert [o.shape for o in s.objects].count("box") == 2


def test_ch5():
    for seed in SEEDS:
        s = random_scene("ch5", seed)
        assert len(s.objects) == 20
        g = s.objects[s.goal_index]
        assert 0.50 <= g.x <= 0.56
        assert all(o.shape == "cylinder" and o.mass == 1.0 for o in s.objects)
    # "others anywhere": over a few seeds they cover the front and the back of the shelf.
    xs = [o.x for seed in SEEDS for o in random_scene("ch5", seed).objects[1:]]
    assert min(xs) < 0.30 and max(xs) > 0.50


@pytest.mark.parametrize("preset", ["heavy", "heavy-corner"])
def test_heavy_presets(preset):
    """10 kg cylinders around a 1 kg goal; heavy-corner presses the goal into the back-left corner."""
    for seed in SEEDS:
        s = random_scene(preset, seed)
        g = s.objects[s.goal_index]
        assert g.mass == 1.0 and all(o.mass == 10.0 for o in s.objects if o is not g)
        assert all(math.hypot(o.x - g.x, o.y - g.y) <= 0.25 + 1e-9 for o in s.objects)
        if preset == "heavy-corner":
            assert g.x >= s.shelf.x_max - 0.07 and g.y >= s.shelf.y_max - 0.09


def test_ch3():
    for seed in SEEDS:
        s = random_scene("ch3", seed)
        sh = s.shelf
        # The thesis code's shelf: interior 0.59 m deep, 0.58 m wide; the gripper just in front of it.
        assert (sh.x_min, sh.x_max, sh.y_min, sh.y_max, sh.wall_thickness, sh.wall_height) == (
            1.19, 1.78, -0.29, 0.29, 0.01, 0.31)
        assert (s.robot.x, s.robot.y, s.robot.yaw) == (pytest.approx(0.99), 0.0, 0.0)
        tips = max(bounds(p)[1] for p in gripper.footprint(s.robot.x, s.robot.y, s.robot.yaw))
        assert sh.x_min < tips < sh.x_min + 0.03
        assert len(s.objects) == 10
        for o in s.objects:
            assert o.shape == "cylinder" and o.size == (0.03, 0.05) and o.mass == 10.0 and o.friction == 0.3
        g = s.objects[s.goal_index]
        assert g.x >= (sh.x_min + sh.x_max) / 2


@pytest.mark.parametrize("preset, n", [("ch4", 200), ("ch5", 200), ("ch4-boxes", 100), ("ch3", 150)])
def test_impossible_request_raises(preset, n):
    t0 = time.perf_counter()
    with pytest.raises(SceneError) as e:
        random_scene(preset, 0, n_objects=n)
    assert time.perf_counter() - t0 < 30.0  # generous guard: it must return, not hang
    m = re.search(r"could place only (\d+) of (\d+) objects", str(e.value))
    assert m, str(e.value)
    placed, asked = int(m.group(1)), int(m.group(2))
    assert asked == n and 0 < placed < n
    # Says what to do with what the caller can change (the CLI has no option for tries).
    assert f"ask for {placed} or fewer" in str(e.value) and "more tries" not in str(e.value)


def test_object_cap():
    with pytest.raises(SceneError, match=f"n_objects: {MAX_OBJECTS + 1} objects; a scene holds at most {MAX_OBJECTS}"):
        random_scene("ch4", 0, n_objects=MAX_OBJECTS + 1)


def test_exhausted_tries_raise():
    with pytest.raises(SceneError, match=r"could place only \d+ of 20 objects") as e:
        random_scene("ch5", 0, max_tries=5)
    assert "5 tries" in str(e.value)


def test_unknown_preset_lists_presets():
    with pytest.raises(SceneError, match="unknown preset 'ch9'") as e:
        random_scene("ch9", 0)
    for p in PRESETS:
        assert p in str(e.value)


@pytest.mark.parametrize("kw", [dict(n_objects=0), dict(n_objects=-3), dict(n_objects=2.5), dict(max_tries=0),
                                dict(seed=-1), dict(seed="a")])
def test_bad_arguments(kw):
    args = dict(preset="ch4", seed=0) | kw
    with pytest.raises(SceneError, match=next(iter(kw))):
        random_scene(**args)


def test_keeps_clear_of_robot_reaching_into_shelf(monkeypatch):
    # The presets start the robot outside the shelf; move it in to see the gripper is avoided,
    # with the fingers closed and open.
    from dataclasses import replace

    import rtcjax.scene.random as rnd
    from rtcjax.scene import RobotPose

    monkeypatch.setitem(rnd._PRESETS, "ch5", replace(rnd._PRESETS["ch5"], robot=RobotPose(0.22, 0.05, 0.3)))
    for seed in SEEDS:
        s = random_scene("ch5", seed)
        assert s.robot == RobotPose(0.22, 0.05, 0.3)
        _check_placement(s)
