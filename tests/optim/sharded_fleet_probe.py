"""Run by tests/optim/test_sharding.py in a subprocess whose XLA_FLAGS force 4 host devices (set before JAX starts).

``python -m tests.optim.sharded_fleet_probe DEVICES OUT.json``: plans a fleet of R = 6 robots (scenes of the
suite's one MJX layout, tests/dynamics/conftest.py; k = 3 samples, n = 3 knots of 25 engine steps, 3
iterations each; three robots push an object) with `FleetRun` on ``mjx`` split over DEVICES devices, and
writes every robot's result, the effects' robots and, on a mesh, where the arrays lay: the model's
per-robot fields, the inputs and the raw outputs of each sharded call (rows per device), and the parked
rows of the ``active`` mask.
"""

from __future__ import annotations

import json
import sys
import time


def main(devices: int, out: str) -> None:
    import jax
    import numpy as np

    from rtcjax.dynamics import make_batch_model
    from rtcjax.dynamics.sharding import RobotMesh
    from rtcjax.fleet.solve import FleetRun
    from rtcjax.optim.planners import load
    from rtcjax.optim.trajopt import OptConfig
    from rtcjax.scene import from_dict
    from rtcjax.scene.physics import DEFAULT_TIMESTEP
    from tests.dynamics.conftest import SCENE_A, SCENE_B

    def moved(scene, dx):
        """``scene`` with the gripper 8 cm nearer the shelf and every object but the goal moved by dx (m)."""
        d = scene.to_dict()
        d["robot"]["x"] = 0.08
        for o in d["objects"][1:]:
            o["x"] += dx
        return from_dict(d)

    R = 6
    # robots 0, 2, 4 push a cylinder on their way to the goal (contact forces over 60 N); 1, 3, 5 move freely
    scenes = [moved(SCENE_A if r % 2 == 0 else SCENE_B, 0.005 * r - 0.01) for r in range(R)]
    bm = make_batch_model(scenes, knot_dt=25 * DEFAULT_TIMESTEP)     # 25 engine steps a knot: a short run
    # no wall-time limit in reach (planning time is measured): iterations decide, so results can be compared
    cfg = load("autonomous", {"opt": OptConfig(k=3), "n_knots": 3, "max_iterations": 3, "time_limit": 1e9})

    def rows(a) -> list:
        """Rows of the leading axis held by each device, in device order."""
        by_dev = {s.device.id: s.index[0] for s in a.addressable_shards}
        return [[sl.start or 0, sl.stop if sl.stop is not None else a.shape[0]] for _, sl in sorted(by_dev.items())]

    seen = {"outputs": [], "inputs": [], "active_parked": []}
    unpad, place, parked_mask = RobotMesh.unpad, RobotMesh.place, RobotMesh.parked_mask

    def spy_unpad(tree, R_):          # the raw outputs of a sharded call, before the parked rows are dropped
        seen["outputs"].append([rows(a) for a in jax.tree_util.tree_leaves(tree)])
        return unpad(tree, R_)

    def spy_place(self, tree, R_):
        placed = place(self, tree, R_)
        seen["inputs"].append([rows(a) for a in jax.tree_util.tree_leaves(placed)])
        return placed

    def spy_parked_mask(self, mask, R_):
        m = parked_mask(self, mask, R_)
        seen["active_parked"].append(np.asarray(m[R_:]).tolist())
        return m

    RobotMesh.unpad, RobotMesh.place, RobotMesh.parked_mask = staticmethod(spy_unpad), spy_place, spy_parked_mask
    effects = []
    t0 = time.perf_counter()
    run = FleetRun(scenes, cfg, "mjx", seed=0, bm=bm, devices=devices,
                   on_effect=lambda run_, e: effects.append([type(e).__name__, int(e.robot)]))
    t_run = time.perf_counter()
    results = run.run()
    print(f"probe D={devices}: compile {t_run - t0:.1f} s, run {time.perf_counter() - t_run:.1f} s", file=sys.stderr)
    core = run.fleet.core
    report = {
        "devices": jax.device_count(),
        "mesh": None if core.mesh is None else core.mesh.size,
        "results": [{k: v for k, v in r.to_json().items() if k not in ("planning_time_s", "total_time_s")} for r in results],
        "effects": effects,
        "rollouts": core.rollouts,
    }
    if core.mesh is not None:
        mx = core._model()
        axes = jax.tree_util.tree_structure(mx).flatten_up_to(core._mjx.mx_axes)
        report["model_rows"] = [rows(a) for a, ax in zip(jax.tree_util.tree_leaves(mx), axes) if ax == 0]
        report["model_shared"] = [len(a.sharding.device_set) for a, ax in zip(jax.tree_util.tree_leaves(mx), axes) if ax is None]
        report.update(seen)
    with open(out, "w") as f:
        json.dump(report, f)


if __name__ == "__main__":
    main(int(sys.argv[1]), sys.argv[2])
