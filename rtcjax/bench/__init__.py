"""Benchmarks shipped with the package (run by `rtc bench` and benchmarks/)."""
