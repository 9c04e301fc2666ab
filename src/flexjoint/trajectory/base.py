r"""The :class:`Trajectory` base class, the C⁴ smoothstep b(x) every blend is built from, and the
argument checks shared by the trajectory modules.

Shapes (docs/DESIGN.md): a reference at one instant is ``(5, n)`` with ``r[k]`` the k-th time
derivative of q_d [rad/sᵏ]; at N instants ``(N, 5, n)``.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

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


class HomeTrajectory(Trajectory):
    """A trajectory stored relative to its home configuration (a ``q_home`` field, (n,) [rad])."""

    q_home: NDArray[np.float64]

    @property
    def n(self) -> int:  # type: ignore[override]
        """Number of joints."""
        return self.q_home.size


def fade_in(out: NDArray[np.float64], ts: NDArray[np.float64], ramp: float) -> None:
    """Multiply the jets ``out`` (N, 5, n) of a curve s(t) by the C⁴ smoothstep b(t/ramp), in place.

    b = 0 for t ≤ 0, b = 1 for t ≥ ramp; in between the Leibniz rule
    (b s)⁽ᵏ⁾ = Σⱼ C(k, j) b⁽ʲ⁾ s⁽ᵏ⁻ʲ⁾ = T @ s with T[k, m] = C(k, m) b⁽ᵏ⁻ᵐ⁾.

    Parameters
    ----------
    out : (N, 5, n) float64
        Jets s, ṡ, …, s⁽⁴⁾ of the curve at the times ``ts``; multiplied in place.
    ts : (N,) float64
        Times [s].
    ramp : float
        Duration of the fade-in [s].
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


@dataclass(frozen=True, eq=False)
class FadedSeriesTrajectory(HomeTrajectory):
    """q_d(t) = q_home + b(t/ramp)·s(t): a curve s(t) (:meth:`series`) faded in by the C⁴ smoothstep
    b (q_d = q_home for t ≤ 0; derivatives by the Leibniz rule, :func:`fade_in`).

    The base of the periodic and the Fourier-series trajectories: ``q_home`` comes first, each
    subclass adds the coefficients of its series, ``period``, ``ramp`` and ``duration`` are
    keywords (:func:`series_timing` validates them).

    Parameters
    ----------
    q_home : ndarray, shape (n,)
        Home configuration [rad].
    period : float
        Period of the series (fundamental) [s].
    ramp : float
        Length of the smoothstep fade-in [s].
    duration : float
        Recommended run length [s].
    """

    q_home: NDArray[np.float64]
    period: float = field(kw_only=True)
    ramp: float = field(kw_only=True)
    duration: float = field(kw_only=True)

    def series(self, ts: NDArray[np.float64]) -> NDArray[np.float64]:
        """The un-faded series s⁽ᵏ⁾(t) − relative to q_home −, k = 0..4, shape (N, 5, n) [rad/sᵏ].

        Parameters
        ----------
        ts : (N,) float64
            Times [s].
        """
        raise NotImplementedError

    def _evaluate_many(self, ts: NDArray[np.float64]) -> NDArray[np.float64]:
        out = self.series(ts)
        fade_in(out, ts, self.ramp)
        out[:, 0] += self.q_home
        return out


def series_timing(name: str, period, ramp, duration) -> dict[str, float]:
    """``{period, ramp, duration}`` of a :class:`FadedSeriesTrajectory`, validated: period and ramp
    finite and > 0, duration > 0 (``inf`` allowed); else :class:`TrajectoryError` naming the factory.

    Parameters
    ----------
    name : str
        The factory (``"periodic"``, ``"fourier"``), named in messages.
    period, ramp, duration : float
        The values [s].
    """
    return {"period": _positive(f"{name}: period", period), "ramp": _positive(f"{name}: ramp", ramp),
            "duration": _positive(f"{name}: duration", duration, allow_inf=True)}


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
