"""The help desk's operator loop: closing it while the loop is still busy does not raise."""

from __future__ import annotations

import threading
import time

from rtcjax.fleet.solve import HelpDesk


def test_closing_a_busy_operator_loop_leaves_it_to_finish():
    desk = HelpDesk(None, None, "native", 0, [0], [0], time.perf_counter, None)
    desk.STOP_WAIT_S = 0.05
    busy = threading.Event()
    loop = desk._loop_()
    loop.call_soon_threadsafe(lambda: (busy.set(), time.sleep(6.0)))    # an operator computing synchronously (old wait: 5 s)
    busy.wait(5)
    desk.close()                  # raised "Cannot close a running event loop" when the loop outlived the wait
    assert desk._loop is None
    desk._loop_()                 # a fresh loop serves the next requests
    desk.STOP_WAIT_S = 5.0
    desk.close()
