"""`rtc console`: run scenes as robots a person guides from a browser page."""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path
from typing import Optional

import typer

from .common import _fail, _load_scene, _output


def console_cmd(
    paths: list[Path] = typer.Argument(..., help="scene JSON files, one robot each"),
    planner: str = typer.Option("or-hitl-adaptive", help="or-hitl-adaptive or or-hitl-fixed"),
    port: int = typer.Option(8000, help="port of the console page"),
    host: str = typer.Option("127.0.0.1", help="address to serve on; another than loopback needs --token"),
    token: Optional[str] = typer.Option(None, help="access token (required off loopback)"),
    help_after: float = typer.Option(20.0, help="or-hitl-fixed: seconds without success before asking"),
    time_limit: float = typer.Option(180.0, help="per robot: planning + human + execution seconds"),
    seed: int = typer.Option(0, help="optimiser and world seed"),
    json_out: Optional[Path] = typer.Option(None, "--json", help="write every robot's result as JSON here"),
    exit_when_done: bool = typer.Option(False, "--exit-when-done",
                                        help="exit once every robot is done instead of serving the final state"),
):
    """Run each scene as a robot of one fleet and let a person guide them from a browser page.

    When every robot is done the page keeps showing the final state until
    Ctrl-C (or SIGTERM); ``--exit-when-done`` exits at once instead. The JSON
    results are written as soon as the robots are done.
    Exit status: 0 when the robots are done (or Ctrl-C), 2 bad input.
    """
    from ..fleet.solve import solve_fleet
    from ..optim.planners import load

    if planner not in ("or-hitl-adaptive", "or-hitl-fixed"):
        _fail(f"--planner must be or-hitl-adaptive or or-hitl-fixed for the console, got {planner!r}")
    if not (time_limit > 0 and time_limit < float("inf")):
        _fail(f"--time-limit must be a positive number of seconds, got {time_limit}")
    if seed < 0:
        _fail(f"--seed must be a non-negative integer, got {seed}")
    scenes = [_load_scene(p) for p in paths]
    from ..console import ConsoleOperator

    try:
        op = ConsoleOperator(host=host, port=port, token=token)
    except ValueError as e:
        _fail(str(e))
    results: dict[int, object] = {}
    cfg = load(planner, {"time_limit": time_limit, "help_after": help_after})

    def finished(r: int, res) -> None:
        results[r] = res
        typer.echo(f"robot {r} ({paths[r].name}): {'success' if res.success else 'failure (' + str(res.failure) + ')'}, "
                   f"human {res.human_time_s:.1f} s (a person), {res.human_inputs} inputs")

    try:
        op.start()
    except OSError as e:
        _fail(f"cannot serve on {host}:{port} ({e.strerror or e})")

    def write_results() -> None:
        if json_out is not None:
            with _output(json_out) as tmp:
                tmp.write_text(json.dumps({str(r): res.to_json() for r, res in sorted(results.items())}, indent=1))

    written = False
    previous_sigterm = signal.getsignal(signal.SIGTERM)
    try:
        signal.signal(signal.SIGTERM, _interrupt)  # stop like Ctrl-C: the server shuts down, results are kept
        for r, s in enumerate(scenes):
            op.label(r, paths[r].name)
            op.update(r, "planning", s)
        typer.echo(f"console: {op.url}  ({len(scenes)} robots, planner {planner}; Ctrl-C to stop)")
        solve_fleet(scenes, cfg, backend="native", seed=seed, operator=op, on_finish=finished,
                    on_update=lambda r, phase, scene, plan: op.update(r, phase, scene, plan),
                    on_progress=lambda r, it, cost, order_s, _order: op.progress(r, it, cost, order_s))
        write_results()
        written = True
        if not exit_when_done:
            typer.echo(f"all robots done; the console still shows the final state at {op.url} (Ctrl-C to stop)")
            while op.serving:  # until Ctrl-C / SIGTERM, or the server stops
                time.sleep(0.2)
    except KeyboardInterrupt:
        typer.echo("stopped")
    finally:
        op.stop()
        signal.signal(signal.SIGTERM, previous_sigterm)
    if not written:
        write_results()


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt
