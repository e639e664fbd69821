#!/usr/bin/env python3
"""Rollout throughput benchmark: rtcjax native and mjx beside the raw MuJoCo engine.

Same as `rtc bench rollout`; prints a markdown table with the hardware.
  python benchmarks/rollout_throughput.py [--objects 10,20] [--batches 1,15,120,480,4096,16384]
      [--engines native,mjx,mjx-warp,raw-batch,raw-rollout] [--max-seconds 30] [--json] [--out tp.json]
(mjx-warp needs warp-lang: pip install ".[warp]")
"""

from rtcjax.cli import app

if __name__ == "__main__":
    import sys

    app(["bench", "rollout", *sys.argv[1:]])
