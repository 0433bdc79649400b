"""05: the CANopen CiA-402 driver against 5 emulated drives on python-can's in-process ``virtual`` bus.

Brings the drives up (NMT reset, SDO configuration of the PDOs, NMT start, shutdown → switch on → enable
operation), then holds the arm against gravity in cyclic synchronous torque mode for 2 s at 500 Hz:
SYNC, the 5 TPDOs (statusword, position, velocity, torque), then the 5 RPDOs (controlword, target
torque). The emulator answers inside the master's sends (lockstep), as drives on their own hardware would,
and both run on one simulated clock (``SimulatedTime``): every timeout and heartbeat counts simulated time.
Run: ``.venv/bin/python examples/05_can_emulated_drives.py``
"""

import time

import numpy as np

from drivers.can_motor.emulator import build_emulator
from drivers.can_motor.master import CanMotorInterface
from drivers.can_motor.timebase import SimulatedTime
from drivers.sim_backend.build import make_plant
from exort.assembly.deploy_config import load_deploy
from exort.model import load_robot
from hal import JointCommand

robot = load_robot()
config = load_deploy("exo5_virtual").replace_bus(channel="example-05")
q0 = np.array([0.3, 0.3, 0.0, 1.0, 0.0])
clock = SimulatedTime()
emulator = build_emulator(config, make_plant(robot), clock="sync", q0=q0, timebase=clock).start(thread=False)
bus = emulator.master_bus()
driver = CanMotorInterface(config, clock="lockstep", bus=bus, timebase=clock)
try:
    t = time.perf_counter()
    driver.configure()  # unconfigured -> inactive: NMT reset, SDO writes, NMT start
    driver.activate()  # inactive -> active: up to SWITCHED ON; enable operation goes out with the first command
    state = driver.read()
    for _ in range(round(2.0 * config.rate_hz)):  # 2 s of holding
        driver.write(JointCommand(robot.gravity(state.q)))
        state = driver.read()
    print(f"bring-up and 2 s of cycles in {time.perf_counter() - t:.2f} s wall, {config.rate_hz:g} Hz")
    print("drive states:", driver.drive_states())
    s = driver.stats
    # a TPDO received later than the deadline after its SYNC (0.6 × the period) is missed: that joint's
    # state is STALE for the cycle. On the simulated clock that never happens by chance.
    print(f"cycles {s.cycles}, TPDOs missed {s.missed_tpdos} in {s.missed_cycles} cycles, longest SYNC -> last "
          f"TPDO {s.max_wait_s * 1e3:.2f} ms, malformed {s.malformed}, unknown {s.unknown}")
    print("q [rad]:", np.round(state.q, 4), f" drift from the start: {np.abs(state.q - q0).max():.1e} rad")
    assert set(driver.drive_states().values()) == {"OPERATION ENABLED"} and np.abs(state.q - q0).max() < 0.01
finally:
    driver.shutdown()  # NMT: the drives go PRE-OPERATIONAL
    bus.shutdown()
    emulator.stop()
