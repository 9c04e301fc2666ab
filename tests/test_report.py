"""Report: metrics from saved signals, findings logic, figures, self-contained HTML (no simulation)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from flexjoint.experiments.metrics import run_metrics
from flexjoint.experiments.spec import Experiment, FigureSpec, Panel, RunSpec, TrajectorySpec
from flexjoint.report.build import build_report
from flexjoint.report.findings import evaluate_findings
from flexjoint.sim import RunResult


def _synthetic(amp_deg=(0.01, 0.02, 0.03), T=10.0, rate=1000.0, ctrl="cascaded"):
    t = np.arange(0, T, 1 / rate)
    a = np.deg2rad(np.asarray(amp_deg))
    e = np.sin(2 * np.pi * 1.0 * t)[:, None] * a  # RMS = a/sqrt(2) over whole periods
    z = np.zeros_like(e)
    sig = {"e_theta": e, "e_q": 2 * e, "tau": 10 + 0 * e + np.sin(2 * np.pi * 40 * t)[:, None] * [1, 2, 3],
           "u": z, "q": z, "theta": z, "q_d": z}
    return RunResult(t=t, signals=sig, meta={"controller": {"name": ctrl}})


def test_metrics_of_a_sine():
    r = _synthetic()
    m = run_metrics(r, (2.0, 8.0), ("torque_ripple", "convergence"))
    np.testing.assert_allclose(m["rmse_e_theta_deg"], np.array([0.01, 0.02, 0.03]) / np.sqrt(2), rtol=1e-3)
    np.testing.assert_allclose(m["rmse_e_q_deg"], 2 * np.array([0.01, 0.02, 0.03]) / np.sqrt(2), rtol=1e-3)
    np.testing.assert_allclose(m["max_abs_e_theta_deg"], [0.01, 0.02, 0.03], rtol=1e-4)
    # a 40 Hz ripple of amplitude 1, 2, 3 Nm survives a 50 ms moving average as ~ its RMS
    np.testing.assert_allclose(m["tau_ripple_rms_Nm"], np.array([1, 2, 3]) / np.sqrt(2), rtol=0.05)
    assert m["window_s"] == [2.0, 8.0]


def test_metrics_window_clipped_to_short_run():
    r = _synthetic(T=0.5)
    m = run_metrics(r, (5.0, 40.0))
    assert m["window_s"][0] == 0.0 and m["window_s"][1] == pytest.approx(r.t[-1])


def _summary(rm):
    c = lambda v, **kw: {"status": "ok", "rmse_e_theta_deg": v, **kw}  # noqa: E731
    return {"experiments": {
        "fig8": {"window_s": [5, 40], "controllers": {"pid": c(rm["pid"]), "cascaded": c(rm["cascaded"]),
                                                      "adaptive": c(rm["adaptive"])}},
        "fig3": {"controllers": {"pid": c([1, 1, 1], tau1_osc_rms_Nm=5.0, tau1_osc_peak_Nm=9, tau1_zero_crossings=8),
                                 "cascaded": c([1, 1, 1], tau1_osc_rms_Nm=2.0, tau1_osc_peak_Nm=4, tau1_zero_crossings=3)}},
        "fig5": {"controllers": {"tau_d_40": c([1, 1, 1], max_abs_e_theta_deg=[0.1, 0.2, 0.3], message="")}},
        "fig6": {"controllers": {"tau_f_0": {"status": "diverged", "message": "plant state diverged at t = 3 s",
                                             "rmse_e_theta_deg": None, "max_abs_e_theta_deg": None}}},
        "fig10": {"controllers": {"pid": c([1, 1, 1], mean_abs_e_theta_last1s_deg=[0, 0.01, 0.01]),
                                  "cascaded": c([1, 1, 1], mean_abs_e_theta_last1s_deg=[0, 0.02, 0.02]),
                                  "adaptive": c([1, 1, 1], mean_abs_e_theta_last1s_deg=[0, 1e-5, 2e-5])}},
    }}


def test_findings_logic():
    s = _summary({"pid": [0.01, 0.02, 0.03], "cascaded": [0.005, 0.01, 0.01], "adaptive": [0.001, 0.004, 0.005]})
    f = {x["id"]: x for x in evaluate_findings(s)}
    assert f["periodic_accuracy"]["holds"] is True
    assert f["step_damping"]["holds"] is True
    assert f["robustness"]["holds"] is False and "diverged" in f["robustness"]["evidence"]
    assert f["p2p_convergence"]["holds"] is True
    s = _summary({"pid": [0.01, 0.02, 0.03], "cascaded": [0.005, 0.003, 0.01], "adaptive": [0.001, 0.004, 0.005]})
    assert {x["id"]: x for x in evaluate_findings(s)}["periodic_accuracy"]["holds"] is False
    assert evaluate_findings({"experiments": {}})[0]["holds"] is None
    # p2p: a motor-side PID whose e_θ converges still keeps a link-side error e_q; C3 must
    # converge in both e_θ and e_q
    s = _summary({"pid": [0.01, 0.02, 0.03], "cascaded": [0.005, 0.01, 0.01], "adaptive": [0.001, 0.004, 0.005]})
    fc = s["experiments"]["fig10"]["controllers"]
    fc["pid"].update(mean_abs_e_theta_last1s_deg=[0, 1e-4, 1e-4], mean_abs_e_q_last1s_deg=[0, 0.03, 0.02])
    fc["cascaded"].update(mean_abs_e_theta_last1s_deg=[0, 1e-4, 1e-4], mean_abs_e_q_last1s_deg=[0, 1e-4, 1e-4])
    fc["adaptive"]["mean_abs_e_q_last1s_deg"] = [0, 1e-4, 1e-4]
    assert {x["id"]: x for x in evaluate_findings(s)}["p2p_convergence"]["holds"] is False  # C2 converged
    fc["cascaded"]["mean_abs_e_q_last1s_deg"] = [0, 0.01, 1e-4]
    assert {x["id"]: x for x in evaluate_findings(s)}["p2p_convergence"]["holds"] is True
    fc["adaptive"]["mean_abs_e_q_last1s_deg"] = [0, 2e-3, 1e-4]
    assert {x["id"]: x for x in evaluate_findings(s)}["p2p_convergence"]["holds"] is False  # C3's e_q not


def test_report_from_saved_runs_only(tmp_path):
    exp = Experiment(id="figX", title="synthetic", trajectory=TrajectorySpec.of("periodic"), duration=10.0,
                     runs=(RunSpec.of("pid", "C1 PID", "pid"), RunSpec.of("cascaded", "C2 cascaded", "cascaded")),
                     window=(2.0, 8.0),
                     figures=(FigureSpec("e", (Panel("e_theta", (0, 1, 2)), Panel("tau", (1, 2), (3, 4))),
                                         rmse_bars="e_theta"),))
    _synthetic((0.02, 0.03, 0.04), ctrl="pid").save(tmp_path / "runs" / "a")
    _synthetic(ctrl="cascaded").save(tmp_path / "runs" / "b")
    mapping = {"figX": {"pid": "a", "cascaded": "b"}}
    s = build_report(tmp_path, [exp], mapping, "ideal", wall_time_s=1.0, findings=False, svg=True)
    assert (tmp_path / "figures" / "figX_e.png").exists() and (tmp_path / "figures" / "figX_e.svg").exists()
    svg = (tmp_path / "figures" / "figX_e.svg").read_text()
    assert "C1 PID" in svg and "C2 cascaded" in svg and "deg" in svg  # legend and units
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk == json.loads(json.dumps(s, default=str))
    np.testing.assert_allclose(on_disk["experiments"]["figX"]["controllers"]["pid"]["rmse_e_theta_deg"],
                               np.array([0.02, 0.03, 0.04]) / np.sqrt(2), rtol=1e-3)
    html = (tmp_path / "report.html").read_text()
    assert "data:image/png;base64," in html and "RMSE" in html and "ideal" in html
