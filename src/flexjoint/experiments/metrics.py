"""Numbers of the report, computed from *saved* run results only (data flows one way).

Every number of ``summary.json`` comes from :func:`run_metrics` applied to a result loaded from
``OUT/runs/<run_id>/``, inside the experiment's window clipped to the run
(:func:`flexjoint.experiments.spec.clip_window`). Angles are reported in degrees.

Metrics per run (per joint lists):

- ``rmse_e_theta_deg``, ``rmse_e_q_deg``: √(mean x²) over the window;
- ``max_abs_e_theta_deg``, ``max_abs_e_q_deg``: max |x| over the window;
- ``final_abs_e_theta_deg``, ``final_abs_e_q_deg``: |x| at the last sample of the window.

Extra metrics (``Experiment.extra_metrics``):

- ``step_oscillation`` (fig3): the τ₁ oscillation after the step: with τ_ss the mean of τ₁ over
  the last 0.2 s of the run, the RMS and the peak of |τ₁ − τ_ss| over 4.0–4.4 s [Nm], the
  number of sign changes of τ₁ − τ_ss there (ignoring |·| < 0.5 Nm; fewer = better damped) and
  the settling time after the step: the last time |τ₁ − τ_ss| > 1 Nm, minus 4 s.
- ``torque_ripple`` (fig9): RMS of τ minus its 50 ms centred moving average over the window
  [Nm], per joint: the oscillatory part of the link torque.
- ``estimates`` (fig7): first and last values of Ĵ, Φ̂₀, Φ̂₁, Φ̂₂ per joint (if logged); C3's learned
  payload mass [kg] and centre of mass [m] at 20, 40 and 80 s and the final mass (if logged); the
  settling time of every estimate, ``<name>_settling_time_s`` (per joint for Ĵ, Φ̂; one number for
  the payload's mass and centre of mass): from the run's start until the estimate stays within
  ±2 % of its value at the window's end (:func:`settling_time`; the band of the payload mass is at
  least ±2 g, of a centre-of-mass coordinate ±2 mm, so that a payload of 0 kg has one).
- ``convergence`` (fig10): mean |e_θ| and |e_q| over the last 1 s of the window [deg].
"""

from __future__ import annotations

import numpy as np

from .spec import clip_window

__all__ = ["run_metrics", "METRIC_NAMES", "stored_rms", "settling_time"]

#: band of the estimates' settling times (fraction of the final value)
SETTLING_BAND = 0.02

METRIC_NAMES = ("rmse_e_theta_deg", "rmse_e_q_deg", "max_abs_e_theta_deg", "max_abs_e_q_deg",
                "final_abs_e_theta_deg", "final_abs_e_q_deg")


def settling_time(t, x, band: float = 0.02, scale: float | None = None) -> float:
    """When the signal ``x`` (N,) enters, for good, the band ±``band``·s around its final value.

    s = max(|x_final|, ``scale``) (``scale`` for signals whose final value may be ~0, e.g. a
    learned payload of 0 kg); the result is the first time from which |x − x_final| ≤ band·s
    until the end, relative to ``t[0]`` [s] (0: always inside; NaN for an empty signal).

    Parameters
    ----------
    t : (N,) array_like
        Times [s].
    x : (N,) array_like
        The signal.
    band : float
        Half-width of the band relative to s.
    scale : float, optional
        Lower bound of s (for final values near 0).
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return float("nan")
    fin = x[-1]
    s = max(abs(fin), 0.0 if scale is None else float(scale))
    if s == 0.0:
        s = float(np.max(np.abs(x))) or 1.0
    out = np.flatnonzero(np.abs(x - fin) > band * s)
    if out.size == 0:
        return 0.0
    k = out[-1] + 1
    return float(t[min(k, t.size - 1)] - t[0])


def _lst(x) -> list[float]:
    return [float(v) for v in np.atleast_1d(x)]


def _mask(t, window):
    t0, t1 = window
    return (t >= t0 - 1e-9) & (t <= t1 + 1e-9)


def _core(t, x, window):
    m = _mask(t, window)
    if not np.any(m):
        return None
    xm = np.rad2deg(np.asarray(x[m], dtype=float))
    return {
        "rmse": _lst(np.sqrt(np.mean(xm**2, axis=0))),
        "max_abs": _lst(np.max(np.abs(xm), axis=0)),
        "final_abs": _lst(np.abs(xm[-1])),
    }


def run_metrics(result, window, extras=()) -> dict:
    """Metrics of one saved run over ``window`` (see the module docstring).

    Parameters
    ----------
    result : RunResult or StoredRun
        A loaded run, or a run read chunk-wise from its files
        (:class:`flexjoint.sim.result.StoredRun`: the same numbers up to rounding, at a memory
        that does not grow with the run's duration).
    window : (t0, t1)
        Window [s]; clipped to the run (whole run if nothing is left).
    extras : iterable of str
        Names of extra metrics.

    Returns
    -------
    dict
        JSON-able; ``None`` values where a run has no samples in the window.
    """
    from ..sim.result import StoredRun

    if isinstance(result, StoredRun):
        return _stored_metrics(result, window, extras)
    t = result.t
    t_end = float(t[-1]) if t.size else 0.0
    w = clip_window(tuple(window), t_end) if t.size else tuple(window)
    out: dict = {"window_s": [float(w[0]), float(w[1])], "t_end_s": t_end}
    for sig in ("e_theta", "e_q"):
        c = _core(t, result.signals[sig], w) if (t.size and sig in result.signals) else None
        for k in ("rmse", "max_abs", "final_abs"):
            out[f"{k}_{sig}_deg"] = None if c is None else c[k]
    for name in extras:
        fn = _EXTRAS[name]
        try:
            out.update(fn(result, w))
        except (KeyError, ValueError, IndexError):
            pass  # a missing signal (e.g. estimates of a controller without them) or no samples
    return out


def _step_oscillation(result, w):
    t = result.t
    tau = np.asarray(result.signals["tau"][:, 0], dtype=float)
    ss = _mask(t, (t[-1] - 0.2, t[-1]))
    osc = _mask(t, (4.0, 4.4))
    if not np.any(osc) or t[-1] < 4.4:
        return {}
    d = tau[osc] - np.mean(tau[ss])
    sgn = np.sign(d[np.abs(d) > 0.5])
    outside = np.flatnonzero(np.abs(d) > 1.0)
    settle = float(t[osc][outside[-1]] - 4.0) if outside.size else 0.0
    return {
        "tau1_osc_rms_Nm": float(np.sqrt(np.mean(d**2))),
        "tau1_osc_peak_Nm": float(np.max(np.abs(d))),
        "tau1_zero_crossings": int(np.sum(sgn[1:] != sgn[:-1])) if sgn.size > 1 else 0,
        "tau1_settling_time_s": settle,
    }


def _moving_average(x, n):
    if n < 2 or x.shape[0] < n:
        return x
    k = np.ones(n) / n
    return np.stack([np.convolve(x[:, j], k, mode="same") for j in range(x.shape[1])], axis=1)


def _torque_ripple(result, w):
    t = result.t
    if t.size < 3:
        return {}
    dt = float(np.median(np.diff(t)))
    n = max(1, int(round(0.05 / dt)))
    tau = np.asarray(result.signals["tau"], dtype=float)
    ripple = tau - _moving_average(tau, n)
    m = _mask(t, w)
    # drop half a window at both ends of the run (edge effects of the average)
    m &= (np.arange(t.size) >= n) & (np.arange(t.size) < t.size - n)
    if not np.any(m):
        return {}
    return {"tau_ripple_rms_Nm": _lst(np.sqrt(np.mean(ripple[m] ** 2, axis=0)))}


def _estimates(result, w):
    out = {}
    m = _mask(result.t, w)
    last = np.flatnonzero(m)[-1]
    t = result.t
    for name in ("J_hat", "Phi0_hat", "Phi1_hat", "Phi2_hat"):
        if name in result.signals:
            x = result.signals[name]
            out[f"{name}_initial"] = _lst(x[0])
            out[f"{name}_final"] = _lst(x[last])
            out[f"{name}_settling_time_s"] = [settling_time(t[:last + 1], x[:last + 1, j], SETTLING_BAND)
                                              for j in range(x.shape[1])]
    if all(k in result.signals for k in ("payload_mass", "payload_com_x", "payload_com_y", "payload_com_z")):
        # C3's learned payload (tool body γ̂_q − π₀)
        for tt in (20.0, 40.0, 80.0):
            if t[last] >= tt - 1e-3:
                k = int(np.argmin(np.abs(t - tt)))
                out[f"payload_mass_at_{tt:g}s_kg"] = float(result.signals["payload_mass"][k])
                out[f"payload_com_at_{tt:g}s_m"] = [float(result.signals[f"payload_com_{a}"][k]) for a in "xyz"]
        out["payload_mass_final_kg"] = float(result.signals["payload_mass"][last])
        out["payload_mass_settling_time_s"] = settling_time(t[:last + 1], result.signals["payload_mass"][:last + 1],
                                                            SETTLING_BAND, scale=0.1)
        for a in "xyz":
            out[f"payload_com_{a}_settling_time_s"] = settling_time(
                t[:last + 1], result.signals[f"payload_com_{a}"][:last + 1], SETTLING_BAND, scale=0.1)
    return out


def _convergence(result, w):
    t = result.t
    m = _mask(t, (max(w[0], w[1] - 1.0), w[1]))
    if not np.any(m):
        return {}
    return {
        "mean_abs_e_theta_last1s_deg": _lst(np.mean(np.abs(np.rad2deg(result.signals["e_theta"][m])), axis=0)),
        "mean_abs_e_q_last1s_deg": _lst(np.mean(np.abs(np.rad2deg(result.signals["e_q"][m])), axis=0)),
    }


_EXTRAS = {
    "step_oscillation": _step_oscillation,
    "torque_ripple": _torque_ripple,
    "estimates": _estimates,
    "convergence": _convergence,
}


# -- the same metrics, chunk-wise from the files (StoredRun) ---------------------------------------
def _stored_core(run, names, w):
    """``{sig: {"rmse", "max_abs", "final_abs"} or None}`` of each signal over ``w`` in one pass."""
    acc = {n: None for n in names}
    cnt = 0
    for _, t, sig in run.chunks(names, w[0], w[1]):
        cnt += t.size
        for n in names:
            xm = np.rad2deg(np.asarray(sig[n], dtype=float))
            a = acc[n]
            s2, mx = np.sum(xm**2, axis=0), np.max(np.abs(xm), axis=0)
            acc[n] = [s2, mx, np.abs(xm[-1])] if a is None else [a[0] + s2, np.maximum(a[1], mx), np.abs(xm[-1])]
    return {n: None if a is None else {"rmse": _lst(np.sqrt(a[0] / cnt)), "max_abs": _lst(a[1]),
                                       "final_abs": _lst(a[2])} for n, a in acc.items()}


def stored_rms(run, name, window, scale: float = 1.0):
    """RMS of ``scale`` × a stored signal over ``window`` per column, chunk-wise.

    Parameters
    ----------
    run : flexjoint.sim.result.StoredRun
        The saved run.
    name : str
        Signal name.
    window : (float, float)
        Time window [s].
    scale : float
        Factor applied to the signal (e.g. rad to deg).

    Returns
    -------
    ndarray or float
        Per joint (a float for a scalar signal); NaN without samples in the window.
    """
    s2, cnt = 0.0, 0
    for _, t, sig in run.chunks([name], window[0], window[1]):
        x = np.asarray(sig[name], dtype=float) * scale
        s2 = s2 + np.sum(x**2, axis=0)
        cnt += t.size
    return np.sqrt(s2 / cnt) if cnt else np.nan


def _stored_metrics(run, window, extras) -> dict:
    t_end = run.t_end
    w = clip_window(tuple(window), t_end) if run.n_samples else tuple(window)
    out: dict = {"window_s": [float(w[0]), float(w[1])], "t_end_s": t_end}
    names = [s for s in ("e_theta", "e_q") if s in run]
    core = _stored_core(run, names, w) if run.n_samples else {}
    for sig in ("e_theta", "e_q"):
        c = core.get(sig)
        for k in ("rmse", "max_abs", "final_abs"):
            out[f"{k}_{sig}_deg"] = None if c is None else c[k]
    for name in extras:
        try:
            out.update(_STORED_EXTRAS[name](run, w))
        except (KeyError, ValueError, IndexError):
            pass
    return out


def _stored_step_oscillation(run, w):
    # the two windows the in-memory version reads (4.0–4.4 s and the last 0.2 s), as one short result
    te = run.t_end
    if te - 0.2 <= 4.4 + 1e-3:
        sub = run.window(min(4.0, te - 0.2), te, ["tau"])
    else:
        a, b = run.window(4.0, 4.4, ["tau"]), run.window(te - 0.2, te, ["tau"])
        sub = a.__class__(t=np.concatenate([a.t, b.t]), signals={"tau": np.concatenate([a["tau"], b["tau"]])})
    if sub.t.size == 0 or sub.t[-1] < te - 1e-9:
        return {}
    return _step_oscillation(sub, w)


def _stored_convergence(run, w):
    return _convergence(run.window(max(w[0], w[1] - 1.0), w[1], ["e_theta", "e_q"]), w)


def _stored_estimates(run, w):
    # the rows the in-memory version reads: the first, the last in the window, those nearest 20/40/80 s
    names = ["J_hat", "Phi0_hat", "Phi1_hat", "Phi2_hat", "payload_mass", "payload_com_x", "payload_com_y",
             "payload_com_z"]
    dt = max(0.01, 2.0 * run.t_end / max(1, run.n_samples - 1))
    t0 = run.first_time()
    spans = [(t0, t0), (w[1] - dt, w[1])] + [(tt - dt, tt + dt) for tt in (20.0, 40.0, 80.0)]
    parts = [run.window(a, b, names) for a, b in sorted(spans)]
    t = np.concatenate([p.t for p in parts])
    t, idx = np.unique(t, return_index=True)
    sig = {n: np.concatenate([p[n] for p in parts])[idx] for n in parts[0].signals}
    out = _estimates(parts[0].__class__(t=t, signals=sig), w)
    # the settling times need every row up to the window's end: one pass over the chunks
    keys = [k for k in out if k.endswith("_settling_time_s")]
    if keys:
        names = [k[:-len("_settling_time_s")] for k in keys]
        fin = {n: np.atleast_1d(np.asarray(sig[n][np.searchsorted(t, w[1] + 1e-9) - 1], float)) for n in names}
        band = {n: SETTLING_BAND * np.maximum(np.abs(fin[n]), 0.1 if n.startswith("payload_") else 0.0)
                for n in names}
        settle = {n: np.full(fin[n].shape, np.nan) for n in names}  # NaN: not outside yet
        pending = {n: np.zeros(fin[n].shape, bool) for n in names}
        t_first = t_last = None
        for _, tc, sc in run.chunks(names, -np.inf, w[1]):
            if tc.size == 0:
                continue
            t_first = tc[0] if t_first is None else t_first
            t_last = tc[-1]
            for n in names:
                x = np.asarray(sc[n], float).reshape(tc.size, -1)
                for j in range(x.shape[1]):
                    if pending[n][j]:
                        settle[n][j] = tc[0]
                        pending[n][j] = False
                    outside = np.flatnonzero(np.abs(x[:, j] - fin[n][j]) > band[n][j])
                    if outside.size:
                        k = outside[-1] + 1
                        if k < tc.size:
                            settle[n][j] = tc[k]
                        else:
                            pending[n][j] = True
        for n, key in zip(names, keys):
            v = [0.0 if np.isnan(x) and not p else float((t_last if p else x) - t_first)
                 for x, p in zip(settle[n], pending[n])]
            out[key] = v if isinstance(out[key], list) else v[0]
    return out


def _stored_torque_ripple(run, w):
    # the moving average of the in-memory version, computed over a buffer that holds each chunk
    # and n rows on either side of the rows finished with it: every row the metric uses gets the
    # same sum as over the whole array
    if run.n_samples < 3 or "tau" not in run:
        return {}
    first = next(run.chunks(["tau"]), None)
    if first is None or first[1].size < 3:
        return {}
    dt = float(np.median(np.diff(first[1])))
    n = max(1, int(round(0.05 / dt)))
    N = run.n_samples
    if N < n:
        return {}
    s2, cnt, done = 0.0, 0, 0
    b0, bt, bx = 0, np.zeros(0), None  # the buffer: global rows [b0, b0 + len(bt))
    for i0, t, sig in run.chunks(["tau"]):
        x = np.asarray(sig["tau"], dtype=float)
        bt = np.concatenate([bt, t])
        bx = x if bx is None else np.concatenate([bx, x])
        end = i0 + t.size
        hi = end if end >= N else end - n  # rows whose average needs no later row
        if hi > done:
            ripple = bx - _moving_average(bx, n)
            lo_l, hi_l = done - b0, hi - b0
            gi = np.arange(done, hi)
            m = _mask(bt[lo_l:hi_l], w) & (gi >= n) & (gi < N - n)
            if np.any(m):
                s2 = s2 + np.sum(ripple[lo_l:hi_l][m] ** 2, axis=0)
                cnt += int(np.sum(m))
            done = hi
        cut = max(0, done - n - b0)  # keep n rows before the first unfinished one
        b0, bt, bx = b0 + cut, bt[cut:], bx[cut:]
    if not cnt:
        return {}
    return {"tau_ripple_rms_Nm": _lst(np.sqrt(s2 / cnt))}


_STORED_EXTRAS = {
    "step_oscillation": _stored_step_oscillation,
    "torque_ripple": _stored_torque_ripple,
    "estimates": _stored_estimates,
    "convergence": _stored_convergence,
}
