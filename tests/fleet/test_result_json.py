"""`SolveResult.to_json`: every field but the executed poses and openings, as JSON types."""

from __future__ import annotations

import json
from dataclasses import asdict

from rtcjax.fleet.solve import SolveResult


def test_to_json_is_asdict_without_the_poses_and_leaves_the_result_whole():
    r = SolveResult(True, None, 1.5, 3.0, 4.5, 12, 2, 1, {"reach": 0.4, "force": 0.0}, [[0.1, 0.0, 0.05, 0.0]] * 3,
                    "or-hitl-adaptive", "native", 7, 0.02, human_time_s=2.0, human_inputs=1, operator="simulated",
                    robot_poses=[[0.1, 0.2, 0.3]] * 4, object_poses=[[[0.5, 0.0, 0.0]] * 2] * 4, openings=[0.0] * 4)
    want = asdict(r)
    for k in ("robot_poses", "object_poses", "openings"):
        want.pop(k)
    d = r.to_json()
    assert d == want and json.loads(json.dumps(d)) == want
    assert len(r.robot_poses) == len(r.object_poses) == len(r.openings) == 4   # the result keeps its frames
    d["controls"][0][0] = 9.0
    assert r.controls[0][0] == 0.1                                            # a copy, not the result's lists
