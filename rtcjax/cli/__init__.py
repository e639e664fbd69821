"""The `rtc` command: thin shells over the library.

Errors in user input (a malformed scene, wrong control shapes, an unknown
backend) print one line ``rtc: error: …`` and exit with status 2.
"""

from __future__ import annotations

import typer

from . import bench, scene, sweep
from .common import UserError
from .console import console_cmd
from .demo import demo
from .rollout import rollout_cmd
from .solve import solve_cmd
from .train import train_cmd
from .warehouse import warehouse_cmd

__all__ = ["UserError", "app", "main"]

app = typer.Typer(add_completion=False, no_args_is_help=True, help="rtcjax: batched planning for reaching through clutter.")
app.add_typer(scene.app, name="scene")
app.add_typer(bench.app, name="bench")
app.add_typer(sweep.app, name="sweep")
app.command("rollout")(rollout_cmd)
app.command("demo")(demo)
app.command("solve")(solve_cmd)
app.command("console")(console_cmd)
app.command("warehouse")(warehouse_cmd)
app.command("train")(train_cmd)


def _click_exceptions():
    """The click exceptions typer raises (typer 0.2x ships its own copy of click)."""
    try:
        from typer._click import exceptions
    except ImportError:  # pragma: no cover - older typer on click
        from click import exceptions
    return exceptions


def main() -> None:
    """Run ``rtc``; every usage error (a wrong type, an unknown option, a missing argument) is one line, exit 2."""
    import sys

    E = _click_exceptions()
    exits = tuple({getattr(E, "Exit", typer.Exit), typer.Exit})
    aborts = tuple({getattr(E, "Abort", typer.Abort), typer.Abort, KeyboardInterrupt})
    try:
        rv = app(standalone_mode=False)
    except E.NoArgsIsHelpError as e:
        typer.echo(e.ctx.get_help())
        sys.exit(0)
    except E.UsageError as e:
        where = f" (see rtc {e.ctx.command_path.partition(' ')[2]} --help)".replace("rtc  ", "rtc ") if e.ctx else ""
        typer.echo(f"rtc: error: {e.format_message()}{where}", err=True)
        sys.exit(2)
    except E.ClickException as e:
        typer.echo(f"rtc: error: {e.format_message()}", err=True)
        sys.exit(2)
    except exits as e:
        sys.exit(getattr(e, "exit_code", 0))
    except aborts:
        typer.echo("rtc: interrupted", err=True)
        sys.exit(130)
    sys.exit(rv if isinstance(rv, int) else 0)
