"""Drives emulated in the run's own process: ``exort run --backend can_motor --emulate``.

python-can's ``virtual`` interface connects only the buses of one process, so ``exort emulate`` in a
second process cannot serve ``exort run`` (``drivers.can_motor.config.VIRTUAL_ONE_PROCESS`` says so where
it shows). ``--emulate`` starts the CiA-402 drive emulator of the deploy config
(``drivers.can_motor.emulator``) in this process, on the simulated arm at the patient's rest pose, the arm
advancing one period a SYNC, before the run brings the drives up, and stops it when the run ends. It refuses any bus
but the virtual interface or a vcan channel, so that emulated drives never answer beside real ones.

The emulator's thread shares the loop's GIL, so its TPDOs come late when the machine is busy: measured on a
loaded 2-core machine at the shipped 500 Hz, thousands of overruns and a stale_state FAULT within the
first second. It checks the CAN path without hardware (bring-up, PDOs, stops) at a low rate; a session at
500 Hz needs ``exort emulate`` on vcan in a process of its own.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from hal.errors import ConfigError

#: the deploy config of ``--emulate`` without ``--deploy``
DEFAULT_EMULATED_DEPLOY = "exo5_virtual"
#: the simulated arm's sub-step rate at least [Hz] (the SYNC rate if higher)
PLANT_RATE_HZ = 1000.0


@contextmanager
def emulated_drives(deploy: str, patient: str) -> Iterator[None]:
    """The deploy config's drives emulated in this process for the duration of the block.

    Raises:
        ConfigError: the config's bus is neither the virtual interface nor a vcan channel, or it cannot
            be opened.
    """
    from drivers.can_motor.emulator import build_emulator
    from drivers.sim_backend.build import make_plant
    from exort.assembly.deploy_config import load_deploy
    from exort.model import load_robot
    from exort.trajectory.patient import load_patient

    robot = load_robot()
    config = load_deploy(deploy, enforce_bus_load=False, joint_names=robot.joint_names)
    bus = config.bus
    if not (bus.interface == "virtual" or (bus.interface == "socketcan" and bus.channel.startswith("vcan"))):
        raise ConfigError(f"--emulate: bus {bus.interface}/{bus.channel} may carry real drives; emulated drives "
                          "run only on the virtual interface or a vcan channel", file=config.source, key="bus")
    plant = make_plant(robot, rate_hz=max(PLANT_RATE_HZ, config.rate_hz))
    emulator = build_emulator(config, plant, clock="sync", q0=load_patient(patient, robot).rest)
    try:
        emulator.start()
    except Exception as exc:
        raise ConfigError(f"--emulate: cannot open {bus.interface}/{bus.channel}: {exc}", file=config.source) from None
    try:
        yield
    finally:
        emulator.stop()
    if emulator.error is not None:
        raise RuntimeError("the emulated drives stopped during the run") from emulator.error
