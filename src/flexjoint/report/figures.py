"""Figures of the experiments (matplotlib, Agg): PNG and SVG, angles in degrees, labelled.

One generic drawing function, :func:`draw_figure`, turns a
:class:`~flexjoint.experiments.spec.FigureSpec` into a grid. Two runs are overlaid (one panel per
signal and joint); three or more get one row per run so no trace hides another, sharing the y
axis per column except an off-scale run, which gets its own scale (marked). RMSE bars over the
experiment's metric window are optional. Titles are derived from the plotted signals; joints are
numbered from 1. Inputs are saved run results only.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .. import _timeline as _tl  # noqa: E402
from ..experiments.metrics import stored_rms  # noqa: E402
from ..experiments.spec import clip_window  # noqa: E402
from ..sim.result import StoredRun  # noqa: E402
from .envelope import envelope, stored_envelope  # noqa: E402
from .png import PNG_OPTIONS, write_png  # noqa: E402

__all__ = ["SIGNAL_INFO", "SIGNAL_TITLES", "draw_figure", "figure_title", "run_colors", "no_data_text"]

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
    "J_hat": (r"$\hat J$ joint %d", "kg m²", 1.0),
    "payload_mass": (r"learned payload $\hat m_p$", "kg", 1.0),
    "payload_com_x": (r"learned payload $\hat c_{p,x}$", "m", 1.0),
    "payload_com_z": (r"learned payload $\hat c_{p,z}$", "m", 1.0),
}

#: rc settings while a figure is built and saved (see draw_figure)
_RC = {"axes.titley": 1.0}

#: the panels' grid, as rc settings (read once per tick as it is made) instead of a ``grid()`` call per
#: axes, which walks the axes' ticks and is stored as extra keywords replayed on every new tick
_RC_GRID = {"axes.grid": True, "grid.linewidth": 0.3, "grid.alpha": 0.6}

#: and the tick label size of the one-row-per-run layout (instead of ``tick_params`` per axes)
_RC_PER_RUN = {**_RC_GRID, "xtick.labelsize": 7, "ytick.labelsize": 7}

#: False: the same style through the straightforward per-axes calls (``grid``, ``tick_params``), the
#: reference that tests/test_report_figures.py and benchmarks/bench_figures.py compare pixels against
_RC_STYLE = True

#: True: the PNG is written by :func:`flexjoint.report.png.write_png` (every row "up"-filtered, one
#: zlib pass) instead of Pillow, which tries every PNG filter on every row: the same pixels, ~3× less
#: encoding CPU, ~5 % larger files (benchmarks/bench_figures.py)
_FAST_PNG = True

_CTRL_COLORS = {"pid": "tab:blue", "cascaded": "tab:green", "adaptive": "tab:red"}


def _label(sym: str, j: int) -> str:
    """Axis label of joint index j (0-based) numbered from 1; scalar signals have no number."""
    return sym % (j + 1) if "%d" in sym else sym


def _info(sig):
    return SIGNAL_INFO.get(sig, (sig + " %d", "", 1.0))


_KEY_COLORS = {"pid": "tab:blue", "cascaded": "tab:green", "adaptive": "tab:red", "adaptive_i0": "tab:purple",
               "adaptive_paper_z1": "tab:orange", "adaptive_paper_law": "tab:orange"}


def run_colors(keys, controllers) -> dict:
    """A colour per run: fixed per controller for C1/C2/C3; a sequence for variants of one.

    Parameters
    ----------
    keys : sequence of str
        Run keys of one figure, in legend order.
    controllers : sequence of str
        The controller of each key.
    """
    if all(k in _KEY_COLORS for k in keys):
        return {k: _KEY_COLORS[k] for k in keys}
    if len(set(controllers)) == len(controllers):
        return {k: _CTRL_COLORS.get(c, f"C{i}") for i, (k, c) in enumerate(zip(keys, controllers))}
    cmap = plt.get_cmap("viridis")
    m = max(1, len(keys) - 1)
    return {k: cmap(0.9 * i / m) for i, k in enumerate(keys)}


#: what a signal is, for figure titles (mathtext)
SIGNAL_TITLES = {
    "e_theta": r"motor-side tracking error $e_\theta$",
    "e_q": r"link-side tracking error $e_q = q_d - q$",
    "q": r"link angle $q$",
    "q_d": r"reference $q_d$",
    "theta": r"motor angle $\theta$",
    "tau": r"link torque $\tau$",
    "u": r"motor torque command $u$",
    "tau_d": r"desired torque $\tau_d$",
    "tau_f_hat": r"friction compensation $\hat\tau_f$",
    "Phi0_hat": r"$\hat\Phi_0$",
    "Phi1_hat": r"$\hat\Phi_1$",
    "Phi2_hat": r"$\hat\Phi_2$",
    "J_hat": r"$\hat J$",
}

#: a run is drawn on its own y scale when the range of its trace is this many times the median
#: run's (it would flatten the others); the panel says so
OFF_SCALE = 3.0


def figure_title(exp, fig, title_suffix: str = "") -> str:
    """Two lines: what is plotted (from the panels' signals, so it cannot disagree with the
    axes) and the context (trajectory, scenario).

    Parameters
    ----------
    exp : Experiment
        The experiment the figure belongs to.
    fig : FigureSpec
        The figure.
    title_suffix : str
        Appended to the context line (e.g. the scenario).
    """
    seen, parts = set(), []
    for p in fig.panels:
        t = SIGNAL_TITLES.get(p.signal, p.signal)
        if p.signal.startswith("Phi") and p.signal.endswith("_hat"):
            t = "friction estimates " + t
        if t not in seen:
            seen.add(t)
            parts.append(t)
    est = [x for x in parts if x.startswith("friction estimates ")]
    if len(est) > 1:  # "friction estimates Φ̂0, Φ̂1, Φ̂2"
        parts = [x for x in parts if x not in est] + ["friction estimates " + ", ".join(x[19:] for x in est)]
    what = " and ".join(parts)
    wins = {p.window for p in fig.panels}
    if len(wins) == 1 and None not in wins:
        (w,) = wins
        what += f", {w[0]:g}–{w[1]:g} s"
    if fig.rmse_bars:
        sym = {"e_theta": r"$e_\theta$", "e_q": r"$e_q$", "tau": r"$\tau$"}.get(fig.rmse_bars, fig.rmse_bars)
        what += f"; RMSE of {sym} over {exp.window[0]:g}–{exp.window[1]:g} s"
    what = what[0].upper() + what[1:]
    if exp.id in ("run", "runs"):
        ctx = exp.title
    else:
        ctx = f"{exp.trajectory.name.replace('_', '-')} trajectory, {exp.duration:g} s"
        if ":" in exp.title:  # e.g. "C2 robustness: ..." (the part before the colon names the study)
            ctx += f", {exp.title.split(':')[0]}"
    if title_suffix and title_suffix not in ctx:
        ctx += f" — {title_suffix}"
    return f"{exp.id}: {what}\n{ctx}"


def _window(exp, panel, t_end):
    # default window: the experiment's duration (a shared run may be longer)
    return clip_window(panel.window or (0.0, exp.duration), t_end)


def _t_end(res) -> float:
    return float(res.t_end) if isinstance(res, StoredRun) else float(res.t[-1])


def _trace(exp, panel, res, j, scale):
    """(t, y) of a run's signal in the panel's window (min/max envelope), or None."""
    if res is None or res.n_samples == 0 or panel.signal not in res.signals:
        return None
    w = _window(exp, panel, _t_end(res))
    if isinstance(res, StoredRun):
        tt, yy = stored_envelope(res, panel.signal, j, w, scale)
        return tt, yy, w
    m = (res.t >= w[0] - 1e-9) & (res.t <= w[1] + 1e-9)
    x = res.signals[panel.signal]
    y = np.asarray((x[m, j] if x.ndim == 2 else x[m]) * scale, float)
    tt, yy = envelope(res.t[m], y)
    return tt, yy, w


def _short(label: str) -> str:
    return label.split()[0] if label else "?"


def _short_labels(runs) -> list[str]:
    """Row labels: the first word of each label ("C1", "C3'"), or, when those repeat (variants
    of one controller), what follows the "=" ("80 %"), else the whole label."""
    first = [_short(rs.label) for rs, _ in runs]
    if len(set(first)) == len(first):
        return first
    tail = [rs.label.split("=")[-1].strip() if "=" in rs.label else rs.label for rs, _ in runs]
    return tail if len(set(tail)) == len(tail) else [rs.label for rs, _ in runs]


def draw_figure(exp, fig, runs, out_dir, *, title_suffix: str = "", svg: bool = False,
                references=None, absent=None) -> list[Path]:
    """Draw one figure of an experiment from saved results.

    Layout: with up to two runs, one panel per (signal, joint) with the runs overlaid. With
    three or more runs (traces would hide each other), one *row per run* and one column per
    (signal, joint): within a column the runs share the y axis, except a run whose amplitude is
    :data:`OFF_SCALE` × the median run's range (a saturated or oscillating controller), which gets its
    own scale, marked "own scale, ×N" (N = its range over the median range) on the panel,
    instead of flattening the others. RMSE bars (optional) form
    the last row, one panel per joint, log-scaled when the bars differ by more than 30×.

    Parameters
    ----------
    exp : Experiment
    fig : FigureSpec
    runs : list of (RunSpec, RunResult or None)
        In legend order; a run that produced no samples is shown as "no data".
    out_dir : path
    title_suffix : str
        Context for the title (e.g. the scenario), added once.
    svg : bool
        Also write an SVG (vector, for papers; off by default: it takes about as long as the PNG).
    references : dict, optional
        ``{signal: true value (SI; a number, or one per joint)}``: drawn as a dotted horizontal
        line labelled "true value" in every panel of that signal (e.g. fig7's payload, from the
        scenario: :func:`flexjoint.report.findings.true_payload`).
    absent : dict, optional
        ``{run key: status}`` of the runs without data (``missing``, ``incomplete``,
        ``interrupted``, ``error``, ...): a panel without any trace says "no data (runs missing:
        C1, C2)" instead of showing empty axes.

    Returns
    -------
    list of Path
        The PNG (and the SVG) written (``<exp.id>_<fig.name>.png/.svg``).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    keys = [rs.key for rs, _ in runs]
    colors = run_colors(keys, [rs.controller for rs, _ in runs])
    # a fixed title height: matplotlib's automatic one (which moves a title above top-side tick
    # labels; these figures have none, so it lands at 1.0 anyway) measures every axes of the
    # figure at each draw — pixel-identical output, tested in benchmarks/bench_figures.py
    # the rc settings also hold while saving: most ticks are made when the figure is drawn
    per_run = len(runs) >= 3
    style = (_RC_PER_RUN if per_run else _RC_GRID) if _RC_STYLE else {}
    with matplotlib.rc_context({**_RC, **style}):
        if per_run:
            f = _draw_per_run(exp, fig, runs, colors, references or {}, absent or {})
        else:
            f = _draw_overlay(exp, fig, runs, colors, references or {}, absent or {})
        f.suptitle(figure_title(exp, fig, title_suffix), fontsize=10)
        for ax in f.axes:  # an offset ("+5.033e3") above a panel collides with the panel above it
            try:
                ax.ticklabel_format(axis="y", useOffset=False)
            except (AttributeError, TypeError):  # log or categorical axis: no offset to switch off
                pass
            if _RC_STYLE:
                _fix_empty_label_positions(ax)
        base = out_dir / f"{exp.id}_{fig.name}"
        paths = [base.with_suffix(".png")] + ([base.with_suffix(".svg")] if svg else [])
        with _tl.span("savefig", figure=base.name):
            if _FAST_PNG:
                _savefig_atomic(f, paths[0], dpi=110, writer=write_png)
            else:
                _savefig_atomic(f, paths[0], dpi=110, pil_kwargs=PNG_OPTIONS)
        if svg:
            _savefig_atomic(f, paths[1])
    plt.close(f)
    return paths


def _fix_empty_label_positions(ax) -> None:
    """An axis without a label text gets a fixed label position: matplotlib would otherwise place
    the (invisible) label at every draw by measuring all tick labels and the spine again (about a
    fifth of drawing a panel; most panels of the one-row-per-run layout have no x or no y label)."""
    for axis in (ax.xaxis, ax.yaxis):
        if not axis.label.get_text():
            axis.set_label_coords(0.5, 0.5)  # axes coordinates; nothing is drawn there


def _columns(fig):
    return [(p, j) for p in fig.panels for j in p.joints]


def _reference(references, signal, j, scale):
    """The true value of ``signal`` at joint j in plot units, or None."""
    v = references.get(signal)
    if v is None:
        return None
    v = np.asarray(v, float)
    return float((v if v.ndim == 0 else v[j]) * scale)


def _draw_reference(ax, value):
    return ax.axhline(value, color="0.25", ls=":", lw=1.2, zorder=4, label="true value")


def _draw_settling(ax, tt, yy, color, k, signal):
    """A vertical line at the trace's settling time (into ±2 % of its last value, as the
    ``estimates`` metric: a payload's band at least 2 g / 2 mm) and the time."""
    from ..experiments.metrics import SETTLING_BAND, settling_time

    ts = tt[0] + settling_time(tt, yy, SETTLING_BAND, scale=0.1 if signal.startswith("payload_") else None)
    h = ax.axvline(ts, color=color, ls=":", lw=1.0, zorder=2, label="settled (±2 % of final)")
    ax.text(ts, 0.97 - 0.12 * k, f" {ts - tt[0]:.1f} s", transform=ax.get_xaxis_transform(), color=color,
            fontsize=7, va="top")
    return h


#: statuses of a run that has no data yet (it was not run, or not to its end)
_NOT_RUN = ("missing", "incomplete", "interrupted")


def no_data_text(runs, absent, signal=None) -> str:
    """What a panel without any trace says.

    Parameters
    ----------
    runs : list of (RunSpec, RunResult or None)
        The figure's runs.
    absent : dict
        ``{run key: status}`` of the runs without data.
    signal : str, optional
        The panel's signal (named when every run has data but not this signal).

    Returns
    -------
    str
        ``no data (runs missing: C1, C2)``, ``no data (runs failed: C2 error)`` or
        ``no data (no tau saved)``.
    """
    missing = [_short(rs.label) for rs, res in runs if res is None and absent.get(rs.key, "missing") in _NOT_RUN]
    failed = [f"{_short(rs.label)} {absent[rs.key]}" for rs, res in runs
              if res is None and absent.get(rs.key, "missing") not in _NOT_RUN]
    parts = ([f"runs missing: {', '.join(missing)}"] if missing else []) + (
        [f"runs failed: {', '.join(failed)}"] if failed else [])
    if not parts and signal is not None:
        parts = [f"no {signal} saved"]
    return "no data" + (f" ({'; '.join(parts)})" if parts else "")


def _no_data(ax, text) -> None:
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", fontsize=8, color="0.4", wrap=True)
    ax.set_xticks([])
    ax.set_yticks([])


def _draw_per_run(exp, fig, runs, colors, references, absent):
    cols = _columns(fig)
    nr, nc = len(runs), len(cols)
    bars = fig.rmse_bars is not None
    bj = fig.panels[0].joints
    width = min(13.0, max(7.5, 2.55 * nc + 1.5))
    row_h = 1.35
    leg = 0.3 + 0.2 * -(-nr // 3)  # legend: 3 labels per line
    bar_h, gap = (1.6, 0.75) if bars else (0.0, 0.0)  # gap: time axis label + bar titles
    height = row_h * nr + 0.8 + 0.45 + leg + bar_h + gap
    f = plt.figure(figsize=(width, height))
    top = 1 - 0.8 / height
    bottom = (leg + 0.45 + bar_h + gap) / height
    gs = f.add_gridspec(nr, nc, left=1.3 / width, right=1 - 0.2 / width, top=top, bottom=bottom,
                        hspace=0.16, wspace=0.42)
    shorts = _short_labels(runs)
    axes = np.empty((nr, nc), dtype=object)
    rc = matplotlib.rcParams  # inside draw_figure's rc_context, which restores it
    for c in range(nc):
        for r in range(nr):
            if _RC_STYLE:  # shared time axis: numbers on the last row only
                rc["xtick.labelbottom"] = r == nr - 1
            axes[r, c] = f.add_subplot(gs[r, c], sharex=axes[0, c] if r else None)
    rc["xtick.labelbottom"] = True
    for c, (panel, j) in enumerate(cols):
        sym, unit, scale = _info(panel.signal)
        traces = [_trace(exp, panel, res, j, scale) for _, res in runs]
        amps = [float(np.ptp(tr[1])) if tr is not None and tr[1].size and np.all(np.isfinite(tr[1]))
                else np.nan for tr in traces]  # range of the trace in the window
        finite = [a for a in amps if np.isfinite(a)]
        med = float(np.median(finite)) if finite else 0.0
        own = [np.isfinite(a) and med > 0 and a > OFF_SCALE * med for a in amps]
        shared = [tr for tr, o in zip(traces, own) if tr is not None and not o and tr[1].size]
        lim = None
        if shared:
            lo = min(float(np.min(tr[1])) for tr in shared)
            hi = max(float(np.max(tr[1])) for tr in shared)
            pad = 0.08 * (hi - lo) if hi > lo else max(abs(hi), 1e-12)
            lim = (lo - pad, hi + pad)
        for r, ((rs, res), tr) in enumerate(zip(runs, traces)):
            ax = axes[r, c]  # grid and tick label size: from _RC_PER_RUN
            if not _RC_STYLE:
                ax.grid(True, lw=0.3, alpha=0.6)
                ax.tick_params(labelsize=7)
                if r < nr - 1:
                    ax.tick_params(labelbottom=False)
            # plain tick numbers: an offset or ×10ⁿ label above the axes would collide with the row above
            ax.yaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:.6g}"))
            if tr is None:
                why = "no data" if res is None else f"no {panel.signal}" if panel.signal not in res.signals else "empty"
                if res is not None and res.status != "ok":
                    why += f" ({res.status})"
                elif res is None:
                    why += f" (run {absent.get(rs.key, 'missing')})"
                ax.text(0.5, 0.5, why, transform=ax.transAxes, ha="center", va="center", fontsize=8, color="0.4")
                ax.set_yticks([])
            else:
                tt, yy, w = tr
                ax.plot(tt, yy, color=colors[rs.key], lw=0.8)
                ax.set_xlim(w[0], w[1])
                ref = _reference(references, panel.signal, j, scale)
                if ref is not None:
                    _draw_reference(ax, ref)
                if own[r]:
                    ax.text(0.99, 0.95, f"own scale, ×{amps[r] / med:.2g}", transform=ax.transAxes,
                            ha="right", va="top", fontsize=6.5, color="tab:red",
                            bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.8))
                elif lim is not None:
                    ax.set_ylim(*lim)
                if res.status != "ok":
                    ax.text(0.01, 0.05, res.status, transform=ax.transAxes, fontsize=7, color="tab:red")
            if c == 0:
                ax.set_ylabel(shorts[r], fontsize=9, color=colors[rs.key], rotation=0, ha="right",
                              va="center", fontweight="bold")
            if r == 0:
                lab = _label(sym, j)
                ax.set_title(f"{lab} [{unit}]" if unit else lab, fontsize=9)
            if r == nr - 1:
                ax.set_xlabel("time [s]", fontsize=8)
    if bars:
        gb = f.add_gridspec(1, nc, left=1.3 / width, right=1 - 0.2 / width, top=(leg + 0.45 + bar_h) / height,
                            bottom=(leg + 0.45) / height, wspace=0.42)
        rc["axes.grid.axis"] = "y"
        for c, j in enumerate(bj):
            _bars(f.add_subplot(gb[0, c]), exp, fig, runs, colors, j, styled=_RC_STYLE, absent=absent)
    # legend of the full labels (the rows carry the short ones)
    handles = [plt.Line2D([], [], color=colors[rs.key], lw=2) for rs, _ in runs]
    labels = [rs.label for rs, _ in runs]
    if any(p.signal in references for p, _ in cols):
        handles.append(plt.Line2D([], [], color="0.25", ls=":", lw=1.2))
        labels.append("true value")
    f.legend(handles, labels, loc="lower center", ncol=min(3, len(labels)), fontsize=7.5,
             frameon=False, bbox_to_anchor=(0.5, 0.0))
    return f


def _bars(ax, exp, fig, runs, colors, j, styled=False, absent=None):
    """RMSE bars of joint j; ``styled``: the y grid and tick label size come from the rc settings."""
    sym, unit, scale = _info(fig.rmse_bars)
    vals, cols = [], []
    for rs, res in runs:
        v = np.nan
        if isinstance(res, StoredRun) and res.n_samples and fig.rmse_bars in res:
            r = stored_rms(res, fig.rmse_bars, clip_window(exp.window, res.t_end), scale)
            v = float(np.atleast_1d(r)[j]) if np.ndim(r) else float(r)
        elif res is not None and res.t.size and fig.rmse_bars in res.signals:
            w = clip_window(exp.window, float(res.t[-1]))
            m = (res.t >= w[0] - 1e-9) & (res.t <= w[1] + 1e-9)
            if np.any(m):
                v = float(np.sqrt(np.mean((res.signals[fig.rmse_bars][m, j] * scale) ** 2)))
        vals.append(v)
        cols.append(colors[rs.key])
    labels = _short_labels(runs)
    xs = np.arange(len(vals))
    ax.bar(xs, np.nan_to_num(vals), color=cols, width=0.7)
    pos = [v for v in vals if np.isfinite(v) and v > 0]
    log = len(pos) > 1 and max(pos) / min(pos) > 30
    if log:
        ax.set_yscale("log")  # very different bars: keep the small ones readable
        ax.set_ylim(min(pos) / 3, max(pos) * 8)
    elif pos:
        ax.set_ylim(0, max(pos) * 1.3)
    for x, v in zip(xs, vals):
        y = (min(pos) / 3 if log else 0) if (not np.isfinite(v) or v <= 0) else v
        ax.text(x, y, "n/a" if np.isnan(v) else f"{v:.2g}", ha="center", va="bottom", fontsize=6.5)
    if not pos and not any(np.isfinite(v) for v in vals):
        ax.text(0.5, 0.5, no_data_text(runs, absent or {}), transform=ax.transAxes, ha="center", va="center",
                fontsize=7, color="0.4", wrap=True)
        ax.set_yticks([])
    ax.set_xticks(xs, labels, fontsize=7.5)
    if not styled:
        ax.tick_params(axis="y", labelsize=7)
        if _RC_STYLE:
            ax.xaxis.grid(False)  # the rc grid (_RC_GRID) is on both axes; bars need the y lines only
        else:
            ax.grid(True, axis="y", lw=0.3, alpha=0.6)
    ax.set_title(f"RMSE {_label(sym, j)} [{unit}]", fontsize=8.5)


def _draw_overlay(exp, fig, runs, colors, references, absent):
    nrows = max(len(p.joints) for p in fig.panels)
    ncols = len(fig.panels) + (1 if fig.rmse_bars else 0)
    width = [3.0] * len(fig.panels) + ([1.3] if fig.rmse_bars else [])
    width_in = max(7.0, 4.2 * len(fig.panels) + (2.6 if fig.rmse_bars else 0))
    # RMSE bars carry a title above and run labels below: 0.3 in more between rows, so that a bar
    # panel's title clears the run labels of the one above it
    gap = 0.45 + (0.3 if fig.rmse_bars else 0.0)
    f, axes = plt.subplots(nrows, ncols, figsize=(width_in, 2.3 * nrows + 1.2 + (gap - 0.45) * (nrows - 1)),
                           squeeze=False, gridspec_kw={"width_ratios": width})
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
            for k, (rs, res) in enumerate(runs):
                tr = _trace(exp, panel, res, j, scale)
                if tr is None:
                    continue
                tt, yy, w = tr
                (h,) = ax.plot(tt, yy, color=colors[rs.key], lw=1.1, label=rs.label, ls="-" if k == 0 else "--",
                               zorder=3 - k)
                handles.setdefault(rs.key, h)
                ax.set_xlim(w[0], w[1])
                if yy.size and np.all(np.isfinite(yy)):
                    ranges.append((_short(rs.label), float(np.min(yy)), float(np.max(yy))))
                if fig.settling and yy.size:
                    handles.setdefault("settled", _draw_settling(ax, tt, yy, colors[rs.key], k, panel.signal))
            if not ax.lines:  # no run has data for this panel: say why instead of empty 0–1 axes
                _no_data(ax, no_data_text(runs, absent, panel.signal))
            ref = _reference(references, panel.signal, j, scale) if ax.lines else None
            if ref is not None:
                handles.setdefault("true value", _draw_reference(ax, ref))
            _clip_outlier(ax, ranges)
            lab = _label(sym, j)
            ax.set_ylabel(f"{lab} [{unit}]" if unit else lab)  # grid: from _RC_GRID
            if not _RC_STYLE:
                ax.grid(True, lw=0.3, alpha=0.6)
            if r == len(panel.joints) - 1:
                ax.set_xlabel("time [s]")
    if fig.rmse_bars:
        bj = fig.panels[0].joints
        for r in range(nrows):
            if r >= len(bj):
                axes[r, -1].set_visible(False)
                continue
            _bars(axes[r, -1], exp, fig, runs, colors, bj[r], absent=absent)
    if handles:
        f.legend(list(handles.values()), [h.get_label() for h in handles.values()], loc="lower center",
                 ncol=min(4, len(handles)), fontsize=8, frameon=False)
    wi, hi = f.get_size_inches()
    f.subplots_adjust(left=1.0 / wi, right=1 - 0.15 / wi, top=1 - 0.75 / hi, bottom=(0.95 if handles else 0.6) / hi,
                      wspace=1.45 / (wi / ncols), hspace=gap / (hi / nrows))
    return f


def _savefig_atomic(f, path: Path, writer=None, **kw) -> None:
    """``savefig`` into a temporary sibling, then rename (a reader never sees half a file).
    ``writer(f, file, dpi)``: writes the file instead of ``savefig`` (see :func:`.png.write_png`)."""
    import os

    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        if writer is None:
            f.savefig(tmp, format=path.suffix[1:], **kw)
        else:
            writer(f, tmp, **kw)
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


_SUB = str.maketrans("0123456789", "₀₁₂₃₄₅₆₇₈₉")


def _sub(i: int) -> str:
    return str(i).translate(_SUB)
