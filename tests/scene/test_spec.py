"""Scene JSON parsing and validation: every bad input names its field."""

from __future__ import annotations

import copy
import json
import math
import re
from dataclasses import replace

import time

import numpy as np
import pytest

from rtcjax.scene import RobotPose, Scene, SceneError, SceneObject, Shelf, from_dict, load, save, validate
from rtcjax.scene.geometry import Circle, Rect, overlapping_pairs, separation
from rtcjax.scene.spec import MAX_OBJECTS


def base() -> dict:
    """A valid scene: goal cylinder, a rotated box, a second cylinder."""
    return {
        "version": 1,
        "shelf": {"x_min": 0.20, "x_max": 0.595, "y_min": -0.405, "y_max": 0.405,
                  "wall_thickness": 0.01, "wall_height": 0.31},
        "robot": {"x": 0.0, "y": 0.0, "yaw": 0.0},
        "goal": "goal",
        "objects": [
            {"name": "goal", "shape": "cylinder", "radius": 0.03, "half_height": 0.05,
             "mass": 1.0, "friction": 0.3, "x": 0.50, "y": 0.10, "yaw": 0.0},
            {"name": "b1", "shape": "box", "half_extents": [0.04, 0.07, 0.05],
             "mass": 2.0, "friction": 0.5, "x": 0.40, "y": -0.15, "yaw": 0.3},
            {"name": "c1", "shape": "cylinder", "radius": 0.03, "half_height": 0.05,
             "mass": 1.0, "friction": 0.3, "x": 0.30, "y": 0.0, "yaw": 0.0},
        ],
    }


def mutated(fn) -> dict:
    d = base()
    fn(d)
    return d


def obj(d, i):
    return d["objects"][i]


def put(d, i, **kw):
    d["objects"][i].update(kw)


def raises_field(text: str):
    return pytest.raises(SceneError, match=re.escape(text))


def test_base_is_valid():
    s = from_dict(base())
    assert s.names == ["goal", "b1", "c1"]
    assert s.goal_index == 0
    assert s.objects[1].size == (0.04, 0.07, 0.05)


BAD = {
    # version
    "version-unknown": (lambda d: d.update(version=2), "version: unknown version 2"),
    "version-string": (lambda d: d.update(version="1"), "version: unknown version '1'"),
    "version-bool": (lambda d: d.update(version=True), "version: unknown version True"),
    "version-missing": (lambda d: d.pop("version"), "version: missing"),
    # top level
    "top-missing-shelf": (lambda d: d.pop("shelf"), "scene.shelf: missing"),
    "top-missing-robot": (lambda d: d.pop("robot"), "scene.robot: missing"),
    "top-missing-goal": (lambda d: d.pop("goal"), "scene.goal: missing"),
    "top-missing-objects": (lambda d: d.pop("objects"), "scene.objects: missing"),
    "top-unknown": (lambda d: d.update(colour="red"), "scene.colour: unknown key"),
    # shelf
    "shelf-missing": (lambda d: d["shelf"].pop("wall_height"), "shelf.wall_height: missing"),
    "shelf-unknown": (lambda d: d["shelf"].update(depth=0.4), "shelf.depth: unknown key"),
    "shelf-not-object": (lambda d: d.update(shelf=[1, 2]), "shelf: expected a JSON object, got an array"),
    "shelf-x-order": (lambda d: d["shelf"].update(x_max=0.1), "shelf.x_max: must be greater"),
    "shelf-y-order": (lambda d: d["shelf"].update(y_max=-0.5), "shelf.y_max: must be greater"),
    "shelf-thickness-zero": (lambda d: d["shelf"].update(wall_thickness=0.0), "shelf.wall_thickness: must be positive"),
    "shelf-height-negative": (lambda d: d["shelf"].update(wall_height=-0.3), "shelf.wall_height: must be positive"),
    "shelf-string": (lambda d: d["shelf"].update(x_min="0.2"), "shelf.x_min: expected a number"),
    # robot
    "robot-missing": (lambda d: d["robot"].pop("yaw"), "robot.yaw: missing"),
    "robot-unknown": (lambda d: d["robot"].update(z=0.1), "robot.z: unknown key"),
    "robot-bool": (lambda d: d["robot"].update(x=False), "robot.x: expected a number"),
    # objects list
    "objects-empty": (lambda d: d.update(objects=[]), "objects: expected a non-empty list"),
    "objects-not-list": (lambda d: d.update(objects={"a": 1}), "objects: expected a non-empty list"),
    "object-not-object": (lambda d: d["objects"].insert(0, "goal"), "objects[0]: expected a JSON object, got a string"),
    # object keys
    "object-missing-mass": (lambda d: obj(d, 0).pop("mass"), "objects[0].mass: missing"),
    "object-missing-name": (lambda d: obj(d, 2).pop("name"), "objects[2].name: missing"),
    "object-missing-half-extents": (lambda d: obj(d, 1).pop("half_extents"), "objects[1].half_extents: missing"),
    "object-missing-radius": (lambda d: obj(d, 2).pop("radius"), "objects[2].radius: missing"),
    "object-unknown": (lambda d: put(d, 2, colour="red"), "objects[2].colour: unknown key"),
    "object-box-with-radius": (lambda d: put(d, 1, radius=0.03), "objects[1].radius: unknown key"),
    "object-missing-shape": (lambda d: obj(d, 0).pop("shape"), "objects[0].shape: missing"),
    "object-unknown-shape": (lambda d: put(d, 0, shape="sphere"), "objects[0].shape: unknown shape 'sphere'"),
    "object-shape-number": (lambda d: put(d, 1, shape=3), "objects[1].shape: unknown shape 3"),
    "object-bad-name": (lambda d: put(d, 2, name="c 1"), "objects[2].name"),
    "object-empty-name": (lambda d: put(d, 2, name=""), "objects[2].name"),
    "object-name-number": (lambda d: put(d, 2, name=7), "objects[2].name"),
    # sizes and masses
    "radius-zero": (lambda d: put(d, 0, radius=0.0), "objects[0].radius: must be positive"),
    "radius-negative": (lambda d: put(d, 2, radius=-0.01), "objects[2].radius: must be positive"),
    "half-height-zero": (lambda d: put(d, 0, half_height=0), "objects[0].half_height: must be positive"),
    "half-extent-negative": (lambda d: put(d, 1, half_extents=[0.04, 0.07, -0.05]),
                             "objects[1].half_extents[2]: must be positive"),
    "half-extent-zero": (lambda d: put(d, 1, half_extents=[0.0, 0.07, 0.05]),
                         "objects[1].half_extents[0]: must be positive"),
    "half-extents-short": (lambda d: put(d, 1, half_extents=[0.04, 0.07]), "objects[1].half_extents: expected 3 numbers"),
    "half-extents-not-list": (lambda d: put(d, 1, half_extents=0.04), "objects[1].half_extents: expected 3 numbers"),
    "mass-zero": (lambda d: put(d, 1, mass=0.0), "objects[1].mass: must be positive"),
    "mass-negative": (lambda d: put(d, 0, mass=-1.0), "objects[0].mass: must be positive"),
    "mass-string": (lambda d: put(d, 0, mass="1"), "objects[0].mass: expected a number"),
    "mass-bool": (lambda d: put(d, 0, mass=True), "objects[0].mass: expected a number"),
    "friction-negative": (lambda d: put(d, 2, friction=-0.1), "objects[2].friction: must be between 0.01 and 2"),
    # physically meaningful ranges
    "mass-huge": (lambda d: put(d, 0, mass=1e30), "objects[0].mass: must be between 0.01 and 1000 kg, got 1e+30"),
    "mass-tiny": (lambda d: put(d, 1, mass=0.001), "objects[1].mass: must be between 0.01 and 1000 kg"),
    "friction-huge": (lambda d: put(d, 2, friction=1e9), "objects[2].friction: must be between 0.01 and 2, got"),
    "friction-zero": (lambda d: put(d, 2, friction=0), "objects[2].friction: must be between 0.01 and 2"),
    "radius-huge": (lambda d: put(d, 0, radius=0.5), "objects[0].radius: must be between 0.005 and 0.3 m"),
    "radius-tiny": (lambda d: put(d, 2, radius=0.001), "objects[2].radius: must be between 0.005 and 0.3 m"),
    "half-height-huge": (lambda d: put(d, 0, half_height=2.0), "objects[0].half_height: must be between"),
    "half-extent-huge": (lambda d: put(d, 1, half_extents=[0.04, 7.0, 0.05]),
                         "objects[1].half_extents[1]: must be between 0.005 and 0.3 m"),
    "mass-huge-int": (lambda d: put(d, 0, mass=10**400), "objects[0].mass: must be finite"),
    # names and goal
    "duplicate-name": (lambda d: put(d, 2, name="goal"), "objects[2].name: duplicate name 'goal'"),
    "goal-absent": (lambda d: d.update(goal="cup"), "goal: 'cup' is not among the objects"),
    "goal-not-string": (lambda d: d.update(goal=0), "goal: expected an object name"),
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_field(name):
    fn, text = BAD[name]
    with raises_field(text):
        from_dict(mutated(fn))


@pytest.mark.parametrize("top, kind", [([], "an array"), ("scene", "a string"), (None, "null"), (3, "a number")])
def test_top_level_not_object(top, kind):
    with raises_field(f"scene: the file must hold one JSON object") as e:
        from_dict(top)
    assert str(e.value).endswith(f"got {kind}")


def test_null_file_says_what_is_wrong(tmp_path):
    p = tmp_path / "null.json"
    p.write_text("null")
    with pytest.raises(SceneError) as e:
        load(p)
    msg = str(e.value)
    assert "must hold one JSON object" in msg and msg.endswith("got null") and "NoneType" not in msg


def test_limits_accept_their_ends():
    """The ranges are inclusive: 1000 kg walls, 0.01 kg, friction 0.01 and 2, sizes 0.005 and 0.3 m."""
    from_dict(mutated(lambda d: (put(d, 1, mass=1000.0, friction=2.0), put(d, 2, mass=0.01, friction=0.01))))
    from_dict(mutated(lambda d: (put(d, 2, radius=0.005, half_height=0.3))))


NONFINITE_FIELDS = [
    (lambda d, v: put(d, 0, x=v), "objects[0].x"),
    (lambda d, v: put(d, 1, y=v), "objects[1].y"),
    (lambda d, v: put(d, 2, yaw=v), "objects[2].yaw"),
    (lambda d, v: put(d, 0, radius=v), "objects[0].radius"),
    (lambda d, v: put(d, 0, half_height=v), "objects[0].half_height"),
    (lambda d, v: put(d, 1, half_extents=[0.04, v, 0.05]), "objects[1].half_extents[1]"),
    (lambda d, v: put(d, 1, mass=v), "objects[1].mass"),
    (lambda d, v: put(d, 2, friction=v), "objects[2].friction"),
    (lambda d, v: d["shelf"].update(x_max=v), "shelf.x_max"),
    (lambda d, v: d["shelf"].update(wall_thickness=v), "shelf.wall_thickness"),
    (lambda d, v: d["robot"].update(yaw=v), "robot.yaw"),
]
NONFINITE = [float("nan"), float("inf"), float("-inf")]


@pytest.mark.parametrize("value", NONFINITE, ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize("case", range(len(NONFINITE_FIELDS)))
def test_nonfinite_dict(case, value):
    fn, field = NONFINITE_FIELDS[case]
    d = base()
    fn(d, value)
    with raises_field(f"{field}: must be finite"):
        from_dict(d)


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity"])
@pytest.mark.parametrize("case", [0, 4, 6, 8, 10])
def test_nonfinite_file(tmp_path, case, literal):
    fn, field = NONFINITE_FIELDS[case]
    d = base()
    fn(d, {"NaN": math.nan, "Infinity": math.inf, "-Infinity": -math.inf}[literal])
    text = json.dumps(d)
    assert literal in text  # the file really holds the non-standard literal json.loads accepts
    p = tmp_path / "scene.json"
    p.write_text(text)
    with pytest.raises(SceneError) as e:
        load(p)
    assert str(p) in str(e.value)
    assert f"{field}: must be finite" in str(e.value)


def test_huge_integer_literal_in_file(tmp_path):
    text = json.dumps(base()).replace('"mass": 2.0', '"mass": 1' + "0" * 400, 1)
    p = tmp_path / "big.json"
    p.write_text(text)
    with raises_field("objects[1].mass: must be finite"):
        load(p)


# ---------------------------------------------------------------------------
# Geometry


def test_cylinder_cylinder_overlap():
    with raises_field("objects[2] (c1): overlaps objects[0] (goal)"):
        from_dict(mutated(lambda d: put(d, 2, x=0.45, y=0.10)))  # centres 0.05 apart, radii 0.03 + 0.03
    from_dict(mutated(lambda d: put(d, 2, x=0.4399, y=0.10)))  # 0.0601 apart: clear


def test_box_cylinder_overlap():
    with raises_field("objects[2] (c1): overlaps objects[1] (b1)"):
        from_dict(mutated(lambda d: (put(d, 1, yaw=0.0), put(d, 2, x=0.40, y=-0.06))))  # 0.01 into the box side
    # Beside the box corner: bounding boxes overlap, the shapes do not (corner distance 0.035 > 0.03).
    from_dict(mutated(lambda d: (put(d, 1, yaw=0.0), put(d, 2, x=0.465, y=-0.055))))
    # 0.02 clear of the box's short side, until the box turns its long side that way.
    from_dict(mutated(lambda d: (put(d, 1, yaw=0.0), put(d, 2, x=0.49, y=-0.15))))
    with raises_field("objects[2] (c1): overlaps objects[1] (b1)"):
        from_dict(mutated(lambda d: (put(d, 1, yaw=math.pi / 2), put(d, 2, x=0.49, y=-0.15))))


def _two_boxes(d, x, y, yaw_a, yaw_b):
    put(d, 1, x=0.40, y=-0.15, yaw=yaw_a)
    d["objects"][2] = {"name": "b2", "shape": "box", "half_extents": [0.04, 0.07, 0.05],
                       "mass": 2.0, "friction": 0.5, "x": x, "y": y, "yaw": yaw_b}


def test_box_box_rotated_overlap():
    # Side by side along x, 0.005 apart: fine until b2 turns by 90 degrees.
    from_dict(mutated(lambda d: _two_boxes(d, 0.485, -0.15, 0.0, 0.0)))
    with raises_field("objects[2] (b2): overlaps objects[1] (b1)"):
        from_dict(mutated(lambda d: _two_boxes(d, 0.485, -0.15, 0.0, math.pi / 2)))


def test_box_box_both_rotated():
    c = math.cos(math.pi / 4)
    # Both at 45 degrees, offset along their shared x axis: 0.004 gap though the bounding boxes overlap.
    far, near = 0.084, 0.076
    from_dict(mutated(lambda d: _two_boxes(d, 0.40 + far * c, -0.15 + far * c, math.pi / 4, math.pi / 4)))
    with raises_field("objects[2] (b2): overlaps objects[1] (b1)"):
        from_dict(mutated(lambda d: _two_boxes(d, 0.40 + near * c, -0.15 + near * c, math.pi / 4, math.pi / 4)))


@pytest.mark.parametrize(
    "fn, text",
    [
        (lambda d: put(d, 0, x=0.575), "objects[0] (goal): overlaps wall_back"),
        (lambda d: put(d, 0, y=0.39), "objects[0] (goal): overlaps wall_left"),
        (lambda d: put(d, 0, y=-0.39, x=0.55), "objects[0] (goal): overlaps wall_right"),
        (lambda d: put(d, 1, x=0.55, yaw=math.pi / 4), "objects[1] (b1): overlaps wall_back"),
        (lambda d: put(d, 1, y=-0.35, yaw=0.0), "objects[1] (b1): overlaps wall_right"),
    ],
    ids=["back", "left", "right", "box-back-rotated", "box-right"],
)
def test_wall_overlap(fn, text):
    with raises_field(text):
        from_dict(mutated(fn))


def test_box_near_back_wall_fits_unrotated():
    from_dict(mutated(lambda d: put(d, 1, x=0.55, yaw=0.0)))  # reaches x = 0.59 < 0.595


@pytest.mark.parametrize(
    "fn",
    [lambda d: put(d, 0, x=0.70), lambda d: put(d, 0, x=0.10), lambda d: put(d, 0, y=0.5),
     lambda d: put(d, 0, y=-1.0)],
    ids=["behind", "in-front", "left", "right"],
)
def test_centre_outside_shelf(fn):
    with raises_field("objects[0] (goal): centre"):
        from_dict(mutated(fn))


def test_sticks_out_of_open_front():
    with raises_field("objects[2] (c1): sticks out of the open front"):
        from_dict(mutated(lambda d: put(d, 2, x=0.21, y=0.2)))


@pytest.mark.parametrize(
    "robot, text",
    [
        ({"x": 0.40, "y": 0.10, "yaw": 0.0}, "robot: starts inside objects[0] (goal)"),
        ({"x": 0.305, "y": 0.10, "yaw": 0.0}, "robot: starts inside objects[0] (goal)"),  # fingers only
        ({"x": 0.45, "y": 0.30, "yaw": 0.0}, "robot: starts inside wall_back"),
        ({"x": 0.30, "y": 0.37, "yaw": 0.0}, "robot: starts inside wall_left"),
        ({"x": 0.30, "y": -0.25, "yaw": -math.pi / 2}, "robot: starts inside wall_right"),
    ],
    ids=["object", "object-fingers", "back-wall", "left-wall", "right-wall-turned"],
)
def test_robot_starts_inside(robot, text):
    with raises_field(text):
        from_dict(mutated(lambda d: d.update(robot=robot)))


@pytest.mark.parametrize(
    "robot",
    [{"x": 0.0, "y": 0.60, "yaw": 0.0}, {"x": -0.1, "y": -0.40, "yaw": 0.0}],
    ids=["beside-left-wall", "straddling-right-wall-line"],
)
def test_robot_starts_outside_the_wall_lines(robot):
    """The planar model's walls are half-planes: a gripper beside the shelf would start inside one."""
    with raises_field("robot: starts outside the lines of the shelf's walls"):
        from_dict(mutated(lambda d: d.update(robot=robot)))


# ---------------------------------------------------------------------------
# Many objects: a cap, and validation that does not grow as N²


def grid(n: int, r: float = 0.01, step: float = 0.025) -> dict:
    """A valid scene of ``n`` small cylinders on a grid inside the ch4 shelf (the goal first)."""
    d = base()
    cols = int((0.40 - 0.25) / step) + 1
    objs = []
    for k in range(n):
        x, y = 0.25 + step * (k % cols), -0.38 + step * (k // cols)
        objs.append({"name": "goal" if k == 0 else f"c{k}", "shape": "cylinder", "radius": r, "half_height": 0.05,
                     "mass": 1.0, "friction": 0.3, "x": round(x, 6), "y": round(y, 6), "yaw": 0.0})
    assert objs[-1]["y"] < 0.38, "grid does not fit"
    d["objects"] = objs
    return d


def test_many_objects_validate():
    assert len(from_dict(grid(150)).objects) == 150
    d = grid(150)
    d["objects"][149].update(x=d["objects"][3]["x"] + 0.015, y=d["objects"][3]["y"])  # 0.015 apart, radii 0.01
    with raises_field("objects[149] (c149): overlaps objects[3] (c3)"):
        from_dict(d)


def test_two_objects_overlap():
    d = base()
    d["objects"] = d["objects"][:1] + [dict(d["objects"][0], name="twin", x=0.52)]
    with raises_field("objects[1] (twin): overlaps objects[0] (goal)"):
        from_dict(d)


def test_object_cap():
    assert MAX_OBJECTS >= 200
    d = grid(1)
    d["objects"] = d["objects"] * (MAX_OBJECTS + 1)
    with raises_field(f"objects: {MAX_OBJECTS + 1} objects; a scene holds at most {MAX_OBJECTS}"):
        from_dict(d)
    good = from_dict(grid(2))
    with raises_field(f"a scene holds at most {MAX_OBJECTS}"):
        validate(replace(good, objects=good.objects * (MAX_OBJECTS // 2 + 1)))


def test_hostile_file_refused_quickly(tmp_path):
    """A 100 001-object file is refused by the cap, not after N² overlap tests (took 98 s)."""
    d = grid(1)
    d["objects"] = d["objects"] * 100_001
    p = tmp_path / "huge.json"
    p.write_text(json.dumps(d))
    t0 = time.perf_counter()
    with raises_field("objects: 100001 objects; a scene holds at most"):
        load(p)
    assert time.perf_counter() - t0 < 10.0  # generous: well under a second on a quiet machine


def test_overlapping_pairs_matches_all_pairs():
    rng = np.random.default_rng(0)
    fps = []
    for _ in range(120):
        x, y = rng.uniform(0.0, 1.0, 2)
        if rng.random() < 0.5:
            fps.append(Circle(x, y, rng.uniform(0.005, 0.06)))
        else:
            fps.append(Rect(x, y, rng.uniform(0.005, 0.08), rng.uniform(0.005, 0.08), rng.uniform(-3, 3)))
    brute = sorted((i, j) for i in range(len(fps)) for j in range(i) if separation(fps[i], fps[j]) < 0.0)
    assert len(brute) > 5
    assert overlapping_pairs(fps) == brute


# ---------------------------------------------------------------------------
# Scenes built in code


def test_validate_constructed_scene_fields():
    good = from_dict(base())
    assert validate(good) is good
    with raises_field("robot.x: must be finite"):
        validate(replace(good, robot=RobotPose(math.nan, 0.0, 0.0)))
    bad_mass = replace(good.objects[0], mass=-1.0)
    with raises_field("objects[0].mass: must be positive"):
        validate(replace(good, objects=(bad_mass,) + good.objects[1:]))
    bad_x = replace(good.objects[2], x=math.inf)
    with raises_field("objects[2].x: must be finite"):
        validate(replace(good, objects=good.objects[:2] + (bad_x,)))
    with raises_field("shelf.wall_thickness: must be positive"):
        validate(replace(good, shelf=Shelf(wall_thickness=0.0)))


def test_save_refuses_invalid_scene(tmp_path):
    good = from_dict(base())
    bad = replace(good, objects=good.objects[:2] + (replace(good.objects[2], mass=math.nan),))
    p = tmp_path / "bad.json"
    with raises_field("objects[2].mass"):
        save(bad, p)
    assert not p.exists()


# ---------------------------------------------------------------------------
# Files


def test_missing_file(tmp_path):
    p = tmp_path / "nope.json"
    with pytest.raises(SceneError, match="cannot read") as e:
        load(p)
    assert str(p) in str(e.value)


def test_directory_is_unreadable(tmp_path):
    with raises_field("cannot read"):
        load(tmp_path)


def test_binary_file_is_unreadable(tmp_path):
    p = tmp_path / "scene.json"
    p.write_bytes(b"\xff\xfe\x00\x81garbage")
    with raises_field("cannot read"):
        load(p)


@pytest.mark.parametrize("text", ["{", "", '{"version": 1,}', "version: 1", "[1, 2"])
def test_invalid_json(tmp_path, text):
    p = tmp_path / "scene.json"
    p.write_text(text)
    with pytest.raises(SceneError, match="not valid JSON") as e:
        load(p)
    assert str(p) in str(e.value) and "line" in str(e.value)


def test_load_names_file_and_field(tmp_path):
    p = tmp_path / "scene.json"
    p.write_text(json.dumps(mutated(lambda d: put(d, 1, mass=0))))
    with pytest.raises(SceneError) as e:
        load(p)
    assert str(e.value).startswith(str(p)) and "objects[1].mass" in str(e.value)


# ---------------------------------------------------------------------------
# Round trips


def awkward() -> Scene:
    objs = (
        SceneObject("goal", "cylinder", (0.03, 0.05), 1.0, 0.3, 0.1 + 0.2 + 0.2, 1 / 3 - 0.2, 0.0),
        SceneObject("b-1", "box", (0.04, 0.07, 0.05), 2.0, 0.5, 0.40, -0.15, -math.pi + 1e-9),
        SceneObject("c_2", "cylinder", (0.0301, 0.049999999999), 0.7, 0.01, 0.3, 0.0, 1e-17),
    )
    return Scene(objects=objs, goal="goal", shelf=Shelf(), robot=RobotPose(-0.01, 0.002, 0.05))


def test_round_trip_dict():
    d = base()
    s = from_dict(d)
    assert s.to_dict() == d
    assert from_dict(s.to_dict()) == s
    a = validate(awkward())
    assert from_dict(a.to_dict()) == a
    assert from_dict(a.to_dict()).to_dict() == a.to_dict()


def test_round_trip_file(tmp_path):
    a = awkward()
    p = tmp_path / "a.json"
    save(a, p)
    b = load(p)
    assert b == a
    assert b.to_dict() == a.to_dict()
    assert b.to_json() == a.to_json()
    save(b, tmp_path / "b.json")
    assert (tmp_path / "b.json").read_text() == p.read_text()


def test_to_dict_is_json_and_does_not_alias():
    s = from_dict(base())
    d = s.to_dict()
    assert json.loads(json.dumps(d)) == d
    d2 = copy.deepcopy(d)
    d["objects"][1]["half_extents"][0] = 99.0
    assert s.to_dict() == d2
