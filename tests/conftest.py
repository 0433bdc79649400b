"""Shared fixtures. The suite is hardware-free by default; `socketcan` tests run inside the vcan VM
(``scripts/vcan_vm.sh``)."""

from __future__ import annotations

import pytest

from exort.model import RobotModel, load_robot


@pytest.fixture(scope="session")
def robot() -> RobotModel:
    """The shipped nominal exo5 model."""
    return load_robot()
