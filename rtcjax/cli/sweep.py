"""`rtc sweep`: a grid of warehouse or solve runs from a TOML spec, here or on Ray; `rtc sweep report`.

``rtc sweep SPEC --out DIR`` is ``rtc sweep run SPEC --out DIR``.

Exit status (run): 0 every cell finished; 1 some cell failed (its error is printed; the
others ran; ``--resume`` runs it again); 2 bad input — a bad spec, a folder of another sweep,
no Ray cluster at the address — with nothing written. (report): 0 written; 2 not a sweep or
no finished cell.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer
from typer.core import TyperGroup

from .common import _fail


class _RunByDefault(TyperGroup):
    """``rtc sweep SPEC …`` runs the spec: an argument that names no sub-command is taken for ``run``'s."""

    def parse_args(self, ctx, args):
        if args and not args[0].startswith("-") and args[0] not in self.commands:
            args = ["run", *args]
        return super().parse_args(ctx, args)


app = typer.Typer(cls=_RunByDefault, no_args_is_help=True,
                  help="Sweeps: rtc sweep SPEC.toml --out DIR [--resume] [--workers N] [--ray auto|ADDRESS|local]; "
                       "rtc sweep report DIR.")


@app.command("run")
def sweep_run(
    spec: Path = typer.Argument(..., help="the sweep spec (TOML): its kind, the grid table of axes, the resources table"),
    out: Path = typer.Option(..., "--out", help="the sweep folder: spec.json, cells/<key>/ (result.json, run/)"),
    resume: bool = typer.Option(False, "--resume", help="continue the sweep in --out: only unfinished cells run"),
    workers: Optional[int] = typer.Option(None, help="local: a pool of N processes (default: one cell after another in "
                                                     "this process); with --ray local: the CPUs of the Ray instance"),
    ray: Optional[str] = typer.Option(None, "--ray", help="run each cell as a Ray task: auto (the running cluster), "
                                                          "an address (host:port, ray://…), or local (start one here)"),
):
    """Run every cell of SPEC (one warehouse or solve run each) into --out; a killed sweep continues with --resume."""
    from ..sweep.executors import Inline, Pool, Ray, RayUnavailable
    from ..sweep.run import prepare, run_sweep
    from ..sweep.spec import SpecError, load_spec
    from ..sweep.store import SweepError

    if workers is not None and workers < 1:
        _fail(f"--workers must be at least 1, got {workers}")
    if ray is not None and not ray.strip():
        _fail("--ray: give auto, an address, or local")
    if ray not in (None, "local") and workers is not None:
        _fail("--workers: a Ray cluster has its own CPUs (--workers N sizes --ray local only)")
    try:
        sp = load_spec(spec)
        store = prepare(sp, out, resume)
    except (SpecError, SweepError) as e:
        _fail(str(e))
    if ray is not None:
        try:
            ex = Ray(ray, sp.resources, local_cpus=workers)
        except RayUnavailable as e:
            _fail(str(e))
    else:
        ex = Pool(workers) if workers and workers > 1 else Inline()
    try:
        outcome = run_sweep(sp, store, ex, echo=typer.echo)
    except SweepError as e:
        _fail(str(e))
    finally:
        ex.close()
    typer.echo(f"{outcome.skipped + outcome.finished}/{outcome.cells} cells finished in {out} "
               f"({outcome.finished} now, {outcome.skipped} before); rtc sweep report {out}")
    if outcome.failed:
        typer.echo(f"{len(outcome.failed)} cells failed; rtc sweep run {spec} --out {out} --resume runs them again", err=True)
        raise typer.Exit(1)


@app.command("report")
def sweep_report(folder: Path = typer.Argument(..., help="a sweep folder (rtc sweep … --out)")):
    """Tables with 95 % CIs and plots of the finished cells: report.md, report.json and PNGs in FOLDER."""
    from ..sweep.report import write_report
    from ..sweep.store import SweepError

    try:
        rep = write_report(folder)
    except SweepError as e:
        _fail(str(e))
    typer.echo(f"{rep['finished']}/{rep['cells']} cells in {len(rep['rows'])} rows; wrote "
               + ", ".join(str(folder / f) for f in rep["files"]))
