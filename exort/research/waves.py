"""Compiled evaluation of the simulation scenarios' sinusoids (``exort.research.scenario.Sinusoid``): the reference
q_d = offset + A sin(ωt + φ) with its first three derivatives, and a scaled copy (the disturbance torque, with
the step loads).

Called every control cycle (the reference) and every plant sub-step (the disturbance), where a dozen numpy
calls on 5-element vectors cost more than the arithmetic. Each kernel has an explicit signature, so it is
compiled (or loaded from numba's cache in ``__pycache__``) when this module is imported, never in the loop.
Same arithmetic in the same order as the numpy expressions ``offset + A * sin(ω t + φ)`` and
``(A ω) cos``, ``(−A ω²) sin``, ``(−A ω³) cos``, and ``tau += np.where(t >= start, step, 0.0)``; ``sin``/``cos`` are
the C library's. Real-time safe: the kernels write into the caller's array and allocate nothing. Units are the
signal's (rad or N·m), t in s, ω in rad/s.
"""

from __future__ import annotations

import numpy as np
from numba import float64, njit, void

from hal.types import FloatArray

_V = float64[::1]
_M = float64[:, ::1]


@njit(void(float64, float64, _V, _V, _V, float64, _V), cache=True, nogil=True, error_model="numpy")
def scaled_value_into(t: float, omega: float, amplitude: FloatArray, phase: FloatArray, offset: FloatArray,
                      scale: float, out: FloatArray) -> None:
    """out ← scale · (offset + A sin(ω t + φ)) (n,)."""
    wt = omega * t
    for j in range(out.shape[0]):
        out[j] = scale * (offset[j] + amplitude[j] * np.sin(wt + phase[j]))


@njit(void(float64, float64, float64, float64, _M, _M, _V, _V), cache=True, nogil=True, error_model="numpy")
def joint_torque_into(t: float, wave_from: float, omega: float, scale: float, wave: FloatArray, steps: FloatArray,
                      base: FloatArray, out: FloatArray) -> None:
    """out ← base + τ_ext(t): a scenario's external joint torque (``exort.research.scenario.JointTorque``) added to
    ``base``. τ_ext = scale · (offset + A sin(ω t + φ)) from t ≥ ``wave_from`` on (else 0), with ``wave`` (3, n)
    the rows A, φ, offset; then + (step where t ≥ start, else 0) when ``steps`` (2, n) (rows: the step
    torques, their starts) has columns. ``out`` may be ``base``."""
    on = t >= wave_from
    wt = omega * t
    stepped = steps.shape[1] > 0
    for j in range(out.shape[0]):
        ext = scale * (wave[2, j] + wave[0, j] * np.sin(wt + wave[1, j])) if on else 0.0
        if stepped:
            ext += steps[0, j] if t >= steps[1, j] else 0.0
        out[j] = base[j] + ext


@njit(void(float64, float64, float64, float64, _V, _V, _V, float64[:, ::1]), cache=True, nogil=True,
      error_model="numpy")
def derivatives_into(t: float, omega: float, omega2: float, omega3: float, amplitude: FloatArray, phase: FloatArray,
                     offset: FloatArray, out: FloatArray) -> None:
    """Rows q, q̇, q̈, q⃛ of offset + A sin(ω t + φ) into ``out`` (4, n) in place; ``omega2``, ``omega3`` are
    ω², ω³. Allocates nothing."""
    wt = omega * t
    for j in range(amplitude.shape[0]):
        arg = wt + phase[j]
        s = np.sin(arg)
        c = np.cos(arg)
        a = amplitude[j]
        out[0, j] = offset[j] + a * s
        out[1, j] = a * omega * c
        out[2, j] = -a * omega2 * s
        out[3, j] = -a * omega3 * c
