"""A six-axis force/torque sensor at a cuff: its mount, tare, low-pass, and the joint torque τ = J(q)ᵀ W.

The sensor frame S sits on a frame of the robot model (``CuffMount.frame``, the forearm's wrist cuff by
default) at the mount's placement (``xyz`` [m], then ``rpy`` [rad], roll-pitch-yaw about the fixed x, y, z
axes). A reading W = (f, m) [N, N·m] is the wrench the person applies to the cuff, at S's origin and in S's
axes (Pinocchio's order: force first). By virtual work, the joint torque it makes is τ = J_S(q)ᵀ W, with J_S
the 6×n Jacobian of S in its own frame (``pinocchio.ReferenceFrame.LOCAL``: S's twist in S's axes). A wrench
in the null space of J_Sᵀ loads the structure only and makes no joint torque.

Processing per reading (``CuffSensor.update``): the bias taken at enable (``tare``, the mean of readings with
nobody pushing) is removed; a first-order low-pass, W_f ← a W_f + (1 − a) W with a = e^(−2π f_c h) at the
control period h (exact for a reading held over the period; ``cutoff_hz`` None: none); then τ = J_S(q)ᵀ W_f
at the measured q. Not compensated: the gravity and inertia of a cuff mass beyond the sensor (a sensor
between the link and the cuff reads them; ``tare`` removes them only at the tare pose).

Units: m, rad, N, N·m, Hz, s. Real-time: ``update`` is one ``computeFrameJacobian`` and a few numpy
operations on preallocated arrays; building and ``tare`` are start-up work. Any driver with a wrench reading
uses this module (the simulator's cuff sensor: ``drivers.sim_backend.ft_sensor``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from hal.config_section import Section
from hal.types import FloatArray

#: the frame the sensor is mounted on unless the config names another: the forearm's wrist cuff
DEFAULT_FRAME = "wrist_cuff"
#: the name of the sensor's frame in the model copy ``sensor_model`` makes
SENSOR_FRAME = "ft_cuff_sensor"
#: the low-pass's corner unless the config gives one [Hz]: the observer's default bandwidth, which the interaction
#: monitors' thresholds were set on (a wider band passes the sensor's noise into the spasticity catch's one-cycle
#: rate: docs/interaction.md)
DEFAULT_CUTOFF_HZ = 20.0


@dataclass(frozen=True)
class CuffMount:
    """Where the sensor sits: on model frame ``frame``, at ``xyz`` [m] and ``rpy`` [rad] from it."""

    frame: str = DEFAULT_FRAME
    xyz: FloatArray = field(default_factory=lambda: np.zeros(3))
    rpy: FloatArray = field(default_factory=lambda: np.zeros(3))

    def placement(self) -> pin.SE3:
        """The sensor frame's pose in the mount frame."""
        return pin.SE3(pin.rpy.rpyToMatrix(np.asarray(self.rpy, dtype=float)), np.asarray(self.xyz, dtype=float))


def sensor_model(model: pin.Model, mount: CuffMount) -> tuple[pin.Model, int]:
    """A copy of ``model`` with the sensor's frame added (a SENSOR frame, no inertia), and its frame id.
    Raises ValueError when the mount frame is not in the model."""
    if not model.existFrame(mount.frame):
        raise ValueError(f"frame {mount.frame!r} is not in the robot model")
    m = model.copy()
    parent_id = m.getFrameId(mount.frame)
    parent = m.frames[parent_id]
    frame = pin.Frame(SENSOR_FRAME, parent.parentJoint, parent_id, parent.placement * mount.placement(),
                      pin.FrameType.SENSOR)
    return m, int(m.addFrame(frame))


def lowpass_pole(cutoff_hz: float | None, period_s: float) -> float:
    """a = e^(−2π f_c h) of the first-order low-pass at cutoff ``cutoff_hz`` [Hz] sampled every ``period_s``
    [s] (None: 0, no filtering)."""
    return 0.0 if cutoff_hz is None else math.exp(-2.0 * math.pi * cutoff_hz * period_s)


class CuffSensor:
    """The joint torque of a cuff F/T sensor's readings (see the module docstring).

    Args:
        model: the robot's Pinocchio model (copied, with the sensor frame added).
        mount: where the sensor sits.
        period_s: the period between readings [s] (the control period).
        cutoff_hz: the low-pass's corner [Hz], below the Nyquist rate 1/(2 h) (None: unfiltered).
    """

    def __init__(self, model: pin.Model, mount: CuffMount, *, period_s: float, cutoff_hz: float | None) -> None:
        if cutoff_hz is not None and not 0.0 < cutoff_hz < 0.5 / period_s:
            raise ValueError(f"cutoff_hz must be in (0, {0.5 / period_s:g}) Hz, got {cutoff_hz}")
        self.mount = mount
        self.model, self.frame_id = sensor_model(model, mount)
        self.data = self.model.createData()
        self.pole = lowpass_pole(cutoff_hz, period_s)
        self.bias = np.zeros(6)  # [N, N·m] in the sensor frame, from ``tare``
        self.wrench = np.zeros(6)  # the tared, filtered wrench [N, N·m]
        self.torque = np.zeros(self.model.nv)  # τ = Jᵀ W [N·m], rewritten by every update
        self._tared = np.zeros(6)

    def jacobian(self, q: FloatArray) -> FloatArray:
        """J_S(q), 6×n, in the sensor frame (LOCAL)."""
        return np.asarray(pin.computeFrameJacobian(self.model, self.data, q, self.frame_id, pin.ReferenceFrame.LOCAL))

    def tare(self, readings: FloatArray) -> None:
        """Take the bias as the mean of ``readings`` (k×6 or 6, with nobody pushing) and restart the filter."""
        self.bias[...] = np.mean(np.atleast_2d(np.asarray(readings, dtype=float)), axis=0)
        self.wrench.fill(0.0)

    def update(self, raw: FloatArray, q: FloatArray) -> FloatArray:
        """The joint torque [N·m] of reading ``raw`` [N, N·m] at the measured pose q [rad]: ``torque``, the
        sensor's own array, rewritten by the next update."""
        tared, w, a = self._tared, self.wrench, self.pole
        np.subtract(raw, self.bias, out=tared)
        tared *= 1.0 - a
        w *= a
        w += tared
        np.dot(self.jacobian(q).T, w, out=self.torque)
        return self.torque


def read_mount(sec: Section, model: pin.Model) -> CuffMount:
    """The mount keys of an ``ft_sensor`` section: ``frame`` (a frame of the robot model), ``xyz`` [m] and
    ``rpy`` [rad]. Leaves ``sec.done()`` to the caller."""
    frame = sec.take("frame", str, DEFAULT_FRAME)
    if not model.existFrame(frame):
        raise sec.error("frame", f"{frame!r} is not a frame of the robot model")
    return CuffMount(frame, sec.vector("xyz", 3, [0.0, 0.0, 0.0], broadcast=False),
                     sec.vector("rpy", 3, [0.0, 0.0, 0.0], broadcast=False))


def read_cutoff(sec: Section, period_s: float) -> float | None:
    """The ``cutoff_hz`` key of an ``ft_sensor`` section: (0, Nyquist) Hz at the control period, or null (none);
    default ``DEFAULT_CUTOFF_HZ``. Leaves ``sec.done()`` to the caller."""
    cutoff = sec.take("cutoff_hz", (float, type(None)), DEFAULT_CUTOFF_HZ)
    nyquist = 0.5 / period_s
    if cutoff is not None and not 0.0 < cutoff < nyquist:
        raise sec.error("cutoff_hz", f"{cutoff:g} Hz must be in (0, {nyquist:g}) Hz, below the control rate's "
                                     f"Nyquist frequency (null: unfiltered)")
    return cutoff
