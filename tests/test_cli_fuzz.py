"""Every sub-command with wrong types, out-of-range numbers, missing and unwritable paths: exit 2, one line, no traceback.

All cases of one run go through one Python process (typer's app, as `rtc` runs it), so the suite pays the imports once.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from tests.test_cli_solve import FREE

CASES = [
    # (argv, what the one line must contain)
    ("scene random --preset ch4 --seed x -o s.json", "Invalid value for '--seed'"),
    ("scene random --preset ch9 -o s.json", "unknown preset"),
    ("scene random --preset ch4 --objects 0 -o s.json", "--objects: expected a positive integer"),
    ("scene random --preset ch4 -o /nonexistent/dir/s.json", "/nonexistent/dir"),
    ("scene validate missing.json", "missing.json"),
    ("scene validate text.txt", "text.txt"),
    ("scene render SCENE -o out.jpg", "jpg"),
    ("scene export SCENE -o /nonexistent/dir/s.xml", "/nonexistent/dir"),
    ("rollout SCENE --controls nan.npy -o o.npz --backend native", "NaN in controls[0, 1, 2]"),
    ("rollout SCENE --controls text.txt -o o.npz --backend native", "not a NumPy .npy file"),
    ("rollout SCENE --controls missing.npy -o o.npz", "missing.npy"),
    ("rollout SCENE --controls ok.npy -o /nonexistent/dir/o.npz --backend native", "/nonexistent/dir"),
    ("rollout SCENE --controls ok.npy -o o.npz --backend gpu", "unknown backend 'gpu'"),
    ("solve SCENE --seed -1", "--seed must be a non-negative integer"),
    ("solve SCENE --seed abc", "Invalid value for '--seed'"),
    ("solve SCENE --time-limit nan", "--time-limit must be a positive number"),
    ("solve SCENE --samples 0", "--samples must be at least 1"),
    ("solve SCENE --poor 2", "--poor must be a fraction"),
    ("solve SCENE --planner or-hitl-adaptive --operator console --port 70000", "--port must be 0 … 65535"),
    ("solve SCENE --json /nonexistent/dir/r.json", "--json: folder '/nonexistent/dir' does not exist"),
    ("solve SCENE --render /nonexistent/dir/r.gif", "--render: folder '/nonexistent/dir' does not exist"),
    ("solve SCENE --render r.jpg", "must end in .gif or .png"),
    ("solve SCENE --costs ch9", "unknown cost preset"),
    ("solve SCENE --planner pgf", "use rtc warehouse --planner pgf --predictor DIR"),
    ("warehouse --planner pgf --predictor nowhere --out w", "--predictor: nowhere/auto: no predictor here"),
    ("solve SCENE --bogus", "No such option: --bogus"),
    ("solve", "Missing argument"),
    ("console SCENE --port 80000", "port"),
    ("console SCENE --planner autonomous", "--planner must be or-hitl-adaptive or or-hitl-fixed"),
    ("console SCENE --seed -1", "--seed must be a non-negative integer"),
    ("console SCENE --host 10.0.0.1", "token"),
    ("warehouse --robots 0 --out w", "--robots must be at least 1"),
    ("warehouse --robots two --out w", "Invalid value for '--robots'"),
    ("warehouse --orders 1 --robots 2 --out w", "must be at least --robots"),
    ("warehouse --time-limit -3 --out w", "--time-limit must be a positive number"),
    ("warehouse --mismatch mass=abc --out w", "--mismatch: mass needs a number"),
    ("warehouse --out w --resume", "no config.json"),
    ("warehouse --devices 0 --out w", "--devices must be at least 1"),
    ("warehouse --costs ch6 --out w", "unknown cost preset 'ch6'; choose one of ch4, ch5"),
    ("train --costs thesis --out t", "--costs must be one of ch4, ch5"),
    ("warehouse --devices two --out w", "--devices must be 'all' or a positive integer"),
    ("warehouse --devices 64 --backend mjx --out w", "--devices 64: this machine has"),
    ("warehouse --devices 2 --backend native --out w", "--devices 2 needs backend mjx or mjx-warp"),
    ("solve SCENE --devices 64 --backend mjx", "--devices 64: this machine has"),
    ("solve SCENE --devices 2 --backend native", "--devices 2 needs backend mjx or mjx-warp"),
    ("bench plan --devices 0", "--devices must be at least 1"),
    ("bench rollout --batches 0", "--batches: expected positive integers"),
    ("bench rollout --engines warp9", "unknown engine"),
    ("bench plan --robots x", "--robots: expected comma-separated integers"),
    ("bench plan --preset ch9", "unknown preset"),
    ("bench plan --world-noise -0.1", "--world-noise must be a non-negative number"),
    ("bench plan --seed -1", "--seed must be non-negative"),
    ("bench plan --set restart_growth=0.5", "--set: restart_growth must be a finite factor"),
    ("bench plan --set restart_growth", "--set: planner setting 'restart_growth' is not KEY=VALUE"),
    ("bench plan --set restart_fresh_every=two", "--set: planner setting restart_fresh_every: 'two' is not a int"),
    ("bench plan --set warp=1", "--set: unknown planner setting 'warp'"),
    ("bench plan --set time_limit=5", "--set: time_limit has its own option (--time-limit)"),
    ("demo --samples 0", "--samples must be at least 1"),
    ("train --generate-auto 0 --out t", "--generate-auto must be at least 1"),
    ("train --epochs x --out t", "Invalid value for '--epochs'"),
    ("train --seed -2 --out t", "--seed must be a non-negative integer"),
    ("train --generate-auto 2 --generate-human 2 --out damaged", "damaged/data/auto belongs to another run"),
    ("sweep text.txt --out sw", "text.txt: not TOML"),
    ("sweep missing.toml --out sw", "missing.toml: cannot read"),
    ("sweep run text.txt --out sw --workers 0", "--workers must be at least 1"),
    ("sweep text.txt", "Missing option '--out'"),
    ("sweep report nowhere", "nowhere holds no sweep"),
    ("sweep report", "Missing argument"),
    ("nosuch", "No such command 'nosuch'"),
]

DRIVER = textwrap.dedent("""
    import io, json, shlex, sys, contextlib
    from rtcjax.cli import main
    out = []
    for argv in json.load(sys.stdin):
        err, std = io.StringIO(), io.StringIO()
        sys.argv = ["rtc", *shlex.split(argv)]
        code = None
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(std):
            try:
                main()
            except SystemExit as e:
                code = e.code
            except BaseException as e:
                code, err = "raised", io.StringIO(f"Traceback: {type(e).__name__}: {e}")
        out.append([argv, code, err.getvalue()])
    print(json.dumps(out))
""")


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory):
    d = tmp_path_factory.mktemp("fuzz")
    (d / "s.json").write_text(json.dumps(FREE))
    (d / "damaged" / "data" / "auto").mkdir(parents=True)      # a train folder whose data belongs to another run
    (d / "damaged" / "data" / "auto" / "config.json").write_text(json.dumps({"robots": 3, "orders": 9, "preset": "ch5"}))
    (d / "text.txt").write_text("this is not a scene\n")
    u = np.zeros((1, 3, 4))
    np.save(d / "ok.npy", u)
    u[0, 1, 2] = np.nan
    np.save(d / "nan.npy", u)
    argvs = [a.replace("SCENE", "s.json") for a, _ in CASES]
    p = subprocess.run([sys.executable, "-c", DRIVER], input=json.dumps(argvs), capture_output=True, text=True, cwd=d,
                       timeout=600, env={**os.environ, "COLUMNS": "200"})
    assert p.returncode == 0, p.stderr[-3000:]
    return {argv: (code, err) for argv, code, err in json.loads(p.stdout.strip().splitlines()[-1])}, d


@pytest.mark.parametrize("argv, message", CASES, ids=[a for a, _ in CASES])
def test_bad_input_is_one_line_and_exit_2(outcomes, argv, message):
    got, d = outcomes
    code, err = got[argv.replace("SCENE", "s.json")]
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2, (code, err)
    assert "Traceback" not in err
    assert len(lines) == 1 and lines[0].startswith("rtc: error: "), err
    assert message in lines[0]
    assert not (d / "w").exists() and not (d / "o.npz").exists()


def test_a_port_in_use_is_one_line_and_exit_2(outcomes):
    import socket

    from tests.test_cli import rtc

    _, d = outcomes
    busy = socket.socket()
    busy.bind(("127.0.0.1", 0))
    busy.listen(1)
    port = str(busy.getsockname()[1])
    try:
        for args in (["console", "s.json", "--port", port],
                     ["solve", "s.json", "--planner", "or-hitl-adaptive", "--operator", "console", "--port", port],
                     ["warehouse", "--operator", "console", "--port", port, "--robots", "1", "--orders", "1", "--out", "wc"]):
            r = rtc(*args, cwd=d)
            lines = [line for line in r.stderr.splitlines() if line.strip()]
            assert r.returncode == 2, (args, r.stderr)
            assert len(lines) == 1 and "Address already in use" in lines[0] and "Traceback" not in r.stderr
        assert not (d / "wc").exists()
    finally:
        busy.close()
