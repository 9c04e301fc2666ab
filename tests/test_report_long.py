"""Long runs: the report reads a run too big to load chunk-wise (StoredRun), with the numbers and
figure traces of the in-memory path."""

from __future__ import annotations

import json

import numpy as np
import pytest

from flexjoint.experiments.metrics import run_metrics
from flexjoint.report import envelope as E
from flexjoint.sim import RunResult
from flexjoint.sim.result import StoredRun
from flexjoint.sim.store import SignalStream

EXTRAS = ("step_oscillation", "torque_ripple", "estimates", "convergence")


def _write_run(d, T=90.0, rate=1000.0, chunk=1777, seed=0):
    """A run stored as the runner stores it: many row groups (odd chunk length), then meta.json."""
    rng = np.random.default_rng(seed)
    t = np.arange(0, int(T * rate)) / rate
    n = t.size
    e = np.deg2rad(0.01) * (np.sin(2 * np.pi * 0.7 * t)[:, None] * [1, 2, 3] + rng.standard_normal((n, 3)) * 0.1)
    tau = 5 + np.sin(2 * np.pi * 40 * t)[:, None] * [1, 2, 3] + rng.standard_normal((n, 3)) * 0.05
    tau[(t > 4.0) & (t < 4.2), 0] += 20 * np.exp(-(t[(t > 4.0) & (t < 4.2)] - 4.0) * 30)
    sig = {"e_theta": e, "e_q": 2 * e, "tau": tau, "u": tau * 1.1,
           "Phi0_hat": 1 + 0.01 * t[:, None] * [1, 1, 1], "payload_mass": 0.4 + 0.001 * t,
           "payload_com_x": 0 * t, "payload_com_y": 0 * t + 0.1, "payload_com_z": 0.6 + 0 * t}
    d.mkdir(parents=True)
    s = SignalStream(d / "signals.parquet")
    for a in range(0, n, chunk):
        s.write(a, t[a:a + chunk], {k: v[a:a + chunk] for k, v in sig.items()})
    s.close()
    (d / "meta.json").write_text(json.dumps({"status": "ok", "message": "", "controller": {"name": "cascaded"}}))
    return d


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    return _write_run(tmp_path_factory.mktemp("long") / "r")


def test_stored_run_reads_windows_and_chunks(run_dir):
    full = RunResult.load(run_dir)
    lazy = StoredRun(run_dir)
    assert lazy.n_samples == full.n_samples and lazy.t_end == full.t[-1] and "tau" in lazy
    assert lazy.widths["tau"] == 3 and lazy.widths["payload_mass"] == 0
    w = lazy.window(10.0, 10.5, ["tau", "payload_mass"])
    m = full.window(10.0, 10.5)
    np.testing.assert_array_equal(w.t, full.t[m])
    np.testing.assert_array_equal(w["tau"], full["tau"][m])
    np.testing.assert_array_equal(w["payload_mass"], full["payload_mass"][m])
    assert lazy.count(10.0, 10.5) == int(m.sum()) and lazy.count() == full.n_samples
    assert lazy.count(3.3, 61.7) == int(full.window(3.3, 61.7).sum())
    rows = [(i0, t.size) for i0, t, _ in lazy.chunks(["tau"], batch_rows=5000)]
    assert rows[0][0] == 0 and sum(r for _, r in rows) == full.n_samples and len(rows) > 10
    assert all(a + n == b for (a, n), (b, _) in zip(rows, rows[1:]))  # consecutive global rows


@pytest.mark.parametrize("window", [(5.0, 40.0), (0.0, 90.0), (20.0, 1e3)])
def test_stored_metrics_equal_in_memory(run_dir, window):
    full = run_metrics(RunResult.load(run_dir), window, EXTRAS)
    lazy = run_metrics(StoredRun(run_dir), window, EXTRAS)
    assert set(full) == set(lazy)
    for k, v in full.items():
        np.testing.assert_allclose(np.asarray(lazy[k], float), np.asarray(v, float), rtol=1e-12, atol=0, err_msg=k)
    assert "tau_ripple_rms_Nm" in lazy and "payload_mass_at_20s_kg" in lazy and "tau1_osc_rms_Nm" in lazy
    assert ("payload_mass_at_80s_kg" in lazy) == (window[1] >= 80)


def test_stored_envelope_is_the_envelope(run_dir):
    full = RunResult.load(run_dir)
    lazy = StoredRun(run_dir)
    lazy.BATCH_ROWS = 3000  # many chunks, buckets cut across chunks
    for w, j in (((0.0, 90.0), 2), ((3.3, 61.7), 0), ((4.0, 4.4), 1)):
        m = full.window(*w)
        et, ey = E.envelope(full.t[m], np.asarray(full["e_q"][m, j] * 57.0, float))
        lt, ly = E.stored_envelope(lazy, "e_q", j, w, 57.0)
        np.testing.assert_array_equal(lt, et)
        np.testing.assert_array_equal(ly, ey)


def test_report_of_a_run_too_big_to_load(tmp_path, run_dir, monkeypatch):
    """The same summary numbers with the run read chunk-wise, and figures drawn from it."""
    import shutil

    from flexjoint.experiments.spec import Experiment, FigureSpec, Panel, RunSpec, TrajectorySpec
    from flexjoint.report import build, runs

    exp = Experiment(id="run", title="long", trajectory=TrajectorySpec.of("periodic"), duration=90.0,
                     runs=(RunSpec.of("cascaded", "C2 cascaded", "cascaded"),), window=(5.0, 90.0),
                     figures=(FigureSpec("e_theta", (Panel("e_theta", (0, 1, 2)),), rmse_bars="e_theta"),))
    shutil.copytree(run_dir, tmp_path / "a" / "runs" / "r")
    shutil.copytree(run_dir, tmp_path / "b" / "runs" / "r")
    mapping = {"run": {"cascaded": "r"}}
    s_mem = build.build_report(tmp_path / "a", [exp], mapping, "paper", findings=False)
    monkeypatch.setattr(runs, "LOAD_LIMIT", 1000)  # (load_runs reads its module global)
    assert isinstance(runs.load_runs(tmp_path / "b" / "runs", ["r"])["r"], StoredRun)
    s_lazy = build.build_report(tmp_path / "b", [exp], mapping, "paper", findings=False)
    a, b = s_mem["experiments"]["run"]["controllers"]["cascaded"], s_lazy["experiments"]["run"]["controllers"]["cascaded"]
    np.testing.assert_allclose(b["rmse_e_theta_deg"], a["rmse_e_theta_deg"], rtol=1e-12)
    np.testing.assert_allclose(b["max_abs_e_q_deg"], a["max_abs_e_q_deg"], rtol=0)
    assert (tmp_path / "b" / "figures" / "run_e_theta.png").stat().st_size > 10_000


def _u(T, rate=1000.0, osc=None, seed=1):
    rng = np.random.default_rng(seed)
    t = np.arange(int(T * rate)) / rate
    u = np.sin(2 * np.pi * 0.2 * t)[:, None] * [5.0, 5.0] + rng.standard_normal((t.size, 2)) * 1e-3
    if osc is not None:
        m = (t >= osc[0]) & (t < osc[1])
        u[m, 1] += 4.0 * np.sign(np.sin(2 * np.pi * 90 * t[m]))
    return t, u


def _feed(mon, t, u, chunk=777):
    for a in range(0, t.size, chunk):
        mon(a, t[a:a + chunk], {"u": u[a:a + chunk], "u_cmd": u[a:a + chunk] * 1.2})
    return mon.result()


def test_health_monitor_short_run_is_assess():
    from flexjoint.sim.health import HealthMonitor, assess

    t, u = _u(6.0, osc=(3.0, 6.0))
    h = _feed(HealthMonitor(t.size, 1000.0, [20.0, 20.0], segment_s=4.0), t, u)
    assert h == assess(t, u, u * 1.2, [20.0, 20.0])
    assert h["status"] == "oscillating" and "segments" not in h


def test_health_monitor_long_run_in_segments():
    """A long run is assessed per segment: an oscillation in one segment is found and located;
    saturation counts over the whole run; the buffered samples stay within one segment."""
    from flexjoint.sim.health import HealthMonitor

    t, u = _u(20.0, osc=(8.5, 12.0))
    mon = HealthMonitor(t.size, 1000.0, [20.0, 20.0], segment_s=4.0)
    peak = 0
    for a in range(0, t.size, 500):
        mon(a, t[a:a + 500], {"u": u[a:a + 500], "u_cmd": u[a:a + 500] * 1.2})
        peak = max(peak, sum(x.shape[0] for x in mon._u))
    h = mon.result()
    assert peak < 2 * 4000 + 500  # never more than a segment (up to 2 x segment_s) and a chunk
    assert [s["t_s"][0] for s in h["segments"]] == [0.0, 4.0, 8.0, 12.0, 16.0]
    assert [s["status"] for s in h["segments"]] == ["ok", "ok", "oscillating", "ok", "ok"]
    assert h["status"] == "oscillating" and "joint(s) 2" in h["message"] and "segment 8–11.999 s" in h["message"]
    # saturation: over the whole run
    tt, uu = _u(20.0)
    uu[: 3000, 0] = 30.0  # 15 % of the run beyond the limit, all in the first segment
    hs = _feed(HealthMonitor(tt.size, 1000.0, [20.0, 20.0], segment_s=4.0), tt, uu)
    assert hs["status"] == "saturated" and hs["saturated_fraction"][0] == pytest.approx(0.15, abs=1e-3)
