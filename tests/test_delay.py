"""Delay compensation (control/delay.py): the predictor, its linearisation and simulation (issue 7)."""

import dataclasses

import numpy as np
import pytest
from scipy.linalg import expm

from flexjoint import load_robot
from flexjoint.control import make_controller
from flexjoint.control.delay import predict_joint
from flexjoint.control.stability import constant_velocity_trajectory, sampled_loop
from flexjoint.sim import Plant, get_scenario, simulate
from flexjoint.trajectory import periodic


@pytest.fixture(scope="module")
def miro():
    model = load_robot("miro3")
    sc = get_scenario("paper")
    return model, sc, sc.plant_model(model)


def test_predictor_exact_on_its_model():
    """J θ̈ = w − K(θ − q) − F with q̈ = a constant and w held per sample: the d-step prediction
    equals the exact (matrix-exponential) solution of that model."""
    J, K, T, a, F = 0.7, 16000.0, 1.0 / 3000.0, 3.0, 1.5
    rng = np.random.default_rng(0)
    d = 4
    w = rng.normal(50.0, 5.0, d)
    # state (θ, θ̇, q, q̇) with inputs (w − F, a) held over each sample
    A = np.array([[0, 1, 0, 0], [-K / J, 0, K / J, 0], [0, 0, 0, 1], [0, 0, 0, 0]], float)
    B = np.array([[0, 0], [1 / J, 0], [0, 0], [0, 1]], float)
    E = expm(np.block([[A, B], [np.zeros((2, 6))]]) * T)
    x = np.array([0.3, 0.5, 0.3 - 40.0 / K, 0.45])
    th, tau, dth, dtau = x[0], K * (x[0] - x[2]), x[1], K * (x[1] - x[3])
    for j in range(d):
        x = E[:4, :4] @ x + E[:4, 4:] @ np.array([w[j] - F, a])
    om = np.sqrt(K / J)
    p = predict_joint(th, tau, dth, dtau, a, w.reshape(d, 1), 0, d, J, K, np.cos(om * T), np.sin(om * T), om, T, F)
    exact = (x[0], K * (x[0] - x[2]), x[1], K * (x[1] - x[3]))
    np.testing.assert_allclose(p, exact, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("name", ["pid", "cascaded", "adaptive"])
def test_zero_delay_is_unchanged(miro, name):
    """delay_samples = 0 (the default of C1 and C2) takes the kernel path without the predictor:
    bit-identical. C3's default is the 3-sample predictor (it changes the command)."""
    from flexjoint.control.adaptive_options import DEFAULT_DELAY_SAMPLES

    model, sc, pm = miro
    if name == "adaptive":
        assert make_controller(name, model).describe()["options"]["delay_samples"] == DEFAULT_DELAY_SAMPLES == 3
        r2 = simulate(Plant(pm), make_controller(name, model), periodic(model.q_home), 0.3, rate_hz=sc.rate_hz,
                      sensors=sc.sensors, u_max=sc.u_max(model))
    runs = []
    for opts in ({} if name != "adaptive" else {"delay_samples": 0}, {"delay_samples": 0}):
        c = make_controller(name, model, **opts)
        runs.append(simulate(Plant(pm), c, periodic(model.q_home), 0.3, rate_hz=sc.rate_hz, sensors=sc.sensors,
                             u_max=sc.u_max(model)))
        assert c.describe()["options"]["delay_samples"] == 0
    assert np.array_equal(runs[0].signals["u"], runs[1].signals["u"])
    if name == "adaptive":
        assert r2.status == "ok" and not np.array_equal(r2.signals["u"], runs[0].signals["u"])
    c = make_controller("adaptive", model, adaptation=False, delay_samples=0)
    L0 = sampled_loop(c, pm, dtheta0=0.27, sensors=sc.sensors, delay_samples=2)
    L1 = sampled_loop(c, pm, dtheta0=0.27, sensors=sc.sensors, delay_samples=2, compensation=0)
    assert np.array_equal(L0.A, L1.A)


def test_option_validation(miro):
    model = miro[0]
    for bad in (-1, 1.5, "x"):
        with pytest.raises(ValueError, match="delay_samples"):
            make_controller("cascaded", model, delay_samples=bad)


@pytest.mark.parametrize("delay, comp, stable", [
    (3, 0, False),   # uncompensated: the ~107 Hz motor-side mode (rho 1.015)
    (3, 3, True),
    (0, 3, True),    # declared 3, true 0: still stable
    (4, 3, True),    # one sample more than declared
    (6, 3, False),   # three more: rho 1.0166 (at 5, rho = 1.0027 but the simulation stays ok:
])                   # the predicted boundary is 4–5 samples, the simulated one 5–6)
def test_compensated_prediction_agrees_with_simulation(miro, delay, comp, stable):
    """Both sides of the true-delay boundary of a predictor declared for 3 samples (predicted
    between 4 and 5, simulated between 5 and 6: the case d = 5 is left out), and of the
    uncompensated loop; default C3, joints 2–3 at 0.27 rad/s, estimates frozen."""
    model, sc, pm = miro
    v = np.array([0.0, 0.27, 0.27])
    L = sampled_loop(make_controller("adaptive", model, adaptation=False, delay_samples=comp), pm, dtheta0=v,
                     sensors=sc.sensors, delay_samples=delay)
    assert L.stable == stable, L.rho
    traj = constant_velocity_trajectory(model.q_home, v, t_ramp=0.5, duration=4.0)
    res = simulate(Plant(pm), make_controller("adaptive", model, adaptation=False, delay_samples=comp), traj, 4.0,
                   rate_hz=sc.rate_hz, sensors=dataclasses.replace(sc.sensors, delay_samples=delay),
                   u_max=sc.u_max(model))
    late = np.degrees(np.abs(res.signals["e_theta"][res.t > 3.0])).max(axis=0)
    if stable:
        assert res.status == "ok", res.message
        assert np.all(late[1:] < 0.05), late
    else:
        assert res.status == "oscillating", (res.status, late)


@pytest.mark.parametrize("name", ["cascaded", "adaptive"])
def test_three_samples_of_delay_healthy_only_with_compensation(miro, name):
    """paper scenario with 3 samples of delay, fig8's periodic motion (8 s): C2 and the default C3
    oscillate without the predictor and are healthy and accurate with it."""
    model, sc, _ = miro
    sc3 = dataclasses.replace(sc, sensors=dataclasses.replace(sc.sensors, delay_samples=3))
    pm = sc3.plant_model(model)
    out = {}
    for comp in (0, 3):
        res = simulate(Plant(pm), make_controller(name, model, delay_samples=comp), periodic(model.q_home), 8.0,
                       rate_hz=sc3.rate_hz, sensors=sc3.sensors, u_max=sc3.u_max(model))
        out[comp] = res
    assert out[0].status == "oscillating", out[0].message
    assert out[3].status == "ok", out[3].message
    assert np.all(np.degrees(out[3].rmse("e_theta", 3.0, 8.0)) < 0.05)


def test_default_c3_is_healthy_with_an_undeclared_delay_of_three_samples(miro):
    """The default C3 (3-sample predictor) with 3 samples of true delay it is not told about (where C3
    without the predictor oscillates, test above): a healthy, accurate run — also when the plant's J is
    20 % below the model's (point-to-point), where a 2-sample predictor is not enough (the analysis:
    ρ = 1.020 for 2, 1.0001 for 3)."""
    from flexjoint.trajectory import point_to_point

    model, sc, _ = miro
    sc3 = dataclasses.replace(sc, sensors=dataclasses.replace(sc.sensors, delay_samples=3))
    res = simulate(Plant(sc3.plant_model(model)), make_controller("adaptive", model),
                   periodic(model.q_home), 8.0,
                   rate_hz=sc3.rate_hz, sensors=sc3.sensors, u_max=sc3.u_max(model))
    assert res.status == "ok", res.message
    assert np.all(np.degrees(res.rmse("e_theta", 3.0, 8.0)) < 0.05)
    scj = dataclasses.replace(sc3, J_scale=0.8)
    runs = {d: simulate(Plant(scj.plant_model(model)), make_controller("adaptive", model, **opts),
                        point_to_point(model.q_home), 6.0, rate_hz=scj.rate_hz, sensors=scj.sensors,
                        u_max=scj.u_max(model)) for d, opts in ((3, {}), (2, {"delay_samples": 2}))}
    assert runs[3].status == "ok", runs[3].message
    assert runs[2].status in ("saturated", "oscillating"), runs[2].message
    # ... as the sampled-data analysis predicts (largest ρ over motor velocities 0–1 rad/s)
    pmj = scj.plant_model(model)
    lin = make_controller("adaptive", model, adaptation=False)
    rho = {d: max(sampled_loop(lin, pmj, dtheta0=v, sensors=scj.sensors, compensation=d).rho
                  for v in (0.0, 0.1, 0.27, 0.5, 1.0)) for d in (2, 3)}
    assert rho[2] > 1.01 and rho[3] < 1.001, rho


def test_runner_takes_the_declared_delay_from_the_sensors(tmp_path):
    """controller option delay_samples = "sensors" in a run config: the runner uses the run's sensors' delay."""
    from flexjoint.experiments.config import load_config, resolve_config
    from flexjoint.experiments.runner import build_run

    p = tmp_path / "run.toml"
    p.write_text('robot = "miro3"\nscenario = "paper"\nduration = 0.2\n[controller]\nname = "adaptive"\n'
                 'options = { delay_samples = "sensors" }\n[trajectory]\nname = "point_to_point"\n'
                 '[sensors]\ndelay_samples = 3\n')
    _, job, _, _ = resolve_config(load_config(p), str(p), tmp_path)
    ctrl = build_run(job)[1]
    assert ctrl.delay_samples == 3 and ctrl.describe()["options"]["delay_samples"] == 3


def test_scenario_that_declares_its_delay_sets_the_controllers_default(tmp_path):
    """``delay_declared`` (ideal): a run's controller without a delay_samples option gets the sensors'
    delay (ideal: 0, no predictor); in ``paper`` C3 keeps its default predictor; an explicit option wins."""
    from flexjoint.control.adaptive_options import DEFAULT_DELAY_SAMPLES
    from flexjoint.experiments.config import load_config, resolve_config
    from flexjoint.experiments.runner import build_run
    from flexjoint.sim.scenario import Scenario

    assert get_scenario("ideal").delay_declared and not get_scenario("paper").delay_declared
    assert Scenario.from_dict(get_scenario("ideal").to_dict()).delay_declared
    got = {}
    for scen, opt in (("ideal", ""), ("paper", ""), ("ideal", "options = { delay_samples = 2 }\n")):
        p = tmp_path / f"run_{scen}_{len(opt)}.toml"
        p.write_text(f'robot = "miro3"\nscenario = "{scen}"\nduration = 0.2\n[controller]\nname = "adaptive"\n{opt}'
                     '[trajectory]\nname = "point_to_point"\n')
        _, job, _, _ = resolve_config(load_config(p), str(p), tmp_path)
        got[(scen, bool(opt))] = build_run(job)[1].delay_samples
    assert got == {("ideal", False): 0, ("paper", False): DEFAULT_DELAY_SAMPLES, ("ideal", True): 2}
