"""The ``sim`` driver's factory: ``SimJointInterface`` on a plant built from the deploy config's ``plant``.

``plan_sim`` reads the simulator deploy config (``configs/deploy/sim.yaml``: ``plant`` here, ``scheduler``
the caller's) and refuses a CAN one or a bus capture; ``SimPlan.build`` makes the plant (``make_plant``)
with a drill's external torque when there is one, and the joints on the loop's clock, with the simulated
patient of the patient profile's ``simulated`` section when it has one. ``interaction_sensor: true``
gives the joints an ideal interaction-torque sensor (the patient's true torque). Start-up only.
"""

from __future__ import annotations

from typing import Any

from drivers.sim_backend.build import PlantRobot, make_plant, plant_options
from drivers.sim_backend.driver import SimJointInterface
from drivers.sim_backend.patient import PatientModel, SimulatedPatient
from hal.errors import ConfigError
from hal.factory import DriverPlan, DriverRequest, JointsSpec, PositionQuantum


class SimPlan(DriverPlan):
    """The simulated plant's options and the robot it simulates; the loop keeps the request's rate."""

    def __init__(self, robot: PlantRobot, options: dict[str, Any], rate_hz: float, n: int,
                 interaction_sensor: bool = False) -> None:
        self.robot = robot
        self.options = options
        self.interaction_sensor = interaction_sensor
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
        return SimJointInterface(plant, list(spec.joint_names), period_s=spec.period_s, q0=spec.q0, clock=spec.clock,
                                 patient=patient, interaction_sensor=self.interaction_sensor)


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
    sensor = deploy.take("interaction_sensor", bool, False)
    options = plant_options(plant, min_rate_hz=request.rate_hz)
    plant.done()
    deploy.done()
    return SimPlan(robot, options, request.rate_hz, len(robot.joint_names), sensor)
