"""`rtc scene …`: make, check, draw and export scene files."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from ..scene.random import PRESETS
from .common import _fail, _load_scene, _output

PICTURE_SUFFIXES = (".png", ".svg", ".pdf")  # what `rtc scene render` writes

app = typer.Typer(no_args_is_help=True, help="Make, check, draw and export scene files.")


@app.command("random")
def scene_random(
    preset: str = typer.Option("ch4", help=f"one of {', '.join(PRESETS)}"),
    seed: int = typer.Option(0, help="random seed (same seed, same scene)"),
    objects: Optional[int] = typer.Option(None, "--objects", help="override the preset's object count"),
    out: Path = typer.Option(..., "-o", "--out", help="scene JSON to write"),
):
    """Write a random collision-free scene."""
    from ..scene import SceneError, save
    from ..scene.random import random_scene

    try:
        scene = random_scene(preset, seed, n_objects=objects)
    except SceneError as e:
        _fail(str(e).replace("n_objects:", "--objects:", 1))
    with _output(out) as tmp:
        save(scene, tmp)
    typer.echo(f"wrote {out}: preset {preset}, seed {seed}, {len(scene.objects)} objects, goal {scene.goal}")


@app.command("validate")
def scene_validate(path: Path = typer.Argument(..., help="scene JSON")):
    """Check a scene file; prints 'ok' or one line naming the bad field (exit 2)."""
    scene = _load_scene(path)
    typer.echo(f"ok: {path}: {len(scene.objects)} objects, goal {scene.goal}")


@app.command("render")
def scene_render(
    path: Path = typer.Argument(..., help="scene JSON"),
    out: Path = typer.Option(..., "-o", "--out", help="picture to write (PNG, SVG, PDF)"),
):
    """Draw the scene top-down: shelf, objects with names, goal highlighted, gripper."""
    from ..scene.render import render_scene

    if out.suffix.lower() not in PICTURE_SUFFIXES:  # no suffix: matplotlib would write `out`.png
        _fail(f"{out}: unknown picture format {out.suffix or '(no suffix)'!r} (use .png, .svg or .pdf)")
    scene = _load_scene(path)
    with _output(out) as tmp:
        render_scene(scene, path=tmp, title=path.name)
    typer.echo(f"wrote {out}")


@app.command("export")
def scene_export(
    path: Path = typer.Argument(..., help="scene JSON"),
    out: Path = typer.Option(..., "-o", "--out", help="MJCF XML to write"),
    timestep: Optional[float] = typer.Option(None, help="engine timestep (s); default the library's"),
):
    """Write the planar MuJoCo model the engine runs (loadable by mujoco.MjModel.from_xml_path)."""
    from ..scene.build import export_xml
    from ..scene.physics import DEFAULT_TIMESTEP

    scene = _load_scene(path)
    ts = DEFAULT_TIMESTEP if timestep is None else timestep
    if not (ts > 0):
        _fail("--timestep must be positive")
    with _output(out) as tmp:
        export_xml(scene, str(tmp), timestep=ts)
    typer.echo(f"wrote {out} (timestep {ts} s)")
