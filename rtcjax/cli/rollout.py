"""`rtc rollout`: roll out control sequences from a scene's start, write knot states to .npz."""

from __future__ import annotations

import time
from pathlib import Path

import typer

from .common import _check_backend, _fail, _load_scene, _output


def _save_rollout(out: Path, r, bm) -> None:
    import numpy as np

    with _output(out) as tmp, open(tmp, "wb") as f:  # a file object: np.savez then writes exactly `out`
        np.savez(
            f,
            robot=r.robot[0],
            objects=r.objects[0][..., bm.slots[0], :],
            ee=r.ee[0],
            contact_force=r.contact_force[0][..., bm.slots[0]],
            robot_static_contact=r.robot_static_contact[0],
            in_hand=r.in_hand[0][..., bm.slots[0]],
            unstable=r.unstable[0],
            names=np.array(bm.scenes[0].names),
        )


def rollout_cmd(
    path: Path = typer.Argument(..., help="scene JSON"),
    controls: Path = typer.Option(..., "--controls", help="controls .npy of shape (B, n, 4): vx, vy, omega, open"),
    backend: str = typer.Option("auto", help="auto, native, mjx or mjx-warp"),
    out: Path = typer.Option(..., "-o", "--out", help=".npz to write"),
):
    """Roll out B control sequences from the scene's start; write knot states to .npz."""
    import numpy as np

    from ..dynamics import make_batch_model, rollout

    _check_backend(backend)
    if not out.parent.is_dir():
        _fail(f"--out: folder {str(out.parent)!r} does not exist")
    scene = _load_scene(path)
    try:
        with open(controls, "rb") as f:
            magic = f.read(6)
    except OSError as e:
        _fail(f"{controls}: cannot read controls ({e.strerror or e})")
    if magic != b"\x93NUMPY" and magic[:2] != b"PK":
        _fail(f"{controls}: not a NumPy .npy file (save the controls with numpy.save as a (B, n, 4) float array)")
    try:
        u = np.load(controls, allow_pickle=False)
    except (OSError, ValueError) as e:
        msg = "it holds Python objects, not numbers" if "pickle" in str(e) else str(e)
        _fail(f"{controls}: cannot read controls ({msg})")
    if not isinstance(u, np.ndarray):  # an .npz archive
        u.close()
        _fail(f"{controls}: controls must be one .npy array, not an .npz archive")
    if u.ndim != 3 or u.shape[-1] != 4 or u.shape[0] < 1 or u.shape[1] < 1:
        _fail(f"{controls}: controls must have shape (B, n, 4), got {u.shape}")
    if u.dtype.kind not in "iuf":
        _fail(f"{controls}: controls must be real numbers, got dtype {u.dtype}")
    bad = np.argwhere(~np.isfinite(u))
    if len(bad):
        b, k, c = map(int, bad[0])
        what = "NaN" if np.isnan(u[b, k, c]) else "infinity"
        _fail(f"{controls}: {what} in controls[{b}, {k}, {c}] (rollout {b}, knot {k}, channel {'vx vy omega open'.split()[c]})"
              f"{f' and {len(bad) - 1} more' if len(bad) > 1 else ''}")
    bm = make_batch_model(scene)
    t = time.perf_counter()
    r = rollout(bm, bm.initial_state(), u[None], backend=backend)
    dt = time.perf_counter() - t
    _save_rollout(out, r, bm)
    n_unstable = int(r.unstable.sum())
    typer.echo(f"wrote {out}: {u.shape[0]} rollouts × {u.shape[1]} knots in {dt:.2f} s ({n_unstable} unstable)")
