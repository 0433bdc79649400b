"""The ``sim`` driver's factory: ``SimJointInterface`` on a plant built from the deploy config's ``plant``.

``plan_sim`` reads the simulator deploy config (``configs/deploy/sim.yaml``: ``plant`` here, ``scheduler``
the caller's) and refuses a CAN one or a bus capture; ``SimPlan.build`` makes the plant (``make_plant``)
with a drill's external torque when there is one, and the joints on the loop's clock, with the simulated
patient of the patient profile's ``simulated`` section when it has one. ``interaction_sensor`` says what fills
the joint state's interaction torque: ``none`` (the loop's momentum observer), ``ideal`` (the patient's true
torque) or ``ft_cuff`` (a six-axis F/T sensor at a cuff, configured by the ``ft_sensor`` section:
``ft_sensor.SimSensorSpec``). Start-up only.
"""

from __future__ import annotations

from typing import Any

from drivers.sim_backend.build import PlantRobot, make_plant, plant_options
from drivers.sim_backend.driver import SimJointInterface
from drivers.sim_backend.ft_sensor import SimFtCuff, SimSensorSpec
from drivers.sim_backend.patient import PatientModel, SimulatedPatient
from hal.errors import ConfigError
from hal.factory import DriverPlan, DriverRequest, JointsSpec, PositionQuantum

#: what fills the joint state's interaction torque (the deploy key ``interaction_sensor``)
INTERACTION_SENSORS = ("none", "ideal", "ft_cuff")


class SimPlan(DriverPlan):
    """The simulated plant's options and the robot it simulates; the loop keeps the request's rate."""

    def __init__(self, robot: PlantRobot, options: dict[str, Any], rate_hz: float, n: int,
                 interaction_sensor: bool = False, ft_sensor: SimSensorSpec | None = None) -> None:
        self.robot = robot
        self.options = options
        self.interaction_sensor = interaction_sensor
        self.ft_sensor = ft_sensor
        self.rate_hz = rate_hz
        encoder = options["encoder_resolution"]
        self.position_quantum = (PositionQuantum((encoder,) * n, "plant.encoder_resolution")
                                 if encoder is not None else None)

    def build(self, spec: JointsSpec) -> SimJointInterface:
        drill = spec.disturbance
        torque = drill.external_torque if drill is not None else None
        plant = make_plant(self.robot, **self.options, joint_torque=torque)
        if drill is not None:
            drill.attach_plant(plant)
        n = len(spec.joint_names)
        patient = None if spec.patient is None else SimulatedPatient(PatientModel.from_section(spec.patient, n), n)
        cuff = None if self.ft_sensor is None else SimFtCuff(self.robot.model, self.ft_sensor, spec.period_s)
        return SimJointInterface(plant, list(spec.joint_names), period_s=spec.period_s, q0=spec.q0, clock=spec.clock,
                                 patient=patient, interaction_sensor=self.interaction_sensor, ft_cuff=cuff)


def plan_sim(request: DriverRequest) -> SimPlan:
    """Read the simulator deploy config. Raises ConfigError naming the file and the key."""
    deploy = request.deploy
    if request.capture is not None:
        raise ConfigError("--can-log captures a CAN bus; it needs --backend can_motor")
    if request.policy == "sync":
        raise ConfigError("policy sync paces the loop on a CAN bus's kernel SYNC; the simulator has none: use "
                          "realtime, paced or lockstep", file=request.deploy.file, key="scheduler.policy")
    if deploy.has("drives") or deploy.has("bus"):
        raise ConfigError("this is a CAN deploy config; run it with --backend can_motor", file=deploy.file)
    robot = request.robot
    if not isinstance(robot, PlantRobot):
        raise TypeError(f"the simulator needs the robot's dynamics (drivers.sim_backend.build.PlantRobot), "
                        f"not a {type(robot).__name__}")
    plant = deploy.section("plant", {})
    sensor = deploy.choice("interaction_sensor", INTERACTION_SENSORS, "none")
    options = plant_options(plant, min_rate_hz=request.rate_hz)
    plant.done()
    ft_spec = None
    if sensor == "ft_cuff":
        ft_spec = SimSensorSpec.from_section(deploy.section("ft_sensor", {}), robot.model, 1.0 / request.rate_hz)
    elif deploy.has("ft_sensor"):
        raise deploy.error("ft_sensor", f"configures an F/T cuff sensor, but interaction_sensor is {sensor!r}: "
                                        "set interaction_sensor: ft_cuff or remove ft_sensor")
    deploy.done()
    return SimPlan(robot, options, request.rate_hz, len(robot.joint_names), sensor == "ideal", ft_spec)
