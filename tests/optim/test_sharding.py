"""The fleet's robot axis split over 4 devices (forced host devices) gives every robot the result it gets unsharded.

JAX reads ``--xla_force_host_platform_device_count`` when it starts, so the fleets run in two subprocesses
(tests/optim/sharded_fleet_probe.py: R = 6 robots, 2 of them parked on the 4-device mesh), side by side: one on
1 device (today's unsharded program), one split over 4. One MJX shape each; about 2 minutes on 2 idle cores.

Every robot, pushing or not, makes the same decisions (success, failure, iterations, the effects in the same
order) and its numbers (costs, plans) agree to float32 rounding (relative 1e-5). Each device runs the fleet
step's one call (`Core.plan`) on its own robots' worlds, each world through the same compiled body (on a CPU
a `lax.map` over worlds), so a robot's result does not depend on how many devices, or which other robots,
share the call. On most CPUs it is bit for bit; on the 2-core AMD EPYC of session 25 a robot's reach cost
differed in its last float32 bit (308.72006 against 308.72000), because XLA compiles the 1-device and the
4-device programs separately. MJX's Warp implementation is exact split over 4 devices too.
The command line's checks of ``--devices`` are cases of tests/test_cli_fuzz.py.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import rtcjax

ROOT = Path(__file__).resolve().parents[2]
SPLIT = [[0, 2], [2, 4], [4, 6], [6, 8]]     # rows of R_pad = 8 per device: R = 6 robots and 2 parked


@pytest.fixture(scope="module")
def probes(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sharded")
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=4", JAX_PLATFORMS="cpu",
               PYTHONPATH=os.pathsep.join([str(Path(rtcjax.__file__).resolve().parents[1]), str(ROOT),
                                           os.environ.get("PYTHONPATH", "")]))
    procs = {d: subprocess.Popen([sys.executable, "-m", "tests.optim.sharded_fleet_probe", str(d), str(tmp / f"{d}.json")],
                                 cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
             for d in (1, 4)}
    for d, p in procs.items():
        out, _ = p.communicate(timeout=1800)
        assert p.returncode == 0, f"probe on {d} devices failed:\n{out[-4000:]}"
    return {d: json.loads((tmp / f"{d}.json").read_text()) for d in procs}


@pytest.mark.slow
def test_sharded_fleet_gives_every_robot_its_unsharded_result(probes):
    one, four = probes[1], probes[4]
    assert one["devices"] == four["devices"] == 4 and one["mesh"] is None and four["mesh"] == 4
    assert len(four["results"]) == len(one["results"]) == 6
    assert four["effects"] == one["effects"]            # the same effects (iterations, finishes) in the same order
    for r, (a, b) in enumerate(zip(one["results"], four["results"])):
        assert a["iterations"] == 3 and a["cost"]
        assert _same(b, a), (r, b, a)                    # costs and plans to float32 rounding, the rest exactly


def _same(a, b, rel: float = 1e-5) -> bool:
    """``a`` and ``b`` (JSON values) equal, their floats to ``rel`` (of the larger magnitude, at least 1e-6)."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_same(a[k], b[k], rel) for k in a)
    if isinstance(a, list):
        return isinstance(b, list) and len(a) == len(b) and all(_same(x, y, rel) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, (int, float)) and not isinstance(b, bool):
        return abs(a - b) <= rel * max(abs(a), abs(b), 0.1)
    return a == b


def test_same_tells_float32_rounding_from_a_different_result():
    assert _same({"c": [308.7200622558594, 1], "ok": True}, {"c": [308.7200012207031, 1], "ok": True})
    assert not _same({"c": [308.72, 1]}, {"c": [308.80, 1]})
    assert not _same({"c": [1.0, 1]}, {"c": [1.0, 2]}) and not _same({"ok": True}, {"ok": False})
    assert not _same([0.0, 0.0], [0.0, 1e-4]) and not _same({"a": 1.0}, {"b": 1.0})


@pytest.mark.slow
def test_the_arrays_are_split_over_the_four_devices(probes):
    four = probes[4]
    assert four["model_rows"] and all(rows == SPLIT for rows in four["model_rows"])   # per-robot model fields
    assert all(n == 4 for n in four["model_shared"])                                   # shared fields: replicated
    assert four["inputs"] and all(rows == SPLIT for call in four["inputs"] for rows in call)
    assert four["outputs"] and all(rows == SPLIT for call in four["outputs"] for rows in call)


@pytest.mark.slow
def test_parked_robots_never_act_produce_results_or_count(probes):
    one, four = probes[1], probes[4]
    assert four["active_parked"] and all(p == [False, False] for p in four["active_parked"])
    assert {robot for _, robot in four["effects"]} == set(range(6))
    assert sum(kind == "Finished" for kind, _ in four["effects"]) == 6
    assert four["rollouts"] == one["rollouts"] > 0      # rollouts counted for the 6 robots, not the 8 rows


def test_devices_parse_and_a_resumed_warehouse_may_change_them():
    from rtcjax.dynamics.sharding import DeviceError, device_count, parse_devices
    from rtcjax.fleet.warehouse import WarehouseConfig, WarehouseError

    assert parse_devices("all") == "all" and parse_devices(" 3 ") == 3 and parse_devices(2) == 2
    for bad in ("0", "-1", "x", "1.5", True):
        with pytest.raises(DeviceError):
            parse_devices(bad)
    assert device_count("all", "native") == 1           # this process sees one CPU device
    with pytest.raises(DeviceError, match="needs backend mjx"):
        device_count(2, "native")
    assert WarehouseConfig(backend="mjx", devices="4").devices == 4
    assert WarehouseConfig(backend="mjx", devices=4).same_run(WarehouseConfig(backend="mjx-warp", devices="all"))
    assert not WarehouseConfig(devices=1).same_run(WarehouseConfig(devices=1, seed=1))
    with pytest.raises(WarehouseError, match="needs backend mjx"):
        WarehouseConfig(backend="native", devices=2)
