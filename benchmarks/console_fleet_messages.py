#!/usr/bin/env python3
"""What the operator console sends one page for a fleet (numbers, not a test): a real warehouse with a person
at the console, `Meter` in the place of the page (it watches and answers the head of the queue, "reach now", at
most once every ``--answer-every`` s).

  python benchmarks/console_fleet_messages.py [--robots 100] [--help-after 2] [--time-limit 30] [--answer-every 1]

Prints, per kind of message (the full state, state diffs, the watched robot's drawing), the count, rate, mean
and largest size and bytes per second; beside them what the console sent before it was built for fleets — the
whole state with every robot's drawing, after every change of any robot — measured on the same run: the size of
that message at the end and how many changes there were. The fleet plans on ``native`` with a tiny horizon
(2 knots, 2 samples) so that the machine's time goes to the robots asking and planning, not to rollouts.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import threading
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--robots", type=int, default=100)
    ap.add_argument("--help-after", type=float, default=2.0, help="or-hitl-fixed: planning s before a robot asks")
    ap.add_argument("--time-limit", type=float, default=30.0, help="s per order (unanswered robots end there)")
    ap.add_argument("--answer-every", type=float, default=1.0, help="s between two answers of the emulated person")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()

    from rtcjax.bench.rollout import hardware
    from rtcjax.console import ConsoleOperator
    from rtcjax.console.meter import Meter, format_stats
    from rtcjax.fleet.warehouse import WarehouseConfig, run_warehouse
    from rtcjax.optim.trajopt import OptConfig

    changes = {"n": 0}

    class Counting(ConsoleOperator):
        """Counts the changes after each of which the console used to send the whole state."""

        def update(self, *a, **kw):
            changes["n"] += 1
            super().update(*a, **kw)

        async def ask(self, request):
            changes["n"] += 2      # the request opens, and is answered or withdrawn
            return await super().ask(request)

    R = args.robots
    cfg = WarehouseConfig(robots=R, orders=R, preset="ch4", seed=0, planner="or-hitl-fixed", operator="console",
                          help_after=args.help_after, time_limit=args.time_limit, backend="native")
    out = (args.out or Path(tempfile.mkdtemp(prefix="rtc-console-"))) / "run"
    op = Counting(port=0).start()
    meter = Meter(f"ws://127.0.0.1:{op.port}/ws", answer_every=args.answer_every)
    t0 = time.monotonic()
    done = {}
    th = threading.Thread(target=lambda: done.update(s=run_warehouse(cfg, out, person=op,
                                                                      planner_settings={"n_knots": 2, "opt": OptConfig(k=2)})))
    th.start()
    th.join()
    wall = time.monotonic() - t0
    # The old message: every robot's row with its drawing.
    full = op.state.snapshot()
    old = dict(full, robots=[dict(r, scene=op.state.scene(r["robot"])["scene"]) for r in full["robots"]])
    old_bytes = len(json.dumps(old).encode())
    from rtcjax.console.server import _Client, _state_message

    full_bytes = len(json.dumps(_state_message(op.state, _Client(None)), separators=(",", ":")).encode())
    meter.stop()
    op.stop()
    started = next((m.t for m in meter.messages if m.type == "state" and m.rows), t0)
    st = meter.stats(since=started)
    hw = hardware()
    s = done["s"]
    print(f"{R} robots, or-hitl-fixed --help-after {args.help_after}, {args.time_limit} s per order; wall {wall:.1f} s; "
          f"{meter.answered} answers sent by the emulated person, "
          f"{s['successes']}/{s['orders']} orders fulfilled")
    print(format_stats(st))
    print(f"a page that connects now gets the full state: {full_bytes} B ({R} rows)")
    span = st["span_s"]
    print(f"before (whole state with every drawing after every change): {old_bytes} B a message, {changes['n']} changes "
          f"= {changes['n'] / span:.1f}/s, {old_bytes * changes['n'] / span / 1024:.0f} KiB/s")
    print(f"hardware: {hw['cpu']} ({hw['cores']} cores)")


if __name__ == "__main__":
    main()
