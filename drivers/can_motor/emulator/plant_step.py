"""Stepping the simulated plant with the emulated drives' torques, for ``bus.DriveEmulator``.

The ``sync`` clock advances the plant by a duration per SYNC (``advance``); the ``wall`` clock catches it
up with the emulator's time (``advance_to``), from ``wall_origin``, the time at which the plant's time was
zero. ``measure`` gives every drive its joint's measured state. Times: the time base's [s].
"""

from __future__ import annotations

import numpy as np

from drivers.can_motor import objects as ob
from drivers.can_motor.emulator.drive import EmulatedDrive
from drivers.can_motor.emulator.frames import FrameSender
from drivers.can_motor.objects import OperatingMode
from drivers.sim_backend.plant import Plant


class PlantStepper:
    """The plant moved by ``drives`` (drive i on plant joint ``drive.joint``); ``tx`` sends the frames the
    drives queue while the plant steps."""

    def __init__(self, plant: Plant, drives: list[EmulatedDrive], tx: FrameSender) -> None:
        self.plant = plant
        self.drives = drives
        self.tx = tx
        self.wall_origin = 0.0
        self._brakes = np.ones(plant.n, dtype=bool)
        self._tau = np.zeros(plant.n)

    def measure(self) -> None:
        """Give every drive its joint's measured state."""
        q, dq = self.plant.measure()
        for d in self.drives:
            d.set_measurement(float(q[d.joint]), float(dq[d.joint]))

    def advance_to(self, now: float) -> None:
        """Catch the plant up with ``now`` (the ``wall`` clock), by at most one second."""
        due = int((now - self.wall_origin) * self.plant.rate_hz)
        steps = min(due - self.plant.ticks, int(self.plant.rate_hz))  # never catch up more than 1 s
        if steps > 0:
            self.advance(steps / self.plant.rate_hz)
        if due - self.plant.ticks > 0:  # behind by more than the cap: skip ahead
            self.wall_origin = now - self.plant.t

    def advance(self, duration: float) -> None:
        """Advance the plant with the drives' torques: one hold for CST, the plant rate for loops."""
        plant = self.plant
        steps = max(1, round(duration * plant.rate_hz))
        static = all(
            not d.power_on
            or (d.state.name == "OPERATION_ENABLED"
                and int(d.values[(ob.MODES_OF_OPERATION, 0)]) == OperatingMode.CST)
            for d in self.drives
        )
        chunk = steps if static else 1
        done = 0
        while done < steps:
            h = chunk / plant.rate_hz
            for d in self.drives:
                j = d.joint
                self._tau[j] = d.motor_torque(float(plant.q[j]), float(plant.dq[j]), h)
                self._brakes[j] = not d.power_on
            if not np.array_equal(self._brakes, plant.brakes):
                plant.set_brakes(self._brakes)
            plant.step(self._tau, h)
            done += chunk
        for d in self.drives:
            self.tx.flush(d)
