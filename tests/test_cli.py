"""End-to-end tests of the `rtc` command: real subprocesses, real files in tmp_path.

Every command runs as ``python -m rtcjax.cli …`` with the working directory in
a temporary folder. The default JAX compilation cache is left alone, so the
one MJX rollout reuses compiled code between runs.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from rtcjax.dynamics.types import to_ctrl
from rtcjax.scene import load
from rtcjax.scene.build import build_model

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
KNOT_DT = 0.375
SHELF = {"x_min": 0.20, "x_max": 0.595, "y_min": -0.405, "y_max": 0.405, "wall_thickness": 0.01, "wall_height": 0.31}


def rtc(*args, cwd: Path, timeout: float = 180, env: dict | None = None) -> subprocess.CompletedProcess:
    """Run ``rtc ARGS`` in ``cwd`` (``env``: extra variables); returns the finished process (text stdout/stderr)."""
    return subprocess.run(
        [sys.executable, "-m", "rtcjax.cli", *map(str, args)],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, "COLUMNS": "200", **(env or {})},
    )


def ok(res: subprocess.CompletedProcess) -> subprocess.CompletedProcess:
    assert res.returncode == 0, f"exit {res.returncode}\nstdout:\n{res.stdout}\nstderr:\n{res.stderr}"
    assert "Traceback" not in res.stderr
    return res


def user_error(res: subprocess.CompletedProcess, *names: str) -> str:
    """Exit 2, one stderr line ``rtc: error: …`` naming every one of ``names``; returns that line."""
    assert res.returncode == 2, f"exit {res.returncode}\nstdout:\n{res.stdout}\nstderr:\n{res.stderr}"
    assert "Traceback" not in res.stderr, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, f"expected one line on stderr, got:\n{res.stderr}"
    line = lines[0]
    assert line.startswith("rtc: error:"), line
    for n in names:
        assert n in line, f"{n!r} not named in {line!r}"
    return line


def cyl(name, x, y, r=0.03, m=1.0, mu=0.3):
    return {"name": name, "shape": "cylinder", "radius": r, "half_height": 0.05, "mass": m, "friction": mu,
            "x": x, "y": y, "yaw": 0.0}


def scene_dict(objects, goal="goal"):
    return {"version": 1, "shelf": dict(SHELF), "robot": {"x": 0.0, "y": 0.0, "yaw": 0.0}, "goal": goal,
            "objects": objects}


def write_json(path: Path, d) -> Path:
    path.write_text(json.dumps(d, indent=1))
    return path


def no_leftovers(folder: Path) -> None:
    """No scratch folders of half-done writes are left behind."""
    assert not [p.name for p in folder.iterdir() if p.name.startswith(".rtc-")]


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    """A folder with s.json = `rtc scene random --preset ch4 --seed 3` and free.json (1 object off the path)."""
    d = tmp_path_factory.mktemp("cli")
    ok(rtc("scene", "random", "--preset", "ch4", "--seed", "3", "-o", "s.json", cwd=d))
    write_json(d / "free.json", scene_dict([cyl("goal", 0.40, 0.30)]))
    return d


# ---------------------------------------------------------------------------
# rtc scene ...


def test_scene_random_is_deterministic(tmp_path):
    for name in ("a.json", "b.json"):
        res = ok(rtc("scene", "random", "--preset", "ch4", "--seed", "3", "-o", name, cwd=tmp_path))
        assert name in res.stdout
    a, b = (tmp_path / "a.json").read_bytes(), (tmp_path / "b.json").read_bytes()
    assert len(a) > 100 and a == b
    ok(rtc("scene", "random", "--preset", "ch4", "--seed", "4", "-o", "c.json", cwd=tmp_path))
    assert (tmp_path / "c.json").read_bytes() != a
    d = json.loads(a)
    assert d["version"] == 1 and len(d["objects"]) == 10 and d["goal"] == "goal"
    no_leftovers(tmp_path)


def test_scene_validate_ok(work):
    res = ok(rtc("scene", "validate", "s.json", cwd=work))
    assert res.stdout.startswith("ok")
    assert "10 objects" in res.stdout


def test_scene_render_png(work, tmp_path):
    ok(rtc("scene", "render", work / "s.json", "-o", "s.png", cwd=tmp_path))
    data = (tmp_path / "s.png").read_bytes()
    assert data[:8] == PNG_MAGIC
    assert len(data) > 5_000
    no_leftovers(tmp_path)


ODD_SCENE = {  # numbers with more than the 6 significant digits MuJoCo's XML writer prints by default
    "version": 1, "shelf": SHELF, "robot": {"x": 0.0123456789, "y": -0.00987654321, "yaw": 0.0314159265}, "goal": "goal",
    "objects": [
        {"name": "goal", "shape": "cylinder", "radius": 0.0312345678, "half_height": 0.0456789123, "mass": 1.23456789,
         "friction": 0.345678912, "x": 0.4012345678, "y": 0.0112233445, "yaw": 0.0},
        {"name": "b1", "shape": "box", "half_extents": [0.0412345678, 0.0654321987, 0.0498765432], "mass": 2.3456789,
         "friction": 0.5678912345, "x": 0.4987654321, "y": -0.2123456789, "yaw": 0.7123456789},
    ],
}


@pytest.mark.parametrize("which", ["random", "odd-digits"])
def test_scene_export_matches_build_model(work, tmp_path, which):
    src = work / "s.json" if which == "random" else write_json(tmp_path / "odd.json", ODD_SCENE)
    ok(rtc("scene", "export", src, "-o", "s.xml", cwd=tmp_path))
    xml = tmp_path / "s.xml"
    assert xml.read_text().lstrip().startswith("<mujoco")
    no_leftovers(tmp_path)
    exported = mujoco.MjModel.from_xml_path(str(xml))
    built = build_model(load(src))
    assert (exported.nq, exported.nv, exported.nu, exported.nsensordata) == (built.nq, built.nv, built.nu, built.nsensordata)
    assert exported.nkey >= 1 and built.nkey >= 1
    assert exported.opt.timestep == built.opt.timestep
    for field in ("key_qpos", "geom_size", "geom_friction", "body_mass", "dof_damping", "dof_frictionloss",
                  "actuator_gainprm", "actuator_biasprm"):
        np.testing.assert_allclose(getattr(exported, field), getattr(built, field), rtol=1e-14, atol=1e-15, err_msg=field)

    ctrl = to_ctrl(np.array([0.2, 0.03, 0.2, 1.0]))
    assert ctrl.shape == (built.nu,)
    qpos = []
    for m in (exported, built):
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, 0)
        d.ctrl[:] = ctrl
        for _ in range(200):
            mujoco.mj_step(m, d)
        qpos.append(d.qpos.copy())
    assert np.all(np.isfinite(qpos[0]))
    np.testing.assert_allclose(qpos[0], qpos[1], rtol=0, atol=1e-9)
    # the gripper really moved forward, so the comparison is not of two resting states
    assert qpos[1][0] - built.key_qpos[0][0] > 0.05


# ---------------------------------------------------------------------------
# Bad inputs: exit 2, one line naming the field or file, no traceback, no output file


@pytest.fixture(scope="module")
def bad(work):
    """Bad input files beside the good ones in `work`."""
    s = json.loads((work / "s.json").read_text())
    (work / "malformed.json").write_text('{"version": 1, "objects": [\n')
    write_json(work / "v2.json", {**s, "version": 2})
    obj = dict(s["objects"][1], colour="red")
    write_json(work / "unknown_key.json", {**s, "objects": [s["objects"][0], obj, *s["objects"][2:]]})
    write_json(work / "overlap.json", scene_dict([cyl("goal", 0.45, 0.0), cyl("o1", 0.47, 0.01)]))
    (work / "null.json").write_text("null\n")
    write_json(work / "heavy.json", {**s, "objects": [dict(s["objects"][0], mass=1e30), *s["objects"][1:]]})
    u = np.zeros((6, 4, 4))
    u[..., 0] = 0.1
    np.save(work / "good.npy", u)
    np.save(work / "wrong_shape.npy", np.zeros((6, 4, 3)))
    u_nan = u.copy()
    u_nan[2, 1, 0] = np.nan
    np.save(work / "nan.npy", u_nan)
    np.save(work / "complex.npy", u.astype(complex))
    np.savez(work / "archive.npz", u=u)
    return work


BAD_CASES = {
    # id: (args, words the error line must contain, output that must not appear)
    "malformed-json": (["scene", "validate", "malformed.json"], ["malformed.json", "JSON"], None),
    "missing-file": (["scene", "validate", "nope.json"], ["nope.json"], None),
    "unknown-version": (["scene", "validate", "v2.json"], ["v2.json", "version"], None),
    "unknown-key": (["scene", "validate", "unknown_key.json"], ["unknown_key.json", "objects[1].colour"], None),
    "overlap": (["scene", "validate", "overlap.json"], ["overlap.json", "objects[1]", "overlaps"], None),
    "null-scene": (["scene", "validate", "null.json"], ["null.json", "must hold one JSON object", "got null"], None),
    "mass-huge": (["scene", "validate", "heavy.json"], ["heavy.json", "objects[0].mass", "1000 kg"], None),
    "export-malformed": (["scene", "export", "malformed.json", "-o", "bad.xml"], ["malformed.json"], "bad.xml"),
    "render-missing": (["scene", "render", "nope.json", "-o", "bad.png"], ["nope.json"], "bad.png"),
    "unknown-preset": (["scene", "random", "--preset", "nope", "-o", "out.json"], ["preset", "nope"], "out.json"),
    "too-many-objects": (["scene", "random", "--preset", "ch4", "--objects", "200", "-o", "out.json"],
                         ["--objects", "200", "or fewer"], "out.json"),
    "over-object-cap": (["scene", "random", "--preset", "ch4", "--objects", "201", "-o", "out.json"],
                        ["--objects", "201", "at most 200"], "out.json"),
    "controls-wrong-shape": (["rollout", "s.json", "--controls", "wrong_shape.npy", "--backend", "native", "-o", "out.npz"],
                             ["wrong_shape.npy", "(6, 4, 3)"], "out.npz"),
    "controls-nan": (["rollout", "s.json", "--controls", "nan.npy", "--backend", "native", "-o", "out.npz"],
                     ["nan.npy", "NaN in controls["], "out.npz"),
    "unknown-backend": (["rollout", "s.json", "--controls", "good.npy", "--backend", "tpu", "-o", "out.npz"],
                        ["backend", "tpu"], "out.npz"),
    "controls-missing": (["rollout", "s.json", "--controls", "nope.npy", "--backend", "native", "-o", "out.npz"],
                         ["nope.npy"], "out.npz"),
    "rollout-bad-scene": (["rollout", "overlap.json", "--controls", "good.npy", "--backend", "native", "-o", "out.npz"],
                          ["overlap.json"], "out.npz"),
    "controls-npz": (["rollout", "s.json", "--controls", "archive.npz", "--backend", "native", "-o", "out.npz"],
                     ["archive.npz", ".npz"], "out.npz"),
    "controls-complex": (["rollout", "s.json", "--controls", "complex.npy", "--backend", "native", "-o", "out.npz"],
                         ["complex.npy", "complex"], "out.npz"),
    "random-no-folder": (["scene", "random", "--preset", "ch4", "-o", "no_such_dir/out.json"],
                         ["no_such_dir/out.json"], "no_such_dir"),
    "rollout-no-folder": (["rollout", "s.json", "--controls", "good.npy", "--backend", "native", "-o", "no_such_dir/o.npz"],
                          ["--out: folder 'no_such_dir' does not exist"], "no_such_dir"),
    "export-no-folder": (["scene", "export", "s.json", "-o", "no_such_dir/s.xml"], ["no_such_dir/s.xml"], "no_such_dir"),
    "render-no-folder": (["scene", "render", "s.json", "-o", "no_such_dir/s.png"], ["no_such_dir/s.png"], "no_such_dir"),
    "render-unknown-format": (["scene", "render", "s.json", "-o", "s.foo"], ["s.foo", "format"], "s.foo"),
    "render-jpg": (["scene", "render", "s.json", "-o", "s.jpg"], ["s.jpg", "format", ".png, .svg or .pdf"], "s.jpg"),
    "render-no-suffix": (["scene", "render", "s.json", "-o", "picture"], ["picture", "format"], "picture"),
    "demo-out-is-a-file": (["demo", "--backend", "native", "--samples", "2", "-o", "s.json"], ["s.json"], None),
    "bench-too-many-objects": (["bench", "rollout", "--objects", "200", "--batches", "1", "--engines", "native",
                                "--knots", "1", "--repeats", "1"], ["--objects", "200"], None),
    "bench-zero-batch": (["bench", "rollout", "--objects", "10", "--batches", "1,0", "--engines", "native"],
                         ["--batches"], None),
    "bench-zero-repeats": (["bench", "rollout", "--objects", "10", "--batches", "1", "--repeats", "0"], ["--repeats"], None),
    "bench-unknown-engine": (["bench", "rollout", "--engines", "native,warp"], ["engine", "warp"], None),
    "bench-out-missing-folder": (["bench", "rollout", "--objects", "10", "--batches", "1", "--engines", "native",
                                  "--out", "nowhere/tp.json"], ["--out", "nowhere"], None),
}


@pytest.mark.parametrize("case", list(BAD_CASES), ids=list(BAD_CASES))
def test_bad_input(bad, case):
    args, words, out = BAD_CASES[case]
    res = rtc(*args, cwd=bad)
    user_error(res, *words)
    assert res.stdout == ""
    if out is not None:
        assert not (bad / out).exists(), f"{out} was written although the command failed"
    no_leftovers(bad)


# ---------------------------------------------------------------------------
# rtc rollout


def _controls(path: Path, B: int, n: int, vx: float = 0.1) -> Path:
    u = np.zeros((B, n, 4))
    u[..., 0] = vx  # forward, fingers closed (u[..., 3] = 0)
    np.save(path, u)
    return path


def test_rollout_native_shapes_and_free_motion(work, tmp_path):
    B, n = 6, 4
    _controls(tmp_path / "c.npy", B, n)
    res = ok(rtc("rollout", work / "s.json", "--controls", "c.npy", "--backend", "native", "-o", "out.npz", cwd=tmp_path))
    assert "out.npz" in res.stdout
    with np.load(tmp_path / "out.npz") as z:
        r = {k: z[k] for k in z.files}
    assert r["robot"].shape == (B, n + 1, 3)
    assert r["objects"].shape == (B, n + 1, 10, 3)
    assert r["contact_force"].shape == (B, n, 10)
    assert r["robot_static_contact"].shape == (B, n)
    assert r["unstable"].shape == (B,)
    assert list(r["names"]) == load(work / "s.json").names
    assert not r["unstable"].any()
    np.testing.assert_allclose(r["robot"][:, 0], 0.0, atol=1e-12)  # knot 0 is the scene's start
    hit = (r["contact_force"] > 0).any(axis=(1, 2)) | r["robot_static_contact"].any(axis=1)
    free = ~hit
    np.testing.assert_allclose(r["robot"][free, -1, 0], 0.1 * n * KNOT_DT, atol=3e-3)
    no_leftovers(tmp_path)

    # a scene of our own with nothing near the path: every sample moves freely
    ok(rtc("rollout", work / "free.json", "--controls", "c.npy", "--backend", "native", "-o", "free.npz", cwd=tmp_path))
    with np.load(tmp_path / "free.npz") as z:
        f = {k: z[k] for k in z.files}
    assert f["robot"].shape == (B, n + 1, 3) and f["objects"].shape == (B, n + 1, 1, 3)
    assert f["contact_force"].shape == (B, n, 1) and f["robot_static_contact"].shape == (B, n)
    assert f["unstable"].shape == (B,) and not f["unstable"].any()
    assert not f["robot_static_contact"].any()
    np.testing.assert_array_equal(f["contact_force"], 0.0)
    knots = 0.1 * KNOT_DT * np.arange(n + 1)
    np.testing.assert_allclose(f["robot"][..., 0], np.broadcast_to(knots, (B, n + 1)), atol=3e-3)
    np.testing.assert_allclose(f["robot"][..., 1:], 0.0, atol=1e-6)
    np.testing.assert_allclose(f["objects"][..., 0, :], np.broadcast_to([0.40, 0.30, 0.0], (B, n + 1, 3)), atol=1e-6)


def test_rollout_writes_exactly_the_named_file(work, tmp_path):
    _controls(tmp_path / "c.npy", 2, 1)
    res = ok(rtc("rollout", work / "free.json", "--controls", "c.npy", "--backend", "native", "-o", "result", cwd=tmp_path))
    assert "result" in res.stdout
    assert (tmp_path / "result").is_file() and not (tmp_path / "result.npz").exists()
    with np.load(tmp_path / "result") as z:
        assert z["robot"].shape == (2, 2, 3)
    no_leftovers(tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["mjx", "mjx-warp"])
def test_rollout_mjx_matches_native(work, tmp_path, backend):
    if backend == "mjx-warp":
        from tests.dynamics.conftest import require_warp

        require_warp()
    u = np.zeros((2, 2, 4))
    u[0, :, 0] = 0.1
    u[1, :, :3] = [0.08, 0.04, 0.3]
    np.save(tmp_path / "c.npy", u)
    out = {}
    for be in ("native", backend):
        ok(rtc("rollout", work / "free.json", "--controls", "c.npy", "--backend", be, "-o", f"{be}.npz",
               cwd=tmp_path, timeout=300))
        with np.load(tmp_path / f"{be}.npz") as z:
            out[be] = {k: z[k] for k in z.files}
    for k in ("robot", "objects"):
        assert out[backend][k].shape == out["native"][k].shape
        np.testing.assert_allclose(out[backend][k], out["native"][k], atol=3e-3, err_msg=k)
    assert not out[backend]["unstable"].any()
    assert out["native"]["robot"][0, -1, 0] > 0.05  # it moved


def test_mjx_warp_without_warp_lang_is_a_one_line_error(bad, tmp_path):
    """With warp-lang unimportable (a shadowing package that fails), asking for mjx-warp
    fails with one line, exit 2, and writes nothing."""
    shadow = tmp_path / "shadow" / "warp"
    shadow.mkdir(parents=True)
    (shadow / "__init__.py").write_text('raise ImportError("warp-lang hidden by the test")\n')
    env = {"PYTHONPATH": os.pathsep.join([str(shadow.parent), os.environ.get("PYTHONPATH", "")])}
    for args in (["rollout", "s.json", "--controls", "good.npy", "--backend", "mjx-warp", "-o", "w.npz"],
                 ["bench", "rollout", "--objects", "10", "--batches", "1", "--engines", "mjx-warp"]):
        user_error(rtc(*args, cwd=bad, env=env), "mjx-warp", "warp-lang")
    assert not (bad / "w.npz").exists()
    no_leftovers(bad)


# ---------------------------------------------------------------------------
# rtc demo, rtc bench rollout


def test_demo_native(tmp_path):
    res = ok(rtc("demo", "--backend", "native", "--samples", "8", "--robots", "2", "--orders", "3", "-o", "outdir", cwd=tmp_path))
    out = tmp_path / "outdir"
    load(out / "scene.json")
    png = (out / "rollouts.png").read_bytes()
    assert png[:8] == PNG_MAGIC and len(png) > 5_000
    assert (out / "best.gif").read_bytes()[:6] in (b"GIF87a", b"GIF89a")
    assert any("rollouts/s" in line for line in res.stdout.splitlines())
    assert any(line.startswith("solve (autonomous") for line in res.stdout.splitlines())
    assert json.loads((out / "solve.json").read_text())["planner"] == "autonomous"
    assert (out / "solve.gif").read_bytes()[:6] in (b"GIF87a", b"GIF89a")
    w = json.loads((out / "warehouse" / "summary.json").read_text())
    assert w["orders"] == 3 and w["operator_kind"] == "simulated"
    assert (out / "warehouse" / "timeline.png").read_bytes()[:8] == PNG_MAGIC
    assert "orders fulfilled" in res.stdout


def test_bench_rollout_json(tmp_path):
    res = ok(rtc("bench", "rollout", "--objects", "10", "--batches", "1,4", "--engines", "native,raw-batch",
                 "--knots", "2", "--repeats", "1", "--json", "--out", "tp.json", cwd=tmp_path))
    d = json.loads(res.stdout)
    assert json.loads((tmp_path / "tp.json").read_text())["rows"] == d["rows"]
    assert "hardware" in d and "rows" in d
    rows = d["rows"]
    assert {(r["engine"], r["batch"]) for r in rows} == {(e, b) for e in ("native", "raw-batch") for b in (1, 4)}
    for r in rows:
        assert r["steps_per_s"] > 0
        assert r["objects"] == 10


def test_bench_rollout_killed_between_rows_keeps_the_finished_rows(tmp_path):
    """--out is rewritten atomically after each row: SIGKILL after the first row
    leaves a valid file holding the rows measured so far, not a partial one."""
    import signal
    import time

    out = tmp_path / "tp.json"
    p = subprocess.Popen([sys.executable, "-m", "rtcjax.cli", "bench", "rollout", "--objects", "10",
                          "--batches", "1,64,512,2048", "--engines", "raw-batch", "--repeats", "3", "--out", str(out)],
                         cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        t0 = time.monotonic()
        while not out.exists() and time.monotonic() - t0 < 120 and p.poll() is None:
            time.sleep(0.02)
        p.send_signal(signal.SIGKILL)
    finally:
        p.wait(30)
    rows = json.loads(out.read_text())["rows"]
    assert 1 <= len(rows) < 4, f"{len(rows)} rows: the kill came too late to test anything"
    assert [r["batch"] for r in rows] == [1, 64, 512, 2048][: len(rows)]
    assert all(r["steps_per_s"] > 0 for r in rows)


@pytest.mark.parametrize("command, leaves_out", [("solve", {"pgf"}), ("warehouse", set())])
def test_planner_help_names_every_registered_planner(command, leaves_out):
    """`rtc solve --help` and `rtc warehouse --help` list what `--planner` accepts (the registry and, for solve,
    the tree-search planners); a planner registered without its help updated fails here."""
    import typer.main

    from rtcjax.cli import app
    from rtcjax.optim.planners import PLANNERS
    from rtcjax.search import SEARCH_PLANNERS

    cmd = typer.main.get_command(app).commands[command]
    text = next(p.help for p in cmd.params if p.name == "planner")
    named = set(re_words(text))
    expected = set(PLANNERS) - leaves_out | (set(SEARCH_PLANNERS) if command == "solve" else set())
    assert expected <= named, f"rtc {command} --planner help misses {sorted(expected - named)}"


def re_words(text: str) -> list[str]:
    import re
    return re.findall(r"[a-z][a-z0-9]*(?:-[a-z0-9]+)*", text)
