"""Min/max envelopes of long signals for drawing: at most :data:`MAX_POINTS` points a line, every
local extreme kept, from an array (:func:`envelope`) or chunk-wise from a stored run
(:func:`stored_envelope`, the same points at a memory that does not grow with the run)."""

from __future__ import annotations

import numpy as np

__all__ = ["MAX_POINTS", "envelope", "stored_envelope"]

#: points per line drawn (min/max envelope beyond that, see :func:`envelope`)
MAX_POINTS = 4000


def envelope(t, y, max_points: int = MAX_POINTS):
    """Min/max decimation for drawing: at most ``max_points`` points, every local extreme kept.

    The samples are cut into ``max_points // 2`` buckets; each bucket contributes its minimum and
    its maximum in time order, so peaks and the oscillation envelope look as in the full data
    (a line plot cannot show more detail at figure resolution anyway).

    Parameters
    ----------
    t : (N,) ndarray
        Times.
    y : (N,) ndarray
        Values.
    max_points : int
        Largest number of points returned.
    """
    n = t.size
    if n <= max_points:
        return t, y
    nb = max_points // 2
    edges = np.linspace(0, n, nb + 1).astype(int)
    starts = edges[:-1]
    # one row per bucket (buckets differ in length by at most one sample): the short rows are
    # padded with +inf for the argmin and -inf for the argmax, after the real samples, so a tie
    # with the padding resolves to a real sample and a NaN is found as np.argmin/argmax find it
    idx = starts[:, None] + np.arange(int(np.max(np.diff(edges))))[None, :]
    pad = idx >= edges[1:, None]
    yb = np.asarray(y)[np.minimum(idx, n - 1)]
    imin = starts + np.argmin(np.where(pad, np.inf, yb), axis=1)
    imax = starts + np.argmax(np.where(pad, -np.inf, yb), axis=1)
    order = np.stack([np.minimum(imin, imax), np.maximum(imin, imax)], axis=1).ravel()
    return t[order], y[order]


def stored_envelope(run, name, j, window, scale: float = 1.0, max_points: int = MAX_POINTS):
    """:func:`envelope` of ``scale`` × column ``j`` of a stored signal over ``window``, chunk-wise.

    The same points as :func:`envelope` of the whole column, at a memory that does not grow with
    the run.

    Parameters
    ----------
    run : flexjoint.sim.result.StoredRun
        The saved run.
    name : str
        Signal name.
    j : int
        Joint index (0-based column; ignored for a scalar signal).
    window : (float, float)
        Time window [s].
    scale : float
        Factor applied to the signal.
    max_points : int
        Points of the envelope at most.

    Returns
    -------
    t, y : ndarray
        The points to draw.
    """
    t0, t1 = window
    n = run.count(t0, t1)
    if n <= max_points:
        r = run.window(t0, t1, [name])
        x = r.signals[name]
        return r.t, np.asarray((x[:, j] if x.ndim == 2 else x) * scale, float)
    nb = max_points // 2
    edges = np.linspace(0, n, nb + 1).astype(int)
    best = {"min": (np.full(nb, np.inf), np.zeros(nb, int), np.zeros(nb)),
            "max": (np.full(nb, -np.inf), np.zeros(nb, int), np.zeros(nb))}
    seen = np.zeros(nb, bool)
    k = 0  # rows of the window before this chunk
    for _, t, sig in run.chunks([name], t0, t1):
        x = sig[name]
        y = np.asarray((x[:, j] if x.ndim == 2 else x) * scale, float)
        # buckets that this chunk's rows [k, k + m) touch, and each one's part of the chunk
        b_lo = int(np.searchsorted(edges, k, side="right")) - 1
        b_hi = int(np.searchsorted(edges, k + y.size, side="left"))
        for b in range(max(0, b_lo), min(nb, b_hi)):
            a, c = max(edges[b], k) - k, min(edges[b + 1], k + y.size) - k
            if c <= a:
                continue
            seg = y[a:c]
            for kind, pick in (("min", np.argmin), ("max", np.argmax)):
                val, idx, tim = best[kind]
                i = int(pick(seg))
                v = seg[i]
                # the first extreme wins a tie (as np.argmin over the bucket); a NaN wins (as np.argmin)
                better = (not seen[b]) or (v < val[b] if kind == "min" else v > val[b]) or (
                    np.isnan(v) and not np.isnan(val[b]))
                if better and not (seen[b] and np.isnan(val[b])):
                    val[b], idx[b], tim[b] = v, k + a + i, t[a + i]
            seen[b] = True
        k += y.size
    vmin, imin, tmin = best["min"]
    vmax, imax, tmax = best["max"]
    first = imin <= imax
    tt = np.stack([np.where(first, tmin, tmax), np.where(first, tmax, tmin)], axis=1).ravel()
    yy = np.stack([np.where(first, vmin, vmax), np.where(first, vmax, vmin)], axis=1).ravel()
    return tt, yy


def _envelope_loop(t, y, max_points: int = MAX_POINTS):
    """The per-bucket Python loop that :func:`envelope` replaced (kept as the reference of its test)."""
    n = t.size
    if n <= max_points:
        return t, y
    nb = max_points // 2
    edges = np.linspace(0, n, nb + 1).astype(int)
    imin = np.array([a + int(np.argmin(y[a:b])) for a, b in zip(edges[:-1], edges[1:])])
    imax = np.array([a + int(np.argmax(y[a:b])) for a, b in zip(edges[:-1], edges[1:])])
    order = np.stack([np.minimum(imin, imax), np.maximum(imin, imax)], axis=1).ravel()
    return t[order], y[order]
