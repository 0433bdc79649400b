"""02: drive the simulated arm through the hal joint interface: registry, lifecycle, read/write.

Holds the arm at 30° of shoulder flexion and 90° of elbow flexion with PD + gravity compensation for 2 s
of simulated time. Run: ``.venv/bin/python examples/02_hal_sim_backend.py``
"""

import numpy as np

import drivers  # noqa: F401 - each driver package registers its factory
from exort.model import load_robot
from hal import DriverRequest, JointCommand, JointsSpec, get_factory
from hal.config_section import Section

robot = load_robot()
factory = get_factory("sim")  # imported lazily by name, like python-can's interfaces
# the simulator's deploy config (here: no keys, the plant's defaults) and what the run asks of the driver
plan = factory(DriverRequest(Section({}, "example"), robot, robot.source, rate_hz=1000.0, rate_given=False,
                             policy="lockstep", lockstep=True, drills=False))
target = np.array([0.52, 0.0, 0.0, 1.57, 0.0])
kp, kd = np.array([300.0, 300, 150, 150, 30]), np.array([25.0, 25, 12, 12, 2])

with plan.build(JointsSpec(tuple(robot.joint_names), 1e-3, "lockstep", q0=np.zeros(robot.n))) as joints:
    joints.configure()  # unconfigured -> inactive: plant reset, brakes on
    joints.activate()  # inactive -> active: brakes off, commands accepted
    for _ in range(2000):
        state = joints.read()
        tau = robot.gravity(state.q) - kp * (state.q - target) - kd * state.dq
        joints.write(JointCommand(tau))
    state = joints.read()
print("final q [rad]:", np.round(state.q, 4))
print("max error [rad]:", float(np.abs(state.q - target).max()))
