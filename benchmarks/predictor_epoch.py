#!/usr/bin/env python3
"""Seconds an epoch of predictor training: `rtcjax.predict.train.train` (one device call an epoch) beside the plain
loop of one jitted call a batch fed from host numpy (what it was before), on the same rows, in the same run.

  python benchmarks/predictor_epoch.py --npz ROWS.npz [--epochs 5] [--out epoch.json]
  python benchmarks/predictor_epoch.py --events DIR/data/auto/events.jsonl --save-npz ROWS.npz   # rows from a log

``ROWS.npz`` holds a φ dataset (``x`` (M, 10), ``y`` (M,), ``groups`` (M,)); it needs no MuJoCo, so it travels to a
GPU machine on its own. `train`'s epochs include its validation RMSE and orbax checkpoint; the loop's are its
batches alone, so the ratio is the loop's best case. The first epoch of each includes its compile and is shown
apart. Exit 0; 2 on a missing or malformed input.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def load(path: Path):
    from rtcjax.predict.features import FEATURES, Dataset

    try:
        z = np.load(path)
        ds = Dataset(np.asarray(z["x"], np.float64), np.asarray(z["y"], np.float64), np.asarray(z["groups"], np.int64))
    except (OSError, KeyError, ValueError) as e:
        sys.exit(print(f"predictor_epoch: {path}: not a φ dataset ({type(e).__name__}: {e})", file=sys.stderr) or 2)
    if ds.x.ndim != 2 or ds.x.shape[1] != len(FEATURES) or len(ds.y) != len(ds.x):
        sys.exit(print(f"predictor_epoch: {path}: x must be (M, {len(FEATURES)}) with one y a row", file=sys.stderr) or 2)
    return ds


def plain_loop(ds, epochs: int, batch: int = 50, seed: int = 0) -> list[float]:
    """Wall s of each epoch of the per-batch loop: one jitted Adam step a batch, the batch indexed on the host."""
    import jax
    import jax.numpy as jnp
    import optax

    from rtcjax.predict.features import FEATURES
    from rtcjax.predict.model import ModelConfig, make

    model, tx, key = make(ModelConfig()), optax.adam(1e-3), jax.random.PRNGKey(seed)
    params = model.init(jax.random.fold_in(key, 1), jnp.zeros((1, len(FEATURES))))["params"]
    opt = tx.init(params)
    zx = (ds.x - ds.x.mean(0)) / np.where(ds.x.std(0) > 1e-9, ds.x.std(0), 1.0)
    zy = (ds.y - ds.y.mean()) / max(ds.y.std(), 1e-6)

    @jax.jit
    def step(params, opt, xb, yb, k):
        def loss(p):
            return jnp.mean((model.apply({"params": p}, xb, train=True, rngs={"dropout": k}) - yb) ** 2)

        upd, opt = tx.update(jax.grad(loss)(params), opt, params)
        return optax.apply_updates(params, upd), opt

    walls = []
    for e in range(epochs):
        t = time.perf_counter()
        ke = jax.random.fold_in(key, 1000 + e)
        perm = np.asarray(jax.random.permutation(ke, len(zy)))
        for b, lo in enumerate(range(0, len(perm), batch)):
            idx = perm[lo: lo + batch]
            params, opt = step(params, opt, jnp.asarray(zx[idx], jnp.float32), jnp.asarray(zy[idx], jnp.float32),
                               jax.random.fold_in(ke, b))
        jax.block_until_ready(params)
        walls.append(time.perf_counter() - t)
    return walls


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--npz", type=Path)
    ap.add_argument("--events", type=Path, help="an event log to build the φ_auto rows from (needs MuJoCo's stack)")
    ap.add_argument("--save-npz", type=Path, help="with --events: write the rows and stop")
    ap.add_argument("--epochs", type=int, default=5)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    if args.events is not None:
        from rtcjax.fleet.warehouse import EventLog
        from rtcjax.predict.features import build

        if not args.events.exists():
            sys.exit(print(f"predictor_epoch: {args.events}: no such event log", file=sys.stderr) or 2)
        ds = build([EventLog.read(args.events)])
        if args.save_npz is not None:
            np.savez_compressed(args.save_npz, x=ds.x, y=ds.y, groups=ds.groups)
            print(f"wrote {args.save_npz}: {len(ds.y)} rows")
            return
    elif args.npz is not None:
        ds = load(args.npz)
    else:
        sys.exit(print("predictor_epoch: give --npz or --events", file=sys.stderr) or 2)
    if args.epochs < 2:
        sys.exit(print("predictor_epoch: --epochs must be ≥ 2 (the first one compiles)", file=sys.stderr) or 2)

    import jax

    from rtcjax.predict.model import ModelConfig
    from rtcjax.predict.train import TrainConfig, train

    ticks = []
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        train(ds, Path(d), "auto", ModelConfig(), TrainConfig(epochs=args.epochs, patience=args.epochs),
              progress=lambda e, a, b: ticks.append(time.perf_counter()))
    ours = np.diff([t0] + ticks).tolist()
    from rtcjax.predict.features import split

    tr, _ = split(ds, TrainConfig().val_fraction, TrainConfig().seed)   # the rows `train` trains on
    loop = plain_loop(tr, args.epochs)
    dev = jax.devices()[0]
    rows = [("train: one device call an epoch (+ RMSE, checkpoint)", ours), ("plain loop: one call a batch", loop)]
    print(f"\n{len(ds.y)} rows, {len(tr.y)} of them trained on (the same by both), batch 50, "
          f"JAX device {dev.platform} ({dev.device_kind})\n")
    print(f"| {'variant':<55} | first epoch s (compile) | later epochs s (mean) |")
    print(f"|{'-' * 57}|------------------------:|----------------------:|")
    for name, w in rows:
        print(f"| {name:<55} | {w[0]:23.2f} | {np.mean(w[1:]):21.3f} |")
    print(f"\nlater epochs: the loop takes {np.mean(loop[1:]) / np.mean(ours[1:]):.1f}× train's time")
    if args.out is not None:
        args.out.write_text(json.dumps({"rows": len(ds.y), "trained_rows": len(tr.y), "device": f"{dev.platform} ({dev.device_kind})",
                                        "train_epoch_s": ours, "loop_epoch_s": loop}, indent=1))


if __name__ == "__main__":
    main()
