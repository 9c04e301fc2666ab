r"""The C⁴ check: :func:`check_c4` samples a trajectory and refuses it, with a message naming the
derivative, the joint and the time, if a derivative 0..4 jumps or row k+1 is not the time
derivative of row k.
"""

from __future__ import annotations

import math

import numpy as np

from .base import _DERIV_NAMES, _DERIV_UNITS, NDERIV, Trajectory, TrajectoryError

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
