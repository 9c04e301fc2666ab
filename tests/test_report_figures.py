"""Figures show their comparison: one row per run for 3+ runs, an off-scale run on its own marked
scale, titles from the plotted signals, consistent windows, joints numbered from 1."""

import numpy as np
import pytest

import flexjoint.report.figures as F
from flexjoint.experiments.paper import get_experiments
from flexjoint.experiments.spec import Experiment, FigureSpec, Panel, RunSpec, TrajectorySpec
from flexjoint.sim import RunResult


def _runs(amps):
    t = np.arange(2000) * 1e-3
    out = []
    for i, a in enumerate(amps):
        x = np.stack([a * np.sin(7 * t + k) for k in range(3)], axis=1)
        out.append((RunSpec.of(f"k{i}", f"C{i + 1} ctrl", "pid"), RunResult(t, {"e_q": x, "tau": x})))
    return out


def _exp(runs):
    return Experiment("figX", "Something: else", TrajectorySpec("periodic"), 2.0, tuple(r for r, _ in runs),
                      (0.5, 2.0), ())


@pytest.fixture
def captured(monkeypatch):
    figs = []
    monkeypatch.setattr(F, "_savefig_atomic", lambda f, p, **kw: figs.append(f))
    monkeypatch.setattr(F.plt, "close", lambda f: None)
    return figs


def test_three_runs_get_one_row_each_and_off_scale_run_its_own_scale(captured, tmp_path):
    runs = _runs([1.0, 1.2, 100.0, 0.9])
    fs = FigureSpec("e_q", (Panel("e_q", (0, 1, 2)),), rmse_bars="e_q")
    F.draw_figure(_exp(runs), fs, runs, tmp_path, title_suffix="scenario paper")
    f = captured[0]
    ts = [a for a in f.axes if a.get_xlabel() == "time [s]" or not a.get_title().startswith("RMSE")]
    grid = [a for a in ts if not a.get_title().startswith("RMSE")]
    assert len(grid) == 4 * 3  # a row per run, a column per joint
    assert len([a for a in f.axes if a.get_title().startswith("RMSE")]) == 3
    col0 = grid[:4]  # first column (axes created column by column)
    marked = [any("own scale" in t.get_text() for t in a.texts) for a in col0]
    assert marked == [False, False, True, False]
    lims = {a.get_ylim() for i, a in enumerate(col0) if i != 2}
    assert len(lims) == 1  # the others share one y axis
    assert col0[2].get_ylim()[1] > 5000 and list(lims)[0][1] < 100  # degrees
    assert grid[0].get_title() == "$e_{q 1}$ [deg]" and grid[8].get_title() == "$e_{q 3}$ [deg]"
    title = f._suptitle.get_text()
    assert title.startswith("figX: Link-side tracking error") and "RMSE of $e_q$ over 0.5–2 s" in title
    assert title.count("scenario paper") == 1


def test_two_runs_are_overlaid(captured, tmp_path):
    runs = _runs([1.0, 2.0])
    fs = FigureSpec("tau", (Panel("tau", (0,)),))
    F.draw_figure(_exp(runs), fs, runs, tmp_path)
    (ax,) = [a for a in captured[0].axes if a.get_visible()]
    assert len(ax.lines) == 2 and ax.get_ylabel() == r"$\tau_{1}$ [Nm]"
    assert captured[0]._suptitle.get_text().startswith("figX: Link torque")


def test_paper_figures_are_consistent():
    for e in get_experiments(None):
        for fs in e.figures:
            assert len({p.window for p in fs.panels}) == 1, (e.id, fs.name)  # one window per figure
            title = F.figure_title(e, fs, "scenario paper")
            sigs = {p.signal for p in fs.panels}
            if sigs == {"e_q"}:
                assert "Link-side" in title and "Motor-side" not in title, (e.id, fs.name)
            if sigs == {"e_theta"}:
                assert "Motor-side" in title and "Link-side" not in title
            if "tau" in sigs and "e_theta" not in sigs:
                assert "torque" in title
    fig10 = get_experiments(["fig10"])[0]
    assert all(p.joints == (1, 2) for fs in fig10.figures for p in fs.panels)  # joint 1 does not move


def test_vectorised_envelope_equals_the_per_bucket_loop():
    from flexjoint.report.envelope import _envelope_loop, envelope

    rng = np.random.default_rng(0)
    for n, mp in [(4001, 4000), (10_000, 4000), (12_345, 4000), (120_001, 4000), (999, 10), (1000, 7), (50, 2)]:
        t = np.arange(n) / 1000.0
        for y in (rng.standard_normal(n), rng.integers(-3, 3, n).astype(float),  # ties
                  np.cumsum(rng.standard_normal(n)).astype(np.float32)):
            y = y.copy()
            if n > 100:  # NaN and inf inside buckets
                y[rng.integers(0, n, 5)] = np.nan
                y[rng.integers(0, n, 3)] = np.inf
                y[rng.integers(0, n, 3)] = -np.inf
            ta, ya = envelope(t, y, mp)
            tb, yb = _envelope_loop(t, y, mp)
            assert ta.size <= mp and ta.size == tb.size
            np.testing.assert_array_equal(ta, tb)
            np.testing.assert_array_equal(ya, yb)
    t = np.arange(100.0)
    assert envelope(t, t, 4000)[0] is t  # short traces are not decimated


def test_run_workers_draw_the_figures_once_their_runs_are_saved(tmp_path):
    """reproduce's follow-ups: the run pool draws each figure after its runs are saved; the PNG
    equals the one drawn in this process from the same runs, and build_report keeps it."""
    import matplotlib.image as mpimg

    from flexjoint.experiments import expand_runs
    from flexjoint.experiments.runner import run_jobs
    from flexjoint.report.figure_jobs import draw_figures, figure_followups
    from flexjoint.report.runs import load_runs

    exps = get_experiments(["fig3"])
    jobs, mapping = expand_runs(exps, "paper", horizon=0.2)
    fus = figure_followups(exps, mapping, tmp_path / "runs", tmp_path / "figures", "paper")
    assert len(fus) == len(exps[0].figures) and all(f.needs == frozenset(mapping["fig3"].values()) for f in fus)
    infos = run_jobs(jobs, tmp_path / "runs", workers=2, show_progress=False, after=fus)
    assert [i["status"] for i in infos] == ["ok"] * len(jobs)
    assert all(f.done and f.error is None for f in fus), [f.error for f in fus]
    last_run = max((tmp_path / "runs" / j.run_id / "meta.json").stat().st_mtime for j in jobs)
    for f in fus:
        (png,) = f.result
        assert png.stat().st_mtime >= last_run
    runs = load_runs(tmp_path / "runs", [j.run_id for j in jobs])
    figs = draw_figures(exps, mapping, runs, tmp_path / "runs", tmp_path / "again", "paper", drawn=fus)
    assert figs["fig3"] == [f.result[0] for f in sorted(fus, key=lambda f: [x.name for x in exps[0].figures].index(f.args[1].name))]
    assert not (tmp_path / "again").exists()  # nothing left to draw
    ref = draw_figures(exps, mapping, runs, tmp_path / "runs", tmp_path / "ref", "paper")
    for p, q in zip(figs["fig3"], ref["fig3"]):
        assert p.name == q.name
        np.testing.assert_array_equal(mpimg.imread(p), mpimg.imread(q))


def test_fig7_payload_figure_draws_the_scenarios_true_payload(captured, tmp_path, monkeypatch):
    """fig7's payload panels carry a "true value" line at the scenario's payload (0.5 kg at
    z = 0.6 m on miro3/paper, from the plant model, not a constant of the figure code)."""
    import flexjoint.report.figure_jobs as FJ
    import flexjoint.report.runs as RR
    from flexjoint.report.findings import true_payload

    tp = true_payload("paper")
    assert tp["payload_mass"] == pytest.approx(0.5) and tp["payload_com_z"] == pytest.approx(0.6)
    assert true_payload("ideal")["payload_mass"] == 0.0
    fig7 = get_experiments(["fig7"])[0]
    fs = next(f for f in fig7.figures if f.name == "payload")
    t = np.arange(2000) * 0.04
    res = RunResult(t, {"payload_mass": 0.4 * (1 - np.exp(-t / 10)), "payload_com_x": 0 * t, "payload_com_z": 0.5 + 0 * t})
    monkeypatch.setattr(RR, "load_runs", lambda *a, **k: {rid: res for rid in {"r0", "r1"}})
    mapping = {rs.key: f"r{i}" for i, rs in enumerate(fig7.runs)}
    FJ._draw_one(fig7, fs, mapping, tmp_path, tmp_path, "paper")
    f = captured[0]
    vis = [a for a in f.axes if a.get_visible()]
    refs = [[ln.get_ydata()[0] for ln in a.lines if ln.get_label() == "true value"] for a in vis]
    assert refs == [[pytest.approx(0.5)], [pytest.approx(0.0)], [pytest.approx(0.6)]]  # mass, com x, com z
    assert "true value" in [t.get_text() for t in f.legends[0].get_texts()]
    # the settling time of the mass trace 0.4(1 − e^{−t/10}) (into ±2 % of its value at 80 s) is
    # marked: it enters the band where e^{−t/10} ≤ 0.02·(1 − e^{−8}) + e^{−8}
    ts = [ln.get_xdata()[0] for ln in vis[0].lines if ln.get_label().startswith("settled")]
    expect = -10 * np.log(0.02 * (1 - np.exp(-8.0)) + np.exp(-8.0))
    assert ts and all(abs(x - expect) < 0.1 for x in ts), (ts, expect)
    # the convergence figure: every estimate of every joint with the plant's value
    fc = next(f for f in fig7.figures if f.name == "convergence")
    res2 = RunResult(t, {k: np.ones((t.size, 3)) for k in ("J_hat", "Phi0_hat", "Phi1_hat", "Phi2_hat")})
    monkeypatch.setattr(RR, "load_runs", lambda *a, **k: {rid: res2 for rid in {"r0", "r1"}})
    captured.clear()
    FJ._draw_one(fig7, fc, mapping, tmp_path, tmp_path, "paper")
    vis = [a for a in captured[0].axes if a.get_visible()]
    refs = [[ln.get_ydata()[0] for ln in a.lines if ln.get_label() == "true value"] for a in vis]
    from flexjoint.report.findings import true_estimates
    te = true_estimates("paper")
    assert len(vis) == 12 and te["J_hat"][1] == pytest.approx(1.1 * 1.5)
    # Φ̂₀'s line: the plant's Coulomb level (1.2 × in `paper`) in the model's terms, σ₀,nom × 1.2
    assert te["Phi0_hat"][1] == pytest.approx(1.2 * 5033.382)
    # axes row by row (joints), columns J, Φ₀, Φ₁, Φ₂
    assert refs[0] == [pytest.approx(te["J_hat"][0])] and refs[5] == [pytest.approx(te["Phi0_hat"][1])]
    # without references (other figures) no such line
    captured.clear()
    FJ._draw_one(fig7, fs, mapping, tmp_path, tmp_path, "nonexistent-scenario")
    assert not any(ln.get_label() == "true value" for a in captured[0].axes for ln in a.lines)


def test_fig7_summary_reports_the_learned_payload(tmp_path):
    """fig7's summary entry of C3 carries its estimates and the learned payload (mass and centre of
    mass over time), which the report's C3 section shows beside the true payload."""
    from flexjoint.report.reproduce import reproduce
    from flexjoint.report.findings import learned_payload

    out = tmp_path / "r"
    reproduce(out, only=["fig7"], workers=1, horizon=21.0, show_progress=False)
    import json

    s = json.loads((out / "summary.json").read_text())
    c = s["experiments"]["fig7"]["controllers"]["adaptive"]
    assert len(c["Phi0_hat_final"]) == 3
    p = learned_payload(s)
    assert p is not None and 0.2 < p["payload_mass_at_20s_kg"] < 0.8, p
    assert len(p["payload_com_at_20s_m"]) == 3
    html = (out / "report.html").read_text()
    assert "Payload learned by C3 on the tool body" in html and "True (scenario paper): mass 0.5" in html


@pytest.mark.parametrize("layout", ["per_run", "overlay"])
def test_rc_styled_figures_equal_the_straightforward_per_axes_calls(tmp_path, monkeypatch, layout):
    """Grid, tick label size and hidden shared-x labels set through rc settings, fixed positions
    for empty axis labels (figures._RC_STYLE) and our PNG writer (figures._FAST_PNG) give the same
    pixels as grid()/tick_params() per axes, matplotlib's automatic label placement and Pillow: one-row-per-run with a "no data" run, an
    off-scale run, RMSE bars (one log-scaled) and a reference line; and the overlay with bars."""
    import matplotlib.image as mpimg

    if layout == "per_run":
        runs = _runs([1.0, 1.2, 100.0, 0.9]) + [(RunSpec.of("k9", "C9 none", "pid"), None)]
        fs = FigureSpec("e_q", (Panel("e_q", (0, 2)), Panel("tau", (1,))), rmse_bars="e_q")
    else:
        runs = _runs([1.0, 0.02])
        fs = FigureSpec("e_q", (Panel("e_q", (0, 1, 2)), Panel("tau", (0,))), rmse_bars="e_q")
    refs = {"tau": [0.5, -0.25, 0.1]}
    out = {}
    from PIL import Image

    info = {}
    for fast in (False, True):  # our PNG writer (_FAST_PNG) against Pillow's, too
        monkeypatch.setattr(F, "_RC_STYLE", fast)
        monkeypatch.setattr(F, "_FAST_PNG", fast)
        (png,) = F.draw_figure(_exp(runs), fs, runs, tmp_path / str(fast), title_suffix="scenario x", references=refs)
        out[fast] = mpimg.imread(png)
        with Image.open(png) as im:
            im.verify()
        with Image.open(png) as im:
            info[fast] = (im.mode, im.size, im.info)
    assert out[True].shape == out[False].shape and out[True].std() > 0
    np.testing.assert_array_equal(out[True], out[False])
    assert info[True] == info[False]  # RGBA, size, Software text and dpi as matplotlib writes them
    # and the rc path is the one taken (the comparison above is not between two equal code paths)
    monkeypatch.setattr(F, "_RC_STYLE", True)
    figs = []
    monkeypatch.setattr(F, "_savefig_atomic", lambda f, p, **kw: figs.append(f))
    monkeypatch.setattr(F.plt, "close", lambda f: None)
    F.draw_figure(_exp(runs), fs, runs, tmp_path / "x", references=refs)
    axes = figs[0].axes
    if layout == "per_run":
        assert all("labelsize" not in a.yaxis._major_tick_kw for a in axes)  # from rc, not tick_params
    assert any(not a.xaxis._autolabelpos for a in axes)  # an empty x label at a fixed position
    assert all(a.xaxis._autolabelpos for a in axes if a.get_xlabel())
