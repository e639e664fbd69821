"""Experiment sweeps: resumable CSV result rows, the local grid runner, summary helpers."""
