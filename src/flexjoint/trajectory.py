r"""C⁴ desired link trajectories with analytic derivatives up to the 4th order.

The cascaded and adaptive controllers differentiate the link reference four times
(SPEC §9), so every shipped trajectory is C⁴ and provides q_d, q̇_d, q̈_d, q_d⁽³⁾, q_d⁽⁴⁾
analytically.  The one documented exception is :func:`step` (paper Fig. 3).

Symbols (SPEC §9)
-----------------
==============  =====================================================  ==========
symbol          meaning                                                unit
==============  =====================================================  ==========
``q_home``      home (rest) configuration, (n,)                        rad
``b(x)``        C⁴ smoothstep 126x⁵ − 420x⁶ + 540x⁷ − 315x⁸ + 70x⁹       –
``a, c, phi``   amplitude, offset, phase of :func:`periodic`, (n,)     rad
``omega``       2π / period                                            rad/s
``r[k]``        k-th time derivative of q_d, k = 0..4                  rad/sᵏ
==============  =====================================================  ==========

Shapes (docs/DESIGN.md): a reference at one instant is ``(5, n)`` with ``r[k]`` the k-th time
derivative; at N instants ``(N, 5, n)``.

Errors: anything that is not a valid C⁴ trajectory raises :class:`TrajectoryError`
(a :class:`ValueError`) with a message that says what is wrong, where, and what would be right.
"""

from __future__ import annotations

import abc
import csv
import math
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any, Callable, Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import make_interp_spline

__all__ = [
    "TrajectoryError",
    "Trajectory",
    "smoothstep",
    "deg",
    "PeriodicTrajectory",
    "PointToPointTrajectory",
    "StepTrajectory",
    "ViaPointSpline",
    "CallableTrajectory",
    "periodic",
    "point_to_point",
    "step",
    "check_c4",
    "get_trajectory",
    "TRAJECTORIES",
]

#: Number of derivative rows in a reference (q_d, q̇_d, q̈_d, q_d⁽³⁾, q_d⁽⁴⁾).
NDERIV = 5

_DERIV_NAMES = ("position", "velocity", "acceleration", "jerk", "snap")
_DERIV_UNITS = ("rad", "rad/s", "rad/s²", "rad/s³", "rad/s⁴")

# Smoothstep b(x) = 126x⁵ − 420x⁶ + 540x⁷ − 315x⁸ + 70x⁹, ascending coefficients.
_SMOOTHSTEP_COEF = np.array([0, 0, 0, 0, 0, 126, -420, 540, -315, 70], dtype=float)


class TrajectoryError(ValueError):
    """Invalid trajectory: not C⁴, bad via-points, wrong shapes, unknown name, bad file."""


def deg(*values: float) -> NDArray[np.float64]:
    """Convert angles from degrees to radians.

    Parameters
    ----------
    *values : float
        Angles [deg].

    Returns
    -------
    ndarray, shape (len(values),)
        Angles [rad].
    """
    return np.deg2rad(np.asarray(values, dtype=float))


# --------------------------------------------------------------------------------------------
# smoothstep
# --------------------------------------------------------------------------------------------
def smoothstep(x: ArrayLike, order: int = 4) -> NDArray[np.float64]:
    """C⁴ smoothstep b(x) = 126x⁵ − 420x⁶ + 540x⁷ − 315x⁸ + 70x⁹ and its derivatives.

    b is 0 for x ≤ 0 and 1 for x ≥ 1; its derivatives 1..4 vanish at both ends, so the
    extended function is C⁴ on the whole real line.

    Parameters
    ----------
    x : array_like
        Normalised time [-], any shape.
    order : int, default 4
        Highest derivative returned, 0 ≤ order ≤ 4.

    Returns
    -------
    ndarray, shape (order + 1, *x.shape)
        Row k is dᵏb/dxᵏ evaluated at ``x``.  Divide row k by Tᵏ for the time derivative of
        b(t/T).

    Raises
    ------
    TrajectoryError
        If ``order`` is outside 0..4 (higher derivatives are not continuous at 0 and 1).
    """
    if not (isinstance(order, (int, np.integer)) and 0 <= order <= 4):
        raise TrajectoryError(f"smoothstep: order must be an integer in 0..4, got {order!r}")
    x = np.asarray(x, dtype=float)
    xc = np.clip(x, 0.0, 1.0)
    inside = (x > 0.0) & (x < 1.0)
    out = np.empty((order + 1,) + x.shape)
    coef = _SMOOTHSTEP_COEF
    for k in range(order + 1):
        # Horner on the k-th derivative polynomial.
        acc = np.zeros_like(xc)
        for c in coef[::-1]:
            acc = acc * xc + c
        out[k] = acc
        coef = np.polynomial.polynomial.polyder(coef)
    # Exact values outside the open interval (the clipped polynomial is 1 ± 1e-15 at x = 1).
    out[0] = np.where(x >= 1.0, 1.0, np.where(x <= 0.0, 0.0, out[0]))
    if order > 0:
        out[1:] = np.where(inside, out[1:], 0.0)
    return out


# --------------------------------------------------------------------------------------------
# base class
# --------------------------------------------------------------------------------------------
class Trajectory(abc.ABC):
    """Desired link trajectory q_d(t) with derivatives up to the 4th order.

    Subclasses are immutable and implement :meth:`_evaluate_many`.

    Attributes
    ----------
    n : int
        Number of joints.
    duration : float
        Recommended run length [s]; may be ``inf``.
    is_c4 : bool
        ``True`` if derivatives 0..4 are continuous (all trajectories except :func:`step`).
    """

    is_c4: bool = True
    n: int
    duration: float

    def evaluate(self, t: float) -> NDArray[np.float64]:
        """Reference at one instant.

        Parameters
        ----------
        t : float
            Time [s].

        Returns
        -------
        ndarray, shape (5, n)
            Row k is the k-th time derivative of q_d [rad/sᵏ].
        """
        return self.evaluate_many(np.array([float(t)]))[0]

    def evaluate_many(self, ts: ArrayLike) -> NDArray[np.float64]:
        """References at many instants (vectorised).

        Parameters
        ----------
        ts : array_like, shape (N,)
            Times [s], any order.

        Returns
        -------
        ndarray, shape (N, 5, n)
            ``out[i, k]`` is the k-th time derivative of q_d at ``ts[i]`` [rad/sᵏ].
        """
        ts = np.asarray(ts, dtype=float)
        if ts.ndim != 1:
            raise TrajectoryError(f"evaluate_many: ts must be 1-D (N,), got shape {ts.shape}")
        return self._evaluate_many(ts)

    @abc.abstractmethod
    def _evaluate_many(self, ts: NDArray[np.float64]) -> NDArray[np.float64]:
        """Evaluate at 1-D float ``ts``; return (N, 5, n)."""

    @abc.abstractmethod
    def describe(self) -> dict[str, Any]:
        """JSON-able parameters for reports.

        Returns
        -------
        dict
            ``kind`` plus the parameters in SI units (angles in rad, times in s); an infinite
            ``duration`` is written as ``None``.
        """

    def __setattr__(self, name: str, value: Any) -> None:
        if getattr(self, "_frozen", False):
            raise AttributeError(f"{type(self).__name__} is immutable; build a new one")
        object.__setattr__(self, name, value)


def fade_in(out: NDArray[np.float64], ts: NDArray[np.float64], ramp: float) -> None:
    """Multiply the jets ``out`` (N, 5, n) of a curve s(t) by the C⁴ smoothstep b(t/ramp), in place.

    b = 0 for t ≤ 0, b = 1 for t ≥ ramp; in between the Leibniz rule
    (b s)⁽ᵏ⁾ = Σⱼ C(k, j) b⁽ʲ⁾ s⁽ᵏ⁻ʲ⁾ = T @ s with T[k, m] = C(k, m) b⁽ᵏ⁻ᵐ⁾.
    """
    x = ts / ramp
    out[x <= 0.0] = 0.0
    r = np.flatnonzero((x > 0.0) & (x < 1.0))
    if r.size:
        B = smoothstep(x[r])  # (5, M), w.r.t. x
        B *= (1.0 / ramp) ** np.arange(NDERIV)[:, None]  # w.r.t. t
        T = np.zeros((r.size, NDERIV, NDERIV))
        for k in range(NDERIV):
            for m in range(k + 1):
                T[:, k, m] = math.comb(k, m) * B[k - m]
        out[r] = T @ out[r]


def _json_duration(d: float) -> float | None:
    return None if math.isinf(d) else float(d)


def _vec(name: str, value: ArrayLike, n: int | None = None) -> NDArray[np.float64]:
    """Validated read-only 1-D float array (optionally of length n)."""
    try:
        arr = np.array(value, dtype=float).reshape(-1) if np.ndim(value) <= 1 else None
    except (TypeError, ValueError) as exc:
        raise TrajectoryError(f"{name} must be a 1-D array of numbers: {exc}") from None
    if arr is None:
        raise TrajectoryError(f"{name} must be 1-D, got shape {np.shape(value)}")
    if n is not None and arr.shape != (n,):
        raise TrajectoryError(f"{name} must have length n = {n}, got length {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise TrajectoryError(f"{name} contains NaN or inf: {arr.tolist()}")
    arr.flags.writeable = False
    return arr


def _positive(name: str, value: float, allow_inf: bool = False) -> float:
    v = float(value)
    if math.isnan(v) or v <= 0.0 or (math.isinf(v) and not allow_inf):
        rng = "> 0 (inf allowed)" if allow_inf else "finite and > 0"
        raise TrajectoryError(f"{name} must be {rng}, got {value!r}")
    return v


# --------------------------------------------------------------------------------------------
# shipped trajectories
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class PeriodicTrajectory(Trajectory):
    """q_d(t) = q_home + b(t/ramp)·(c + a ⊙ sin(ωt + φ)), ω = 2π/period (paper Fig. 4a).

    Build with :func:`periodic`.  Derivatives by the Leibniz rule
    q_d⁽ᵏ⁾ = Σⱼ C(k, j)·b⁽ʲ⁾(t/ramp)/rampʲ · s⁽ᵏ⁻ʲ⁾(t), s = c + a ⊙ sin(ωt + φ).

    Parameters
    ----------
    q_home, a, c, phi : ndarray, shape (n,)
        Home [rad], amplitude [rad], offset [rad], phase [rad].
    period : float
        Period of the sinusoid [s].
    ramp : float
        Length of the smoothstep fade-in [s]; q_d = q_home for t ≤ 0.
    duration : float
        Recommended run length [s].
    """

    q_home: NDArray[np.float64]
    a: NDArray[np.float64]
    c: NDArray[np.float64]
    phi: NDArray[np.float64]
    period: float
    ramp: float
    duration: float

    @property
    def n(self) -> int:  # type: ignore[override]
        """Number of joints."""
        return self.q_home.size

    def _evaluate_many(self, ts: NDArray[np.float64]) -> NDArray[np.float64]:
        w = 2.0 * np.pi / self.period
        n = self.n
        # s⁽ᵏ⁾ = a ωᵏ sin(ωt + φ + kπ/2) = sin(ωt)·a ωᵏ cos(φ + kπ/2) + cos(ωt)·a ωᵏ sin(φ + kπ/2)
        # (+ c for k = 0): one (N, 3) @ (3, 5n) product writes the contiguous output at once.
        k = np.arange(NDERIV)[:, None]
        amp = self.a * w**k  # (5, n)
        W = np.zeros((3, NDERIV, n))
        W[0] = amp * np.cos(self.phi + k * np.pi / 2)
        W[1] = amp * np.sin(self.phi + k * np.pi / 2)
        W[2, 0] = self.c
        wt = w * ts
        basis = np.stack([np.sin(wt), np.cos(wt), np.ones_like(ts)], axis=1)  # (N, 3)
        # einsum, not BLAS: a K = 3 product is memory-bound and BLAS threads only add overhead.
        out = np.einsum("Np,pq->Nq", basis, W.reshape(3, -1)).reshape(ts.size, NDERIV, n)
        # Here out = s⁽ᵏ⁾ = q_d⁽ᵏ⁾ − q_home for t ≥ ramp (b = 1, b⁽ʲ⁾ = 0).
        fade_in(out, ts, self.ramp)
        out[:, 0] += self.q_home
        return out

    def describe(self) -> dict[str, Any]:
        """JSON-able parameters (rad, s); see :meth:`Trajectory.describe`."""
        return {
            "kind": "periodic",
            "q_home": self.q_home.tolist(),
            "a": self.a.tolist(),
            "c": self.c.tolist(),
            "phi": self.phi.tolist(),
            "period": self.period,
            "ramp": self.ramp,
            "duration": _json_duration(self.duration),
        }


@dataclass(frozen=True, eq=False)
class PointToPointTrajectory(Trajectory):
    """q_d(t) = q_home + delta·b((t − t_start)/t_move) (paper Fig. 4b).

    Build with :func:`point_to_point`.

    Parameters
    ----------
    q_home, delta : ndarray, shape (n,)
        Start configuration and displacement [rad].
    t_start : float
        Start of the motion [s].
    t_move : float
        Length of the motion [s].
    duration : float
        Recommended run length [s].
    """

    q_home: NDArray[np.float64]
    delta: NDArray[np.float64]
    t_start: float
    t_move: float
    duration: float

    @property
    def n(self) -> int:  # type: ignore[override]
        """Number of joints."""
        return self.q_home.size

    def _evaluate_many(self, ts: NDArray[np.float64]) -> NDArray[np.float64]:
        B = smoothstep((ts - self.t_start) / self.t_move)  # (5, N)
        B *= (1.0 / self.t_move) ** np.arange(NDERIV)[:, None]
        out = B.T[:, :, None] * self.delta  # (N, 5, n)
        out[:, 0] += self.q_home
        return out

    def describe(self) -> dict[str, Any]:
        """JSON-able parameters (rad, s); see :meth:`Trajectory.describe`."""
        return {
            "kind": "point_to_point",
            "q_home": self.q_home.tolist(),
            "delta": self.delta.tolist(),
            "t_start": self.t_start,
            "t_move": self.t_move,
            "duration": _json_duration(self.duration),
        }


@dataclass(frozen=True, eq=False)
class StepTrajectory(Trajectory):
    """Set-point step of one joint at ``t_step`` (paper Fig. 3); derivatives are zero.

    The one documented exception to C⁴ (``is_c4 = False``): it tests the regulation response,
    and the controllers see a constant set-point on both sides of the step.  At ``t == t_step``
    the new set-point applies.  Build with :func:`step`.

    Parameters
    ----------
    q_home : ndarray, shape (n,)
        Set-point before the step [rad].
    joint : int
        0-based joint index (the paper's "joint 1" is ``joint=0``).
    amplitude : float
        Step height [rad].
    t_step : float
        Time of the step [s].
    duration : float
        Recommended run length [s].
    """

    q_home: NDArray[np.float64]
    joint: int
    amplitude: float
    t_step: float
    duration: float
    is_c4 = False  # not a dataclass field (no annotation)

    @property
    def n(self) -> int:  # type: ignore[override]
        """Number of joints."""
        return self.q_home.size

    def _evaluate_many(self, ts: NDArray[np.float64]) -> NDArray[np.float64]:
        out = np.zeros((ts.size, NDERIV, self.n))
        out[:, 0] = self.q_home
        out[:, 0, self.joint] += np.where(ts >= self.t_step, self.amplitude, 0.0)
        return out

    def describe(self) -> dict[str, Any]:
        """JSON-able parameters (rad, s); see :meth:`Trajectory.describe`."""
        return {
            "kind": "step",
            "q_home": self.q_home.tolist(),
            "joint": self.joint,
            "amplitude": self.amplitude,
            "t_step": self.t_step,
            "duration": _json_duration(self.duration),
            "c4": False,
        }


def periodic(
    q_home: ArrayLike,
    a: ArrayLike | None = None,
    c: ArrayLike | None = None,
    phi: ArrayLike | None = None,
    period: float = 10.0,
    ramp: float = 3.0,
    duration: float = 40.0,
) -> PeriodicTrajectory:
    """Periodic trajectory of paper Fig. 4a, faded in by the C⁴ smoothstep.

    q_d(t) = q_home + b(t/ramp)·(c + a ⊙ sin(ωt + φ)), ω = 2π/period.

    Parameters
    ----------
    q_home : array_like, shape (n,)
        Home configuration [rad].
    a : array_like, shape (n,), optional
        Amplitude [rad]; default (10°, 25°, 25°) (n = 3 only).
    c : array_like, shape (n,), optional
        Offset [rad]; default (0°, −5°, −5°) (n = 3 only).
    phi : array_like, shape (n,), optional
        Phase [rad]; default (0, 0, π/3) (n = 3 only).
    period : float, default 10.0
        Period [s].
    ramp : float, default 3.0
        Fade-in length [s]; C⁴ blend at t = 0 and t = ramp.
    duration : float, default 40.0
        Recommended run length [s] (80 s for paper Fig. 7).

    Returns
    -------
    PeriodicTrajectory

    Raises
    ------
    TrajectoryError
        On n ≠ 3 with a default left in place, wrong lengths, NaN, non-positive times.
    """
    q_home = _vec("periodic: q_home", q_home)
    n = q_home.size
    defaults = {"a": deg(10, 25, 25), "c": deg(0, -5, -5), "phi": np.array([0, 0, np.pi / 3])}
    given = {"a": a, "c": c, "phi": phi}
    vals = {}
    for key, val in given.items():
        if val is None:
            if n != 3:
                missing = [k for k, v in given.items() if v is None]
                raise TrajectoryError(
                    f"periodic: the default {', '.join(missing)} are the paper's values for "
                    f"n = 3 joints, but q_home has n = {n}; pass a, c and phi of length {n} [rad]"
                )
            val = defaults[key]
        vals[key] = _vec(f"periodic: {key}", val, n)
    return PeriodicTrajectory(
        q_home,
        vals["a"],
        vals["c"],
        vals["phi"],
        _positive("periodic: period", period),
        _positive("periodic: ramp", ramp),
        _positive("periodic: duration", duration, allow_inf=True),
    )


def point_to_point(
    q_home: ArrayLike,
    delta: ArrayLike | None = None,
    t_start: float = 0.5,
    t_move: float = 2.5,
    duration: float = 15.0,
) -> PointToPointTrajectory:
    """Point-to-point motion of paper Fig. 4b: q_d = q_home + delta·b((t − t_start)/t_move).

    Parameters
    ----------
    q_home : array_like, shape (n,)
        Start configuration [rad].
    delta : array_like, shape (n,), optional
        Displacement [rad]; default (0°, 30°, 30°) (n = 3 only).
    t_start : float, default 0.5
        Start of the motion [s] (finite, may be negative).
    t_move : float, default 2.5
        Length of the motion [s].
    duration : float, default 15.0
        Recommended run length [s].

    Returns
    -------
    PointToPointTrajectory

    Raises
    ------
    TrajectoryError
        On n ≠ 3 without ``delta``, wrong lengths, NaN, non-positive ``t_move``.
    """
    q_home = _vec("point_to_point: q_home", q_home)
    n = q_home.size
    if delta is None:
        if n != 3:
            raise TrajectoryError(
                f"point_to_point: the default delta (0°, 30°, 30°) is for n = 3 joints, but "
                f"q_home has n = {n}; pass delta of length {n} [rad]"
            )
        delta = deg(0, 30, 30)
    if not math.isfinite(float(t_start)):
        raise TrajectoryError(f"point_to_point: t_start must be finite, got {t_start!r}")
    return PointToPointTrajectory(
        q_home,
        _vec("point_to_point: delta", delta, n),
        float(t_start),
        _positive("point_to_point: t_move", t_move),
        _positive("point_to_point: duration", duration, allow_inf=True),
    )


def step(
    q_home: ArrayLike,
    joint: int = 0,
    amplitude: float = float(np.deg2rad(2.0)),
    t_step: float = 4.0,
    duration: float = 5.0,
) -> StepTrajectory:
    """Set-point step of paper Fig. 3 (not C⁴ — the documented exception).

    Parameters
    ----------
    q_home : array_like, shape (n,)
        Set-point before the step [rad].
    joint : int, default 0
        0-based index of the stepped joint (paper: joint 1).
    amplitude : float, default deg(2)
        Step height [rad].
    t_step : float, default 4.0
        Time of the step [s].
    duration : float, default 5.0
        Recommended run length [s].

    Returns
    -------
    StepTrajectory
    """
    q_home = _vec("step: q_home", q_home)
    if not isinstance(joint, (int, np.integer)) or not 0 <= joint < q_home.size:
        raise TrajectoryError(
            f"step: joint must be an integer index in 0..{q_home.size - 1}, got {joint!r}"
        )
    amp, ts_ = float(amplitude), float(t_step)
    if not (math.isfinite(amp) and math.isfinite(ts_)):
        raise TrajectoryError(f"step: amplitude and t_step must be finite, got {amplitude}, {t_step}")
    return StepTrajectory(
        q_home, int(joint), amp, ts_, _positive("step: duration", duration, allow_inf=True)
    )


# --------------------------------------------------------------------------------------------
# via-point spline
# --------------------------------------------------------------------------------------------
class ViaPointSpline(Trajectory):
    """C⁴ interpolating spline through via-points, held constant outside [t₀, t_m].

    A degree-9 B-spline (scipy ``make_interp_spline(k=9)``) with knots at the via-points and
    the 4 + 4 boundary conditions q̇ = q̈ = q⁽³⁾ = q⁽⁴⁾ = 0 at both ends.  Degree 9 is the lowest
    odd degree whose interpolation problem leaves exactly 4 free conditions per end, which are
    needed so that holding the end points (all derivatives zero outside [t₀, t_m]) keeps the
    whole trajectory C⁴; inside, the spline is C⁸.  Two via-points give exactly the smoothstep
    b((t − t₀)/(t₁ − t₀)).  For speed the spline is stored per interval as a polynomial in the
    normalised time u ∈ [0, 1] and all five derivative rows are one matrix product.

    Parameters
    ----------
    times : array_like, shape (m,)
        Via-point times [s], strictly increasing, m ≥ 2.
    points : array_like, shape (m, n) (or (m,) for n = 1)
        Via-point configurations [rad].
    duration : float, optional
        Recommended run length [s]; default ``times[-1]``.

    Raises
    ------
    TrajectoryError
        Too few via-points, non-increasing times, NaN/inf, wrong shapes, or an ill-conditioned
        interpolation (extremely uneven spacing).

    Notes
    -----
    High-degree interpolation overshoots between via-points that are unevenly spaced; check
    ``evaluate_many`` against joint limits for user input.
    """

    #: Spline degree.
    degree = 9
    #: Minimum number of via-points for the degree with 4 clamped derivatives per end.
    min_points = 2

    def __init__(self, times: ArrayLike, points: ArrayLike, duration: float | None = None):
        try:
            t = np.array(times, dtype=float)
            p = np.array(points, dtype=float)
        except (TypeError, ValueError) as exc:
            raise TrajectoryError(f"ViaPointSpline: times and points must be numeric: {exc}") from None
        if t.ndim != 1:
            raise TrajectoryError(f"ViaPointSpline: times must be 1-D (m,), got shape {t.shape}")
        if p.ndim == 1:
            p = p[:, None]
        if p.ndim != 2 or p.shape[0] != t.size:
            raise TrajectoryError(
                f"ViaPointSpline: points must have shape (m, n) with m = len(times) = {t.size}, "
                f"got shape {np.shape(points)}"
            )
        if p.shape[1] == 0:
            raise TrajectoryError("ViaPointSpline: points have n = 0 joints")
        if t.size < self.min_points:
            raise TrajectoryError(
                f"ViaPointSpline: too few via-points: got {t.size}, a degree-{self.degree} spline "
                f"clamped to zero derivatives 1..4 at both ends needs at least {self.min_points}"
            )
        bad_t = ~np.isfinite(t)
        if bad_t.any():
            raise TrajectoryError(
                f"ViaPointSpline: times contain NaN or inf at index {np.flatnonzero(bad_t).tolist()}"
            )
        bad_p = ~np.isfinite(p).all(axis=1)
        if bad_p.any():
            raise TrajectoryError(
                f"ViaPointSpline: points contain NaN or inf at via-point index "
                f"{np.flatnonzero(bad_p).tolist()}"
            )
        dt = np.diff(t)
        if np.any(dt <= 0):
            i = int(np.flatnonzero(dt <= 0)[0])
            raise TrajectoryError(
                f"ViaPointSpline: times must be strictly increasing, but times[{i + 1}] = "
                f"{t[i + 1]} s is not greater than times[{i}] = {t[i]} s"
            )
        n = p.shape[1]
        zero = np.zeros(n)
        bc = [(k, zero) for k in range(1, 5)]
        spl = make_interp_spline(t, p, k=self.degree, bc_type=(bc, bc))
        resid = np.max(np.abs(spl(t) - p))
        scale = max(1.0, float(np.max(np.abs(p))))
        if not np.isfinite(resid) or resid > 1e-8 * scale:
            raise TrajectoryError(
                f"ViaPointSpline: the interpolation is ill-conditioned (residual {resid:.2e} rad at "
                f"the via-points); the via-point spacing is too uneven (min {dt.min():.3g} s, "
                f"max {dt.max():.3g} s) — resample the via-points more evenly"
            )
        t.flags.writeable = False
        p.flags.writeable = False
        # Piecewise-polynomial form for fast evaluation: on interval i of length L_i, with
        # u = (t − t_i)/L_i ∈ [0, 1], q⁽ᵏ⁾(t) = Σ_p M[i, p, k] uᵖ (scaled, well-conditioned).
        deriv = [spl] + [spl.derivative(k) for k in range(1, self.degree + 1)]
        L = dt
        taylor = np.array([deriv[e](t[:-1]) / math.factorial(e) for e in range(self.degree + 1)])
        cu = taylor * (L[None, :, None] ** np.arange(self.degree + 1)[:, None, None])  # (10, m-1, n)
        M = np.zeros((t.size - 1, self.degree + 1, NDERIV, n))
        for k in range(NDERIV):
            for e in range(k, self.degree + 1):
                # d^k/dt^k of u^e = e!/(e−k)! u^(e−k) / L^k
                M[:, e - k, k] = math.perm(e, k) * cu[e] / L[:, None] ** k
        M.flags.writeable = False
        self._M = M
        self.times = t
        self.points = p
        self.n = n
        self.duration = float(t[-1]) if duration is None else _positive(
            "ViaPointSpline: duration", duration, allow_inf=True
        )
        self._frozen = True

    def _evaluate_many(self, ts: NDArray[np.float64]) -> NDArray[np.float64]:
        t, M = self.times, self._M
        nint, deg1 = M.shape[0], M.shape[1]
        out = np.zeros((ts.size, NDERIV, self.n))
        before, after = ts <= t[0], ts >= t[-1]
        out[before, 0] = self.points[0]
        out[after, 0] = self.points[-1]
        inside = np.flatnonzero(~(before | after))
        if inside.size:
            tin = ts[inside]
            idx = np.clip(np.searchsorted(t, tin, side="right") - 1, 0, nint - 1)
            order = np.argsort(idx, kind="stable")
            bounds = np.searchsorted(idx[order], np.arange(nint + 1))
            for i in range(nint):
                sel = order[bounds[i] : bounds[i + 1]]
                if sel.size == 0:
                    continue
                u = (tin[sel] - t[i]) / (t[i + 1] - t[i])
                U = u[:, None] ** np.arange(deg1)  # (N_i, 10)
                out[inside[sel]] = np.einsum("Np,pq->Nq", U, M[i].reshape(deg1, -1)).reshape(
                    -1, NDERIV, self.n
                )
        return out

    def describe(self) -> dict[str, Any]:
        """JSON-able parameters (rad, s); see :meth:`Trajectory.describe`."""
        return {
            "kind": "via_point_spline",
            "degree": self.degree,
            "times": self.times.tolist(),
            "points": self.points.tolist(),
            "duration": _json_duration(self.duration),
        }

    @classmethod
    def from_file(
        cls, path: str | Path, angle_unit: str = "rad", duration: float | None = None
    ) -> "ViaPointSpline":
        """Read via-points from a CSV file.

        Format: a header ``t, q1, ..., qn`` then one via-point per line.  Blank lines and lines
        starting with ``#`` are ignored.  The time column is ``t`` or ``t_s`` [s].  A joint
        column whose name ends in ``_deg`` is in degrees, ``_rad`` in radians; columns without
        a suffix use ``angle_unit``.  Example::

            t, q1_deg, q2_deg
            0.0, 0, 0
            2.0, 10, -20

        Parameters
        ----------
        path : str or Path
            CSV file.
        angle_unit : {"rad", "deg"}, default "rad"
            Unit of joint columns without a ``_deg``/``_rad`` suffix.
        duration : float, optional
            Recommended run length [s]; default: the last time.

        Returns
        -------
        ViaPointSpline

        Raises
        ------
        TrajectoryError
            With ``<path>:<line>:`` and the reason (unreadable file, bad header, wrong number of
            fields, non-numeric value, non-increasing time, too few via-points).
        """
        path = Path(path)
        if angle_unit not in ("rad", "deg"):
            raise TrajectoryError(f"{path}: angle_unit must be 'rad' or 'deg', got {angle_unit!r}")
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise TrajectoryError(f"{path}: cannot read via-point file: {exc.strerror}") from None
        header: list[str] | None = None
        header_line = 0
        rows: list[list[float]] = []
        lines: list[int] = []
        for lineno, fields in enumerate(csv.reader(text.splitlines()), start=1):
            fields = [f.strip() for f in fields]
            if not fields or all(f == "" for f in fields) or fields[0].startswith("#"):
                continue
            if header is None:
                header, header_line = fields, lineno
                if header[0].lower() not in ("t", "t_s"):
                    raise TrajectoryError(
                        f"{path}:{lineno}: the first header column must be 't' (time in s), "
                        f"got {header[0]!r}; expected a header like 't, q1, q2, ...'"
                    )
                if len(header) < 2:
                    raise TrajectoryError(f"{path}:{lineno}: header has no joint columns")
                continue
            if len(fields) != len(header):
                raise TrajectoryError(
                    f"{path}:{lineno}: expected {len(header)} fields as in the header "
                    f"(line {header_line}), got {len(fields)}"
                )
            try:
                vals = [float(f) for f in fields]
            except ValueError:
                bad = next(f for f in fields if not _is_float(f))
                raise TrajectoryError(f"{path}:{lineno}: not a number: {bad!r}") from None
            if not all(math.isfinite(v) for v in vals):
                raise TrajectoryError(f"{path}:{lineno}: NaN or inf value")
            if rows and vals[0] <= rows[-1][0]:
                raise TrajectoryError(
                    f"{path}:{lineno}: time {vals[0]} s is not greater than the previous time "
                    f"{rows[-1][0]} s (line {lines[-1]}); times must be strictly increasing"
                )
            rows.append(vals)
            lines.append(lineno)
        if header is None:
            raise TrajectoryError(f"{path}: empty via-point file (expected a header 't, q1, ...')")
        if len(rows) < cls.min_points:
            raise TrajectoryError(
                f"{path}: too few via-points: got {len(rows)}, need at least {cls.min_points}"
            )
        data = np.array(rows)
        factors = np.array(
            [
                np.pi / 180.0
                if name.lower().endswith("_deg")
                or (not name.lower().endswith("_rad") and angle_unit == "deg")
                else 1.0
                for name in header[1:]
            ]
        )
        try:
            return cls(data[:, 0], data[:, 1:] * factors, duration)
        except TrajectoryError as exc:
            raise TrajectoryError(f"{path}: {exc}") from None


def _is_float(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


# --------------------------------------------------------------------------------------------
# user callables
# --------------------------------------------------------------------------------------------
# 9-point central stencil, offsets −4..4; row d of _FD_W holds the weights of derivative d
# (truncation order 8, 6, 6, 4 for d = 1..4).
_FD_OFFSETS = np.arange(-4, 5, dtype=float)


def _fd_weights(offsets: NDArray[np.float64], max_d: int) -> NDArray[np.float64]:
    """Finite-difference weights w[d, j] with f⁽ᵈ⁾(t) ≈ Σⱼ w[d, j] f(t + offsets[j] h) / hᵈ."""
    m = offsets.size
    V = np.vander(offsets, m, increasing=True).T  # V[p, j] = offsets[j]^p
    rhs = np.zeros((m, max_d + 1))
    for d in range(max_d + 1):
        rhs[d, d] = math.factorial(d)
    return np.linalg.solve(V, rhs).T


_FD_W = _fd_weights(_FD_OFFSETS, NDERIV - 1)


class CallableTrajectory(Trajectory):
    """Trajectory from a user function returning the reference and its derivatives.

    The function is checked by :func:`check_c4` on construction (continuity of derivatives
    0..4 and consistency: row k+1 must be the time derivative of row k).

    Parameters
    ----------
    f : callable
        ``f(t: float) -> array (5, n)`` [rad/sᵏ]; with ``vectorized=True``
        ``f(ts: ndarray (N,)) -> array (N, 5, n)``.
    n : int
        Number of joints.
    duration : float
        Recommended run length [s] (may be ``inf``).
    vectorized : bool, default False
        Whether ``f`` accepts an array of times.  A scalar ``f`` is called once per sample by
        :meth:`evaluate_many` (≈ 1 µs·N of Python overhead plus the cost of ``f``).
    check : bool, default True
        Run :func:`check_c4` on ``check_span``.
    check_span : (float, float), optional
        Interval [s] checked; default ``(0, duration)``, or ``(0, 10)`` for infinite duration.
    check_samples : int, default 2001
        Grid size of the check; it must resolve the fastest feature of the trajectory.
    description : dict, optional
        Extra JSON-able entries for :meth:`describe`.

    Raises
    ------
    TrajectoryError
        If ``f`` returns the wrong shape, non-finite values, or is not C⁴.
    """

    def __init__(
        self,
        f: Callable[..., ArrayLike],
        n: int,
        duration: float,
        *,
        vectorized: bool = False,
        check: bool = True,
        check_span: tuple[float, float] | None = None,
        check_samples: int = 2001,
        description: Mapping[str, Any] | None = None,
    ):
        if not callable(f):
            raise TrajectoryError(f"CallableTrajectory: f must be callable, got {type(f).__name__}")
        if not isinstance(n, (int, np.integer)) or n < 1:
            raise TrajectoryError(f"CallableTrajectory: n must be a positive integer, got {n!r}")
        self._f = f
        self._vectorized = bool(vectorized)
        self.n = int(n)
        self.duration = _positive("CallableTrajectory: duration", duration, allow_inf=True)
        self._description = dict(description or {})
        if check_span is None:
            check_span = (0.0, self.duration if math.isfinite(self.duration) else 10.0)
        self._frozen = True
        # Shape check with a clear message before the full check.
        self.evaluate_many(np.array([float(check_span[0])]))
        if check:
            check_c4(self, check_span[0], check_span[1], samples=check_samples)

    def _evaluate_many(self, ts: NDArray[np.float64]) -> NDArray[np.float64]:
        if self._vectorized:
            out = np.asarray(self._f(ts), dtype=float)
            expected = (ts.size, NDERIV, self.n)
        else:
            out = np.empty((ts.size, NDERIV, self.n))
            for i, t in enumerate(ts):
                r = np.asarray(self._f(float(t)), dtype=float)
                if r.shape != (NDERIV, self.n):
                    raise TrajectoryError(
                        f"CallableTrajectory: f({float(t)}) returned shape {r.shape}, expected "
                        f"(5, n) = (5, {self.n}) (rows: q_d and its derivatives 1..4)"
                    )
                out[i] = r
            expected = out.shape
        if out.shape != expected:
            raise TrajectoryError(
                f"CallableTrajectory: vectorized f returned shape {out.shape} for {ts.size} "
                f"times, expected {expected}"
            )
        return out

    def describe(self) -> dict[str, Any]:
        """JSON-able parameters; see :meth:`Trajectory.describe`."""
        d = {
            "kind": "callable",
            "function": getattr(self._f, "__qualname__", repr(self._f)),
            "n": self.n,
            "duration": _json_duration(self.duration),
        }
        d.update(self._description)
        return d

    @classmethod
    def from_position(
        cls,
        f: Callable[..., ArrayLike],
        n: int,
        duration: float,
        h: float = 0.01,
        *,
        vectorized: bool = False,
        check: bool = True,
        check_span: tuple[float, float] | None = None,
        check_samples: int = 2001,
    ) -> "CallableTrajectory":
        """Trajectory from a position function; derivatives by finite differences.

        Derivatives 1..4 are 9-point central differences with step ``h`` (offsets −4h..4h),
        which have truncation orders 8, 6, 6, 4 for derivatives 1, 2, 3, 4.  The error of
        derivative k is about ``C_k·h^p·|q⁽ᵏ⁺ᵖ⁾| + 2e-16·|q|·W_k/hᵏ`` (truncation + round-off,
        W = 2.1, 6.5, 7.5, 34).  Measured for q = sin(2πt/T) with the default h = 0.01 s, the
        error of q⁽⁴⁾ relative to its amplitude is 2e-8 at T = 0.5 s, 1e-9 at T = 1 s and 7e-6
        at T = 10 s (round-off, ≈ 1e-7 rad/s⁴ absolute); derivatives 1..3 are more accurate.
        Pick h ≈ T_min/100 for the shortest time scale T_min of
        the motion.  Row 0 is ``f(t)`` itself.

        Besides :func:`check_c4`, the construction checks that the finite differences
        converge (step h, h/2, h/4): a jump in a derivative ≤ 4 of ``f`` makes the estimate of
        that derivative stop converging, and ``f`` is refused with the time and the order.

        Parameters
        ----------
        f : callable
            ``f(t: float) -> array (n,)`` [rad]; with ``vectorized=True``
            ``f(ts: ndarray (N,)) -> array (N, n)``.
        n : int
            Number of joints.
        duration : float
            Recommended run length [s].
        h : float, default 0.01
            Finite-difference step [s].
        vectorized, check, check_span, check_samples
            As for :class:`CallableTrajectory`.

        Returns
        -------
        CallableTrajectory

        Raises
        ------
        TrajectoryError
            Wrong shape, non-finite values, or ``f`` not C⁴.
        """
        h = _positive("CallableTrajectory.from_position: h", h)
        if not isinstance(n, (int, np.integer)) or n < 1:
            raise TrajectoryError(f"CallableTrajectory: n must be a positive integer, got {n!r}")
        n = int(n)

        def position(ts: NDArray[np.float64]) -> NDArray[np.float64]:
            if vectorized:
                q = np.asarray(f(ts), dtype=float)
            else:
                q = np.array([np.asarray(f(float(t)), dtype=float) for t in ts])
            if q.shape != (ts.size, n):
                raise TrajectoryError(
                    f"CallableTrajectory.from_position: f returned shape "
                    f"{q.shape[1:] if not vectorized else q.shape}, expected "
                    f"{(n,) if not vectorized else (ts.size, n)}"
                )
            return q

        def fd(ts: NDArray[np.float64], step: float = h) -> NDArray[np.float64]:
            grid = (ts[:, None] + _FD_OFFSETS * step).reshape(-1)
            q = position(grid).reshape(ts.size, _FD_OFFSETS.size, n)
            out = np.einsum("dj,Njn->Ndn", _FD_W, q)
            out /= (step ** np.arange(NDERIV))[:, None]
            out[:, 0] = q[:, 4]  # exact position, not the (identical) stencil sum
            return out

        traj = cls(
            fd,
            n,
            duration,
            vectorized=True,
            check=False,
            description={
                "kind": "callable_fd",
                "function": getattr(f, "__qualname__", repr(f)),
                "h": h,
                "stencil": "9-point central",
            },
        )
        if check:
            if check_span is None:
                check_span = (0.0, traj.duration if math.isfinite(traj.duration) else 10.0)
            _check_fd_convergence(fd, n, h, check_span[0], check_span[1])
            check_c4(traj, check_span[0], check_span[1], samples=check_samples)
        return traj


def _check_fd_convergence(
    fd: Callable[[NDArray[np.float64], float], NDArray[np.float64]],
    n: int,
    h: float,
    t0: float,
    t1: float,
) -> None:
    """Refuse a position function whose finite-difference derivatives do not converge.

    For a C⁴ function the estimates at steps h, h/2, h/4 agree to truncation + round-off.
    Near a jump of size J in derivative j, the estimate of derivative j is a step smeared over
    ≈ 8h, so |D_j(h) − D_j(h/2)| ≈ |D_j(h/2) − D_j(h/4)| ≈ O(J) does not shrink with h
    (derivative j − 1 shrinks ∝ h, a smooth function ∝ h⁴ or faster).
    """
    # Grid resolving the finest stencil (width 2h) with ~16 points per h.
    span = t1 - t0
    m = int(min(max(span / (h / 16.0), 64), 200_000))
    ts = np.linspace(t0, t1, m + 1)
    D = [fd(ts, h / 2**i) for i in range(3)]  # each (N, 5, n)
    q_scale = np.max(np.abs(D[0][:, 0]), axis=0) + 1e-300  # (n,)
    wsum = np.abs(_FD_W).sum(axis=1)
    for k in range(1, NDERIV):
        scale = np.max(np.abs(D[2][:, k]), axis=0)  # (n,)
        e1 = np.abs(D[0][:, k] - D[1][:, k])  # (N, n)
        e2 = np.abs(D[1][:, k] - D[2][:, k])
        m1, m2 = e1.max(axis=0), e2.max(axis=0)
        # Round-off floor of the finest estimate, and a relative floor.
        floor = 1e3 * np.finfo(float).eps * q_scale * wsum[k] / (h / 4.0) ** k
        floor = np.maximum(floor, 1e-6 * scale)
        bad = (m2 > floor) & (m2 > 0.7 * m1)
        if bad.any():
            j = int(np.flatnonzero(bad)[np.argmax((m2 / np.maximum(scale, 1e-300))[bad])])
            i = int(np.argmax(e2[:, j]))
            raise TrajectoryError(
                f"trajectory is not C⁴: the {_DERIV_NAMES[k]} (derivative {k}) of joint {j} of "
                f"the position function does not converge under finite differences near "
                f"t ≈ {ts[i]:.6g} s (the {_DERIV_NAMES[k]} jumps there, by about "
                f"{m2[j]:.3g} {_DERIV_UNITS[k]}); the controllers need q_d … q_d⁽⁴⁾ continuous — "
                f"smooth the corner (e.g. with flexjoint.trajectory.smoothstep) or use "
                f"ViaPointSpline"
            )


# --------------------------------------------------------------------------------------------
# C⁴ check
# --------------------------------------------------------------------------------------------
def check_c4(
    traj: Trajectory,
    t0: float,
    t1: float,
    *,
    samples: int = 2001,
    rtol: float = 1e-6,
    consistency: bool = True,
    candidates: int = 3,
) -> None:
    """Numerically check that derivatives 0..4 of a trajectory are continuous on [t0, t1].

    Jump detection: on a grid of ``samples`` points, the increments of each derivative row are
    scanned for isolated spikes; each of the ``candidates`` largest spikes per derivative is
    zoomed into (7 levels of 16× refinement, down to ≈ 1e-10 × the grid step).  The increment
    of a continuous function shrinks with the interval; a jump does not.  A jump is reported if
    it exceeds ``rtol`` times the derivative's range and survives the zoom.  With
    ``consistency``, row k+1 must also integrate to row k (cumulative trapezoid, confirmed on
    a fine local grid), which catches user functions whose derivative rows do not match.

    A jump exactly at ``t0`` or ``t1`` cannot be seen (no left/right side): put the points to
    check inside the interval.  Features shorter than the grid step may be missed.

    Parameters
    ----------
    traj : Trajectory
        Trajectory to check.
    t0, t1 : float
        Interval [s], t0 < t1.
    samples : int, default 2001
        Grid size.
    rtol : float, default 1e-6
        Smallest reported jump relative to the derivative's maximum magnitude on the grid.
    consistency : bool, default True
        Also check that row k+1 is the time derivative of row k.
    candidates : int, default 3
        Spikes zoomed into per derivative.

    Raises
    ------
    TrajectoryError
        Non-finite values, a jump (with the time, derivative order, joint and size), or
        inconsistent derivative rows.
    """
    t0, t1 = float(t0), float(t1)
    if not (math.isfinite(t0) and math.isfinite(t1) and t1 > t0):
        raise TrajectoryError(f"check_c4: need finite t0 < t1, got [{t0}, {t1}]")
    if samples < 5:
        raise TrajectoryError(f"check_c4: samples must be ≥ 5, got {samples}")
    ts = np.linspace(t0, t1, int(samples))
    R = traj.evaluate_many(ts)
    if R.shape != (ts.size, NDERIV, traj.n):
        raise TrajectoryError(
            f"check_c4: evaluate_many returned shape {R.shape}, expected {(ts.size, NDERIV, traj.n)}"
        )
    finite = np.isfinite(R)
    if not finite.all():
        i, k, j = np.argwhere(~finite)[0]
        raise TrajectoryError(
            f"trajectory has a non-finite {_DERIV_NAMES[k]} (derivative {k}) of joint {j} at "
            f"t = {ts[i]:.6g} s"
        )
    scale = np.max(np.abs(R), axis=0)  # (5, n)
    floor = rtol * np.maximum(scale, 1e-12 * max(1.0, float(scale.max())))
    dt = ts[1] - ts[0]

    for k in range(NDERIV):
        d = np.abs(np.diff(R[:, k], axis=0)) / floor[k]  # (N-1, n), in units of the tolerance
        nb = np.zeros_like(d)
        nb[1:] = d[:-1]
        nb[:-1] = np.maximum(nb[:-1], d[1:])
        spike = d - nb
        order = np.argsort(spike, axis=None)[::-1][:candidates]
        for flat in order:
            i, j = np.unravel_index(flat, spike.shape)
            if spike[i, j] <= 1.0:
                break
            a, b, left, right, inc = _zoom(traj, k, j, ts[i], ts[i + 1])
            if inc > floor[k, j] and inc > 1e-3 * d[i, j] * floor[k, j]:
                raise TrajectoryError(
                    f"trajectory is not C⁴: the {_DERIV_NAMES[k]} (derivative {k}) of joint {j} "
                    f"jumps at t ≈ {0.5 * (a + b):.9g} s from {left:.6g} to {right:.6g} "
                    f"{_DERIV_UNITS[k]}; the controllers need q_d … q_d⁽⁴⁾ continuous — smooth "
                    f"the corner (e.g. with flexjoint.trajectory.smoothstep) or use ViaPointSpline"
                )

    if not consistency:
        return
    span = t1 - t0
    for k in range(NDERIV - 1):
        integ = np.zeros_like(R[:, k])
        integ[1:] = np.cumsum(0.5 * dt * (R[1:, k + 1] + R[:-1, k + 1]), axis=0)
        err = np.abs(R[:, k] - R[0, k] - integ)  # (N, n)
        tol = 1e-3 * (np.ptp(R[:, k], axis=0) + span * scale[k + 1]) + floor[k]
        bad = err > tol
        if not bad.any():
            continue
        # Locate where the error grows fastest and confirm on a fine local grid.
        growth = np.abs(np.diff(err, axis=0)) / tol
        i, j = np.unravel_index(np.argmax(growth), growth.shape)
        a, b = ts[max(i - 2, 0)], ts[min(i + 3, ts.size - 1)]
        tl = np.linspace(a, b, 4001)
        Rl = traj.evaluate_many(tl)
        yk, yk1 = Rl[:, k, j], Rl[:, k + 1, j]
        h = tl[1] - tl[0]
        simpson = h / 3.0 * (yk1[0] + yk1[-1] + 4 * yk1[1:-1:2].sum() + 2 * yk1[2:-1:2].sum())
        lerr = abs(yk[-1] - yk[0] - simpson)
        ltol = 1e-4 * (abs(yk[-1] - yk[0]) + (b - a) * np.max(np.abs(yk1))) + floor[k, j]
        if lerr > ltol:
            raise TrajectoryError(
                f"trajectory derivatives are inconsistent: row {k + 1} ({_DERIV_NAMES[k + 1]}) "
                f"of joint {j} is not the time derivative of row {k} ({_DERIV_NAMES[k]}) near "
                f"t ≈ {ts[i]:.6g} s (∫ over [{a:.6g}, {b:.6g}] s differs by {lerr:.3g} "
                f"{_DERIV_UNITS[k]}); return q_d and its exact derivatives 1..4"
            )


def _zoom(
    traj: Trajectory, k: int, j: int, a: float, b: float, levels: int = 7, sub: int = 16
) -> tuple[float, float, float, float, float]:
    """Shrink [a, b] to the sub-interval with the largest increment of r[k, j]."""
    left = right = inc = 0.0
    for _ in range(levels):
        ts = np.linspace(a, b, sub + 1)
        r = traj.evaluate_many(ts)[:, k, j]
        d = np.abs(np.diff(r))
        i = int(np.argmax(d))
        a, b, left, right, inc = ts[i], ts[i + 1], r[i], r[i + 1], d[i]
        if b - a <= 64 * np.finfo(float).eps * max(1.0, abs(a)):
            break
    return a, b, float(left), float(right), float(inc)


# --------------------------------------------------------------------------------------------
# registry
# --------------------------------------------------------------------------------------------
#: Shipped trajectory factories by name (read-only).
TRAJECTORIES: Mapping[str, Callable[..., Trajectory]] = MappingProxyType(
    {"periodic": periodic, "point_to_point": point_to_point, "step": step}
)


def get_trajectory(name: str, q_home: ArrayLike, **params: Any) -> Trajectory:
    """Build a shipped trajectory by name.

    Parameters
    ----------
    name : {"periodic", "point_to_point", "step"}
        Trajectory kind.
    q_home : array_like, shape (n,)
        Home configuration [rad].
    **params
        Keyword parameters of the factory (SI units, rad).

    Returns
    -------
    Trajectory

    Raises
    ------
    TrajectoryError
        Unknown name (the message lists the known names) or unknown parameter.
    """
    try:
        factory = TRAJECTORIES[name]
    except (KeyError, TypeError):
        raise TrajectoryError(
            f"unknown trajectory {name!r}; known trajectories: {', '.join(sorted(TRAJECTORIES))}"
        ) from None
    import inspect

    accepted = list(inspect.signature(factory).parameters)[1:]
    unknown = sorted(set(params) - set(accepted))
    if unknown:
        raise TrajectoryError(
            f"trajectory {name!r}: unknown parameter(s) {', '.join(unknown)}; accepted: "
            f"{', '.join(accepted)}"
        )
    return factory(q_home, **params)



# excitation trajectories for identification (``segments``, ``fourier``): the module registers
# them in TRAJECTORIES when it is imported (either import order works)
from . import trajectory_excite  # noqa: E402,F401
