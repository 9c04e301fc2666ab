r"""The shipped analytic trajectories: :func:`periodic` (paper Fig. 4a), :func:`point_to_point`
(smoothstep blends between set-points) and :func:`step` (paper Fig. 3, the one that is not C⁴).

All derivatives are analytic: the C⁴ smoothstep b of :mod:`flexjoint.trajectory.base`, its
derivatives, and the Leibniz rule for products.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .base import (NDERIV, FadedSeriesTrajectory, HomeTrajectory, TrajectoryError, _json_duration, _positive, _vec, deg,
                   series_timing, smoothstep)

#: Defaults of :func:`periodic` and :func:`point_to_point` for a robot with n ≠ 3 joints: amplitude
#: and displacement [rad], capped at ROOM_FRACTION of the room between q_home and the limits.
GENERIC_AMPLITUDE = float(np.deg2rad(15.0))
GENERIC_MOVE = float(np.deg2rad(20.0))
ROOM_FRACTION = 0.4


def _room(q_home, q_min, q_max):
    """Distances [rad] from q_home down to q_min and up to q_max (inf where no limit is given)."""
    n = q_home.size
    lo = np.full(n, np.inf) if q_min is None else q_home - np.broadcast_to(np.asarray(q_min, float), (n,))
    hi = np.full(n, np.inf) if q_max is None else np.broadcast_to(np.asarray(q_max, float), (n,)) - q_home
    return np.maximum(lo, 0.0), np.maximum(hi, 0.0)


@dataclass(frozen=True, eq=False)
class PeriodicTrajectory(FadedSeriesTrajectory):
    """q_d(t) = q_home + b(t/ramp)·(c + a ⊙ sin(ωt + φ)), ω = 2π/period (paper Fig. 4a).

    Build with :func:`periodic`.  Derivatives by the Leibniz rule
    q_d⁽ᵏ⁾ = Σⱼ C(k, j)·b⁽ʲ⁾(t/ramp)/rampʲ · s⁽ᵏ⁻ʲ⁾(t), s = c + a ⊙ sin(ωt + φ)
    (:class:`~flexjoint.trajectory.base.FadedSeriesTrajectory`: ``q_home``, ``period``, ``ramp``,
    ``duration``).

    Parameters
    ----------
    a, c, phi : ndarray, shape (n,)
        Amplitude [rad], offset [rad], phase [rad].
    """

    a: NDArray[np.float64]
    c: NDArray[np.float64]
    phi: NDArray[np.float64]

    def series(self, ts: NDArray[np.float64]) -> NDArray[np.float64]:
        """s⁽ᵏ⁾(t) = q_d⁽ᵏ⁾ − q_home for t ≥ ramp, k = 0..4, shape (N, 5, n) [rad/sᵏ].

        Parameters
        ----------
        ts : (N,) float64
            Times [s].
        """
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
        return np.einsum("Np,pq->Nq", basis, W.reshape(3, -1)).reshape(ts.size, NDERIV, n)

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
class PointToPointTrajectory(HomeTrajectory):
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
class StepTrajectory(HomeTrajectory):
    """Set-point step of one joint at ``t_step`` (paper Fig. 3); derivatives are zero.

    The one documented exception to C⁴ (``is_c4 = False``): it tests the regulation response,
    and the controllers see a constant set-point on both sides of the step.  At ``t == t_step``
    the new set-point applies.  Build with :func:`step`.

    Parameters
    ----------
    q_home : ndarray, shape (n,)
        Set-point before the step [rad].
    joint : int
        The stepped joint, numbered from 1 (the paper's "joint 1" is ``joint=1``).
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

    def _evaluate_many(self, ts: NDArray[np.float64]) -> NDArray[np.float64]:
        out = np.zeros((ts.size, NDERIV, self.n))
        out[:, 0] = self.q_home
        out[:, 0, self.joint - 1] += np.where(ts >= self.t_step, self.amplitude, 0.0)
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
    *,
    q_min: ArrayLike | None = None,
    q_max: ArrayLike | None = None,
) -> PeriodicTrajectory:
    """Periodic trajectory of paper Fig. 4a, faded in by the C⁴ smoothstep.

    q_d(t) = q_home + b(t/ramp)·(c + a ⊙ sin(ωt + φ)), ω = 2π/period.

    Parameters
    ----------
    q_home : array_like, shape (n,)
        Home configuration [rad].
    a : array_like, shape (n,), optional
        Amplitude [rad]; default for n = 3 the paper's (10°, 25°, 25°); for any other n,
        per joint ``min(15°, 0.4·room)``, room = the distance from q_home to the nearer
        position limit (``q_min``/``q_max``; none given or a continuous joint: 15°).
    c : array_like, shape (n,), optional
        Offset [rad]; default (0°, −5°, −5°) for n = 3, else 0.
    phi : array_like, shape (n,), optional
        Phase [rad]; default (0, 0, π/3) for n = 3, else 0.
    period : float, default 10.0
        Period [s].
    ramp : float, default 3.0
        Fade-in length [s]; C⁴ blend at t = 0 and t = ramp.
    duration : float, default 40.0
        Recommended run length [s] (80 s for paper Fig. 7).
    q_min, q_max : array_like, shape (n,), optional
        The robot's position limits [rad] (set by the run from the robot file, not a user
        parameter): the defaults for n ≠ 3 stay within 40 % of the room to them.

    Returns
    -------
    PeriodicTrajectory

    Raises
    ------
    TrajectoryError
        On wrong lengths, NaN, non-positive times.
    """
    q_home = _vec("periodic: q_home", q_home)
    n = q_home.size
    if n == 3:
        defaults = {"a": deg(10, 25, 25), "c": deg(0, -5, -5), "phi": np.array([0, 0, np.pi / 3])}
    else:
        lo, hi = _room(q_home, q_min, q_max)
        defaults = {"a": np.minimum(GENERIC_AMPLITUDE, ROOM_FRACTION * np.minimum(lo, hi)),
                    "c": np.zeros(n), "phi": np.zeros(n)}
    given = {"a": a, "c": c, "phi": phi}
    vals = {}
    for key, val in given.items():
        vals[key] = _vec(f"periodic: {key}", defaults[key] if val is None else val, n)
    return PeriodicTrajectory(q_home, vals["a"], vals["c"], vals["phi"], **series_timing("periodic", period, ramp, duration))


def point_to_point(
    q_home: ArrayLike,
    delta: ArrayLike | None = None,
    t_start: float = 0.5,
    t_move: float = 2.5,
    duration: float = 15.0,
    *,
    q_min: ArrayLike | None = None,
    q_max: ArrayLike | None = None,
) -> PointToPointTrajectory:
    """Point-to-point motion of paper Fig. 4b: q_d = q_home + delta·b((t − t_start)/t_move).

    Parameters
    ----------
    q_home : array_like, shape (n,)
        Start configuration [rad].
    delta : array_like, shape (n,), optional
        Displacement [rad]; default for n = 3 the paper's (0°, 30°, 30°); for any other n,
        per joint ``min(20°, 0.4·room)`` towards the farther position limit (room = the
        distance from q_home to it; positive direction on a tie or without limits).
    t_start : float, default 0.5
        Start of the motion [s] (finite, may be negative).
    t_move : float, default 2.5
        Length of the motion [s].
    duration : float, default 15.0
        Recommended run length [s].
    q_min, q_max : array_like, shape (n,), optional
        The robot's position limits [rad] (set by the run from the robot file, not a user
        parameter), for the default ``delta`` when n ≠ 3.

    Returns
    -------
    PointToPointTrajectory

    Raises
    ------
    TrajectoryError
        On wrong lengths, NaN, non-positive ``t_move``.
    """
    q_home = _vec("point_to_point: q_home", q_home)
    n = q_home.size
    if delta is None:
        if n == 3:
            delta = deg(0, 30, 30)
        else:
            lo, hi = _room(q_home, q_min, q_max)
            up = hi >= lo
            delta = np.where(up, np.minimum(GENERIC_MOVE, ROOM_FRACTION * hi),
                             -np.minimum(GENERIC_MOVE, ROOM_FRACTION * lo))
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
    joint: int = 1,
    amplitude: float = float(np.deg2rad(2.0)),
    t_step: float = 4.0,
    duration: float = 5.0,
) -> StepTrajectory:
    """Set-point step of paper Fig. 3 (not C⁴ — the documented exception).

    Parameters
    ----------
    q_home : array_like, shape (n,)
        Set-point before the step [rad].
    joint : int, default 1
        The stepped joint, numbered from 1 like every joint in flexjoint (paper: joint 1).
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
    if isinstance(joint, bool) or not isinstance(joint, (int, np.integer)) or not 1 <= joint <= q_home.size:
        raise TrajectoryError(
            f"step: joint must be a joint number in 1..{q_home.size} (joints are numbered from 1), got {joint!r}"
        )
    amp, ts_ = float(amplitude), float(t_step)
    if not (math.isfinite(amp) and math.isfinite(ts_)):
        raise TrajectoryError(f"step: amplitude and t_step must be finite, got {amplitude}, {t_step}")
    return StepTrajectory(
        q_home, int(joint), amp, ts_, _positive("step: duration", duration, allow_inf=True)
    )
