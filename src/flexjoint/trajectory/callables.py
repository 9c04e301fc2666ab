r"""User-supplied trajectories: :class:`CallableTrajectory` wraps a function that returns q_d and its
derivatives (or, with :meth:`CallableTrajectory.from_position`, only q_d, differentiated by a
9-point central stencil); both are checked for C⁴ continuity on construction (:func:`check_c4`).
"""

from __future__ import annotations

import math
from typing import Any, Callable, Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .base import _DERIV_NAMES, _DERIV_UNITS, NDERIV, Trajectory, TrajectoryError, _json_duration, _positive
from .check import check_c4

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
