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
    loop.call_soon_threadsafe(lambda: (busy.set(), time.sleep(1.0)))    # an operator computing synchronously
    busy.wait(5)
    old = desk._thread
    desk.close()                  # raised "Cannot close a running event loop" when the loop outlived the wait
    assert desk._loop is None
    old.join(10)                  # once free, the loop cancels what is left, stops and is closed by its own thread
    assert not old.is_alive() and loop.is_closed()   # (it stayed open, with a pending task destroyed at exit, before)
    desk._loop_()                 # a fresh loop serves the next requests
    desk.STOP_WAIT_S = 5.0
    desk.close()


def test_closing_cancels_the_requests_still_in_flight_before_the_loop_stops():
    """A --part-s part that ends with operators still answering: each task ends cancelled, none is left pending
    on a stopped loop (asyncio's "Task was destroyed but it is pending" at exit)."""
    import asyncio

    desk = HelpDesk(None, None, "native", 0, [0], [0], time.perf_counter, None)
    loop = desk._loop_()
    started = threading.Event()

    async def answering():
        started.set()
        await asyncio.sleep(30.0)

    futures = [asyncio.run_coroutine_threadsafe(answering(), loop) for _ in range(3)]
    started.wait(5)
    desk.close()
    assert all(f.cancelled() for f in futures)
    assert loop.is_closed()


def test_closing_skips_the_answers_still_queued_behind_a_busy_operator():
    """A simulated operator answers synchronously: four requests queue behind each other on the loop. Closing
    waits for the one being answered, not for the three behind it (a part's end waited ~12 s for them): they
    never reach the operator and end cancelled."""
    import asyncio

    started, release = threading.Event(), threading.Event()

    class Slow:
        simulated = True
        calls = 0

        async def ask(self, request):
            Slow.calls += 1
            if Slow.calls == 1:   # the one being answered when the desk closes
                started.set()
                release.wait(10)
            else:
                time.sleep(1.0)
            return request

    desk = HelpDesk(None, Slow(), "native", 0, [0], [0], time.perf_counter, None)
    loop = desk._loop_()
    futures = [asyncio.run_coroutine_threadsafe(desk._ask(i), loop) for i in range(4)]
    assert started.wait(10)
    closer = threading.Thread(target=desk.close)
    closer.start()
    t = time.monotonic()
    while not desk._closing.is_set():   # close() has begun before the first answer is done
        assert time.monotonic() - t < 10
        time.sleep(0.001)
    release.set()
    closer.join(30)
    assert not closer.is_alive() and loop.is_closed()
    # the three behind never reached the operator and end cancelled (on one loaded core their tasks could end in the
    # loop's last iteration, whose done callbacks never ran: the futures stayed pending)
    assert futures[0].result() == 0 and Slow.calls == 1
    assert all(f.cancelled() for f in futures[1:]), futures


def test_the_operator_thread_runs_its_jax_work_on_the_host_cpu_device():
    """A simulated operator prices its candidate pushes with JAX on the desk's thread. There it runs on the host's
    CPU device, never on the fleet's GPU stream, which a Warp call of the main thread may be capturing (one op
    queued there broke the H200 warehouse's capture); the main thread's default device is left as it was."""
    import asyncio

    import jax
    import jax.numpy as jnp

    seen = {}

    class Pricing:
        simulated = True

        async def ask(self, request):
            seen["default"] = jax.config.jax_default_device
            seen["devices"] = {d.platform for d in jnp.zeros(3).devices()}
            return request

    before = jax.config.jax_default_device
    desk = HelpDesk(None, Pricing(), "native", 0, [0], [0], time.perf_counter, None)
    try:
        asyncio.run_coroutine_threadsafe(desk.operator.ask(0), desk._loop_()).result(10)
    finally:
        desk.close()
    assert seen["default"] == jax.devices("cpu")[0] and seen["devices"] == {"cpu"}
    assert jax.config.jax_default_device == before   # the main thread's own calls stay where they were
