"""What a driver factory is given and what it gives back: plain typed data, no driver knowledge.

A factory (``hal.registry``) builds a driver from configuration in two steps, because a driver may set
the control rate (a CAN bus runs at its config's SYNC rate) that the session, the supervisor and the
drills need before the joints exist:

1. ``factory(DriverRequest) -> DriverPlan``: read the driver's keys of the deploy config, refuse what it
   cannot run (a simulated clock on real drives, a fault drill), say the rate it runs at.
2. ``plan.build(JointsSpec) -> JointInterface``: the joints, with the loop's period and clock, the initial
   pose and the hooks (an e-stop input, a drill's external torque), not yet configured.

Units: Hz, s, rad, N·m. Start-up only; nothing here runs in the control cycle.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, Protocol

from hal.config_section import Section
from hal.interface import JointInterface
from hal.types import CommandMode, FloatArray

#: ``"wall"``: the joints follow the monotonic clock; ``"lockstep"``: one period per ``write()``
Clock = Literal["wall", "lockstep"]
#: called with the level of an external e-stop input (True: pressed) and the input's name
EStopInput = Callable[[bool, str], None]


class RobotData(Protocol):
    """The robot data every driver may use (``exort.model.RobotModel`` has them); a driver that needs more
    (the simulator: the dynamics) narrows it with its own protocol."""

    @property
    def joint_names(self) -> Sequence[str]: ...
    @property
    def torque_peak(self) -> FloatArray: ...  # per joint [N·m]


class PlantState(Protocol):
    """The true state of a simulated plant [rad], [rad/s] (not its measurement)."""

    @property
    def q(self) -> FloatArray: ...
    @property
    def dq(self) -> FloatArray: ...


class Disturbance(Protocol):
    """An external joint torque that a simulated plant adds to the actuators' (a fault drill's push)."""

    def attach_plant(self, plant: PlantState) -> None: ...
    def external_torque(self, t: float) -> FloatArray: ...  # [N·m] at simulated time t [s]


@dataclass(frozen=True, slots=True)
class DriverRequest:
    """Step 1's input: the deploy config and what the run asks of the driver.

    ``deploy`` is the whole deploy config; its ``scheduler`` section is the caller's (already taken), every
    other key the driver's, which calls ``deploy.done()`` when it has taken them all.
    """

    deploy: Section
    robot: RobotData
    robot_file: str  # the robot config, as errors name it
    rate_hz: float  # the loop's rate unless the driver sets it: --rate, else scheduler.rate_hz [Hz]
    rate_given: bool  # rate_hz was asked for explicitly (--rate)
    policy: str  # the scheduler's policy: realtime, paced or lockstep
    lockstep: bool  # simulated time was asked for (exort run --fast)
    drills: bool  # fault drills were asked for (exort run --inject)
    capture: Path | None = None  # a bus capture file was asked for (exort run --can-log)
    emulate: bool = False  # drives emulated in this process were asked for (exort run --emulate)
    command_mode: CommandMode = CommandMode.TORQUE  # what the loop writes


@dataclass(frozen=True, slots=True)
class PositionQuantum:
    """The joint-side position step of the driver's sensors [rad], per joint, and the deploy key it comes from."""

    quanta: tuple[float, ...]
    key: str


@dataclass(frozen=True, slots=True)
class JointsSpec:
    """Step 2's input: the loop's timing, the initial pose and the hooks."""

    joint_names: tuple[str, ...]
    period_s: float  # the control period [s]
    clock: Clock
    q0: FloatArray  # initial pose [rad] (a simulated plant starts there)
    on_estop: EStopInput | None = None
    disturbance: Disturbance | None = None
    patient: Section | None = None  # a simulated patient (a patient profile's ``simulated``); others ignore it


class DriverPlan(ABC):
    """A driver's reading of its deploy config: what the loop must do for it, and how to build its joints.

    Attributes:
        rate_hz: the rate the loop runs at [Hz] (the request's, or the one the driver sets).
        position_quantum: its sensors' position step, for the frozen-sensor check (None: none).
        summary_key: the key of the driver's section in a session summary (None: it has none).
    """

    rate_hz: float
    position_quantum: PositionQuantum | None = None
    summary_key: str | None = None

    @abstractmethod
    def build(self, spec: JointsSpec) -> JointInterface:
        """The joints, unconfigured."""

    def format_summary(self, section: Mapping[str, object]) -> str:
        """The driver's lines of the printed summary, from its section (``JointInterface.summary``)."""
        return ""

    def counters(self, joints: JointInterface) -> object | None:
        """An object whose numeric attributes telemetry logs once a writer tick (None: none)."""
        return None


DriverFactory = Callable[[DriverRequest], DriverPlan]
