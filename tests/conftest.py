"""Shared fixtures. The suite is hardware-free by default; `socketcan` tests run inside the vcan VM
(``scripts/vcan_vm.sh``).

The suite's telemetry rings get a shared-memory prefix of their own (``EXORT_SHM_PREFIX``, inherited by
every process a test starts), so that no other run on the machine sees them or is seen, and every test
fails that leaves a segment it created in ``/dev/shm``.
"""

from __future__ import annotations

import gc
import os
from collections.abc import Iterator

import pytest

from exort.model import RobotModel, load_robot
from exort.telemetry.segments import PREFIX_ENV, SHM_DIR, segments

os.environ[PREFIX_ENV] = f"exort-test{os.getpid()}"


@pytest.fixture(scope="session")
def robot() -> RobotModel:
    """The shipped nominal exo5 model."""
    return load_robot()


@pytest.fixture(autouse=True)
def no_leaked_segment() -> Iterator[None]:
    """Fail a test that leaves a shared-memory segment it created (removed then, not to fail the next)."""
    before = set(segments())
    yield
    gc.collect()  # a ring no longer referenced frees its segment when collected
    left = [name for name in segments() if name not in before]
    for name in left:
        os.unlink(os.path.join(SHM_DIR, name))
    assert not left, f"the test left shared-memory segments in {SHM_DIR}: {', '.join(left)}"
