r"""C⁴ excitation trajectories for identification: constant-velocity segments and Fourier series.

Both are registered as shipped trajectories (``segments``, ``fourier``), so a run configuration of
``flexjoint simulate`` can name them::

    [trajectory]
    name = "segments"
    params = { times = [1.0, 3.0, 5.0], offsets_deg = [0, 0, 10, 0, 0, 0], blend = 0.2 }

Symbols
-------
==============  ==========================================================  ==========
symbol          meaning                                                     unit
==============  ==========================================================  ==========
``t_k``         knot times of :func:`segments`, (m,)                         s
``p_k``         knot offsets from q_home, (m, n) (flattened row-major)       rad
``v_k``         (p_{k+1} − p_k)/(t_{k+1} − t_k): velocity of segment k       rad/s
``w_k``         blend width at knot k: min(blend, t_k − t_{k−1}, t_{k+1} − t_k)  s
``b, I``        C⁴ smoothstep and its antiderivative I(x) = ∫₀ˣ b            –
``a, b``        sine / cosine coefficients of :func:`fourier`, (n, H)        rad
``omega``       2π / period (fundamental)                                    rad/s
==============  ==========================================================  ==========

:func:`segments`: q_d(t) = q_home + p_0 + Σ_k (v_k − v_{k−1}) B_k(t − t_k), with the ramp
integral B_k(s) = w_k I(s/w_k + ½) (0 before the blend, s after it). Because b is symmetric
(b(x) + b(1 − x) = 1), q_d equals the piecewise-linear interpolation of the knots outside the
blends, exactly, and the velocity is exactly constant inside each segment; the velocity changes
by a C⁴ smoothstep of width w_k centred on each knot (the blends never overlap). Before the
first and after the last knot the velocity is zero.

:func:`fourier`: q_d(t) = q_home + b_e(t/ramp)·(c + Σ_h a_h sin(hωt) + b_h cos(hωt)), faded in
by the C⁴ smoothstep b_e like :func:`flexjoint.trajectory.periodic` (derivatives by Leibniz).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .base import (NDERIV, FadedSeriesTrajectory, HomeTrajectory, TrajectoryError, _json_duration, _positive, _vec,
                   series_timing, smoothstep)

__all__ = ["SegmentTrajectory", "FourierTrajectory", "segments", "fourier"]

# antiderivative of the smoothstep, ascending coefficients: I(x) = 21x⁶ − 60x⁷ + 67.5x⁸ − 35x⁹ + 7x¹⁰
_I_COEF = np.array([0, 0, 0, 0, 0, 0, 21.0, -60.0, 67.5, -35.0, 7.0])


def _smoothstep_integral(x: NDArray[np.float64]) -> NDArray[np.float64]:
    xc = np.clip(x, 0.0, 1.0)
    acc = np.zeros_like(xc)
    for c in _I_COEF[::-1]:
        acc = acc * xc + c
    return np.where(x >= 1.0, x - 0.5, np.where(x <= 0.0, 0.0, acc))


@dataclass(frozen=True, eq=False)
class SegmentTrajectory(HomeTrajectory):
    """Piecewise constant-velocity motion through knots, with C⁴ smoothstep velocity blends.

    Build with :func:`segments`; see the module docstring for the formula.

    Parameters
    ----------
    q_home : ndarray (n,)
        Home configuration [rad].
    times : ndarray (m,)
        Knot times [s], strictly increasing.
    points : ndarray (m, n)
        Knot offsets from q_home [rad].
    widths : ndarray (m,)
        Blend width at each knot [s].
    duration : float
        Recommended run length [s].
    """

    q_home: NDArray[np.float64]
    times: NDArray[np.float64]
    points: NDArray[np.float64]
    widths: NDArray[np.float64]
    duration: float

    @property
    def velocities(self) -> NDArray[np.float64]:
        """Segment velocities v_k [rad/s], shape (m + 1, n): zero before the first and after the last knot."""
        v = np.diff(self.points, axis=0) / np.diff(self.times)[:, None]
        z = np.zeros((1, self.n))
        return np.concatenate([z, v, z])

    def _evaluate_many(self, ts: NDArray[np.float64]) -> NDArray[np.float64]:
        t, p, w = self.times, self.points, self.widths
        n, m = self.n, t.size
        v = self.velocities  # v[k] is the velocity before knot k (k = 0..m): v[k+1] after it
        out = np.zeros((ts.size, NDERIV, n))
        # piecewise linear part (exact outside the blends)
        k = np.clip(np.searchsorted(t, ts, side="right") - 1, -1, m - 1)  # last knot ≤ t
        kk = np.maximum(k, 0)
        vel = v[k + 1]  # velocity of the segment after knot k (k = -1: before the first knot)
        out[:, 0] = np.where((k >= 0)[:, None], p[kk] + vel * (ts - t[kk])[:, None], p[0])
        out[:, 1] = vel
        # blends: each sample is inside at most one blend (w_k ≤ adjacent intervals)
        for j in range(m):
            half = 0.5 * w[j]
            sel = np.flatnonzero(np.abs(ts - t[j]) < half)
            if sel.size == 0:
                continue
            s = ts[sel] - t[j]
            x = s / w[j] + 0.5
            dv = v[j + 1] - v[j]
            B = smoothstep(x, 3)  # b, b', b'', b''' w.r.t. x
            out[sel, 0] = p[j] + np.outer(s, v[j]) + np.outer(w[j] * _smoothstep_integral(x), dv)
            out[sel, 1] = v[j] + np.outer(B[0], dv)
            for d in range(1, 4):
                out[sel, d + 1] = np.outer(B[d] / w[j] ** d, dv)
        out[:, 0] += self.q_home
        return out

    def describe(self) -> dict[str, Any]:
        """JSON-able parameters (rad, s)."""
        return {
            "kind": "segments",
            "q_home": self.q_home.tolist(),
            "times": self.times.tolist(),
            "points": self.points.tolist(),
            "widths": self.widths.tolist(),
            "duration": _json_duration(self.duration),
        }


def segments(
    q_home: ArrayLike,
    times: ArrayLike,
    offsets: ArrayLike,
    blend: float = 0.2,
    duration: float | None = None,
) -> SegmentTrajectory:
    """Constant-velocity segments through knots (offsets from q_home), C⁴ velocity blends.

    Parameters
    ----------
    q_home : array_like, shape (n,)
        Home configuration [rad].
    times : array_like, shape (m,)
        Knot times [s], strictly increasing, m ≥ 2; ``times[0] ≥ blend/2`` so that the motion
        starts after t = 0.
    offsets : array_like, shape (m·n,) or (m, n)
        Knot positions relative to q_home [rad], row-major (knot 0 joints 1..n, knot 1, ...).
        Start with zeros for a run that begins at rest at q_home.
    blend : float, default 0.2
        Maximum blend width [s]; at knot k the width is min(blend, t_k − t_{k−1}, t_{k+1} − t_k).
    duration : float, optional
        Recommended run length [s]; default ``times[-1] + blend``.

    Returns
    -------
    SegmentTrajectory

    Raises
    ------
    TrajectoryError
        Wrong lengths, non-increasing times, NaN, non-positive blend, a first knot before blend/2.
    """
    q_home = _vec("segments: q_home", q_home)
    n = q_home.size
    t = _vec("segments: times", times)
    m = t.size
    if m < 2:
        raise TrajectoryError(f"segments: need at least 2 knots, got {m}")
    dt = np.diff(t)
    if np.any(dt <= 0):
        i = int(np.flatnonzero(dt <= 0)[0])
        raise TrajectoryError(f"segments: times must be strictly increasing, but times[{i + 1}] = {t[i + 1]} s "
                              f"is not greater than times[{i}] = {t[i]} s")
    p = np.array(offsets, dtype=float)
    if p.size != m * n:
        raise TrajectoryError(f"segments: offsets must have m·n = {m}·{n} = {m * n} entries (one per knot and "
                              f"joint, row-major), got {p.size}")
    p = p.reshape(m, n)
    if not np.all(np.isfinite(p)):
        raise TrajectoryError("segments: offsets contain NaN or inf")
    blend = _positive("segments: blend", blend)
    w = np.full(m, blend)
    w[:-1] = np.minimum(w[:-1], dt)
    w[1:] = np.minimum(w[1:], dt)
    if t[0] < 0.5 * w[0] - 1e-12:
        raise TrajectoryError(f"segments: times[0] = {t[0]} s must be >= blend/2 = {0.5 * w[0]} s (the first "
                              "velocity blend would start before t = 0)")
    dur = float(t[-1] + blend) if duration is None else _positive("segments: duration", duration, allow_inf=True)
    for a in (t, p, w):
        a.flags.writeable = False
    return SegmentTrajectory(q_home, t, p, w, dur)


@dataclass(frozen=True, eq=False)
class FourierTrajectory(FadedSeriesTrajectory):
    """q_d = q_home + b(t/ramp)·(c + Σ_h a_h sin(hωt) + b_h cos(hωt)); build with :func:`fourier`
    (:class:`~flexjoint.trajectory.base.FadedSeriesTrajectory`: ``q_home``, ``period`` = the
    fundamental period, ``ramp``, ``duration``).

    Parameters
    ----------
    c : ndarray (n,)
        Offset [rad].
    a, b : ndarray (n, H)
        Sine and cosine coefficients [rad] of harmonics h = 1..H.
    """

    c: NDArray[np.float64]
    a: NDArray[np.float64]
    b: NDArray[np.float64]

    def series(self, ts: NDArray[np.float64]) -> NDArray[np.float64]:
        """The un-faded series s⁽ᵏ⁾(t), k = 0..4, shape (N, 5, n) [rad/sᵏ].

        Parameters
        ----------
        ts : (N,) float64
            Times [s].
        """
        H = self.a.shape[1]
        w = 2.0 * np.pi / self.period
        h = np.arange(1, H + 1)
        ph = np.outer(ts, h * w)  # (N, H)
        S, C = np.sin(ph), np.cos(ph)
        out = np.empty((ts.size, NDERIV, self.n))
        for k in range(NDERIV):
            f = (h * w) ** k  # (H,)
            # d^k/dt^k sin = sin(x + kπ/2), cos(x + kπ/2) = ...
            ck, sk = math.cos(k * math.pi / 2), math.sin(k * math.pi / 2)
            # sin(x + kπ/2) = S ck + C sk ; cos(x + kπ/2) = C ck − S sk
            out[:, k] = (S * ck + C * sk) @ (self.a * f).T + (C * ck - S * sk) @ (self.b * f).T
        out[:, 0] += self.c
        return out

    def describe(self) -> dict[str, Any]:
        """JSON-able parameters (rad, s)."""
        return {"kind": "fourier", "q_home": self.q_home.tolist(), "c": self.c.tolist(), "a": self.a.tolist(),
                "b": self.b.tolist(), "period": self.period, "ramp": self.ramp,
                "duration": _json_duration(self.duration)}


def fourier(
    q_home: ArrayLike,
    a: ArrayLike,
    b: ArrayLike,
    c: ArrayLike | None = None,
    period: float = 10.0,
    ramp: float = 2.0,
    duration: float = 40.0,
) -> FourierTrajectory:
    """Band-limited Fourier-series trajectory (Swevers et al.), faded in by the C⁴ smoothstep.

    Parameters
    ----------
    q_home : array_like, shape (n,)
        Home configuration [rad].
    a, b : array_like, shape (n·H,) or (n, H)
        Sine / cosine coefficients [rad] of harmonics 1..H, row-major per joint.
    c : array_like, shape (n,), optional
        Offset [rad] (default 0).
    period : float, default 10.0
        Fundamental period [s]; the highest frequency is H/period [Hz].
    ramp : float, default 2.0
        Fade-in [s].
    duration : float, default 40.0
        Recommended run length [s].

    Returns
    -------
    FourierTrajectory

    Raises
    ------
    TrajectoryError
        Wrong lengths, NaN, non-positive times.
    """
    q_home = _vec("fourier: q_home", q_home)
    n = q_home.size
    A = np.array(a, dtype=float).reshape(-1)
    Bc = np.array(b, dtype=float).reshape(-1)
    if A.size == 0 or A.size % n or Bc.size != A.size:
        raise TrajectoryError(f"fourier: a and b must each have n·H entries (n = {n}, H harmonics), "
                              f"got {A.size} and {Bc.size}")
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(Bc))):
        raise TrajectoryError("fourier: a or b contains NaN or inf")
    H = A.size // n
    c = np.zeros(n) if c is None else _vec("fourier: c", c, n)
    A, Bc = A.reshape(n, H), Bc.reshape(n, H)
    for x in (A, Bc):
        x.flags.writeable = False
    return FourierTrajectory(q_home, c, A, Bc, **series_timing("fourier", period, ramp, duration))
