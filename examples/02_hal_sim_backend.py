"""02: drive the simulated arm through the hal joint interface: registry, lifecycle, read/write.

Holds the arm at 30° of shoulder flexion and 90° of elbow flexion with PD + gravity compensation for 2 s
of simulated time. Run: ``.venv/bin/python examples/02_hal_sim_backend.py``
"""

import numpy as np

from drivers.sim_backend.build import make_plant
from exort.model import load_robot
from hal import JointCommand, get_driver_class

robot = load_robot()
SimJoints = get_driver_class("sim")  # imported lazily by name, like python-can's interfaces
target = np.array([0.52, 0.0, 0.0, 1.57, 0.0])
kp, kd = np.array([300.0, 300, 150, 150, 30]), np.array([25.0, 25, 12, 12, 2])

with SimJoints(make_plant(robot), robot.joint_names, period_s=1e-3, clock="lockstep") as joints:
    joints.configure()  # unconfigured -> inactive: plant reset, brakes on
    joints.activate()  # inactive -> active: brakes off, commands accepted
    for _ in range(2000):
        state = joints.read()
        tau = robot.gravity(state.q) - kp * (state.q - target) - kd * state.dq
        joints.write(JointCommand(tau))
    state = joints.read()
print("final q [rad]:", np.round(state.q, 4))
print("max error [rad]:", float(np.abs(state.q - target).max()))
