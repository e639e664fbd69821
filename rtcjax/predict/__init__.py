"""The chapter-5 predictor: features from fleet event logs, flax MLPs of future cost, optax training, orbax checkpoints."""
