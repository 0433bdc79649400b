"""The simulated exoskeleton: Pinocchio forward dynamics integrated at a fixed step.

Model::

    M(q) q̈ + C(q, q̇) q̇ + g(q) = sat(τ) + τ_ext(t) + Jᵀ(q) F_hand(t) − τ_friction(q̇)
    τ_friction = b ⊙ q̇ + τ_c ⊙ tanh(q̇ / v_c)            (viscous + smoothed Coulomb)

- ``sat`` clips the command to ±``torque_limit`` (actuator saturation).
- Actuation delay: a command given to ``step`` at time t acts from t + ``actuation_delay`` (rounded to whole
  sub-steps); before the first command arrives the actuator gives zero torque. ``tau_applied`` is the torque
  acting at the end of the last step.
- Integration: semi-implicit (symplectic) Euler at ``rate_hz``: q̇ ← q̇ + h q̈; q ← q + h q̇, with the friction
  either explicit (``integrator="explicit_friction"``: q̈ = q̈(q, q̇), one ABA) or linearly implicit
  (``"implicit_friction"``: (M + h D) Δq̇ = h (τ − f(q̇) − h(q, q̇)), D = ∂f/∂q̇, one CRBA, one RNEA and a 5×5
  Cholesky solve). The smoothed Coulomb term is stiff (τ_c / v_c up to 60 N·m·s/rad against the forearm's
  small inertia), so explicit friction needs h well under 0.3 ms; implicit friction is stable at any h and
  the same scheme as the explicit one where there is no friction. Errors and costs: docs/reproduction.md
  ("The plant's integrator").
- The command is held constant between control ticks (zero-order hold); ``step(tau, duration)`` runs
  ``round(duration · rate_hz)`` sub-steps.
- Brakes: a braked joint is locked (q̇ᵢ = q̈ᵢ = 0); the free joints follow the reduced dynamics
  M_FF q̈_F = τ_F − h_F. The holding torque the locked joints need is kept in ``brake_load``.
- Sensors: optional Gaussian noise on q and q̇ from a seeded generator, and encoder quantisation of q.
- Mechanical joint limits are *not* enforced here: the paper's scenario 2 leaves them on purpose, and
  the safety monitors, not the plant, guard the range of motion.
- Deterministic: the same inputs and seed give the same trajectory bit for bit. Time is an integer
  sub-step count, so it does not drift.
- Ownership: ``q``, ``dq``, ``ddq`` and ``tau_applied`` are the plant's own arrays, rewritten in place by the
  next ``step`` on the free path (copy them to keep a value), with or without an actuation delay (its queue is
  a preallocated ring) and with ``joint_torque_into``; the braked path allocates new ones.

Cost per free sub-step: one ``pinocchio.aba`` and one compiled call (``substep.euler_friction``: the
Euler update and the next sub-step's friction), or with implicit friction ``crba`` + ``nonLinearEffects`` and
one compiled call (``substep.implicit_friction_euler``) (see ``bench/``). The braked path (reduced dynamics) stays
in numpy: it runs only while a brake is engaged.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import numpy as np
import pinocchio as pin

from drivers.sim_backend.substep import euler_friction, friction, implicit_friction_euler
from hal.types import FloatArray

TimeFunction = Callable[[float], FloatArray]
Integrator = Literal["explicit_friction", "implicit_friction"]
INTEGRATORS: tuple[Integrator, ...] = ("explicit_friction", "implicit_friction")
#: the research scenarios' integrator unless they name one (``plant.integrator``)
DEFAULT_INTEGRATOR: Integrator = "explicit_friction"


class Plant:
    """The simulated arm. Units: rad, rad/s, N·m, N, s.

    Args:
        model: the plant's Pinocchio model (armature in ``model.armature``).
        viscous, coulomb: friction per joint [N·m·s/rad], [N·m].
        torque_limit: actuator saturation per joint [N·m].
        hand_frame_id: frame where ``hand_force`` acts.
        rate_hz: integration rate [Hz] (a whole multiple of the control rate).
        integrator: ``"explicit_friction"`` or ``"implicit_friction"`` (module docstring).
        coulomb_velocity: v_c of the smoothed Coulomb term [rad/s].
        joint_torque: τ_ext(t) [N·m], added to the actuator torque (None: none).
        joint_torque_into: ``joint_torque_into(t, base, out)`` writes base + τ_ext(t) into ``out`` (n,; may be
            ``base``): the same load without an array per sub-step (None: none; give at most one of the two).
        hand_force: F_hand(t) [N] in the world frame at the hand (None: none).
        noise_q, noise_dq: standard deviation of the measurement noise [rad], [rad/s] (0: none).
        encoder_resolution: joint-side position quantum [rad] (None: none).
        seed: seed of the noise generator.
        actuation_delay: the time from a command to its action [s] (0: none; see the module docstring).
    """

    def __init__(
        self,
        model: pin.Model,
        *,
        viscous: FloatArray,
        coulomb: FloatArray,
        torque_limit: FloatArray,
        hand_frame_id: int,
        rate_hz: float = 5000.0,
        integrator: Integrator = DEFAULT_INTEGRATOR,
        coulomb_velocity: float = 0.01,
        joint_torque: TimeFunction | None = None,
        joint_torque_into: Callable[[float, FloatArray, FloatArray], None] | None = None,
        hand_force: TimeFunction | None = None,
        noise_q: float = 0.0,
        noise_dq: float = 0.0,
        encoder_resolution: float | None = None,
        seed: int = 0,
        actuation_delay: float = 0.0,
    ) -> None:
        if integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {INTEGRATORS}, not {integrator!r}")
        if not actuation_delay >= 0.0:
            raise ValueError(f"actuation_delay must be >= 0 s, got {actuation_delay}")
        if joint_torque is not None and joint_torque_into is not None:
            raise ValueError("give joint_torque or joint_torque_into, not both")
        self.model = model
        self.data = model.createData()
        self.n = model.nv
        # contiguous (n,) float64 arrays: the compiled sub-step kernels take nothing else
        self.viscous = np.broadcast_to(np.asarray(viscous, dtype=float), (self.n,)).copy()
        self.coulomb = np.broadcast_to(np.asarray(coulomb, dtype=float), (self.n,)).copy()
        self.torque_limit = np.asarray(torque_limit, dtype=float)
        self._neg_torque_limit = -self.torque_limit
        self.hand_frame_id = hand_frame_id
        self.rate_hz = float(rate_hz)
        self.h = 1.0 / self.rate_hz
        self.integrator: Integrator = integrator
        self.coulomb_velocity = coulomb_velocity
        self.joint_torque = joint_torque
        self.joint_torque_into = joint_torque_into
        self.hand_force = hand_force
        self.noise_q = noise_q
        self.noise_dq = noise_dq
        self.encoder_resolution = encoder_resolution
        self.seed = seed
        self.delay_steps = round(actuation_delay * self.rate_hz)
        self._inv_vc = 1.0 / coulomb_velocity
        self._tau_net = np.zeros(self.n)  # the free path's torque after friction, rewritten every sub-step
        self._tau_ext = np.zeros(self.n)  # the free path's torque with the external loads, rewritten every sub-step
        self._tau_motor = np.zeros(self.n)  # the saturated command without actuation delay
        self._ddq = np.zeros(self.n)  # the free explicit path's q̈ of the last sub-step
        self._work = np.zeros((self.n, self.n + 1))  # implicit friction: the Cholesky factor and Δq̇
        self._has_external = joint_torque is not None or joint_torque_into is not None or hand_force is not None
        self._noise = np.zeros(self.n)  # the sensor noise of one measurement, drawn in place
        self.brakes = np.zeros(self.n, dtype=bool)
        self._any_brake = False
        self._make_delay_queue()
        self.reset(np.zeros(self.n), np.zeros(self.n))

    def _make_delay_queue(self) -> None:
        """The commands behind the actuation delay: a ring of delay_steps + 2 rows and their first sub-steps. A
        command acts delay_steps sub-steps after its step began and every step runs at least one, so at most
        delay_steps are still queued when the next one comes: with it, delay_steps + 1 rows, and the row acting
        (``tau_applied``) is never the one written."""
        self._slots = list(np.zeros((self.delay_steps + 2, self.n)))  # the ring's rows (views, made once)
        self._acts_at = [0] * (self.delay_steps + 2)
        self._head = self._queued = 0

    # ---- state ---------------------------------------------------------------------------------------
    def reset(self, q0: FloatArray, dq0: FloatArray) -> None:
        """Set the state, zero the clock and reseed the noise generator."""
        self.q = np.array(q0, dtype=float)
        self.dq = np.array(dq0, dtype=float)
        self.ddq = np.zeros(self.n)
        self.tau_applied = np.zeros(self.n)
        self.brake_load = np.zeros(self.n)
        self.ticks = 0
        self.rng = np.random.default_rng(self.seed)
        self._head = self._queued = 0  # no command queued behind the actuation delay

    @property
    def t(self) -> float:
        """Simulated time [s]."""
        return self.ticks * self.h

    @property
    def any_brake_engaged(self) -> bool:
        """True when at least one joint's brake is engaged."""
        return self._any_brake

    def set_brakes(self, engaged: FloatArray | bool) -> None:
        """Engage (True) or release (False) the holding brakes, all joints or per joint; a released joint's
        ``brake_load`` is zero."""
        self.brakes = np.broadcast_to(np.asarray(engaged, dtype=bool), (self.n,)).copy()
        self._any_brake = bool(self.brakes.any())
        self.dq[self.brakes] = 0.0
        self.brake_load[~self.brakes] = 0.0  # a released brake holds nothing (the braked path recomputes)

    # ---- dynamics ------------------------------------------------------------------------------------
    def external_torque(self, t: float, q: FloatArray) -> FloatArray:
        """τ_ext(t) + Jᵀ F_hand(t) [N·m] at time t and pose q."""
        tau = np.zeros(self.n) if self.joint_torque is None else np.asarray(self.joint_torque(t), dtype=float)
        if self.joint_torque_into is not None:
            self.joint_torque_into(t, tau, tau)
        if self.hand_force is not None:
            J = pin.computeFrameJacobian(
                self.model, self.data, q, self.hand_frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            )
            tau = tau + J[:3].T @ np.asarray(self.hand_force(t), dtype=float)
        return tau

    def acceleration(self, q: FloatArray, dq: FloatArray, tau_motor: FloatArray, t: float) -> FloatArray:
        """q̈ for the saturated motor torque, external loads and friction (brakes honoured)."""
        tau = np.empty(self.n)
        friction(np.ascontiguousarray(tau_motor, dtype=float), np.ascontiguousarray(dq, dtype=float),
                 self.viscous, self.coulomb, self._inv_vc, tau)
        if self._has_external:
            tau = tau + self.external_torque(t, q)
        if not self._any_brake:
            return np.asarray(pin.aba(self.model, self.data, q, dq, tau))
        free = ~self.brakes
        M = pin.crba(self.model, self.data, q)
        M = np.triu(M) + np.triu(M, 1).T
        nle = pin.nonLinearEffects(self.model, self.data, q, dq)
        ddq = np.zeros(self.n)
        if free.any():
            ddq[free] = np.linalg.solve(M[np.ix_(free, free)], (tau - nle)[free])
        self.brake_load = np.where(self.brakes, M @ ddq + nle - tau, 0.0)
        return ddq

    def step(self, tau: FloatArray, duration: float, held: FloatArray | None = None) -> None:
        """Command ``tau`` [N·m] and run for ``duration`` [s] (rounded to whole sub-steps); the command acts after
        the actuation delay, the one it replaces until then. ``held`` [N·m] is an external joint torque held
        over the whole step (a simulated patient's), not limited by ``torque_limit`` and not delayed."""
        steps = max(1, round(duration * self.rate_hz))
        if self.delay_steps == 0:  # = np.clip, cheaper; into the plant's own array (``tau_applied``)
            out = self._tau_motor
            tau_motor = np.minimum(np.maximum(tau, self._neg_torque_limit, out=out), self.torque_limit, out=out)
            self._hold(tau_motor, steps, held)
            return
        slots, acts_at, size = self._slots, self._acts_at, len(self._slots)
        slot = (self._head + self._queued) % size
        np.minimum(np.maximum(tau, self._neg_torque_limit, out=slots[slot]), self.torque_limit, out=slots[slot])
        acts_at[slot] = self.ticks + self.delay_steps
        self._queued += 1
        end = self.ticks + steps
        while self.ticks < end:
            while self._queued and acts_at[self._head] <= self.ticks:
                self.tau_applied = slots[self._head]  # the plant's own array, a row of the ring
                self._head = (self._head + 1) % size
                self._queued -= 1
            until = min(end, acts_at[self._head]) if self._queued else end
            self._hold(self.tau_applied, until - self.ticks, held)

    def _hold(self, tau_motor: FloatArray, steps: int, held: FloatArray | None) -> None:
        """Run ``steps`` sub-steps with the saturated motor torque ``tau_motor`` [N·m] (and ``held``) acting."""
        self.tau_applied = tau_motor
        h = self.h
        q, dq, ddq = self.q, self.dq, self.ddq
        if self._any_brake:  # the reduced dynamics of the free joints (``acceleration``)
            for _ in range(steps):
                ddq = self.acceleration(q, dq, tau_motor if held is None else tau_motor + held, self.ticks * h)
                dq = dq + h * ddq
                q = q + h * dq
                self.ticks += 1
        else:  # ``acceleration`` without brakes, inlined: friction (+ external loads) + one ABA per sub-step
            model, data, aba, crba, nle = self.model, self.data, pin.aba, pin.crba, pin.nonLinearEffects
            work = self._work
            implicit = self.integrator == "implicit_friction"
            viscous, coulomb, inv_vc, tau_net = self.viscous, self.coulomb, self._inv_vc, self._tau_net
            # the external load: a time function alone (the scenarios' disturbance) is called directly, without
            # external_torque's checks; with a hand force, external_torque adds Jᵀ F
            timed = self.joint_torque if self.hand_force is None else None
            into = self.joint_torque_into if self.hand_force is None else None
            external = self.external_torque if self.hand_force is not None else None
            t0 = self.ticks
            if implicit:
                ddq = self.ddq  # written in place by every sub-step
            tau_ext = self._tau_ext
            friction(tau_motor, dq, viscous, coulomb, inv_vc, tau_net)
            for i in range(steps):
                if into is not None:  # tau_net + τ_ext, into the plant's own array
                    into((t0 + i) * h, tau_net, tau_ext)
                    tau_i = tau_ext
                elif timed is not None:
                    tau_i = np.add(tau_net, timed((t0 + i) * h), tau_ext)
                elif external is not None:
                    tau_i = np.add(tau_net, external((t0 + i) * h, q), tau_ext)
                else:
                    tau_i = tau_net
                if held is not None:
                    tau_i = np.add(tau_i, held, tau_ext)
                if implicit:
                    implicit_friction_euler(q, dq, crba(model, data, q), nle(model, data, q, dq), tau_i, h, tau_motor,
                                            viscous, coulomb, inv_vc, tau_net, ddq, work)
                else:
                    ddq = aba(model, data, q, dq, tau_i)
                    euler_friction(q, dq, ddq, h, tau_motor, viscous, coulomb, inv_vc, tau_net)
            self.ticks += steps
            if not implicit:  # into the plant's own array: the binding's fresh one is not kept
                self._ddq[...] = ddq
                ddq = self._ddq
        self.q, self.dq, self.ddq = q, dq, ddq

    # ---- sensors -------------------------------------------------------------------------------------
    def measure(self) -> tuple[FloatArray, FloatArray]:
        """Measured (q, q̇), fresh arrays: the true state with noise and quantisation applied. Advances the
        noise RNG."""
        q, dq = np.empty(self.n), np.empty(self.n)
        self.measure_into(q, dq)
        return q, dq

    def measure_into(self, q: FloatArray, dq: FloatArray) -> None:
        """``measure`` written into the caller's arrays; allocates nothing (the noise is drawn into the plant's own
        array: σ · z with z from ``standard_normal``, the values ``normal(0, σ)`` gives)."""
        q[...] = self.q
        dq[...] = self.dq
        noise = self._noise
        if self.noise_q > 0:
            self.rng.standard_normal(out=noise)
            q += np.multiply(noise, self.noise_q, out=noise)
        if self.noise_dq > 0:
            self.rng.standard_normal(out=noise)
            dq += np.multiply(noise, self.noise_dq, out=noise)
        if self.encoder_resolution:  # round(q / resolution) · resolution, in place
            np.multiply(np.round(np.divide(q, self.encoder_resolution, out=q), out=q), self.encoder_resolution, out=q)

    def energy(self) -> float:
        """Kinetic + potential energy [J] of the true state (armature included in the kinetic part)."""
        kinetic = 0.5 * float(self.dq @ self._mass(self.q) @ self.dq)
        return kinetic + float(pin.computePotentialEnergy(self.model, self.data, self.q))

    def _mass(self, q: FloatArray) -> FloatArray:
        M = pin.crba(self.model, self.data, q)
        return np.triu(M) + np.triu(M, 1).T
