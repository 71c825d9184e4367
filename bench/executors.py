"""Where the scenario suite's missions run, behind one small interface: `Executor.run(fn, items)`
yields fn(item) for every item as each finishes. A local pool of processes is the default; Dask
distributed and Ray (optional extras, `pip install .[dask]` / `.[ray]`) run the same functions on
a LocalCluster / local Ray instance, or on a real cluster given its address.

`fn` must be importable by name on every worker (a module-level function of this package, which
the workers must have installed). Results do not depend on the executor: each mission runs in a
fresh process of its own whichever executor starts it (bench.suite_job).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed
from typing import Any

EXECUTORS = ("local", "dask", "ray")


class ExecutorUnavailable(RuntimeError):
    """The executor's optional extra is not installed, or its cluster cannot be reached."""


class Executor(ABC):
    name: str

    def __init__(self, workers: int) -> None:
        if workers < 1:
            raise ValueError("workers must be at least 1")
        self.workers = workers

    @abstractmethod
    def run(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[Any]:
        """fn(item) for each item, yielded in the order they finish."""

    def close(self) -> None:  # noqa: B027 (a no-op where there is nothing to release)
        """Release the workers."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class LocalExecutor(Executor):
    """`workers` calls at a time on threads; each call starts its own process (the job does)."""

    name = "local"

    def run(self, fn, items):
        with ThreadPoolExecutor(self.workers) as pool:
            futures = [pool.submit(fn, item) for item in items]
            for done in as_completed(futures):
                yield done.result()


class DaskExecutor(Executor):
    """A dask.distributed Client on a LocalCluster of `workers` single-threaded processes, or on
    the scheduler at `address` (e.g. tcp://host:8786)."""

    name = "dask"

    def __init__(self, workers: int, address: str | None = None) -> None:
        super().__init__(workers)
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise ExecutorUnavailable(
                "the dask executor needs the dask extra: pip install '.[dask]'"
            ) from None
        self._cluster = None
        try:
            if address is None:
                self._cluster = LocalCluster(
                    n_workers=workers, threads_per_worker=1, processes=True,
                    dashboard_address=None,
                )  # fmt: skip
                self._client = Client(self._cluster)
            else:
                self._client = Client(address, timeout=30)
        except OSError as exc:
            raise ExecutorUnavailable(f"cannot reach the dask scheduler: {exc}") from None

    def run(self, fn, items):
        from distributed import as_completed as dask_completed

        futures = self._client.map(fn, list(items), pure=False)
        for done in dask_completed(futures):
            yield done.result()

    def close(self) -> None:
        self._client.close()
        if self._cluster is not None:
            self._cluster.close()


class RayExecutor(Executor):
    """Ray tasks of one CPU each on a local Ray instance of `workers` CPUs, or on the cluster at
    `address` (e.g. ray://host:10001 or auto)."""

    name = "ray"

    def __init__(self, workers: int, address: str | None = None) -> None:
        super().__init__(workers)
        try:
            import ray
        except ImportError:
            raise ExecutorUnavailable(
                "the ray executor needs the ray extra: pip install '.[ray]'"
            ) from None
        self._ray = ray
        try:
            if address is None:
                ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
            else:
                ray.init(address=address, log_to_driver=False)
        except (ConnectionError, RuntimeError) as exc:
            raise ExecutorUnavailable(f"cannot start or reach ray: {exc}") from None

    def run(self, fn, items):
        remote = self._ray.remote(num_cpus=1)(fn)
        pending = [remote.remote(item) for item in items]
        while pending:
            done, pending = self._ray.wait(pending, num_returns=1)
            yield self._ray.get(done[0])

    def close(self) -> None:
        self._ray.shutdown()


def make_executor(kind: str, workers: int, address: str | None = None) -> Executor:
    if kind == "local":
        if address is not None:
            raise ValueError("--address needs --executor dask or ray")
        return LocalExecutor(workers)
    if kind == "dask":
        return DaskExecutor(workers, address)
    if kind == "ray":
        return RayExecutor(workers, address)
    raise ValueError(f"executor must be one of {', '.join(EXECUTORS)}, got {kind!r}")
