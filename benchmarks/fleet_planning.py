#!/usr/bin/env python3
"""Fleet planning benchmark (numbers, not a test): `rtc bench plan` as a script.

  python benchmarks/fleet_planning.py [--robots 1,4,16,64] [--backend native] [--time-limit 60] [--out f.json]

R random ch4 problems solved as one fleet (one batched call per iteration) and,
in the same run, one at a time through the one-robot loop; see rtcjax/bench/plan.py.
"""

import sys

from rtcjax.cli import main

if __name__ == "__main__":
    sys.argv = ["rtc", "bench", "plan", *sys.argv[1:]]
    main()
