"""The `Scene` value, its JSON form (version 1) and validation.

All lengths are metres, angles radians, masses kilograms, in the world frame
(z up, the shelf floor at z = 0). The shelf interior is
``x_min … x_max`` × ``y_min … y_max``: ``x_max`` is the inner face of the back
wall, ``y_min``/``y_max`` the inner faces of the side walls, the front at
``x_min`` is open.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from . import gripper
from .catalog import KINDS
from .geometry import Circle, Footprint, Rect, bounds, overlapping_pairs, separation

VERSION = 1

# Limits on what a scene may hold. The presets use at most 20 objects of 0.03–0.07 m, 1–10 kg,
# friction 0.3–0.5; tests use 1000 kg boxes as immovable walls.
MAX_OBJECTS = 200                # objects per scene
MASS_RANGE = (0.01, 1000.0)      # kg
FRICTION_RANGE = (0.01, 2.0)     # sliding friction coefficient
SIZE_RANGE = (0.005, 0.3)        # radius, half height, half extents (m)

_JSON_KIND = {type(None): "null", bool: "true/false", int: "a number", float: "a number", str: "a string",
              list: "an array", dict: "an object"}


class SceneError(ValueError):
    """A scene is malformed; the message names the offending field."""


@dataclass(frozen=True)
class Shelf:
    x_min: float = 0.20
    x_max: float = 0.595
    y_min: float = -0.405
    y_max: float = 0.405
    wall_thickness: float = 0.01
    wall_height: float = 0.31

    def walls(self) -> dict[str, Rect]:
        """Footprints of the three static walls (back, left = +y, right = −y)."""
        t = self.wall_thickness
        depth = (self.x_max + t - self.x_min) / 2.0
        cx = (self.x_min + self.x_max + t) / 2.0
        width = (self.y_max - self.y_min) / 2.0 + t
        return {
            "wall_back": Rect(self.x_max + t / 2.0, (self.y_min + self.y_max) / 2.0, t / 2.0, width),
            "wall_left": Rect(cx, self.y_max + t / 2.0, depth, t / 2.0),
            "wall_right": Rect(cx, self.y_min - t / 2.0, depth, t / 2.0),
        }


@dataclass(frozen=True)
class RobotPose:
    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0


@dataclass(frozen=True)
class SceneObject:
    """A movable object standing on the shelf floor.

    ``size`` is (radius, half_height) for a cylinder, (hx, hy, hz) for a box.
    """

    name: str
    shape: str
    size: tuple[float, ...]
    mass: float
    friction: float
    x: float
    y: float
    yaw: float = 0.0

    @property
    def half_height(self) -> float:
        return self.size[1] if self.shape == "cylinder" else self.size[2]

    @property
    def radius(self) -> float:
        """Radius of the bounding circle in the plane (m)."""
        return self.size[0] if self.shape == "cylinder" else math.hypot(self.size[0], self.size[1])

    def footprint(self, x: float | None = None, y: float | None = None, yaw: float | None = None) -> Footprint:
        x = self.x if x is None else x
        y = self.y if y is None else y
        yaw = self.yaw if yaw is None else yaw
        if self.shape == "cylinder":
            return Circle(x, y, self.size[0])
        return Rect(x, y, self.size[0], self.size[1], yaw)


@dataclass(frozen=True)
class Scene:
    objects: tuple[SceneObject, ...]
    goal: str
    shelf: Shelf = field(default_factory=Shelf)
    robot: RobotPose = field(default_factory=RobotPose)

    @property
    def goal_index(self) -> int:
        return [o.name for o in self.objects].index(self.goal)

    @property
    def names(self) -> list[str]:
        return [o.name for o in self.objects]

    def with_poses(self, poses) -> "Scene":
        """A copy with object poses replaced by ``poses`` (N × 3: x, y, yaw)."""
        objs = tuple(replace(o, x=float(p[0]), y=float(p[1]), yaw=float(p[2])) for o, p in zip(self.objects, poses))
        return replace(self, objects=objs)

    # -- JSON -------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        objs = []
        for o in self.objects:
            d: dict[str, Any] = {"name": o.name, "shape": o.shape}
            if o.shape == "cylinder":
                d["radius"], d["half_height"] = o.size
            else:
                d["half_extents"] = list(o.size)
            d.update(mass=o.mass, friction=o.friction, x=o.x, y=o.y, yaw=o.yaw)
            objs.append(d)
        s, r = self.shelf, self.robot
        return {
            "version": VERSION,
            "shelf": {k: getattr(s, k) for k in ("x_min", "x_max", "y_min", "y_max", "wall_thickness", "wall_height")},
            "robot": {"x": r.x, "y": r.y, "yaw": r.yaw},
            "goal": self.goal,
            "objects": objs,
        }

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=1)


# ---------------------------------------------------------------------------
# Parsing


def _json_kind(value: Any) -> str:
    """What a JSON value is, in JSON's words (null, an array, …)."""
    return _JSON_KIND.get(type(value), type(value).__name__)


def _number(value: Any, where: str, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SceneError(f"{where}: expected a number, got {value!r}")
    try:
        v = float(value)
    except OverflowError:  # an integer literal too large for a float
        raise SceneError(f"{where}: must be finite, got an integer of {len(str(abs(value)))} digits") from None
    if not math.isfinite(v):
        raise SceneError(f"{where}: must be finite, got {value!r}")
    if positive and v <= 0.0:
        raise SceneError(f"{where}: must be positive, got {value!r}")
    return v


def _in_range(value: Any, where: str, lo_hi: tuple[float, float], unit: str = "") -> float:
    """A finite number within ``lo_hi`` (inclusive); the error names the field, range and unit."""
    v = _number(value, where)
    lo, hi = lo_hi
    if not lo <= v <= hi:
        raise SceneError(f"{where}: must be between {lo:g} and {hi:g}{unit}, got {value!r}")
    return v


def _size(value: Any, where: str) -> float:
    _number(value, where, True)
    return _in_range(value, where, SIZE_RANGE, " m")


def _mass(value: Any, where: str) -> float:
    _number(value, where, True)
    return _in_range(value, where, MASS_RANGE, " kg")


def _keys(d: Any, where: str, required: set[str], optional: set[str] = frozenset()) -> None:
    if not isinstance(d, dict):
        raise SceneError(f"{where}: expected a JSON object, got {_json_kind(d)}")
    missing = sorted(required - d.keys(), key=str)
    if missing:
        raise SceneError(f"{where}.{missing[0]}: missing")
    unknown = sorted(d.keys() - required - optional, key=str)
    if unknown:
        raise SceneError(f"{where}.{unknown[0]}: unknown key")


def _parse_object(d: Any, i: int) -> SceneObject:
    where = f"objects[{i}]"
    if not isinstance(d, dict):
        raise SceneError(f"{where}: expected a JSON object, got {_json_kind(d)}")
    if "shape" not in d:
        raise SceneError(f"{where}.shape: missing")
    shape = d["shape"]
    if not isinstance(shape, str) or shape not in KINDS:
        raise SceneError(f"{where}.shape: unknown shape {shape!r} (expected one of {', '.join(KINDS)})")
    common = {"name", "shape", "mass", "friction", "x", "y"}
    if shape == "cylinder":
        _keys(d, where, common | {"radius", "half_height"}, {"yaw"})
        size = (_size(d["radius"], f"{where}.radius"), _size(d["half_height"], f"{where}.half_height"))
    else:
        _keys(d, where, common | {"half_extents"}, {"yaw"})
        he = d["half_extents"]
        if not isinstance(he, list) or len(he) != 3:
            raise SceneError(f"{where}.half_extents: expected 3 numbers, got {he!r}")
        size = tuple(_size(he[j], f"{where}.half_extents[{j}]") for j in range(3))
    name = d["name"]
    if not isinstance(name, str) or not name or not name.replace("_", "").replace("-", "").isalnum():
        raise SceneError(f"{where}.name: expected a non-empty alphanumeric name, got {name!r}")
    mass = _mass(d["mass"], f"{where}.mass")
    friction = _in_range(d["friction"], f"{where}.friction", FRICTION_RANGE)
    return SceneObject(
        name=name,
        shape=shape,
        size=size,
        mass=mass,
        friction=friction,
        x=_number(d["x"], f"{where}.x"),
        y=_number(d["y"], f"{where}.y"),
        yaw=_number(d.get("yaw", 0.0), f"{where}.yaw"),
    )


def from_dict(d: Any) -> Scene:
    """Parse and validate a scene dictionary; raises :class:`SceneError`."""
    if not isinstance(d, dict):
        raise SceneError(
            f'scene: the file must hold one JSON object ({{"version": 1, "shelf": …}}), got {_json_kind(d)}')
    if "version" not in d:
        raise SceneError("version: missing")
    if isinstance(d["version"], bool) or d["version"] != VERSION:
        raise SceneError(f"version: unknown version {d['version']!r} (this reader knows {VERSION})")
    _keys(d, "scene", {"version", "shelf", "robot", "goal", "objects"})
    sd = d["shelf"]
    shelf_keys = {"x_min", "x_max", "y_min", "y_max", "wall_thickness", "wall_height"}
    _keys(sd, "shelf", shelf_keys)
    shelf = Shelf(**{k: _number(sd[k], f"shelf.{k}") for k in shelf_keys})
    if shelf.x_max <= shelf.x_min:
        raise SceneError("shelf.x_max: must be greater than shelf.x_min")
    if shelf.y_max <= shelf.y_min:
        raise SceneError("shelf.y_max: must be greater than shelf.y_min")
    for k in ("wall_thickness", "wall_height"):
        _number(sd[k], f"shelf.{k}", True)
    rd = d["robot"]
    _keys(rd, "robot", {"x", "y", "yaw"})
    robot = RobotPose(**{k: _number(rd[k], f"robot.{k}") for k in ("x", "y", "yaw")})
    if not isinstance(d["objects"], list) or not d["objects"]:
        raise SceneError("objects: expected a non-empty list")
    _check_count(len(d["objects"]))
    objects = tuple(_parse_object(o, i) for i, o in enumerate(d["objects"]))
    goal = d["goal"]
    if not isinstance(goal, str):
        raise SceneError(f"goal: expected an object name, got {goal!r}")
    scene = Scene(objects=objects, goal=goal, shelf=shelf, robot=robot)
    validate(scene)
    return scene


def _check_count(n: int) -> None:
    if n > MAX_OBJECTS:
        raise SceneError(f"objects: {n} objects; a scene holds at most {MAX_OBJECTS}")


def _check_values(scene: Scene) -> None:
    """Field checks for scenes built in code rather than parsed (NaN poses, bad sizes …)."""
    s = scene.shelf
    for k in ("x_min", "x_max", "y_min", "y_max"):
        _number(getattr(s, k), f"shelf.{k}")
    for k in ("wall_thickness", "wall_height"):
        _number(getattr(s, k), f"shelf.{k}", True)
    if s.x_max <= s.x_min:
        raise SceneError("shelf.x_max: must be greater than shelf.x_min")
    if s.y_max <= s.y_min:
        raise SceneError("shelf.y_max: must be greater than shelf.y_min")
    for k in ("x", "y", "yaw"):
        _number(getattr(scene.robot, k), f"robot.{k}")
    if not scene.objects:
        raise SceneError("objects: expected a non-empty list")
    _check_count(len(scene.objects))
    for i, o in enumerate(scene.objects):
        where = f"objects[{i}]"
        if o.shape not in KINDS:
            raise SceneError(f"{where}.shape: unknown shape {o.shape!r} (expected one of {', '.join(KINDS)})")
        if o.shape == "cylinder":
            fields = ("radius", "half_height")
        else:
            fields = ("half_extents[0]", "half_extents[1]", "half_extents[2]")
        if len(o.size) != len(fields):
            raise SceneError(f"{where}.size: expected {len(fields)} numbers for a {o.shape}, got {o.size!r}")
        for f, v in zip(fields, o.size):
            _size(v, f"{where}.{f}")
        _mass(o.mass, f"{where}.mass")
        _in_range(o.friction, f"{where}.friction", FRICTION_RANGE)
        for k in ("x", "y", "yaw"):
            _number(getattr(o, k), f"{where}.{k}")


def validate(scene: Scene) -> Scene:
    """Check the consistency of a scene (field values, then geometry); raises :class:`SceneError`."""
    _check_values(scene)
    names = [o.name for o in scene.objects]
    seen: set[str] = set()
    for i, n in enumerate(names):
        if n in seen:
            raise SceneError(f"objects[{i}].name: duplicate name {n!r}")
        seen.add(n)
    if scene.goal not in seen:
        raise SceneError(f"goal: {scene.goal!r} is not among the objects")
    s = scene.shelf
    walls = s.walls()
    fps = [o.footprint() for o in scene.objects]
    pairs = overlapping_pairs(fps, first_only=True)  # reported when object i's own checks pass
    first = pairs[0] if pairs else (-1, -1)
    for i, o in enumerate(scene.objects):
        where = f"objects[{i}] ({o.name})"
        fp = fps[i]
        if not (s.x_min < o.x < s.x_max and s.y_min < o.y < s.y_max):
            raise SceneError(f"{where}: centre ({o.x:.3f}, {o.y:.3f}) is outside the shelf")
        for wname, w in walls.items():
            if separation(fp, w) < 0.0:
                raise SceneError(f"{where}: overlaps {wname}")
        if bounds(fp)[0] < s.x_min:
            raise SceneError(f"{where}: sticks out of the open front of the shelf (x < {s.x_min})")
        if i == first[0]:
            j = first[1]
            raise SceneError(f"{where}: overlaps objects[{j}] ({scene.objects[j].name})")
    r = scene.robot
    for part in gripper.footprint(r.x, r.y, r.yaw, opening=0.0):
        for wname, w in walls.items():
            if separation(part, w) < 0.0:
                raise SceneError(f"robot: starts inside {wname}")
        c = part.corners()
        if c[:, 1].max() >= s.y_max or c[:, 1].min() <= s.y_min or c[:, 0].max() >= s.x_max:
            raise SceneError(
                f"robot: starts outside the lines of the shelf's walls (gripper must lie within "
                f"{s.y_min} < y < {s.y_max} and x < {s.x_max}; the planar model's walls are half-planes)"
            )
        for i, o in enumerate(scene.objects):
            if separation(part, o.footprint()) < 0.0:
                raise SceneError(f"robot: starts inside objects[{i}] ({o.name})")
    return scene


def load(path: str | Path) -> Scene:
    """Read and validate a scene file; raises :class:`SceneError` with the file name."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as e:
        raise SceneError(f"{p}: cannot read ({e.strerror or e})") from None
    except UnicodeDecodeError as e:
        raise SceneError(f"{p}: cannot read (not UTF-8 text: byte {e.start})") from None
    try:
        d = json.loads(text)
    except json.JSONDecodeError as e:
        raise SceneError(f"{p}: not valid JSON (line {e.lineno}, column {e.colno}: {e.msg})") from None
    except RecursionError:
        raise SceneError(f"{p}: not valid JSON (nested too deeply)") from None
    try:
        return from_dict(d)
    except SceneError as e:
        raise SceneError(f"{p}: {e}") from None


def save(scene: Scene, path: str | Path) -> None:
    validate(scene)
    Path(path).write_text(scene.to_json() + "\n")
