"""Tracking, control-effort and failure indices of one run.

x̃ is the joint position error e = q − q_d (the paper's x̃₁) and x_d the position reference q_d; u is the
torque the loop wrote (after the supervisor's peak clamp). Integrals use the trapezoidal rule on the
control samples. Lower is better. ``TRANSIENT_S`` = 5 s ends the initial transient: every paper scenario
starts with its largest error and scenario 2's disturbance starts there.

- ISE  = ∫ x̃ᵀx̃ dt (eq. 50) [rad²·s];  ITSE = ∫ t x̃ᵀx̃ dt (51) [rad²·s²];  CE = ∫ uᵀu dt (53) [N²·m²·s]
- ACM  = RMS(√(x̃ᵀx̃) − √(x_dᵀx_d)) (52) *as printed*: dominated by the reference's norm, it does not
  measure chattering; reported for comparison with the paper only. [rad]
- TV   = Σ_k Σ_i |u_{k+1,i} − u_{k,i}| / T, the chattering index [N·m/s]; DU_RMS = √(mean_k ‖Δu_k/Δt‖²) [N·m/s]
- PEAK_E5 = max_{t ≥ 5 s} max_i |e_i| [rad];  ISE_5 = ∫_{t ≥ 5 s} x̃ᵀx̃ dt [rad²·s]
- SETTLING = first time after which max_i |e_i| stays ≤ 0.01 rad; NaN if never [s]
- RMS_Q4 = √(mean ‖e_k‖²) over the samples of the run's last quarter, t ≥ t_end − (t_end − t_0)/4 [rad]
- SATURATED = share of samples with any joint at ≥ (1 − ``SAT_RTOL``) of its peak torque |u|, or of its
  torque-rate limit |Δu/Δt| (the rate into that sample) [1]
- RECOVERY = the worst over the step-load onsets t_i of the time from t_i after which max_i |e_i| stays ≤
  ``RECOVERY_RAD`` = 5 mrad until the next onset or the end; NaN if not back by then, or without steps [s]
- failed (``failure``): the run diverged (simulate's 10 rad / non-finite stop), a non-finite sample, or
  PEAK_E5 > ``FAIL_RAD`` = 0.5 rad. A run that ends before 5 s fails only by the first two.
Offline work: nothing here runs in a control cycle.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hal.types import FloatArray

INDEX_NAMES = ("ISE", "ITSE", "CE", "ACM", "TV", "DU_RMS", "PEAK_E5", "ISE_5", "SETTLING", "RMS_Q4", "SATURATED",
               "RECOVERY")

#: end of the initial transient [s]: PEAK_E5, ISE_5 and the failure bound start here
TRANSIENT_S = 5.0
#: a peak |e| above this [rad] after the transient is a failed run
FAIL_RAD = 0.5
#: a joint within this fraction of its torque or torque-rate limit is on that limit
SAT_RTOL = 1e-3
#: the error band a run must be back in after a step load [rad]
RECOVERY_RAD = 0.005


def _integral(t: FloatArray, y: FloatArray) -> float:
    return float(np.trapezoid(y, t)) if len(t) > 1 else 0.0


def ise(t: FloatArray, e: FloatArray) -> float:
    """∫ eᵀe dt for e of shape (N, n)."""
    return _integral(t, np.einsum("ij,ij->i", e, e))


def ise_after(t: FloatArray, e: FloatArray, t0: float = TRANSIENT_S) -> float:
    """∫_{t ≥ t0} eᵀe dt over the samples at or after t0; NaN if the run ends before t0."""
    mask = t >= t0
    return ise(t[mask], e[mask]) if mask.any() else float("nan")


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


def peak_error_after(t: FloatArray, e: FloatArray, t0: float = TRANSIENT_S) -> float:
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


def rms_last_quarter(t: FloatArray, e: FloatArray) -> float:
    """√(mean ‖e_k‖²) over the samples with t ≥ t_end − (t_end − t_0)/4."""
    mask = t >= t[-1] - (t[-1] - t[0]) / 4
    return float(np.sqrt(np.mean(np.einsum("ij,ij->i", e[mask], e[mask]))))


def recovery_time(t: FloatArray, e: FloatArray, onsets: Sequence[float], tol: float = RECOVERY_RAD) -> float:
    """max over the onsets of the time from each until max_i |e_i| ≤ tol for the rest of its window (up to the
    next onset or the end); NaN if a window ends outside tol, or without onsets in the run."""
    starts = sorted({float(t0) for t0 in onsets if t[0] <= t0 <= t[-1]})
    if not starts:
        return float("nan")
    outside = np.abs(e).max(axis=1) > tol
    worst = 0.0
    for t0, t1 in zip(starts, [*starts[1:], np.inf], strict=True):
        window = np.flatnonzero((t >= t0) & (t < t1))
        late = window[outside[window]]
        if late.size and late[-1] == window[-1]:
            return float("nan")
        worst = max(worst, float(t[late[-1] + 1] - t0) if late.size else 0.0)
    return worst


def saturation_mask(t: FloatArray, u: FloatArray, torque_peak: FloatArray, rate_limit: FloatArray) -> np.ndarray:
    """Per sample: True where any joint is on (within ``SAT_RTOL`` of) or beyond its peak torque, or moved
    into this sample at or beyond its torque-rate limit (the first sample has no rate)."""
    on_peak = (np.abs(u) >= (1.0 - SAT_RTOL) * np.asarray(torque_peak)).any(axis=1)
    on_rate = np.zeros(len(t), dtype=bool)
    if len(t) > 1:
        rate = np.abs(np.diff(u, axis=0)) / np.diff(t)[:, None]
        on_rate[1:] = (rate >= (1.0 - SAT_RTOL) * np.asarray(rate_limit)).any(axis=1)
    return np.asarray(on_peak | on_rate)


def saturated_share(t: FloatArray, u: FloatArray, torque_peak: FloatArray, rate_limit: FloatArray) -> float:
    """The share of samples ``saturation_mask`` marks (0 to 1)."""
    return float(saturation_mask(t, u, torque_peak, rate_limit).mean()) if len(t) else float("nan")


def failure(t: FloatArray, q: FloatArray, q_d: FloatArray, u: FloatArray, diverged: bool) -> str | None:
    """Why the run failed (the module docstring's rule), in one line; None when it did not."""
    if diverged:
        return "diverged: a non-finite state or torque, or a joint error over 10 rad"
    if not (np.isfinite(q).all() and np.isfinite(u).all()):
        return "non-finite state or torque"
    peak = peak_error_after(t, q - q_d)
    if peak > FAIL_RAD:
        return f"peak |e| {peak:.3g} rad after {TRANSIENT_S:g} s is over {FAIL_RAD:g} rad"
    return None


def tracking_indices(t: FloatArray, q: FloatArray, q_d: FloatArray, u: FloatArray,
                     torque_peak: FloatArray | None = None, rate_limit: FloatArray | None = None,
                     step_times: Sequence[float] = ()) -> dict[str, float]:
    """All indices of the module docstring, keyed by ``INDEX_NAMES``; SATURATED is NaN without the limits,
    RECOVERY without ``step_times`` (the step-load onsets [s]), and every index NaN for a run with fewer than two
    samples (one that diverged in its first step)."""
    if len(t) < 2:
        return dict.fromkeys(INDEX_NAMES, float("nan"))
    e = q - q_d
    saturated = (float("nan") if torque_peak is None or rate_limit is None
                 else saturated_share(t, u, torque_peak, rate_limit))
    return {
        "ISE": ise(t, e),
        "ITSE": itse(t, e),
        "CE": control_energy(t, u),
        "ACM": acm_as_printed(e, q_d),
        "TV": total_variation_rate(t, u),
        "DU_RMS": du_rms(t, u),
        "PEAK_E5": peak_error_after(t, e),
        "ISE_5": ise_after(t, e),
        "SETTLING": settling_time(t, e),
        "RMS_Q4": rms_last_quarter(t, e),
        "SATURATED": saturated,
        "RECOVERY": recovery_time(t, e, step_times),
    }
