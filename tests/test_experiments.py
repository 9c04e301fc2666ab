"""Experiments as data, the runner, and the reproduction smoke test (short horizon)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from flexjoint.experiments import EXPERIMENTS, expand_runs, get_experiments
from flexjoint.experiments.runner import run_jobs
from flexjoint.experiments.spec import RunJob, RunKey, TrajectorySpec, clip_window
from flexjoint.sim import RunResult

HORIZON = 0.3


def test_every_paper_experiment_is_defined_once():
    ids = [e.id for e in EXPERIMENTS]
    assert ids == ["fig3", "fig5", "fig6", "fig7", "fig8", "fig9", "fig10"]
    for e in EXPERIMENTS:
        keys = [r.key for r in e.runs]
        assert len(keys) == len(set(keys)), e.id
        assert e.figures, e.id
        assert e.window[0] < e.window[1] <= e.duration


def test_expand_runs_shares_identical_runs():
    jobs, mapping = expand_runs(EXPERIMENTS, "paper")
    ids = [j.run_id for j in jobs]
    assert len(ids) == len(set(ids))
    # fig8 and fig9 use the very same three runs
    assert mapping["fig8"] == mapping["fig9"]
    # the 100 % variants of fig5/fig6 are the nominal cascaded run of fig8
    assert mapping["fig5"]["tau_d_100"] == mapping["fig6"]["tau_f_100"] == mapping["fig8"]["cascaded"]
    # the adaptive periodic run is simulated once, for fig7's 80 s
    for key in ("adaptive", "adaptive_paper_law"):
        j = {x.run_id: x for x in jobs}[mapping["fig8"][key]]
        assert j.duration == 80.0 and set(j.used_by) == {"fig7", "fig8", "fig9"}
    # 2 step + 7 cascaded periodic + pid + 2 adaptive periodic + 4 point-to-point
    assert len(jobs) == 16
    assert jobs[0].duration == max(x.duration for x in jobs)  # longest first


def test_horizon_caps_every_run_and_windows_clip():
    jobs, _ = expand_runs(EXPERIMENTS, "ideal", horizon=0.5)
    assert all(j.duration == 0.5 for j in jobs)
    assert clip_window((5.0, 40.0), 0.5) == (0.0, 0.5)
    assert clip_window((5.0, 40.0), 20.0) == (5.0, 20.0)


def test_unknown_experiment_is_refused():
    with pytest.raises(ValueError, match="fig4"):
        get_experiments(["fig8", "fig4"])


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    from flexjoint.report.reproduce import reproduce

    out = tmp_path_factory.mktemp("repro")
    summary = reproduce(out, horizon=HORIZON, workers=1, show_progress=False)
    return out, summary


def test_smoke_every_experiment_writes_figures_report_summary(quick):
    out, summary = quick
    assert (out / "report.html").exists() and (out / "summary.json").exists()
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk["scenario"] == "paper"
    assert set(on_disk["experiments"]) == {e.id for e in EXPERIMENTS}
    assert on_disk["wall_time_s"] > 0
    for e in EXPERIMENTS:
        for f in e.figures:
            p = out / "figures" / f"{e.id}_{f.name}.png"
            assert p.exists() and p.stat().st_size > 1000, p
            assert not p.with_suffix(".svg").exists()  # SVG only with --svg
        for rs in e.runs:
            c = on_disk["experiments"][e.id]["controllers"][rs.key]
            assert c["status"] == "ok", (e.id, rs.key, c["message"])
            assert len(c["rmse_e_theta_deg"]) == 3 and len(c["rmse_e_q_deg"]) == 3
            assert len(c["max_abs_e_theta_deg"]) == 3 and len(c["final_abs_e_theta_deg"]) == 3
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") >= sum(len(e.figures) for e in EXPERIMENTS)
    assert "Condition (25)" in html and "Software" in html and "numba" in html
    assert 'src="http' not in html  # self-contained


def test_summary_numbers_equal_those_recomputed_from_saved_signals(quick):
    out, _ = quick
    s = json.loads((out / "summary.json").read_text())
    for eid, e in s["experiments"].items():
        for key, c in e["controllers"].items():
            r = RunResult.load(out / "runs" / c["run_id"])
            t0, t1 = c["window_s"]
            m = (r.t >= t0 - 1e-9) & (r.t <= t1 + 1e-9)
            for sig in ("e_theta", "e_q"):
                x = np.rad2deg(r.signals[sig][m].astype(float))
                np.testing.assert_allclose(c[f"rmse_{sig}_deg"], np.sqrt(np.mean(x**2, axis=0)), rtol=1e-12)
                np.testing.assert_allclose(c[f"max_abs_{sig}_deg"], np.max(np.abs(x), axis=0), rtol=1e-12)
                np.testing.assert_allclose(c[f"final_abs_{sig}_deg"], np.abs(x[-1]), rtol=1e-12)


def test_shared_run_is_simulated_once(quick):
    out, _ = quick
    plan = json.loads((out / "plan.json").read_text())
    dirs = sorted(p.name for p in (out / "runs").iterdir())
    assert dirs == sorted(r["run_id"] for r in plan["runs"])
    assert len(dirs) == 16


def test_failed_and_diverged_runs_are_reported_and_others_complete(tmp_path):
    ok = RunJob("ok", RunKey("miro3", "ideal", TrajectorySpec.of("point_to_point"), "cascaded"), 0.1)
    bad = RunJob("bad", RunKey("miro3", "ideal", TrajectorySpec.of("point_to_point"), "no_such_controller"), 0.1)
    # an absurd PID gain on the ideal plant (no torque limit) makes the discrete loop unstable
    div = RunJob("div", RunKey("miro3", "ideal", TrajectorySpec.of("point_to_point"), "pid"), 0.5,
                 gains=(("k_D", (1.0, 1.0, 1.0)), ("k_I", (1.0, 1.0, 1.0)), ("k_P", (1e9, 1e9, 1e9))))
    infos = {i["run_id"]: i for i in run_jobs([bad, div, ok], tmp_path, workers=1, show_progress=False)}
    assert infos["ok"]["status"] == "ok"
    assert infos["bad"]["status"] == "error" and "no_such_controller" in infos["bad"]["message"]
    assert infos["div"]["status"] == "diverged"
    assert "t = " in infos["div"]["message"] and "joint" in infos["div"]["message"]
    meta = json.loads((tmp_path / "bad" / "meta.json").read_text())
    assert meta["status"] == "error"
    r = RunResult.load(tmp_path / "div")
    assert r.status == "diverged" and r.t.size > 0


@pytest.mark.slow
def test_parallel_runner_matches_in_process(tmp_path):
    jobs, _ = expand_runs(get_experiments(["fig10"]), "paper", horizon=0.2)
    a = run_jobs(jobs, tmp_path / "a", workers=2, show_progress=False)
    b = run_jobs(jobs, tmp_path / "b", workers=1, show_progress=False)
    assert [i["status"] for i in a] == [i["status"] for i in b] == ["ok"] * len(jobs)
    for j in jobs:
        ra, rb = RunResult.load(tmp_path / "a" / j.run_id), RunResult.load(tmp_path / "b" / j.run_id)
        np.testing.assert_array_equal(ra.signals["e_theta"], rb.signals["e_theta"])


def test_report_command_rebuilds_same_numbers_without_simulating(quick, capsys):
    from flexjoint.cli import main

    out, _ = quick
    before = json.loads((out / "summary.json").read_text())
    mtimes = {p: p.stat().st_mtime for p in (out / "runs").rglob("signals.parquet")}
    assert main(["report", str(out), "-j", "1"]) == 0
    after = json.loads((out / "summary.json").read_text())
    assert after["experiments"] == before["experiments"]
    assert after["wall_time_s"] == before["wall_time_s"]
    assert {p: p.stat().st_mtime for p in mtimes} == mtimes  # runs untouched


def _exited(p, timeout=10.0):
    """The worker process ``p`` has ended (within ``timeout`` s). Asked of the OS too: when the
    executor's own thread reaps the child first, ``p.is_alive()`` can say True for a moment after
    ``join`` returned (its waitpid got ECHILD before that thread stored the exit code)."""
    import os
    import time

    t_end = time.monotonic() + timeout
    while True:
        p.join(timeout=0.05)
        if p.exitcode is not None:
            return True
        try:
            os.kill(p.pid, 0)
        except ProcessLookupError:
            return True  # reaped elsewhere: gone
        if time.monotonic() > t_end:
            return False


def test_prestarted_pool_runs_the_jobs_and_is_shut_down(tmp_path):
    """reproduce starts the workers before its resource check (runner.start_pool): run_jobs uses
    that pool (same results as in process) and shuts it down; an unused pool is shut down too."""
    from flexjoint.experiments.runner import start_pool

    jobs, _ = expand_runs(get_experiments(["fig10"]), "paper", horizon=0.05)
    pool = start_pool(2, jobs)
    procs = list(pool.executor._processes.values())
    assert len(procs) == 2  # both started before run_jobs
    a = run_jobs(jobs, tmp_path / "a", workers=2, show_progress=False, pool=pool)
    assert all(_exited(p) for p in procs)
    b = run_jobs(jobs, tmp_path / "b", workers=1, show_progress=False)
    assert [i["status"] for i in a] == [i["status"] for i in b] == ["ok"] * len(jobs)
    for j in jobs:
        ra, rb = RunResult.load(tmp_path / "a" / j.run_id), RunResult.load(tmp_path / "b" / j.run_id)
        np.testing.assert_array_equal(ra.signals["e_theta"], rb.signals["e_theta"])
    unused = start_pool(2, jobs)
    procs = list(unused.executor._processes.values())
    assert procs
    unused.shutdown(terminate=True)
    assert all(_exited(p) for p in procs)  # terminated: gone within moments
    # all runs reusable: run_jobs shuts the (unused) pool down
    pool = start_pool(2, jobs)
    procs = list(pool.executor._processes.values())
    c = run_jobs(jobs, tmp_path / "a", workers=2, show_progress=False, pool=pool)
    assert all(i.get("reused") for i in c)
    for p in procs:
        p.join(timeout=10)
    assert not any(p.is_alive() for p in procs)
