r"""Compensation of a declared measurement delay: a motor-side state predictor.

With a transport delay of d samples (``SensorConfig.delay_samples``) the controller at sample k
sees the motor-side signals of sample k − d. The cascaded laws close a fast torque loop
(k_T, k_S on e_τ, ė_τ, k_D on ė_θ); with Table II on miro3 a ~107 Hz motor-side mode sits on
the unit circle at d = 3 (:mod:`flexjoint.control.stability`). A controller that *knows* d
(option ``delay_samples``) runs this predictor before its kernel: it propagates the delayed
measurement forward over the d commands the controller itself sent since, so the kernel sees
an estimate of the signals at sample k.

Model (per joint, exact for it). Write θ = q + δ with δ = τ/K the spring deflection. The link
is propagated with the acceleration of the reference, q(t) = q₀ + q̇₀t + ½q̈_d t²
(q₀ = θ − τ/K, q̇₀ = θ̇ − τ̇/K from the delayed measurement; q̈_d = ``ref[2]``, which is what the
link does while it tracks). The motor J θ̈ = u − τ − τ_f then gives, with the command u_j and
the controller's own friction compensation τ̂_f,j held over sample j (w_j = u_j − τ̂_f,j),

    J δ̈ + K δ = w_j − J q̈_d,

an undamped oscillator (ω = √(K/J), J and K of the controller's nominal model) with a
constant input over each sample, stepped exactly:

    δ⁺ = δ_eq + (δ − δ_eq) cos ωT + (δ̇/ω) sin ωT,  δ̇⁺ = −(δ − δ_eq) ω sin ωT + δ̇ cos ωT,
    δ_eq = (w_j − J q̈_d)/K.

After the d steps the predicted measurement is θ̂ = q(dT) + δ, τ̂ = Kδ, θ̇̂ = q̇(dT) + δ̇,
τ̇̂ = Kδ̇. What it neglects: the motor's viscous and LuGre damping beyond τ̂_f, the difference
of the link's acceleration from q̈_d over d·T, the filters' lag of θ̇, τ̇ (the predictor does
not try to undo the filters) and the plant's J, K deviating from the nominal. With d = 0 the
controller does not call it (bit-identical to a controller without the option).

F̂, the motor force the model does not explain (friction the compensation τ̂_f misses), is a
first-order low-pass (cut-off :data:`DOB_CUTOFF_HZ`) of w − τ − J θ̈ from the delayed data; it
enters the oscillator's equilibrium. Its cut-off trades how fast F̂ follows the friction at a
reversal against the delay margin (the analysis in :mod:`flexjoint.control.stability` models
it): miro3, ``paper``, C3 with d = 2 — ρ < 1 for a true delay of 0–3 samples up to 46.6 Hz
(50 Hz: ρ = 1.0006 at 3 samples); fig8 e_θ RMSE [deg] at 0 / 3 true samples: 5 Hz
0.00131/0.00357/0.00400 / 0.00130/0.00353/0.00398, 20 Hz 0.00123/0.00351/0.00380 /
0.00125/0.00348/0.00378, 50 Hz 0.00121/0.00351/0.00377 / 0.00174/0.00343/0.00371 (joint 1 near
its boundary); 1 Hz 0.0017/0.0038/0.0050; off 0.0040/0.061/0.21. Default: 20 Hz.

Before the first d commands exist (after ``reset``) the history is filled with the static
balance w = τ + J q̈_d of the first measurement (the plant was at rest before t₀, as the
simulator's delay line assumes).

Storage: one float64 segment (:func:`segment_size`) appended to a controller's packed buffer;
``[0] d, [1] T, [2] started, [3] 0``, then ``J, K, cos ωT, sin ωT, ω`` (n each), the history
``(d, n)`` oldest first and the predicted measurement ``(4, n)``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["segment_size", "init_segment", "predict", "record", "predict_joint", "predictor_segment",
           "check_delay_samples", "resolve_delay_option", "dob_update", "dob_beta", "DOB_CUTOFF_HZ"]

_HDR = 4
#: cut-off of the predictor's disturbance estimate F̂ [Hz] (module docstring: chosen by the
#: sampled-data analysis, a factor 2.3 below the 46.6 Hz where a 2-sample predictor with 3 true
#: samples of delay becomes unstable on miro3)
DOB_CUTOFF_HZ = 20.0


def check_delay_samples(value) -> int:
    """Validate the ``delay_samples`` option (an integer ≥ 0).

    Parameters
    ----------
    value : int
        The option's value.
    """
    try:
        d = int(value)
    except (TypeError, ValueError):
        raise ValueError(f"option delay_samples must be an integer >= 0, got {value!r}") from None
    if d != value or d < 0:
        raise ValueError(f"option delay_samples must be an integer >= 0, got {value!r}")
    return d


def resolve_delay_option(options: dict, sensors_delay: int, declared: bool = False) -> dict:
    """Controller options with ``delay_samples = "sensors"`` (a run config declaring the sensors'
    delay) replaced by ``sensors_delay``, and, if the scenario declares its delay (``declared``,
    :attr:`Scenario.delay_declared`), ``delay_samples`` set to it where the options do not give
    one; other options unchanged (a new dict).

    Parameters
    ----------
    options : dict
        Controller options of a run config.
    sensors_delay : int
        The run's sensor delay [samples].
    declared : bool
        The scenario declares its delay to the controllers.
    """
    opts = dict(options)
    if opts.get("delay_samples") == "sensors" or (declared and "delay_samples" not in opts):
        opts["delay_samples"] = int(sensors_delay)
    return opts


def segment_size(n: int, d: int) -> int:
    """Length of the predictor segment for n joints and d samples of delay.

    Parameters
    ----------
    n : int
        Number of joints.
    d : int
        Predictor horizon [samples].
    """
    return _HDR + 5 * n + (d + 1) * n + 3 * n + 4 * n


def init_segment(seg: np.ndarray, n: int, d: int, T: float, J, K, dob_cutoff_hz: float = DOB_CUTOFF_HZ) -> None:
    """Write the constants of the predictor into ``seg`` (length :func:`segment_size`).

    Parameters
    ----------
    seg : (segment_size(n, d),) float64
        The predictor segment to fill.
    n : int
        Number of joints.
    d : int
        Predictor horizon [samples].
    T : float
        Control period [s].
    J, K : (n,) array_like
        The controller's nominal motor inertia [kg m²] and joint stiffness [N m/rad].
    dob_cutoff_hz : float
        Cut-off of the disturbance estimate F̂ [Hz] (0 = off).
    """
    J = np.asarray(J, float)
    K = np.asarray(K, float)
    seg[...] = 0.0
    seg[0] = d
    seg[1] = T
    seg[3] = dob_beta(dob_cutoff_hz, T)
    om = np.sqrt(K / J)
    o = _HDR
    for v in (J, K, np.cos(om * T), np.sin(om * T), om):
        seg[o:o + n] = v
        o += n


def dob_beta(fc: float, T: float) -> float:
    """Matched-pole factor of the first-order low-pass of F̂ (0 = estimate off).

    Parameters
    ----------
    fc : float
        Cut-off [Hz] (0 = off).
    T : float
        Control period [s].
    """
    return 0.0 if fc <= 0.0 else float(1.0 - np.exp(-2.0 * np.pi * fc * T))


def reset_segment(seg: np.ndarray) -> None:
    """Forget the history (``reset``)."""
    seg[2] = 0.0


@njit(cache=True, inline="always")
def predictor_segment(buf, ints):
    """The predictor segment of a packed buffer (:class:`~flexjoint.compiler.packed.Packed`): it is
    always the controller's last segment, so it starts at the last offset of ``ints``.

    Parameters
    ----------
    buf : float64 array
        The controller's packed buffer.
    ints : int array
        Its segment offsets.
    """
    return buf[ints[ints.shape[0] - 1]:]


@njit(cache=True)
def dob_update(Fh, w_old, tau_prev, dth_prev, dth_now, J, T, beta):
    """F̂ ← F̂ + β(w − τ − J θ̈ − F̂): the motor's force not explained by the drive, from the
    delayed τ and the difference of the delayed (filtered) θ̇ over the sample the drive ``w_old``
    was held.

    Parameters
    ----------
    Fh : float
        Current estimate F̂ [N m].
    w_old : float
        Drive u − τ̂_f held over the sample [N m].
    tau_prev : float
        Delayed joint torque of the previous sample [N m].
    dth_prev, dth_now : float
        Delayed motor velocity of the previous and of this sample [rad/s].
    J : float
        Motor inertia [kg m²].
    T : float
        Control period [s].
    beta : float
        Low-pass factor (:func:`dob_beta`).
    """
    return Fh + beta * (w_old - tau_prev - J * (dth_now - dth_prev) / T - Fh)


@njit(cache=True)
def predict_joint(th, tau, dth, dtau, acc, hist, i, d, J, K, c, s, om, T, Fh):
    """Predicted (θ, τ, θ̇, τ̇) of joint i after the d held drives ``hist[0..d-1, i]`` (module docstring).

    Parameters
    ----------
    th, tau, dth, dtau : float
        The delayed measurement of the joint: θ [rad], τ [N m], θ̇ [rad/s], τ̇ [N m/s].
    acc : float
        Reference link acceleration q̈_d [rad/s²].
    hist : (d, n) float64
        The drives w held since the measurement, oldest first [N m].
    i : int
        Joint index (0-based).
    d : int
        Number of samples to predict.
    J, K : float
        Motor inertia [kg m²] and joint stiffness [N m/rad].
    c, s, om : float
        cos ωT, sin ωT and ω = √(K/J) [rad/s].
    T : float
        Control period [s].
    Fh : float
        Disturbance estimate F̂ [N m].
    """
    q0 = th - tau / K
    dq0 = dth - dtau / K
    de = tau / K
    dde = dtau / K
    off = (J * acc + Fh) / K
    for j in range(d):
        eq = hist[j, i] / K - off
        x = de - eq
        de = eq + x * c + dde * s / om
        dde = -x * om * s + dde * c
    h = d * T
    return (q0 + dq0 * h + 0.5 * acc * h * h + de, K * de, dq0 + acc * h + dde, K * dde)


@njit(cache=True, inline="always")
def predict(seg, n, meas, ref):
    """The predicted measurement (4, n) (a view into ``seg``) from the delayed ``meas`` (4, n).

    Parameters
    ----------
    seg : float64 array
        The predictor segment.
    n : int
        Number of joints.
    meas : (4, n) float64
        The delayed measurement (θ, τ, θ̇, τ̇).
    ref : (5, n) float64
        The reference jets (row 2: q̈_d).
    """
    d = int(seg[0])
    T = seg[1]
    beta = seg[3]
    o = _HDR
    J = seg[o:o + n]
    K = seg[o + n:o + 2 * n]
    c = seg[o + 2 * n:o + 3 * n]
    s = seg[o + 3 * n:o + 4 * n]
    om = seg[o + 4 * n:o + 5 * n]
    o += 5 * n
    hist = seg[o:o + (d + 1) * n].reshape((d + 1, n))  # oldest first: w_{k-d-1} … w_{k-1}
    o += (d + 1) * n
    aux = seg[o:o + 3 * n].reshape((3, n))  # previous delayed τ, θ̇; F̂
    o += 3 * n
    out = seg[o:o + 4 * n].reshape((4, n))
    if seg[2] == 0.0:
        for j in range(d + 1):
            for i in range(n):
                hist[j, i] = meas[1, i] + J[i] * ref[2, i]
        for i in range(n):
            aux[0, i] = meas[1, i]
            aux[1, i] = meas[2, i]
            aux[2, i] = 0.0
        seg[2] = 1.0
    for i in range(n):
        if beta > 0.0:
            aux[2, i] = dob_update(aux[2, i], hist[0, i], aux[0, i], aux[1, i], meas[2, i], J[i], T, beta)
        aux[0, i] = meas[1, i]
        aux[1, i] = meas[2, i]
        a, b, e, f = predict_joint(meas[0, i], meas[1, i], meas[2, i], meas[3, i], ref[2, i], hist[1:], i, d,
                                   J[i], K[i], c[i], s[i], om[i], T, aux[2, i])
        out[0, i] = a
        out[1, i] = b
        out[2, i] = e
        out[3, i] = f
    return out


@njit(cache=True, inline="always")
def record(seg, n, u, tf):
    """Push the drive w = u − τ̂_f of this sample into the history (no-op if d = 0).

    Parameters
    ----------
    seg : float64 array
        The predictor segment.
    n : int
        Number of joints.
    u : (n,) float64
        The command of this sample [N m].
    tf : (n,) float64
        The friction compensation τ̂_f in it [N m].
    """
    d = int(seg[0])
    if d == 0:
        return
    o = _HDR + 5 * n
    hist = seg[o:o + (d + 1) * n].reshape((d + 1, n))
    for j in range(d):
        for i in range(n):
            hist[j, i] = hist[j + 1, i]
    for i in range(n):
        hist[d, i] = u[i] - tf[i]
