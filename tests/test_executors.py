"""sweep and compare on every executor: local processes in parallel, a real local Dask cluster of two
workers, and a local Ray where the ray extra is installed, give the serial results bit for bit for a seed."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from exort.model import RobotModel
from exort.research.compare import Comparison, run_comparison
from exort.research.executors import ExecutorSpec
from exort.research.scenario import load_scenario
from exort.research.sweep import Run, draw_samples, run_sweep
from hal.errors import ConfigError

NAMES = ["pd_gravity", "dsmc", "dtsmc_exp"]


def sweep_rows(runs: list[Run]) -> list[tuple[object, ...]]:
    return [(r.controller, r.sample, r.ise, r.ce, r.diverged, r.failure) for r in runs]


def same_comparison(a: Comparison, b: Comparison) -> bool:
    """Every row's traces and indices equal, bit for bit (NaN where both are NaN)."""
    if [r.controller for r in a.results] != [r.controller for r in b.results]:
        return False
    traces = all(np.array_equal(x.tau, y.tau) and np.array_equal(x.q, y.q) for x, y in zip(a.results, b.results,
                                                                                              strict=True))
    return traces and all(np.array_equal(list(a.indices[c].values()), list(b.indices[c].values()), equal_nan=True)
                          for c in a.indices) and a.failures == b.failures


@pytest.fixture(scope="module")
def dask_cluster() -> Iterator[str]:
    """A local Dask cluster of two single-threaded worker processes on 127.0.0.1: its scheduler's address."""
    distributed = pytest.importorskip("distributed", reason="the dask extra is not installed: pip install "
                                                            "'exort[dask]'")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        yield cluster.scheduler_address


def test_compare_rows_in_parallel_and_on_dask_equal_the_serial_rows(robot: RobotModel, dask_cluster: str) -> None:
    sc = load_scenario("paper_s2").replace(duration=0.3)
    serial = run_comparison(sc, NAMES, robot, progress=False)
    local = run_comparison(sc, NAMES, robot, executor=ExecutorSpec("local", 2))
    on_dask = run_comparison(sc, NAMES, robot, executor=ExecutorSpec("dask", address=dask_cluster))
    assert same_comparison(serial, local) and same_comparison(serial, on_dask)
    assert [r.controller for r in on_dask.results] == NAMES


def test_a_sweep_on_a_dask_cluster_equals_the_local_processes_sweep(dask_cluster: str) -> None:
    sc = load_scenario("paper_s1").replace(duration=0.3)
    samples = draw_samples(3, 7)
    local = run_sweep(sc, NAMES[:2], samples, executor=ExecutorSpec("local", 2))
    on_dask = run_sweep(sc, NAMES[:2], samples, executor=ExecutorSpec("dask", address=dask_cluster))
    assert len(local) == 6 and sweep_rows(on_dask) == sweep_rows(local)


def test_an_executor_is_named_and_the_local_one_takes_no_address() -> None:
    with pytest.raises(ConfigError, match="'spark' is not one of local, dask, ray"):
        ExecutorSpec("spark")
    with pytest.raises(ConfigError, match=r"--cluster tcp://127\.0\.0\.1:8786: the local executor takes no address"):
        ExecutorSpec("local", 2, "tcp://127.0.0.1:8786")


def test_a_sweep_on_a_local_ray_equals_the_local_processes_sweep() -> None:
    """Ray (the ray extra, not in the dev one) started locally with two CPUs, on 127.0.0.1."""
    pytest.importorskip("ray", reason="the ray extra is not installed: pip install 'exort[ray]'")
    sc = load_scenario("paper_s1").replace(duration=0.3)
    samples = draw_samples(2, 7)
    local = run_sweep(sc, NAMES[:2], samples, executor=ExecutorSpec("local", 2))
    on_ray = run_sweep(sc, NAMES[:2], samples, executor=ExecutorSpec("ray", 2))
    assert len(local) == 4 and sweep_rows(on_ray) == sweep_rows(local)
