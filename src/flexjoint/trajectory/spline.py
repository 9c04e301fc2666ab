r"""Via-point trajectories: :class:`ViaPointSpline`, a C⁴ degree-9 interpolating spline through
given configurations (from arrays or a CSV/JSON file), held constant outside its time span.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .base import NDERIV, Trajectory, TrajectoryError, _json_duration, _positive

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
        from scipy.interpolate import make_interp_spline  # (lazy import)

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
