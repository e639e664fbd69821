"""Helpers shared by the `rtc` sub-commands: one-line user errors (exit 2), atomic outputs, argument checks."""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path

import typer


class UserError(Exception):
    """Bad input from the user: reported in one line, exit status 2."""


def _fail(msg: str) -> None:
    typer.echo(f"rtc: error: {msg}", err=True)
    raise typer.Exit(2)


def _serve_console(port: int, op=None):
    """A started `ConsoleOperator` on 127.0.0.1:``port`` (``op``: one made already, e.g. with an allocator);
    a port in use or out of range is a one-line error, exit 2."""
    from ..console import ConsoleOperator

    if isinstance(port, bool) or not 0 <= port <= 65535:
        _fail(f"--port must be 0 … 65535, got {port}")
    op = ConsoleOperator(port=port) if op is None else op
    try:
        op.start()
    except OSError as e:
        _fail(f"cannot serve the console on 127.0.0.1:{port} ({e.strerror or e})")
    return op


@contextlib.contextmanager
def _output(out: Path):
    """Yield a scratch path (same name, in a fresh folder beside ``out``); on success move it to ``out``.

    A failed command leaves no half-written ``out``; a folder that does not
    exist or cannot be written is a user error, not a traceback.
    """
    out = Path(out)
    try:
        tmpdir = tempfile.mkdtemp(prefix=".rtc-", dir=out.parent)
    except OSError as e:
        _fail(f"{out}: cannot write ({e.strerror or e})")
    try:
        tmp = Path(tmpdir) / out.name
        try:
            yield tmp
            os.replace(tmp, out)
        except OSError as e:
            _fail(f"{out}: cannot write ({e.strerror or e})")
    finally:
        shutil.rmtree(tmpdir, ignore_errors=True)


def _positive_ints(value: str, option: str) -> tuple[int, ...]:
    try:
        vals = tuple(int(v) for v in value.split(","))
    except ValueError:
        _fail(f"{option}: expected comma-separated integers, got {value!r}")
    if any(v < 1 for v in vals):
        _fail(f"{option}: expected positive integers, got {value!r}")
    return vals


def _load_scene(path: Path):
    from ..scene import SceneError, load

    try:
        return load(path)
    except SceneError as e:
        _fail(str(e))



def _check_world_noise(world_noise: float) -> None:
    """Fail with one line unless ``world_noise`` (the Worlds' velocity-noise std, m/s) is a finite number ≥ 0."""
    if not (world_noise >= 0 and world_noise < float("inf")):
        _fail(f"--world-noise must be a non-negative number (m/s), got {world_noise}")


def _planner_settings(pairs, own=("time_limit",), planner: str = "autonomous") -> dict:
    """``--set KEY=VALUE`` pairs → `PlannerConfig` overrides, checked against ``planner``'s config; one line and
    exit 2 for a malformed pair, an unknown key or value, or a key with its own option (``own``)."""
    from ..optim.planners import load, parse_settings

    try:
        overrides = parse_settings(pairs)
        for key in own:
            if key in overrides:
                raise ValueError(f"{key} has its own option (--{key.replace('_', '-')})")
        load(planner, overrides)
    except ValueError as e:
        _fail(f"--set: {e}")
    return overrides


def _check_backend(backend: str) -> None:
    """Fail with one line on an unknown backend, or on mjx-warp without warp-lang."""
    from ..dynamics import BACKENDS

    if backend not in BACKENDS:
        _fail(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
    _require_warp(backend == "mjx-warp")


def _require_warp(needed: bool) -> None:
    """Fail with one line when the mjx-warp backend is asked for without warp-lang."""
    if needed:
        from ..dynamics.mjx_backend import warp_available

        if not warp_available():
            _fail("backend mjx-warp needs the warp-lang package: pip install 'rtcjax[warp]'")


def _devices(text: str, backend: str) -> int:
    """``--devices all|N`` checked against this machine and the backend: the device count, or one line and exit 2."""
    from ..dynamics.rollout import default_backend
    from ..dynamics.sharding import DeviceError, device_count

    try:
        return device_count(text, default_backend() if backend == "auto" else backend)
    except DeviceError as e:
        _fail(str(e))
