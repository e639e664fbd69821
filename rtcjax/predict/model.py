"""The predictors φ_auto and φ_human: flax MLPs from the 10 features to the total cost 10 iterations later.

Thesis: 64-32-8 ReLU (its code: 64-32-16), dropout 0.1 on φ_human. Inputs and the target are
standardised with the training set's statistics, saved with the parameters. By default the
network learns the change of the total cost from the current one (``residual``): on our data
"the cost stays" alone beat a network fitting the total (held-out RMSE 17 vs 26).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import flax.linen as nn
import jax.numpy as jnp

from .features import NOW


@dataclass(frozen=True)
class ModelConfig:
    hidden: tuple[int, ...] = (64, 32, 8)
    dropout: float = 0.0           # φ_human: 0.1
    residual: bool = True          # learn the change from the current total (c_d + c_f + c_b at i), not the total

    def __post_init__(self):
        if not self.hidden or any(h < 1 for h in self.hidden):
            raise ValueError(f"hidden sizes must be positive, got {self.hidden}")
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"dropout must be in [0, 1), got {self.dropout}")


class MLP(nn.Module):
    hidden: Sequence[int]
    dropout: float = 0.0

    @nn.compact
    def __call__(self, x, train: bool = False):
        for h in self.hidden:
            x = nn.relu(nn.Dense(h)(x))
            if self.dropout > 0:
                x = nn.Dropout(self.dropout, deterministic=not train)(x)
        return nn.Dense(1)(x)[..., 0]


def make(cfg: ModelConfig) -> MLP:
    return MLP(tuple(cfg.hidden), cfg.dropout)


def base(x, residual: bool):
    """(M,) what the network's output is added to: the current total c_d + c_f + c_b at i (residual), else 0."""
    x = jnp.asarray(x, jnp.float32)
    return x[:, NOW].sum(axis=1) if residual else jnp.zeros(x.shape[0], jnp.float32)


def predict(model: MLP, params, norm: dict, x, residual: bool = False) -> jnp.ndarray:
    """Costs (M,) predicted for raw features x (M, 10); ``residual``: the network learnt the change from `base`."""
    z = (jnp.asarray(x, jnp.float32) - norm["x_mean"]) / norm["x_std"]
    return model.apply({"params": params}, z) * norm["y_std"] + norm["y_mean"] + base(x, residual)


__all__ = ["ModelConfig", "MLP", "make", "base", "predict"]
