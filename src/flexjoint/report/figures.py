"""Figures of the experiments (matplotlib, Agg): PNG and SVG, angles in degrees, labelled.

One generic drawing function, :func:`draw_figure`, turns a
:class:`~flexjoint.experiments.spec.FigureSpec` into a grid: one column per panel (signal over a
time window), one row per joint, one line per run (legend = the run's label, e.g. "C1 PID"), plus
an optional RMSE bar-chart column computed over the experiment's metric window. Inputs are saved
run results only.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..experiments.spec import clip_window  # noqa: E402

__all__ = ["SIGNAL_INFO", "draw_figure", "run_colors", "envelope"]

#: signal -> (symbol, unit, scale from SI)
SIGNAL_INFO = {
    "e_theta": (r"$e_{\theta %d}$", "deg", 180.0 / np.pi),
    "e_q": (r"$e_{q %d}$", "deg", 180.0 / np.pi),
    "q": (r"$q_{%d}$", "deg", 180.0 / np.pi),
    "q_d": (r"$q_{d %d}$", "deg", 180.0 / np.pi),
    "theta": (r"$\theta_{%d}$", "deg", 180.0 / np.pi),
    "tau": (r"$\tau_{%d}$", "Nm", 1.0),
    "u": (r"$u_{%d}$", "Nm", 1.0),
    "tau_d": (r"$\tau_{d %d}$", "Nm", 1.0),
    "tau_f_hat": (r"$\hat\tau_{f %d}$", "Nm", 1.0),
    "Phi0_hat": (r"$\hat\Phi_{0}$ joint %d", "Nm/rad", 1.0),
    "Phi1_hat": (r"$\hat\Phi_{1}$ joint %d", "Nm s/rad", 1.0),
    "Phi2_hat": (r"$\hat\Phi_{2}$ joint %d", "Nm s/rad", 1.0),
}

#: points per line drawn (min/max envelope beyond that, see :func:`envelope`)
MAX_POINTS = 4000

_CTRL_COLORS = {"pid": "tab:blue", "cascaded": "tab:green", "adaptive": "tab:red"}


def _info(sig):
    return SIGNAL_INFO.get(sig, (sig + " %d", "", 1.0))


_KEY_COLORS = {"pid": "tab:blue", "cascaded": "tab:green", "adaptive": "tab:red", "adaptive_i0": "tab:purple",
               "adaptive_paper_z1": "tab:orange"}


def run_colors(keys, controllers) -> dict:
    """A colour per run: fixed per controller for C1/C2/C3; a sequence for variants of one."""
    if all(k in _KEY_COLORS for k in keys):
        return {k: _KEY_COLORS[k] for k in keys}
    if len(set(controllers)) == len(controllers):
        return {k: _CTRL_COLORS.get(c, f"C{i}") for i, (k, c) in enumerate(zip(keys, controllers))}
    cmap = plt.get_cmap("viridis")
    m = max(1, len(keys) - 1)
    return {k: cmap(0.9 * i / m) for i, k in enumerate(keys)}


def draw_figure(exp, fig, runs, out_dir, *, title_suffix: str = "") -> list[Path]:
    """Draw one figure of an experiment from saved results.

    Parameters
    ----------
    exp : Experiment
    fig : FigureSpec
    runs : list of (RunSpec, RunResult or None)
        In legend order; a run that produced no samples is left out of the plots.
    out_dir : path
    title_suffix : str
        Appended to the title (e.g. the scenario name).

    Returns
    -------
    list of Path
        The PNG and the SVG written (``<exp.id>_<fig.name>.png/.svg``).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    nrows = max(len(p.joints) for p in fig.panels)
    ncols = len(fig.panels) + (1 if fig.rmse_bars else 0)
    width = [3.0] * len(fig.panels) + ([1.0] if fig.rmse_bars else [])
    width_in = max(7.0, 4.2 * len(fig.panels) + (2.2 if fig.rmse_bars else 0))
    f, axes = plt.subplots(nrows, ncols, figsize=(width_in, 2.3 * nrows + 0.9),
                           squeeze=False, gridspec_kw={"width_ratios": width})
    keys = [rs.key for rs, _ in runs]
    colors = run_colors(keys, [rs.controller for rs, _ in runs])
    handles = {}
    for c, panel in enumerate(fig.panels):
        sym, unit, scale = _info(panel.signal)
        for r in range(nrows):
            ax = axes[r, c]
            if r >= len(panel.joints):
                ax.set_visible(False)
                continue
            j = panel.joints[r]
            ranges = []  # (label, min, max) of every drawn run, for the outlier rule below
            for rs, res in runs:
                if res is None or res.t.size == 0 or panel.signal not in res.signals:
                    continue
                t = res.t
                # default window: the experiment's duration (a shared run may be longer)
                w = clip_window(panel.window or (0.0, exp.duration), float(t[-1]))
                m = (t >= w[0] - 1e-9) & (t <= w[1] + 1e-9)
                x = res.signals[panel.signal]
                y = (x[m, j] if x.ndim == 2 else x[m]) * scale
                lw = 0.9 if len(runs) > 2 else 1.1
                tt, yy = envelope(t[m], np.asarray(y, float))
                (h,) = ax.plot(tt, yy, color=colors[rs.key], lw=lw, label=rs.label)
                handles.setdefault(rs.key, h)
                ax.set_xlim(w[0], w[1])
                if yy.size and np.all(np.isfinite(yy)):
                    ranges.append((rs.label.split()[0], float(np.min(yy)), float(np.max(yy))))
            _clip_outlier(ax, ranges)
            lab = sym % (j + 1)
            ax.set_ylabel(f"{lab} [{unit}]" if unit else lab)
            ax.grid(True, lw=0.3, alpha=0.6)
            if r == len(panel.joints) - 1:
                ax.set_xlabel("time [s]")
    if fig.rmse_bars:
        sym, unit, scale = _info(fig.rmse_bars)
        bj = fig.panels[0].joints
        for r in range(nrows):
            ax = axes[r, -1]
            if r >= len(bj):
                ax.set_visible(False)
                continue
            j = bj[r]
            vals, cols, labels = [], [], []
            for rs, res in runs:
                v = np.nan
                if res is not None and res.t.size and fig.rmse_bars in res.signals:
                    w = clip_window(exp.window, float(res.t[-1]))
                    m = (res.t >= w[0] - 1e-9) & (res.t <= w[1] + 1e-9)
                    if np.any(m):
                        v = float(np.sqrt(np.mean((res.signals[fig.rmse_bars][m, j] * scale) ** 2)))
                vals.append(v)
                cols.append(colors[rs.key])
                labels.append(rs.label.split()[0])
            xs = np.arange(len(vals))
            ax.bar(xs, np.nan_to_num(vals), color=cols)
            for x, v in zip(xs, vals):
                ax.text(x, 0 if np.isnan(v) else v, "n/a" if np.isnan(v) else f"{v:.3g}", ha="center",
                        va="bottom", fontsize=7)
            pos = [v for v in vals if np.isfinite(v) and v > 0]
            if len(pos) > 1 and max(pos) / min(pos) > 30:
                ax.set_yscale("log")  # very different bars: keep the small ones readable
            ax.set_xticks(xs, labels, fontsize=8)
            ax.set_ylabel(f"RMSE {sym % (j + 1)} [{unit}]")
            ax.grid(True, axis="y", lw=0.3, alpha=0.6)
            if r == len(bj) - 1:
                ax.set_xlabel(f"RMSE over {exp.window[0]:g}–{exp.window[1]:g} s", fontsize=8)
    title = f"{exp.id}: {exp.title}" + (f" — {title_suffix}" if title_suffix else "")
    f.suptitle(title, fontsize=10)
    if handles:
        f.legend(list(handles.values()), [h.get_label() for h in handles.values()], loc="lower center",
                 ncol=min(4 if len(handles) <= 4 else 3, len(handles)), fontsize=8, frameon=False)
    # fixed margins in inches (tight_layout costs ~1 s per figure and is not needed here)
    wi, hi = f.get_size_inches()
    f.subplots_adjust(left=1.15 / wi, right=1 - 0.15 / wi, top=1 - 0.45 / hi, bottom=(0.95 if handles else 0.6) / hi,
                      wspace=1.2 / (wi / ncols), hspace=0.45 / (hi / nrows))
    base = out_dir / f"{exp.id}_{fig.name}"
    paths = [base.with_suffix(".png"), base.with_suffix(".svg")]
    _savefig_atomic(f, paths[0], dpi=110)
    _savefig_atomic(f, paths[1])
    plt.close(f)
    return paths


def _savefig_atomic(f, path: Path, **kw) -> None:
    """``savefig`` into a temporary sibling, then rename (a reader never sees half a file)."""
    import os

    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        f.savefig(tmp, format=path.suffix[1:], **kw)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _clip_outlier(ax, ranges, factor: float = 20.0) -> None:
    """If one run's curve is ``factor`` × larger than every other's (a diverging or oscillating
    controller), scale the axis to the others and say so on the plot, so they stay readable."""
    if len(ranges) < 3:
        return
    amp = sorted(((max(abs(lo), abs(hi)), lab) for lab, lo, hi in ranges), reverse=True)
    (a0, lab0), (a1, _) = amp[0], amp[1]
    if a1 <= 0 or a0 < factor * a1:
        return
    lo = min(r[1] for r in ranges if r[0] != lab0)
    hi = max(r[2] for r in ranges if r[0] != lab0)
    pad = 0.15 * (hi - lo) if hi > lo else a1
    ax.set_ylim(lo - pad, hi + pad)
    ax.text(0.01, 0.97, f"{lab0} off scale (max |·| = {a0:.3g})", transform=ax.transAxes, fontsize=7,
            va="top", ha="left", color="0.3")


def envelope(t, y, max_points: int = MAX_POINTS):
    """Min/max decimation for drawing: at most ``max_points`` points, every local extreme kept.

    The samples are cut into ``max_points // 2`` buckets; each bucket contributes its minimum and
    its maximum in time order, so peaks and the oscillation envelope look as in the full data
    (a line plot cannot show more detail at figure resolution anyway).
    """
    n = t.size
    if n <= max_points:
        return t, y
    nb = max_points // 2
    edges = np.linspace(0, n, nb + 1).astype(int)
    lo = np.minimum.reduceat(y, edges[:-1])
    hi = np.maximum.reduceat(y, edges[:-1])
    idx = np.arange(n)
    # positions of the extremes inside each bucket
    imin = np.array([a + int(np.argmin(y[a:b])) for a, b in zip(edges[:-1], edges[1:])])
    imax = np.array([a + int(np.argmax(y[a:b])) for a, b in zip(edges[:-1], edges[1:])])
    first = np.minimum(imin, imax)
    second = np.maximum(imin, imax)
    order = np.stack([first, second], axis=1).ravel()
    del lo, hi, idx
    return t[order], y[order]


_SUB = str.maketrans("0123456789", "₀₁₂₃₄₅₆₇₈₉")


def _sub(i: int) -> str:
    return str(i).translate(_SUB)
