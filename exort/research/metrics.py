"""Tracking and control-effort indices.

x̃ is the joint position error e = q − q_d (the paper's x̃₁) and x_d the position reference q_d; u is the
joint torque command. Integrals use the trapezoidal rule on the control samples. Lower is better.

- ISE  = ∫ x̃ᵀx̃ dt                                  (paper eq. 50)                       [rad²·s]
- ITSE = ∫ t x̃ᵀx̃ dt                                (51)                                 [rad²·s²]
- ACM  = RMS(√(x̃ᵀx̃) − √(x_dᵀx_d))                 (52) *as printed*: it does not measure
  chattering (it is dominated by the reference's norm); reported for comparison with the paper only. [rad]
- CE   = ∫ uᵀu dt                                  (53)                                 [N²·m²·s]
- TV   = Σ_k Σ_i |u_{k+1,i} − u_{k,i}| / T: total variation of u per second, the chattering index. [N·m/s]
- DU_RMS = √(mean_k ‖Δu_k / Δt‖²): RMS of du/dt (vector norm over joints).              [N·m/s]
- PEAK_E5 = max_{t ≥ 5 s} max_i |e_i(t)|: peak error after the transient.               [rad]
- SETTLING = the first time after which max_i |e_i| stays ≤ ``tol`` (default 0.01 rad); NaN if never. [s]
"""

from __future__ import annotations

import numpy as np

from hal.types import FloatArray

INDEX_NAMES = ("ISE", "ITSE", "CE", "ACM", "TV", "DU_RMS", "PEAK_E5", "SETTLING")


def _integral(t: FloatArray, y: FloatArray) -> float:
    return float(np.trapezoid(y, t)) if len(t) > 1 else 0.0


def ise(t: FloatArray, e: FloatArray) -> float:
    """∫ eᵀe dt for e of shape (N, n)."""
    return _integral(t, np.einsum("ij,ij->i", e, e))


def itse(t: FloatArray, e: FloatArray) -> float:
    """∫ t eᵀe dt."""
    return _integral(t, t * np.einsum("ij,ij->i", e, e))


def control_energy(t: FloatArray, u: FloatArray) -> float:
    """∫ uᵀu dt."""
    return _integral(t, np.einsum("ij,ij->i", u, u))


def acm_as_printed(e: FloatArray, q_d: FloatArray) -> float:
    """RMS(√(eᵀe) − √(q_dᵀq_d)), the paper's eq. 52 as printed (see the module docstring)."""
    d = np.linalg.norm(e, axis=1) - np.linalg.norm(q_d, axis=1)
    return float(np.sqrt(np.mean(d**2)))


def total_variation_rate(t: FloatArray, u: FloatArray) -> float:
    """Σ |Δu| over samples and joints, per second of run time."""
    span = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    return float(np.abs(np.diff(u, axis=0)).sum() / span) if span > 0 else 0.0


def du_rms(t: FloatArray, u: FloatArray) -> float:
    """RMS over time of ‖du/dt‖."""
    if len(t) < 2:
        return 0.0
    rate = np.diff(u, axis=0) / np.diff(t)[:, None]
    return float(np.sqrt(np.mean(np.einsum("ij,ij->i", rate, rate))))


def peak_error_after(t: FloatArray, e: FloatArray, t0: float = 5.0) -> float:
    """max_{t ≥ t0} max_i |e_i|; NaN if the run ends before t0."""
    mask = t >= t0
    return float(np.abs(e[mask]).max()) if mask.any() else float("nan")


def settling_time(t: FloatArray, e: FloatArray, tol: float = 0.01) -> float:
    """First time after which max_i |e_i| ≤ tol for the rest of the run; NaN if it never settles."""
    if len(t) == 0:
        return float("nan")
    outside = np.abs(e).max(axis=1) > tol
    if not outside.any():
        return float(t[0])
    last = int(np.flatnonzero(outside)[-1])
    return float(t[last + 1]) if last + 1 < len(t) else float("nan")


def tracking_indices(t: FloatArray, q: FloatArray, q_d: FloatArray, u: FloatArray) -> dict[str, float]:
    """All indices of the module docstring, keyed by ``INDEX_NAMES``; all NaN for a run with fewer than two
    samples (one that diverged in its first step)."""
    if len(t) < 2:
        return dict.fromkeys(INDEX_NAMES, float("nan"))
    e = q - q_d
    return {
        "ISE": ise(t, e),
        "ITSE": itse(t, e),
        "CE": control_energy(t, u),
        "ACM": acm_as_printed(e, q_d),
        "TV": total_variation_rate(t, u),
        "DU_RMS": du_rms(t, u),
        "PEAK_E5": peak_error_after(t, e),
        "SETTLING": settling_time(t, e),
    }
