"""Run health (sim/health.py): the status says when a run is not fine, and not otherwise."""

import numpy as np
import pytest

from flexjoint import load_robot
from flexjoint.control import make_controller
from flexjoint.sim import Plant, get_scenario, simulate
from flexjoint.sim.health import assess
from flexjoint.trajectory import get_trajectory


def _t(N=6000, T=1 / 3000):
    return np.arange(N) * T


def test_assess_synthetic():
    t = _t()
    smooth = 50 * np.sin(2 * np.pi * 0.1 * t)[:, None] + 0.05 * np.random.default_rng(0).standard_normal((t.size, 1))
    assert assess(t, smooth, smooth, 200.0)["status"] == "ok"
    step = np.where(t > 1.9, 150.0, 0.0)[:, None]  # one edge in the last quarter
    assert assess(t, step, step, 200.0)["status"] == "ok"
    cyc = 200.0 * np.sign(np.sin(2 * np.pi * 120 * t))[:, None]
    h = assess(t, cyc, 1.5 * cyc, 200.0)
    assert h["status"] == "oscillating" and "joint(s) 1" in h["message"] and "torque limit" in h["message"]
    sat = np.full((t.size, 2), 10.0)
    cmd = sat.copy()
    cmd[: t.size // 10, 1] = 30.0
    h = assess(t, sat, cmd, [10.0, 10.0])
    assert h["status"] == "saturated" and "joint(s) 2 (10" in h["message"]
    assert h["saturated_fraction"][0] == 0.0
    # bursts at 120 Hz, 30 % of the limit, 60 ms every 2.5 s (an oscillation at the speed peaks)
    tb = _t(30000)
    smooth_b = 50 * np.sin(2 * np.pi * 0.2 * tb)
    burst = smooth_b + 60.0 * np.sin(2 * np.pi * 120 * tb) * ((tb % 2.5) < 0.06)
    h = assess(tb, burst[:, None], burst[:, None], 200.0)
    assert h["status"] == "oscillating" and h["burst_windows"][0] >= 5 and "bursts" in h["message"]
    one = smooth_b + 60.0 * np.sin(2 * np.pi * 120 * tb) * ((tb > 7.0) & (tb < 7.06))  # one ringing
    assert assess(tb, one[:, None], one[:, None], 200.0)["status"] == "ok"
    grow = (1e-3 + 20.0 * np.exp(4 * (t - t[-1]))) [:, None] * np.sin(2 * np.pi * 100 * t)[:, None]
    assert assess(t, grow, grow, 200.0)["status"] == "oscillating"


@pytest.fixture(scope="module")
def miro():
    model = load_robot("miro3")
    return model, get_scenario("paper")


def _run(model, sc, name, duration=5.0, traj="periodic", u_max=None, **opts):
    return simulate(Plant(sc.plant_model(model)), make_controller(name, model, **opts),
                    get_trajectory(traj, model.q_home), duration, rate_hz=sc.rate_hz, sensors=sc.sensors,
                    u_max=sc.u_max(model) if u_max is None else u_max)


def test_unstable_spec_law_c3_is_flagged(miro):
    model, sc = miro
    res = _run(model, sc, "adaptive", z1_observer="corrected", z1_kappa=1.0, friction_injection=1.0, delay_samples=0)
    assert res.status == "oscillating", res.message
    assert "joint(s) 2" in res.message or "joint(s) 3" in res.message
    h = res.meta["health"]
    assert max(h["hf_level"][1:]) > 0.1 and max(h["saturated_fraction"][1:]) > 0.1
    assert res.completed and not res.ok
    assert res.t.size == 15000  # complete: metrics can be computed


def test_too_small_torque_limit_is_flagged(miro):
    model, sc = miro
    res = _run(model, sc, "cascaded", u_max=[200.0, 20.0, 200.0])
    assert res.status in ("saturated", "oscillating"), res.message
    assert res.meta["health"]["saturated_fraction"][1] > 0.01
    assert "joint(s) 2" in res.message


@pytest.mark.parametrize("name, opts", [("pid", {}), ("cascaded", {}), ("adaptive", {"z1_observer": "paper"}),
                                        ("adaptive", {"z1_observer": "scaled", "z1_kappa": 1000.0,
                                                      "friction_injection": 0.5})])
def test_healthy_runs_stay_ok(miro, name, opts):
    model, sc = miro
    for traj in ("periodic", "point_to_point"):
        res = _run(model, sc, name, traj=traj, **opts)
        assert res.status == "ok", (traj, res.message)
        assert max(res.meta["health"]["hf_level"]) < 0.005


def test_ideal_default_c3_ok():
    model = load_robot("miro3")
    sc = get_scenario("ideal")
    res = _run(model, sc, "adaptive", duration=3.0)
    assert res.status == "ok", res.message


def test_findings_use_completed_unhealthy_runs_and_name_their_status():
    from flexjoint.report.findings import evaluate_findings

    def c(st, r):
        return {"status": st, "rmse_e_theta_deg": r, "message": ""}

    summary = {"experiments": {"fig8": {"window_s": [5, 40], "controllers": {
        "pid": c("ok", [0.004, 0.02, 0.07]), "cascaded": c("ok", [0.001, 0.03, 0.03]),
        "adaptive": c("oscillating", [0.3, 6.2, 2.6])}}}}
    f = evaluate_findings(summary)[0]
    assert f["holds"] is False and "Run status of adaptive: oscillating" in f["evidence"]
    summary["experiments"]["fig8"]["controllers"]["adaptive"]["status"] = "diverged"
    assert evaluate_findings(summary)[0]["holds"] is None


def test_no_torque_limit_is_judged_against_rated_torque(miro):
    """Without a torque limit the levels are relative to the robot's rated torque: the sensor
    noise on the lightly loaded joint 1 (max |u| ≈ 4 Nm) is not an oscillation."""
    model, sc = miro
    # (no limit as an array: a scalar u_max is another argument type than the prebuilt runner's,
    # which would make this run wait for numba's compiler)
    res = _run(model, sc, "cascaded", duration=5.0, u_max=np.full(model.n, np.inf))
    assert res.status == "ok", res.message
    h = res.meta["health"]
    assert max(h["hf_level"]) < 0.005


def test_health_scale_falls_back_to_largest_torque():
    from flexjoint.sim.health import assess
    t = np.arange(3000) / 3000.0
    rng = np.random.default_rng(0)
    u = np.c_[0.05 * rng.standard_normal(3000), 30.0 * np.sin(2 * np.pi * t)]
    inf = np.full(2, np.inf)
    assert assess(t, u, u, inf)["status"] == "ok"  # one scale for all joints: 30 Nm


def test_very_short_run_is_assessed_without_error(miro):
    """A run shorter than the averaging windows (here 10 ms = 30 samples) completes; only the
    saturation check applies."""
    model, sc = miro
    res = _run(model, sc, "cascaded", duration=0.01)
    assert res.status == "ok" and res.t.size == 30
    assert res.meta["health"]["hf_level"] == [0.0] * 3
    t = np.arange(30) / 3000.0
    u = np.full((30, 1), 5.0)
    assert assess(t, u, u * 10, np.array([10.0]))["status"] == "saturated"


def test_sensor_noise_on_a_small_limit_is_not_a_burst():
    """Broadband noise whose peaks pass 5 % of a small limit (median 1.5 %): ok; the same noise with
    120 Hz bursts at the speed peaks: oscillating (the noise-relative burst level hides no burst)."""
    tb = _t(30000)
    rng = np.random.default_rng(1)
    hf = np.convolve(rng.standard_normal(tb.size), np.ones(3) / 3, mode="same")
    noise = 2.0 * np.sin(2 * np.pi * 0.2 * tb) + 0.18 / 0.674 * hf / hf.std()  # 12 Nm limit: median |hf| ≈ 1.5 %
    h = assess(tb, noise[:, None], noise[:, None], 12.0)
    assert h["status"] == "ok", h["message"]
    assert 0.01 < h["hf_level"][0] < 0.02
    burst = noise + 4.0 * np.sin(2 * np.pi * 120 * tb) * ((tb % 2.5) < 0.06)
    h = assess(tb, burst[:, None], burst[:, None], 12.0)
    assert h["status"] == "oscillating" and "bursts" in h["message"], h["message"]


@pytest.mark.parametrize("name", ["cascaded", "adaptive"])
def test_panda_wrist_noise_is_not_oscillation(name):
    """panda, paper-like scenario, point-to-point: joint 7 (12 Nm) carries only sensor noise (the
    noise-free run has no high-frequency torque) and the run is ok."""
    import dataclasses

    model = load_robot("panda")
    sc = get_scenario("paper")
    traj = get_trajectory("point_to_point", model.q_home, delta=np.radians([20.0, 20.0, 0.0, 20.0, 0.0, 20.0, 0.0]))
    res = {}
    for lab, s in (("noisy", sc.sensors),
                   ("quiet", dataclasses.replace(sc.sensors, torque_noise_std=0.0, torque_quantum=0.0, encoder_quantum=0.0))):
        res[lab] = simulate(Plant(sc.plant_model(model)), make_controller(name, model), traj, 6.0, rate_hz=sc.rate_hz,
                            sensors=s, u_max=sc.u_max(model))
    assert res["quiet"].meta["health"]["hf_level"][6] < 1e-4
    assert res["noisy"].meta["health"]["hf_level"][6] > 3e-3  # the noise is there ...
    assert res["noisy"].status == "ok", res["noisy"].message  # ... and is not called an oscillation
