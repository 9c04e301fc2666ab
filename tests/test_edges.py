"""Edges a new user meets: partial results, a report with nothing to redo, long run IDs, export."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from flexjoint.report.findings import evaluate_findings


def _robust_summary(fig6_status):
    c = {"status": "ok", "rmse_e_theta_deg": [1, 1, 1], "max_abs_e_theta_deg": [0.1, 0.2, 0.3]}
    return {"experiments": {
        "fig5": {"controllers": {"tau_d_40": dict(c), "tau_d_100": dict(c)}},
        "fig6": {"controllers": {"tau_f_0": {"status": fig6_status, "message": "", "rmse_e_theta_deg": None,
                                             "max_abs_e_theta_deg": None},
                                 "tau_f_100": dict(c)}}}}


@pytest.mark.parametrize("status", ["missing", "incomplete", "interrupted"])
def test_robustness_with_runs_missing_is_not_evaluated(status):
    """A run that is only missing (Ctrl-C) leaves the finding "not evaluated", and says which."""
    f = {x["id"]: x for x in evaluate_findings(_robust_summary(status))}["robustness"]
    assert f["holds"] is None
    assert f["evidence"].startswith("runs missing: fig6 tau_f_0")


def test_robustness_with_a_failed_run_does_not_hold():
    f = {x["id"]: x for x in evaluate_findings(_robust_summary("diverged"))}["robustness"]
    assert f["holds"] is False
    s = _robust_summary("missing")  # an unstable variant settles it even when another is missing
    s["experiments"]["fig5"]["controllers"]["tau_d_40"]["max_abs_e_theta_deg"] = [5.0, 0.1, 0.1]
    f = {x["id"]: x for x in evaluate_findings(s)}["robustness"]
    assert f["holds"] is False and "Not run: fig6 tau_f_0" in f["evidence"]


def test_long_run_ids_are_capped_and_unique():
    from flexjoint.experiments.spec import RUN_ID_MAX, RunKey, TrajectorySpec, run_id_of

    tr = TrajectorySpec.of("periodic")
    opts = tuple((f"option_number_{i}", "a_long_value") for i in range(12))
    a = run_id_of(RunKey("miro3", "paper", tr, "adaptive", opts))
    b = run_id_of(RunKey("miro3", "paper", tr, "adaptive", opts[:-1] + (("option_number_11", "other"),)))
    assert len(a) <= RUN_ID_MAX and len(b) <= RUN_ID_MAX and a != b
    assert a.startswith("periodic-adaptive-option_number_0")
    short = run_id_of(RunKey("miro3", "paper", tr, "cascaded", (("model_scale", 0.8),)))
    assert short == "periodic-cascaded-model_scale0.8"  # short names are unchanged (saved runs stay reusable)


def test_reproduce_with_nothing_to_redo_keeps_the_report(tmp_path):
    """A second reproduce finds every run and the report up to date: it writes nothing; a run
    whose files changed makes it build the report again."""
    from flexjoint.report.reproduce import reproduce

    kw = dict(only=["fig3"], horizon=0.05, workers=1, show_progress=False)
    s1 = reproduce(tmp_path, **kw)
    assert "report_stamp" in s1 and not s1.get("report_up_to_date")
    html = tmp_path / "report.html"
    st = html.stat().st_mtime_ns
    s2 = reproduce(tmp_path, **kw)
    assert s2.get("report_up_to_date") is True and html.stat().st_mtime_ns == st
    # the command line's check before it imports the simulator says the same, in a fresh process
    import subprocess
    import sys

    code = ("import sys; from flexjoint.experiments.uptodate import saved_reproduction as s; "
            f"r = s({str(tmp_path)!r}, only=['fig3'], horizon=0.05); "
            "print(r is not None and r['report_up_to_date'], 'numba' in sys.modules, 'pyarrow' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["True", "False", "False"], out
    from flexjoint.experiments.uptodate import saved_reproduction

    assert saved_reproduction(tmp_path, only=["fig3"], horizon=0.05, svg=True) is None  # other options
    assert s2["experiments"] == json.loads(json.dumps(s1["experiments"]))
    assert sorted(s2["reused_runs"]) == sorted(s1["runs"])
    assert not reproduce(tmp_path, **kw, svg=True).get("report_up_to_date")  # other options: built again
    assert (tmp_path / "figures" / "fig3_tau1.svg").exists()
    assert reproduce(tmp_path, **kw, svg=True).get("report_up_to_date")
    meta = tmp_path / "runs" / next(iter(s1["runs"])) / "meta.json"
    os.utime(meta, ns=(meta.stat().st_atime_ns, meta.stat().st_mtime_ns + 10**9))
    s4 = reproduce(tmp_path, **kw, svg=True)
    assert not s4.get("report_up_to_date") and html.stat().st_mtime_ns != st
    (tmp_path / "figures" / "fig3_tau1.png").unlink()  # a figure removed: drawn again
    assert not reproduce(tmp_path, **kw, svg=True).get("report_up_to_date")
    assert (tmp_path / "figures" / "fig3_tau1.png").exists()


def test_a_partial_run_dir_reports_missing_runs(tmp_path):
    """After an interrupt some runs are missing: the report names them, the robustness finding is
    "not evaluated" (not "does not hold"), and a figure without data says so."""
    import shutil

    from flexjoint.cli import main
    from flexjoint.report.reproduce import reproduce

    s = reproduce(tmp_path, only=["fig5", "fig6"], horizon=0.05, workers=1, show_progress=False)
    assert {x["id"]: x for x in s["findings"]}["robustness"]["holds"] is True
    gone = s["experiments"]["fig6"]["controllers"]["tau_f_0"]["run_id"]
    shutil.rmtree(tmp_path / "runs" / gone)
    assert main(["report", str(tmp_path), "-j", "1"]) == 0
    s2 = json.loads((tmp_path / "summary.json").read_text())
    f = {x["id"]: x for x in s2["findings"]}["robustness"]
    assert f["holds"] is None and gone.split("-")[-1] in json.dumps(s2["runs"]) and "runs missing: fig6" in f["evidence"]
    assert s2["runs"][gone]["status"] == "missing"
    html = (tmp_path / "report.html").read_text()
    assert "class='na'>not evaluated" in html


def test_a_figure_without_data_says_which_runs_are_missing(tmp_path, monkeypatch):
    import flexjoint.report.figures as F
    from flexjoint.experiments.spec import Experiment, FigureSpec, Panel, RunSpec, TrajectorySpec

    figs = []
    monkeypatch.setattr(F, "_savefig_atomic", lambda f, p, **kw: figs.append(f))
    monkeypatch.setattr(F.plt, "close", lambda f: None)
    runs = [(RunSpec.of("pid", "C1 PID", "pid"), None), (RunSpec.of("cascaded", "C2 cascaded", "cascaded"), None)]
    exp = Experiment("figX", "x", TrajectorySpec("periodic"), 2.0, tuple(r for r, _ in runs), (0.5, 2.0), ())
    F.draw_figure(exp, FigureSpec("e", (Panel("e_q", (0, 1)),), rmse_bars="e_q"), runs, tmp_path,
                  absent={"pid": "missing", "cascaded": "error"})
    texts = [t.get_text() for a in figs[0].axes for t in a.texts]
    assert texts.count("no data (runs missing: C1; runs failed: C2 error)") == 4  # 2 panels, 2 bar panels
    assert all(not a.get_yticks().size for a in figs[0].axes if a.get_visible())  # no empty 0–1 scales


def test_bar_titles_clear_the_labels_above_for_six_joints(tmp_path, monkeypatch):
    """A 6-joint robot's RMSE bars (one panel per joint, stacked): no title overlaps the run
    labels of the panel above."""
    import flexjoint.report.figures as F
    from flexjoint.experiments.spec import Experiment, FigureSpec, Panel, RunSpec, TrajectorySpec
    from flexjoint.sim import RunResult

    figs = []
    monkeypatch.setattr(F, "_savefig_atomic", lambda f, p, **kw: figs.append(f))
    monkeypatch.setattr(F.plt, "close", lambda f: None)
    t = np.arange(2000) * 1e-3
    x = np.stack([0.001 * np.sin(7 * t + j) for j in range(6)], axis=1)
    runs = [(RunSpec.of(k, lab, k), RunResult(t, {"e_theta": x * (i + 1)}))
            for i, (k, lab) in enumerate((("pid", "C1 PID"), ("cascaded", "C2 cascaded")))]
    exp = Experiment("run", "x", TrajectorySpec("periodic"), 2.0, tuple(r for r, _ in runs), (0.5, 2.0), ())
    F.draw_figure(exp, FigureSpec("e", (Panel("e_theta", tuple(range(6))),), rmse_bars="e_theta"), runs, tmp_path)
    f = figs[0]
    f.canvas.draw()
    r = f.canvas.get_renderer()
    bars = [a for a in f.axes if a.get_title().startswith("RMSE")]
    assert len(bars) == 6
    for upper, lower in zip(bars, bars[1:]):
        ticks = [lab.get_window_extent(r) for lab in upper.get_xticklabels() if lab.get_text()]
        title = lower.title.get_window_extent(r)
        assert ticks and all(title.y1 < tk.y0 for tk in ticks), (title, ticks)


def test_run_result_plot_keeps_its_labels_inside(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from flexjoint.sim import RunResult

    t = np.arange(1000) * 1e-3
    res = RunResult(t, {"e_q": np.zeros((1000, 3)), "tau": np.ones((1000, 3))}, meta={"run_id": "x"})
    for sig in ("e_q", ["e_q", "tau"]):  # the default single panel (2.8 in high) and two
        fig = res.plot(sig)
        fig.canvas.draw()
        r = fig.canvas.get_renderer()
        box = fig.bbox
        labels = [lab for a in fig.axes for lab in (a.xaxis.label, a.yaxis.label) if lab.get_text()]
        assert "time [s]" in [lab.get_text() for lab in labels]
        for lab in labels:
            e = lab.get_window_extent(r)
            assert e.x0 >= box.x0 and e.y0 >= box.y0 and e.x1 <= box.x1 and e.y1 <= box.y1, lab.get_text()


RUN = """
robot = "miro3"
scenario = "ideal"
duration = 0.2
[controller]
name = "cascaded"
[trajectory]
name = "point_to_point"
"""


@pytest.mark.parametrize("old,new,field", [
    ("duration = 0.2", 'duration = "5"', "duration"),
    ("duration = 0.2", "duration = true", "duration"),
    ('name = "point_to_point"', 'name = "point_to_point"\n[sensors]\nseed = "3"', "sensors.seed"),
    ('name = "point_to_point"', 'name = "point_to_point"\n[sensors]\ndelay_samples = 1.5', "sensors.delay_samples"),
])
def test_config_types_are_strict(tmp_path, old, new, field):
    """A string, a boolean or a fraction where a number or an integer is expected is an error
    naming the field (lax parsing read "5" as 5 seconds)."""
    from flexjoint.experiments.config import ConfigError, load_config

    p = tmp_path / "run.toml"
    p.write_text(RUN.replace(old, new))
    with pytest.raises(ConfigError, match=rf"run\.toml: {field}: expected"):
        load_config(p)
    p.write_text(RUN.replace("duration = 0.2", "duration = 2"))  # an integer is a number
    assert load_config(p).duration == 2.0


def test_scenario_and_sweep_files_are_strict(tmp_path):
    from flexjoint.sim.scenario import ScenarioError, load_scenario

    p = tmp_path / "sc.toml"
    p.write_text('name = "x"\npayload_kg = "0.5"\n')
    with pytest.raises(ScenarioError, match="payload_kg"):
        load_scenario(p)
    p.write_text('name = "x"\npayload_kg = 1\n')
    assert load_scenario(p).payload_kg == 1.0


def test_messages_count_joints_from_1(tmp_path):
    """Errors name list entries and joints from 1: the second k_P value is k_P[2] (joint 2)."""
    from flexjoint.control.gains.containers import CascadedGains
    from flexjoint.experiments.config import ConfigError, load_config, resolve_config
    from flexjoint.trajectory import TrajectoryError, get_trajectory

    p = tmp_path / "run.toml"
    p.write_text(RUN + "[controller.gains]\nk_P = [1.0, -5.0, 2.0]\n")
    with pytest.raises(ConfigError, match=r"controller\.gains\.k_P\[2\]: must be > 0, got -5\.0"):
        load_config(p)
    g = {k: [1.0, 1.0, 1.0] for k in ("k_I", "k_P", "k_D", "k_T", "k_S", "k_q", "lam")}
    g["k_D"] = [1.0, 1.0, -2.0]
    with pytest.raises(ValueError, match=r"k_D\[3\] \(joint 3\) must be > 0"):
        CascadedGains(**{k: np.array(v) for k, v in g.items()})
    with pytest.raises(TrajectoryError, match=r"joint number in 1\.\.3"):
        get_trajectory("step", np.zeros(3), joint=0)
    p.write_text(RUN.replace('name = "point_to_point"', 'name = "step"\nparams = { joint = 3 }'))
    exp, job, *_ = resolve_config(load_config(p), "run.toml", base_dir=tmp_path)  # the third joint: valid
