"""Where the offline commands' independent runs execute (``--executor local|dask|ray``). Never real time.

``run_tasks(fn, tasks, spec)`` yields ``(index, fn(tasks[index]))`` as each run finishes, in whatever
order they finish; callers that need the input order sort by index. ``open_executor(spec)`` keeps one
engine (pool, client) for many such calls, as tuning's generations do. ``fn`` and the tasks must pickle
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

import contextlib
import functools
import importlib
import os
import pickle
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from multiprocessing.pool import Pool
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


#: an open executor: ``mapper(fn, tasks)`` yields ``(index, fn(tasks[index]))`` as each run finishes
Mapper = Callable[[Callable[[Any], Any], Sequence[Any]], Iterator[tuple[int, Any]]]


def _indexed(fn: Callable[[T], R], item: tuple[int, T]) -> tuple[int, R]:
    return item[0], fn(item[1])


def run_tasks(fn: Callable[[T], R], tasks: Sequence[T], spec: ExecutorSpec) -> Iterator[tuple[int, R]]:
    """``(index, fn(task))`` for every task, as each finishes, on an executor opened for these tasks."""
    if not tasks:
        return
    if spec.kind == "local":
        spec = ExecutorSpec("local", min(spec.workers, len(tasks)))
    with open_executor(spec) as mapper:
        yield from mapper(fn, tasks)


@contextlib.contextmanager
def open_executor(spec: ExecutorSpec) -> Iterator[Mapper]:
    """The engine of ``spec``, open for many ``mapper(fn, tasks)`` calls (a pool, a client: started once)."""
    if spec.kind == "dask":
        with _dask_client(spec) as client:
            yield functools.partial(_dask_map, client)
    elif spec.kind == "ray":
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # Ray reports usage to its vendor otherwise
        ray = _optional("ray", "ray")
        if spec.address is None:  # a local Ray: this machine only, on 127.0.0.1
            ray.init(num_cpus=spec.workers, include_dashboard=False, log_to_driver=False,
                     _node_ip_address="127.0.0.1")
        else:
            ray.init(address=spec.address, log_to_driver=False)
        try:
            yield functools.partial(_ray_map, ray)
        finally:
            ray.shutdown()
    elif spec.workers <= 1:
        yield _serial_map
    else:
        with worker_pool(spec.workers) as pool:
            yield functools.partial(_pool_map, pool)


def _serial_map(fn: Callable[[T], R], tasks: Sequence[T]) -> Iterator[tuple[int, R]]:
    for i, task in enumerate(tasks):
        yield i, fn(task)


def _pool_map(pool: Pool, fn: Callable[[T], R], tasks: Sequence[T]) -> Iterator[tuple[int, R]]:
    yield from pool.imap_unordered(functools.partial(_indexed, fn), enumerate(tasks))


def _optional(module: str, extra: str) -> Any:
    try:
        return importlib.import_module(module)
    except ImportError:
        raise ConfigError(f"--executor {extra}: {module} is not installed (pip install 'exort[{extra}]')") from None


@contextlib.contextmanager
def _dask_client(spec: ExecutorSpec) -> Iterator[Any]:
    """A client of the scheduler at ``spec.address``, or of a local cluster of ``spec.workers`` processes."""
    distributed = _optional("distributed", "dask")
    if spec.address is not None:
        with distributed.Client(spec.address) as client:
            yield client
        return
    with distributed.LocalCluster(n_workers=spec.workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        yield client


def _dask_map(client: Any, fn: Callable[[T], R], tasks: Sequence[T]) -> Iterator[tuple[int, R]]:
    from distributed import as_completed

    futures = client.map(fn, list(tasks), pure=False)
    index = {f.key: i for i, f in enumerate(futures)}
    try:
        for future in as_completed(futures):
            yield index[future.key], future.result()
    finally:
        client.cancel(futures)


def _pickled_call(fn: Callable[[T], R], task: bytes) -> bytes:
    return pickle.dumps(fn(pickle.loads(task)))


def _ray_map(ray: Any, fn: Callable[[T], R], tasks: Sequence[T]) -> Iterator[tuple[int, R]]:
    """Tasks and results travel pickled: Ray hands numpy arrays over read-only, which numba's typed
    functions refuse."""
    remote = ray.remote(_pickled_call)
    refs = [remote.remote(fn, pickle.dumps(t)) for t in tasks]
    index = {ref: i for i, ref in enumerate(refs)}
    pending = list(refs)
    while pending:
        ready, pending = ray.wait(pending, num_returns=1)
        yield index[ready[0]], pickle.loads(ray.get(ready[0]))


def add_executor_arguments(p: Any) -> None:
    """``--executor`` and ``--cluster`` on an argparse parser (``sweep``, ``compare``, ``tune``)."""
    p.add_argument("--executor", choices=EXECUTORS, default="local",
                   help="where the runs execute: local processes (default), a Dask or a Ray cluster")
    p.add_argument("--cluster", default=None, metavar="ADDRESS",
                   help="the dask scheduler (tcp://HOST:8786) or ray (ray://HOST:10001, auto) to use; "
                        "default: start a local one of --workers processes")
