"""Experiment sweeps: TOML specs of warehouse or solve grids (`spec`), the sweep folder (`store`), one cell's run
(`cells`), the local and Ray executors (`executors`), the driver (`run`), the report (`report`); and the resumable
CSV rows of the experiment scripts (`results`)."""
