"""The batched physics core: `rollout` on the `mjx` or `native` backend, and the `World`."""

from ..scene.controls import KNOT_DT, N_KNOTS
from .model import BatchModel, make_batch_model
from .rollout import BACKENDS, default_backend, pick_backend, rollout
from .types import Rollout

__all__ = ["KNOT_DT", "N_KNOTS", "BatchModel", "make_batch_model", "BACKENDS", "Rollout", "default_backend", "pick_backend", "rollout"]
