"""Training the predictors with optax, checkpointed with orbax-checkpoint; resumable after a kill.

Adam on the mean squared error of standardised costs (RMSE reported in cost units), batches
of 50, early stopping on a validation split by problem (20 %), one seed for the split, the
initial parameters, the batch order and the dropout draws. An epoch is one device call (a
``lax.scan`` over its shuffled batches, the data resident on the device). After every epoch the whole
training state (parameters, optimiser state, epoch, best parameters and RMSE, history) is
saved atomically by orbax under ``DIR/<name>/``; a killed training resumes from the latest
step and ends with exactly the parameters of an uninterrupted run. ``DIR/<name>/meta.json``
holds what a checkpoint needs to be used: the feature schema, the normalisation statistics,
the model sizes and the validation RMSE.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np
import optax

from .features import FEATURES, HORIZON, SCHEMA_VERSION, Dataset, split
from .model import ModelConfig, base, make, predict


class PredictorError(ValueError):
    """A checkpoint that cannot be used (missing, damaged, another schema); one line to show."""


@dataclass(frozen=True)
class TrainConfig:
    epochs: int = 200
    batch: int = 50
    lr: float = 1e-3
    patience: int = 20            # epochs without a better validation RMSE before stopping
    val_fraction: float = 0.2
    seed: int = 0

    def __post_init__(self):
        if self.epochs < 1 or self.batch < 1 or self.patience < 1:
            raise ValueError("epochs, batch and patience must be positive")
        if not (self.lr > 0 and math.isfinite(self.lr)):
            raise ValueError(f"lr must be a positive number, got {self.lr}")
        if not 0.0 < self.val_fraction < 1.0:
            raise ValueError(f"val_fraction must be in (0, 1), got {self.val_fraction}")


def _i(v) -> np.ndarray:
    return np.asarray(v, np.int32)


def _f(v) -> np.ndarray:
    return np.asarray(v, np.float32)


def _norm(ds: Dataset, residual: bool) -> dict:
    sd = ds.x.std(axis=0)
    y = ds.y - np.asarray(base(ds.x, residual), np.float64)
    return {"x_mean": ds.x.mean(axis=0).astype(np.float32), "x_std": np.where(sd > 1e-9, sd, 1.0).astype(np.float32),
            "y_mean": np.float32(y.mean()), "y_std": np.float32(max(float(y.std()), 1e-6))}


def _manager(folder: Path):
    import orbax.checkpoint as ocp

    return ocp.CheckpointManager(folder.resolve(), options=ocp.CheckpointManagerOptions(max_to_keep=2, create=True))


def rmse(model, params, norm, ds: Dataset, residual: bool = False) -> float:
    if len(ds.y) == 0:
        return float("nan")
    return float(jnp.sqrt(jnp.mean((predict(model, params, norm, ds.x, residual) - ds.y) ** 2)))


def train(ds: Dataset, out: Path, name: str, model_cfg: ModelConfig = ModelConfig(), cfg: TrainConfig = TrainConfig(),
          progress: Callable[[int, float, float], None] | None = None, stop_after: int | None = None,
          costs: str = "ch4") -> dict:
    """Train one predictor on ``ds`` into ``out/name`` (resuming a killed run there); returns its report.

    ``progress(epoch, train_rmse, val_rmse)`` hears every epoch; ``stop_after`` ends after that many
    epochs of this call (tests use it to interrupt). ``costs``: the cost preset the data's planner priced its
    trajectories with (`rtcjax.optim.costs.COST_PRESETS`), kept in the metadata: features and targets are costs,
    so a predictor serves only fleets that plan with the same weights.
    """
    import orbax.checkpoint as ocp

    tr, va = split(ds, cfg.val_fraction, cfg.seed)
    if len(tr.y) < 2 or len(va.y) < 1:
        raise PredictorError(f"{name}: too little data ({len(ds.y)} rows in {len(np.unique(ds.groups))} problems) to train")
    res = model_cfg.residual
    norm = _norm(tr, res)
    model = make(model_cfg)
    key = jax.random.PRNGKey(cfg.seed)
    params = model.init(jax.random.fold_in(key, 1), jnp.zeros((1, len(FEATURES))))["params"]
    tx = optax.adam(cfg.lr)
    state = {"params": params, "opt": tx.init(params), "epoch": _i(0), "best": params,
             "best_rmse": _f(np.inf), "bad": _i(0), "history": np.full((cfg.epochs, 2), np.nan, np.float32)}
    folder = Path(out) / name
    try:
        mgr = _manager(folder / "ckpt")
        if mgr.latest_step() is not None:
            state = mgr.restore(mgr.latest_step(), args=ocp.args.StandardRestore(state))
    except Exception as e:   # a truncated checkpoint, or one of another model
        raise PredictorError(f"{folder}: cannot resume from its checkpoint ({type(e).__name__}: "
                             f"{str(e).splitlines()[0][:160] if str(e) else 'damaged'})") from None
    zx = (tr.x - norm["x_mean"]) / norm["x_std"]
    zy = (tr.y - np.asarray(base(tr.x, res), np.float64) - norm["y_mean"]) / norm["y_std"]

    def step(params, opt, xb, yb, k):
        def loss(p):
            pred = model.apply({"params": p}, xb, train=True, rngs={"dropout": k})
            return jnp.mean((pred - yb) ** 2)

        g = jax.grad(loss)(params)
        upd, opt = tx.update(g, opt, params)
        return optax.apply_updates(params, upd), opt

    full, rest = divmod(len(zy), cfg.batch)   # the full batches of an epoch, and the rows of its last one

    @jax.jit
    def epoch(params, opt, x, y, ke):
        """One epoch on the device: batch b is rows perm[b·batch:(b+1)·batch], its dropout key fold_in(ke, b)."""
        perm = jax.random.permutation(ke, len(y))

        def body(carry, b):
            idx = jax.lax.dynamic_slice_in_dim(perm, b * cfg.batch, cfg.batch)
            return step(*carry, x[idx], y[idx], jax.random.fold_in(ke, b)), None

        if full:   # fewer rows than a batch: the one short batch below
            (params, opt), _ = jax.lax.scan(body, (params, opt), jnp.arange(full))
        if rest:
            idx = perm[full * cfg.batch:]
            params, opt = step(params, opt, x[idx], y[idx], jax.random.fold_in(ke, full))
        return params, opt

    x_dev, y_dev = jnp.asarray(zx, jnp.float32), jnp.asarray(zy, jnp.float32)
    done_here = 0
    while int(state["epoch"]) < cfg.epochs and int(state["bad"]) < cfg.patience:
        e = int(state["epoch"])
        params, opt = epoch(state["params"], state["opt"], x_dev, y_dev, jax.random.fold_in(key, 1000 + e))
        r_tr, r_va = rmse(model, params, norm, tr, res), rmse(model, params, norm, va, res)
        hist = np.asarray(state["history"]).copy()
        hist[e] = (r_tr, r_va)
        better = r_va < float(state["best_rmse"])
        state = {"params": params, "opt": opt, "epoch": _i(e + 1), "best": params if better else state["best"],
                 "best_rmse": _f(r_va if better else state["best_rmse"]),
                 "bad": _i(0 if better else int(state["bad"]) + 1), "history": hist}
        mgr.save(e + 1, args=ocp.args.StandardSave(state))
        mgr.wait_until_finished()
        if progress is not None:
            progress(e, r_tr, r_va)
        done_here += 1
        if stop_after is not None and done_here >= stop_after:
            break
    mgr.close()
    finished = int(state["epoch"]) >= cfg.epochs or int(state["bad"]) >= cfg.patience
    meta = {"schema": SCHEMA_VERSION, "features": list(FEATURES), "horizon": HORIZON, "model": asdict(model_cfg),
            "train": asdict(cfg), "norm": {k: np.asarray(v).tolist() for k, v in norm.items()},
            "epochs_run": int(state["epoch"]), "finished": finished, "rows": {"train": len(tr.y), "validation": len(va.y)},
            "rmse_val": float(state["best_rmse"]), "rmse_train": rmse(model, state["best"], norm, tr, res),
            "history": np.asarray(state["history"])[: int(state["epoch"])].tolist(),
            "n_objects": sorted({int(v) for v in ds.x[:, 0]}), "costs": costs}
    tmp = folder / ".meta.json.tmp"
    tmp.write_text(json.dumps(meta, indent=1))
    os.replace(tmp, folder / "meta.json")
    return meta


class Predictor:
    """A trained predictor loaded from ``DIR/<name>``: ``predictor(x (M, 10)) -> (M,)`` costs."""

    def __init__(self, folder: Path):
        import orbax.checkpoint as ocp

        folder = Path(folder)
        try:
            meta = json.loads((folder / "meta.json").read_text())
        except FileNotFoundError:
            raise PredictorError(f"{folder}: no predictor here (meta.json missing)") from None
        except (OSError, ValueError) as e:
            raise PredictorError(f"{folder}/meta.json: cannot read ({e})") from None
        if meta.get("schema") != SCHEMA_VERSION or meta.get("features") != list(FEATURES):
            raise PredictorError(f"{folder}: feature schema {meta.get('schema')!r}; this rtcjax reads {SCHEMA_VERSION}")
        self.meta = meta
        self.costs = str(meta.get("costs", "ch4"))   # checkpoints before the option were trained on ch4 costs
        self.residual = bool(meta["model"].get("residual", False))   # checkpoints before the option fit the total
        self.model = make(ModelConfig(tuple(meta["model"]["hidden"]), meta["model"]["dropout"], self.residual))
        self.norm = {k: np.asarray(v, np.float32) for k, v in meta["norm"].items()}
        like = self.model.init(jax.random.PRNGKey(0), jnp.zeros((1, len(FEATURES))))["params"]
        try:
            mgr = _manager(folder / "ckpt")
            step = mgr.latest_step()
            if step is None:
                raise PredictorError(f"{folder}: the checkpoint holds no saved step")
            tx = optax.adam(1e-3)
            T = meta["train"]["epochs"]
            abstract = {"params": like, "opt": tx.init(like), "epoch": _i(0), "best": like,
                        "best_rmse": _f(0), "bad": _i(0), "history": np.zeros((T, 2), np.float32)}
            self.params = mgr.restore(step, args=ocp.args.StandardRestore(abstract))["best"]
            mgr.close()
        except PredictorError:
            raise
        except Exception as e:  # a truncated or damaged checkpoint
            raise PredictorError(f"{folder}: damaged checkpoint ({type(e).__name__}: {str(e).splitlines()[0][:160]})") from None

    def check(self, x) -> None:
        """Refuse feature rows with an object count the predictor was not trained on."""
        seen = set(self.meta["n_objects"])
        bad = sorted({int(v) for v in np.asarray(x)[:, 0]} - seen)
        if bad:
            raise PredictorError(f"predictor trained on scenes of {sorted(seen)} objects, not {bad}")

    def __call__(self, x) -> np.ndarray:
        self.check(x)
        return np.asarray(predict(self.model, self.params, self.norm, x, self.residual))


class Gain:
    """The PGF bid: φ_auto(x) − φ_human(x), predicted cost without help minus with help (cost units).

    ``Gain(folder)`` loads ``folder/auto`` and ``folder/human`` (as `rtc train` writes them); ``costs`` (a
    `rtcjax.optim.costs.COST_PRESETS` name, or None for any): the weights the caller plans with, refused unless
    the predictors were trained on runs with the same (their features and targets are costs: other weights are
    another scale); ``user`` names the caller in that message ("this warehouse", "this sweep").
    """

    def __init__(self, folder: Path, costs: str | None = None, user: str = "this run"):
        self.auto, self.human = Predictor(Path(folder) / "auto"), Predictor(Path(folder) / "human")
        if self.auto.costs != self.human.costs:
            raise PredictorError(f"{folder}: φ_auto was trained on {self.auto.costs} costs, φ_human on {self.human.costs}")
        self.costs = self.auto.costs
        if costs is not None and costs != self.costs:
            raise PredictorError(f"{folder} was trained on runs with {self.costs} costs; {user} plans with {costs} "
                                 f"costs (plan with {self.costs}, or train on {costs})")

    def __call__(self, x) -> np.ndarray:
        return self.auto(x) - self.human(x)


__all__ = ["TrainConfig", "PredictorError", "train", "rmse", "Predictor", "Gain"]
