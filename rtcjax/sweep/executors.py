"""Where a sweep's cells run, behind one small interface: ``run(fn, tasks)`` yields ``(task, result | error)``.

* `Inline` — in this process, one cell after another (the default);
* `Pool` — a `concurrent.futures` process pool of N workers (spawned, as JAX needs);
* `Ray` — each cell one Ray remote task declaring its CPUs and GPUs, retried by Ray when its
  worker dies (``max_retries``); against a running cluster (``auto`` or an address) or a Ray
  instance started here (``local``, N CPUs). Cells of a Ray sweep write into the sweep folder
  themselves, so it must be on storage every node can write (one host, or a shared file system),
  and every node needs the same rtcjax installed.

Results arrive in the order cells finish. No scheduling, queueing or RPC of our own: the
process pool and Ray do that.
"""

from __future__ import annotations

from typing import Callable, Iterator, Protocol

from .spec import Resources


class Executor(Protocol):
    def run(self, fn: Callable[[dict], dict], tasks: list[dict]) -> Iterator[tuple[dict, dict | BaseException]]:
        ...

    def close(self) -> None:
        ...

    def describe(self) -> str:
        ...


class Inline:
    """Every cell in this process, in order."""

    def run(self, fn, tasks):
        for t in tasks:
            try:
                yield t, fn(t)
            except Exception as e:      # a cell's failure is reported; the others still run
                yield t, e

    def close(self) -> None:
        pass

    def describe(self) -> str:
        return "in this process"


class Pool:
    """A process pool of ``workers`` spawned processes (a worker that dies fails its cell; --resume runs it again)."""

    def __init__(self, workers: int):
        self.workers = workers

    def run(self, fn, tasks):
        import concurrent.futures as cf
        import multiprocessing

        with cf.ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn")) as ex:
            futures = {ex.submit(fn, t): t for t in tasks}
            for f in cf.as_completed(futures):
                try:
                    yield futures[f], f.result()
                except Exception as e:
                    yield futures[f], e

    def close(self) -> None:
        pass

    def describe(self) -> str:
        return f"a pool of {self.workers} processes"


class RayUnavailable(RuntimeError):
    """Ray is not installed, or no cluster answers at the address; one line."""


class Ray:
    """Cells as Ray remote tasks; ``address``: ``auto`` (the running cluster), ``ray://…``/``host:port``, or ``local``."""

    def __init__(self, address: str, resources: Resources, local_cpus: int | None = None):
        try:
            import ray
        except ImportError:
            raise RayUnavailable("--ray needs Ray: pip install 'rtcjax[cluster]'") from None
        import logging

        self.ray, self.resources = ray, resources
        kw = dict(include_dashboard=False, log_to_driver=False, logging_level=logging.WARNING)
        if address == "auto":
            found = _auto_address()
            if found is not None:
                _reachable(found, f"--ray auto (the cluster recorded at {found})")
        elif address != "local":
            _reachable(address)
        try:
            if address == "local":      # always a new instance, never the cluster `ray start` left running here
                ray.init(address="local", num_cpus=local_cpus, **kw)
            else:
                ray.init(address=address, **kw)
        except (ConnectionError, RuntimeError, ValueError) as e:
            raise RayUnavailable(f"--ray {address}: no Ray cluster ({str(e).splitlines()[0] if str(e) else type(e).__name__})") from None
        self.address = address
        total = ray.cluster_resources()
        if resources.cpus > total.get("CPU", 0) or resources.gpus > total.get("GPU", 0):
            ray.shutdown()
            raise RayUnavailable(f"a cell asks for {resources.cpus:g} CPUs and {resources.gpus:g} GPUs; the Ray cluster has "
                                 f"{total.get('CPU', 0):g} and {total.get('GPU', 0):g}")

    def run(self, fn, tasks):
        ray, r = self.ray, self.resources
        opts = dict(num_cpus=r.cpus, num_gpus=r.gpus, max_retries=r.retries)
        if 0 < r.gpus < 1:      # cells share a GPU: JAX must not grab most of its memory in each
            opts["runtime_env"] = {"env_vars": {"XLA_PYTHON_CLIENT_PREALLOCATE": "false"}}
        remote = ray.remote(**opts)(fn)
        pending = {remote.remote(t): t for t in tasks}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                t = pending.pop(ref)
                try:
                    yield t, ray.get(ref)
                except Exception as e:   # the cell raised, or its worker died more than max_retries times
                    yield t, e

    def close(self) -> None:
        self.ray.shutdown()

    def describe(self) -> str:
        total = self.ray.cluster_resources()
        return (f"Ray at {self.address} ({total.get('CPU', 0):g} CPUs, {total.get('GPU', 0):g} GPUs; each cell "
                f"{self.resources.cpus:g} CPU, {self.resources.gpus:g} GPU, {self.resources.retries} retries)")


def _reachable(address: str, what: str | None = None, timeout_s: float = 5.0) -> None:
    """Fail fast when nothing listens at ``host:port`` (Ray itself retries an unreachable head for minutes)."""
    import socket

    what = what or f"--ray {address}"
    hostport = address.removeprefix("ray://")
    host, colon, port = hostport.rpartition(":")
    if not colon or not port.isdigit():
        raise RayUnavailable(f"{what}: expected auto, local, HOST:PORT or ray://HOST:PORT")
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as e:
        raise RayUnavailable(f"{what}: no Ray cluster answers there ({e.strerror or e})") from None


def _auto_address() -> str | None:
    """The address ``ray.init("auto")`` would use (RAY_ADDRESS, or the cluster ``ray start`` recorded on this host).

    Ray's own lookup is private API: when it moves, return None and let ray.init find the cluster itself.
    """
    try:
        from ray._private.services import canonicalize_bootstrap_address
    except ImportError:
        return None
    try:
        return canonicalize_bootstrap_address("auto")
    except ConnectionError:
        raise RayUnavailable("--ray auto: no Ray cluster is running (start one with ray start --head, "
                             "or set RAY_ADDRESS)") from None
    except Exception:
        return None


__all__ = ["Executor", "Inline", "Pool", "Ray", "RayUnavailable"]
