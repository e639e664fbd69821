"""`rtcjax.fleet.prefetch.Ahead`: the next orders' scenes and models built on a worker thread; `Builds`: in worker
processes."""

import threading
from pathlib import Path

import numpy as np
import pytest

from rtcjax.dynamics import make_batch_model
from rtcjax.fleet.prefetch import Ahead, Builds, build_procs
from rtcjax.fleet.warehouse import order_model, order_scene
from rtcjax.scene.build import build_model


def test_what_is_taken_is_what_make_returns_built_ahead_on_the_worker_or_on_the_spot():
    where = {}

    def make(k):
        where[k] = threading.current_thread().name
        return k * k

    with Ahead(make, limit=3) as a:
        a.want([1, 2, 3, 4, 5])              # the limit: 4 and 5 are not started
        _until(lambda: len(where) == 3)
        assert [a.take(k) for k in (2, 1, 3)] == [4, 1, 9]
        assert all(where[k].startswith("rtc-ahead") for k in (1, 2, 3))
        assert 4 not in where
        assert a.take(4) == 16 and where[4] == threading.current_thread().name   # never asked ahead: built here
        a.want([6])
    assert 6 not in where or where[6].startswith("rtc-ahead")   # closed: the worker stopped, nothing left behind
    assert a.take(7) == 49                   # after close, still correct (built on the spot)


def _until(cond, timeout_s=10.0):
    import time

    t = time.monotonic()
    while not cond():
        assert time.monotonic() - t < timeout_s, "the worker did not get there"
        time.sleep(0.001)


def test_a_paused_worker_builds_nothing_and_never_blocks_a_take():
    where, gate = {}, threading.Event()

    def make(k):
        where[k] = threading.current_thread().name
        if k == 1:
            gate.wait(10)                    # the build under way when the pause comes
        return -k

    a = Ahead(make, limit=8)
    a.want([1, 2, 3])
    _until(lambda: 1 in where)
    a.pause()
    gate.set()                               # the build under way finishes; the worker then holds
    assert a.take(1) == -1 and where[1].startswith("rtc-ahead")
    assert a.take(3) == -3 and where[3] == threading.current_thread().name   # waiting, not started: built here
    assert 2 not in where                    # paused: nothing more was started
    a.want([4])
    a.resume()
    _until(lambda: 2 in where and 4 in where)
    assert where[2].startswith("rtc-ahead") and (a.take(2), a.take(4)) == (-2, -4)
    a.pause()
    a.want([5])
    a.close()                                # closing a paused worker neither hangs nor builds what waits
    assert 5 not in where


def test_an_error_in_a_build_ahead_raises_where_it_is_taken_and_spares_the_others():
    def make(k):
        if k == 2:
            raise ValueError("no scene for order 2")
        return k

    with Ahead(make) as a:
        a.want([1, 2, 3])
        assert a.take(1) == 1
        with pytest.raises(ValueError, match="order 2"):
            a.take(2)
        assert a.take(3) == 3
    with pytest.raises(ValueError, match="positive"):
        Ahead(make, limit=0)


def test_a_model_built_ahead_is_the_model_built_in_the_refill_byte_for_byte():
    """The warehouse builds order i's scene and model ahead; `BatchModel.with_scenes` given it equals one that
    builds the model itself (the fleet's results cannot depend on which did)."""
    import mujoco

    bm = make_batch_model([order_scene("ch4", 0, i) for i in range(2)])
    with Ahead(lambda i: (lambda sc: (sc, build_model(sc, bm.layout, bm.timestep, shapes=bm.shapes)))(order_scene("ch4", 0, i))) as a:
        a.want([5])
        sc, m = a.take(5)
    given, built = bm.with_scenes({1: sc}, {1: m}), bm.with_scenes({1: sc})

    def saved(model):
        buf = np.empty(mujoco.mj_sizeModel(model), np.uint8)
        mujoco.mj_saveModel(model, None, buf)
        return buf

    assert given.models[1] is m
    np.testing.assert_array_equal(saved(given.models[1]), saved(built.models[1]))
    np.testing.assert_array_equal(given.mask, built.mask)
    np.testing.assert_array_equal(given.goal_slot, built.goal_slot)


@pytest.mark.parametrize("real, mismatch", [("planar", None), ("planar", (1.3, 0.7)), ("3d", None)])
def test_a_world_built_ahead_and_given_its_robot_steps_as_the_refill_s_own(real, mismatch):
    """`FleetRun.world_for`'s World (built on a one-robot model, `BatchModel.one`, before a robot takes the order)
    reports, knot by knot and bit for bit, what the World the refill builds for robot r does."""
    import dataclasses

    from rtcjax.dynamics.world import Mismatch, World

    mm = Mismatch(*mismatch) if mismatch else None
    bm = make_batch_model([order_scene("ch4", 0, i) for i in range(3)])
    sc = order_scene("ch4", 0, 9)
    m = build_model(sc, bm.layout, bm.timestep, shapes=bm.shapes)
    ahead = World(bm.one(sc, m), robot=0, noise_std=0.02, seed=[4, 9], real=real, mismatch=mm)
    bm2 = bm.with_scenes({1: sc}, {1: m})
    own = World(bm2, robot=1, noise_std=0.02, seed=[4, 9], real=real, mismatch=mm)
    ahead.bm, ahead.robot = bm2, 1
    np.testing.assert_array_equal(ahead.observe(), own.observe())
    for u in ([0.05, 0.0, 0.0, 0.0], [0.04, 0.02, 0.1, 1.0], [0.05, -0.01, 0.0, 1.0]):
        a, b = ahead.step(np.array(u)), own.step(np.array(u))
        for f in dataclasses.fields(a):
            np.testing.assert_array_equal(getattr(a, f.name), getattr(b, f.name), err_msg=f.name)
    assert ahead.snapshot().to_dict() == own.snapshot().to_dict()


def _saved(model):
    import mujoco

    buf = np.empty(mujoco.mj_sizeModel(model), np.uint8)
    mujoco.mj_saveModel(model, None, buf)
    return buf


def _pid(k):   # module-level: a worker process runs it
    import os

    if k == 13:
        raise ValueError("no scene for order 13")
    return k, os.getpid()


def _slow_pid(k):
    import time

    time.sleep(0.05)
    return _pid(k)


def test_an_order_built_in_a_worker_process_is_the_one_built_here_byte_for_byte():
    """`Builds` in a spawned process: order i's scene and model equal those built in this process, and the model
    saves to the same bytes (the fleet's results cannot depend on where it was built)."""
    import functools
    import os

    from rtcjax.scene.layout import Layout

    bm = make_batch_model([order_scene("ch4", 0, i) for i in range(2)])
    make = functools.partial(order_model, "ch4", 0, bm.layout, bm.timestep, bm.shapes)
    with Builds(make, procs=1) as b:
        b.submit([5, 6])
        sc, m = b.get(5)
        assert b.get(6)[0] == order_scene("ch4", 0, 6)
        assert b.in_place == 0   # the worker had started both: none was built here
        with Builds(_pid, procs=1) as p:
            p.submit([1, 13])
            k, pid = p.get(1)
            assert k == 1 and pid != os.getpid()
            with pytest.raises(ValueError, match="order 13"):   # an error in the worker raises where it is taken
                p.get(13)
            assert p.get(2) == (2, os.getpid()) and p.in_place == 1   # never submitted: built here
            # get_all: this process builds from the back what no worker has started; the order is the keys'
        with Builds(_slow_pid, procs=1) as p:
            p.submit(range(20, 40))
            got = p.get_all(list(range(20, 40)))
            assert [k for k, _ in got] == list(range(20, 40))
            assert got[0][1] != os.getpid() and got[-1][1] == os.getpid() and 0 < p.in_place < 20
    here_sc, here_m = make(5)
    assert sc == here_sc and isinstance(bm.layout, Layout)
    np.testing.assert_array_equal(_saved(m), _saved(here_m))


def test_a_pool_whose_worker_died_loses_nothing_and_builds_here_from_then_on():
    """A worker process killed (out of memory, a signal): what it held and everything after is built in this
    process; no error reaches the fleet."""
    import os
    import signal

    b = Builds(_pid, procs=1)
    b.submit([1])
    _, pid = b.get(1)
    os.kill(pid, signal.SIGKILL)
    _until(lambda: not _alive(pid))
    b.submit([2, 3])
    assert b.get(2) == (2, os.getpid()) and b.get(3) == (3, os.getpid())
    b.submit([4])   # the broken pool is gone: nothing is sent to it
    assert b.get(4) == (4, os.getpid()) and b.in_place == 3
    b.close()
    assert Builds(_pid, procs=0).get(7) == (7, os.getpid())   # no processes: `get` is make
    with pytest.raises(ValueError, match="0 or more"):
        Builds(_pid, procs=-1)


def _alive(pid):
    import os

    try:
        os.waitpid(pid, os.WNOHANG)
    except ChildProcessError:
        pass
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:   # a zombie (exited, not yet reaped by whoever adopted it) is gone too
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return True


def test_build_procs_reads_rtc_build_procs_and_refuses_anything_but_a_whole_number(monkeypatch):
    import os

    from rtcjax.fleet.prefetch import MIN_ORDERS_FOR_PROCS

    monkeypatch.delenv("RTC_BUILD_PROCS", raising=False)
    assert build_procs(10_000) == min(4, (os.cpu_count() or 1) // 4)
    assert build_procs(MIN_ORDERS_FOR_PROCS - 1) == 0   # a small run: no spawn
    for v, n in (("0", 0), ("3", 3)):
        monkeypatch.setenv("RTC_BUILD_PROCS", v)
        assert build_procs(10_000) == build_procs(2) == n   # set: as set, whatever the run's size
    for bad in ("-1", "1.5", "many", "65"):
        monkeypatch.setenv("RTC_BUILD_PROCS", bad)
        with pytest.raises(ValueError, match="RTC_BUILD_PROCS must be a whole number"):
            build_procs(10_000)


def test_a_batch_model_of_models_built_elsewhere_is_the_one_built_here():
    """`make_batch_model(…, models=)`: the warehouse's first orders come from `Builds`; the batch model equals one
    that builds its models itself, and models without their layout, or too few of them, are refused."""
    from rtcjax.scene.layout import Layout

    scenes = [order_scene("ch4", 0, i) for i in range(3)]
    layout = Layout.of(scenes[0])
    own = make_batch_model(scenes, layout)
    given = make_batch_model(scenes, layout, models=[build_model(s, layout) for s in scenes])
    for a, b in zip(own.models, given.models):
        np.testing.assert_array_equal(_saved(a), _saved(b))
    np.testing.assert_array_equal(own.mask, given.mask)
    np.testing.assert_array_equal(own.goal_slot, given.goal_slot)
    with pytest.raises(ValueError, match="no layout"):
        make_batch_model(scenes, models=list(own.models))
    with pytest.raises(ValueError, match="2 models given for 3 scenes"):
        make_batch_model(scenes, layout, models=list(own.models[:2]))


def test_the_worker_processes_of_a_killed_fleet_exit_with_it(tmp_path):
    """A fleet SIGKILLed part-way (the warehouse's resume contract) leaves no worker process behind."""
    import os
    import signal
    import subprocess
    import sys
    import textwrap
    import time

    prog = textwrap.dedent("""
        import sys, time
        from rtcjax.fleet.prefetch import Builds
        from tests.fleet.test_prefetch import _pid
        b = Builds(_pid, procs=2)
        b.submit([1])
        print(b.get(1)[1], flush=True)
        time.sleep(60)
    """)
    p = subprocess.Popen([sys.executable, "-c", prog], stdout=subprocess.PIPE, text=True, cwd=Path(__file__).parents[2])
    try:
        worker = int(p.stdout.readline())
        assert worker != p.pid and _alive(worker)
        os.kill(p.pid, signal.SIGKILL)
        p.wait(10)
        t = time.monotonic()
        while _alive(worker):
            assert time.monotonic() - t < 10, "the worker outlived its fleet"
            time.sleep(0.05)
    finally:
        p.kill()
