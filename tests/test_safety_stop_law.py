"""Stop categories 2, 1 and 0 on the lockstep simulator (the stop law driven directly, through the limiter).

Targets: category 2 brings the velocity to zero within the stop time (0.3 s) and then holds the stop pose
under gravity with a drift below 0.01 rad per joint over 5 s; categories 1 and 0 write zero torque with
the brakes engaged (category 1 after the deceleration, category 0 at once).
"""

from __future__ import annotations

import numpy as np
import pytest

from drivers.sim_backend import SimJointInterface
from drivers.sim_backend.build import make_plant
from exort.loop.stop_laws import RuckigStopLaw, StopSettings
from exort.model import RobotModel
from hal.types import JointState
from safety.limiter import CommandLimiter
from safety.limits import LimitSet

DT = 0.001
Q0 = np.array([0.5, 0.4, 0.2, 1.0, 0.1])
DQ0 = np.array([1.5, -1.0, 0.8, 2.0, -1.5])  # a fast multi-joint movement when the stop begins
AT_REST = 0.02  # rad/s: |q̇| below this counts as zero (the sensor-free simulator reaches ~1e-3)


def run_stop(robot: RobotModel, plant_model: RobotModel, category: int, seconds: float,
             dq0: np.ndarray = DQ0, settings: StopSettings | None = None, late: int = 0) -> dict[str, np.ndarray]:
    """Run a stop of ``category`` from Q0 moving at ``dq0`` for ``seconds`` of plant time; every cycle is
    ``late`` periods late (the command held that much longer: ``SimJointInterface.stall``)."""
    plant = make_plant(plant_model)
    joints = SimJointInterface(plant, robot.joint_names, period_s=DT, q0=Q0)
    joints.configure()
    joints.activate()
    plant.dq = dq0.copy()  # moving when the stop begins
    lim = LimitSet.from_arrays(
        robot.joint_names, position_limits=robot.position_limits, rom=None, rom_margin=0.0,
        velocity_max=robot.velocity_limit, torque_peak=robot.torque_peak,
        torque_continuous=robot.torque_continuous, thermal_time_at_peak=10.0,
        torque_rate_max=robot.torque_rate_limit,
    )
    limiter = CommandLimiter(lim, DT)
    law = RuckigStopLaw(robot, DT, settings)
    state = joints.read()
    law.begin(state, category)
    q, dq, tau, brake = [], [], [], []
    for _ in range(round(seconds / ((1 + late) * DT))):
        state = joints.read()
        out = law.update(state)
        cmd = limiter.brake() if law.braking else limiter.limit(out)
        joints.write(cmd)
        joints.stall(late)
        q.append(state.q)
        dq.append(state.dq)
        tau.append(0.0 * cmd.values if cmd.brake else cmd.values.copy())
        brake.append(cmd.brake)
    return {"q": np.array(q), "dq": np.array(dq), "tau": np.array(tau), "brake": np.array(brake),
            "duration": np.array(law.plan_duration), "pose": law.stop_pose}


@pytest.mark.parametrize("mass_scale", [1.0, 1.2], ids=["nominal plant", "plant 20% heavier"])
def test_category2_stops_within_stop_time_and_holds_without_drift(robot: RobotModel, mass_scale: float) -> None:
    plant_model = robot if mass_scale == 1.0 else robot.perturbed(mass_scale=mass_scale)
    r = run_stop(robot, plant_model, 2, 0.3 + 5.0)
    k_stop = round(0.3 / DT)
    assert r["duration"] <= 0.3
    assert np.abs(r["dq"][k_stop:]).max() < AT_REST, np.abs(r["dq"][k_stop:]).max(axis=0)
    drift = np.abs(r["q"][k_stop:] - r["q"][k_stop]).max(axis=0)
    assert (drift < 0.01).all(), drift
    assert not r["brake"].any()  # held by the actuators: the arm never drops


def test_late_cycles_do_not_stretch_the_stop(robot: RobotModel) -> None:
    """With every cycle two periods late (the loop overloaded: the drive holds each command three periods)
    the law samples its profile at the state's time, not one period further per cycle: the arm is still at
    rest within the stop time of plant time (counting cycles, the profile would take 3 × as long)."""
    r = run_stop(robot, robot, 2, 0.3 + 1.0, late=2)
    k_stop = round(0.3 / (3 * DT))  # the first sample at or after stop_time
    assert r["duration"] <= 0.3
    assert np.abs(r["dq"][k_stop:]).max() < AT_REST, np.abs(r["dq"][k_stop:]).max(axis=0)
    assert not r["brake"].any()


def test_category2_meets_the_stop_time_from_the_velocity_limit(robot: RobotModel) -> None:
    # from the velocity limit the configured deceleration is too slow; the law scales it up to fit
    dq0 = robot.velocity_limit * np.array([1, -1, 1, -1, 1]) * 0.95
    r = run_stop(robot, robot, 2, 0.8, dq0=dq0, settings=StopSettings(max_acceleration=5.0, max_jerk=50.0))
    assert r["duration"] <= 0.8 * 0.3 + 1e-9
    assert np.abs(r["dq"][round(0.3 / DT):]).max() < AT_REST


def test_category1_decelerates_then_brakes_with_zero_torque(robot: RobotModel) -> None:
    r = run_stop(robot, robot, 1, 1.0)
    k_brake = int(np.argmax(r["brake"]))
    assert r["brake"][k_brake:].all() and not r["brake"][:k_brake].any()
    assert k_brake * DT <= 0.3
    assert (r["tau"][k_brake:] == 0).all()
    assert np.abs(r["dq"][k_brake - 1]).max() < AT_REST  # braked only once at rest
    assert (r["dq"][k_brake + 1:] == 0).all()  # the brakes hold the arm
    np.testing.assert_array_equal(r["q"][-1], r["q"][k_brake + 1])


def test_category0_brakes_at_once(robot: RobotModel) -> None:
    r = run_stop(robot, robot, 0, 0.2)
    assert r["brake"].all() and (r["tau"] == 0).all()
    assert (r["dq"][1:] == 0).all()


@pytest.mark.parametrize("glitch", [np.nan, np.inf, 1e5], ids=["nan", "inf", "finite but absurd"])
@pytest.mark.parametrize("category", [2, 1])
def test_a_velocity_ruckig_refuses_gives_the_fallback_hold_instead_of_raising(
        robot: RobotModel, glitch: float, category: int) -> None:
    # begin runs inside supervisor.check / limit: a RuckigError (or the binding's ValueError on an unknown
    # result code) there would crash the control loop instead of stopping the arm
    law = RuckigStopLaw(robot, DT)
    dq = np.zeros(5)
    dq[3] = glitch
    state = JointState(Q0.copy(), dq, np.zeros(5), np.zeros(5), 0, np.zeros(5, dtype=np.uint32))
    law.begin(state, category)
    assert not law.plan_ok and law.plan_duration == 0.0
    np.testing.assert_array_equal(law.stop_pose, Q0)  # the fallback: hold where the stop began
    at_rest = JointState(Q0.copy(), np.zeros(5), np.zeros(5), np.zeros(5), 1, np.zeros(5, dtype=np.uint32))
    tau = law.update(at_rest)
    assert law.settled
    if category == 1:
        assert law.braking
    else:
        assert not law.braking and np.isfinite(tau).all()
