"""Where the offline commands' independent runs execute (``--executor local|dask|ray``). Never real time.

``run_tasks(fn, tasks, spec)`` yields ``(index, fn(tasks[index]))`` as each run finishes, in whatever
order they finish; callers that need the input order sort by index. ``fn`` and the tasks must pickle
(a top-level function, plain data): every engine ships them to other processes.

- ``local`` (default): a fork pool of ``workers`` processes on this machine (``exort.research.workers``:
  they leave Ctrl-C to this process); one worker, or one task, runs here without a pool.
- ``dask``: a ``distributed`` client of the scheduler at ``address`` (``tcp://HOST:8786``), or of a
  ``LocalCluster`` of ``workers`` single-threaded processes on 127.0.0.1 when no address is given.
- ``ray``: ``ray.init(address)`` (``ray://HOST:10001`` or ``auto``), or a local Ray of ``workers`` CPUs.

The runs are deterministic functions of their task, so every engine gives the same results bit for bit;
only the finishing order differs. The distributed engines are optional extras (``pip install
'exort[dask]'`` / ``'exort[ray]'``); their workers need exort installed at the same version.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

from exort.research.workers import worker_pool
from hal.errors import ConfigError

EXECUTORS = ("local", "dask", "ray")

T = TypeVar("T")
R = TypeVar("R")


@dataclass(frozen=True)
class ExecutorSpec:
    """An engine (one of ``EXECUTORS``), its worker count (when it starts its own) and a cluster address."""

    kind: str = "local"
    workers: int = 1
    address: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in EXECUTORS:
            raise ConfigError(f"--executor: {self.kind!r} is not one of {', '.join(EXECUTORS)}")
        if self.kind == "local" and self.address is not None:
            raise ConfigError(f"--cluster {self.address}: the local executor takes no address (use dask or ray)")


def _indexed(fn: Callable[[T], R], item: tuple[int, T]) -> tuple[int, R]:
    return item[0], fn(item[1])


def run_tasks(fn: Callable[[T], R], tasks: Sequence[T], spec: ExecutorSpec) -> Iterator[tuple[int, R]]:
    """``(index, fn(task))`` for every task, as each finishes (module docstring)."""
    if not tasks:
        return iter(())
    if spec.kind == "dask":
        return _dask(fn, tasks, spec)
    if spec.kind == "ray":
        return _ray(fn, tasks, spec)
    return _local(fn, tasks, spec.workers)


def _local(fn: Callable[[T], R], tasks: Sequence[T], workers: int) -> Iterator[tuple[int, R]]:
    if workers <= 1 or len(tasks) == 1:
        for i, task in enumerate(tasks):
            yield i, fn(task)
        return
    with worker_pool(min(workers, len(tasks))) as pool:
        yield from pool.imap_unordered(functools.partial(_indexed, fn), enumerate(tasks))


def _optional(module: str, extra: str) -> Any:
    try:
        return __import__(module, fromlist=["_"])
    except ImportError:
        raise ConfigError(f"--executor {extra}: {module} is not installed (pip install 'exort[{extra}]')") from None


def _dask(fn: Callable[[T], R], tasks: Sequence[T], spec: ExecutorSpec) -> Iterator[tuple[int, R]]:
    distributed = _optional("distributed", "dask")
    if spec.address is None:
        cluster = distributed.LocalCluster(n_workers=spec.workers, threads_per_worker=1, processes=True,
                                           host="127.0.0.1", dashboard_address=None)
    else:
        cluster = spec.address
    with distributed.Client(cluster) as client:
        futures = client.map(fn, list(tasks), pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            for future in distributed.as_completed(futures):
                yield index[future.key], future.result()
        finally:
            client.cancel(futures)
            if spec.address is None:
                cluster.close()


def _ray(fn: Callable[[T], R], tasks: Sequence[T], spec: ExecutorSpec) -> Iterator[tuple[int, R]]:
    ray = _optional("ray", "ray")
    if spec.address is None:
        ray.init(num_cpus=spec.workers, include_dashboard=False, log_to_driver=False)
    else:
        ray.init(address=spec.address, log_to_driver=False)
    try:
        remote = ray.remote(fn)
        refs = [remote.remote(t) for t in tasks]
        index = {ref: i for i, ref in enumerate(refs)}
        pending = list(refs)
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            yield index[ready[0]], ray.get(ready[0])
    finally:
        ray.shutdown()


def add_executor_arguments(p: Any) -> None:
    """``--executor`` and ``--cluster`` on an argparse parser (``sweep``, ``compare``, ``tune``)."""
    p.add_argument("--executor", choices=EXECUTORS, default="local",
                   help="where the runs execute: local processes (default), a Dask or a Ray cluster")
    p.add_argument("--cluster", default=None, metavar="ADDRESS",
                   help="the dask scheduler (tcp://HOST:8786) or ray (ray://HOST:10001, auto) to use; "
                        "default: start a local one of --workers processes")
