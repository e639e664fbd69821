"""The `rtc` command: thin shells over the library.

Errors in user input (a malformed scene, wrong control shapes, an unknown
backend) print one line ``rtc: error: …`` and exit with status 2.
"""

from __future__ import annotations

import typer

from . import bench, scene
from .common import UserError
from .console import console_cmd
from .demo import demo
from .rollout import rollout_cmd
from .solve import solve_cmd
from .warehouse import warehouse_cmd

__all__ = ["UserError", "app", "main"]

app = typer.Typer(add_completion=False, no_args_is_help=True, help="rtcjax: batched planning for reaching through clutter.")
app.add_typer(scene.app, name="scene")
app.add_typer(bench.app, name="bench")
app.command("rollout")(rollout_cmd)
app.command("demo")(demo)
app.command("solve")(solve_cmd)
app.command("console")(console_cmd)
app.command("warehouse")(warehouse_cmd)


def main() -> None:
    app()
