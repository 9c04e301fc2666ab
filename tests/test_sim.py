"""Sensors, filters, the sampled-data loop and run results."""

import numpy as np
import pytest

import flexjoint
from flexjoint.sim import Measurement, Plant, RunResult, SensorConfig, Sensors, get_scenario, simulate
from flexjoint.sim.sensors import lowpass_alpha
from flexjoint.trajectory import periodic

T = 1.0 / 3000


class GravityPD:
    """A trivial controller: motor PD around θ_d = q_d + K⁻¹g(q_d) plus gravity feed-forward."""

    def __init__(self, model, kp=800.0, kd=40.0):
        self.m = model
        self.kp, self.kd = kp, kd
        self.internals = {"theta_d": np.zeros(model.n)}

    def reset(self, t0, meas):
        pass

    def step(self, t, meas, ref):
        g = self.m.g(ref[0])
        th_d = ref[0] + g / self.m.K
        self.internals["theta_d"][:] = th_d
        return g + self.kp * (th_d - meas.theta) + self.kd * (ref[1] - meas.dtheta)


@pytest.fixture(scope="module")
def miro3():
    return flexjoint.load_robot("miro3")


def _states(n, N, f):
    """Plant states whose θ, τ follow f(t) -> (theta, tau, dtheta, dtau)."""
    return [f(k * T) for k in range(N)]


def _chain(cfg, K, xs):
    s = Sensors(cfg, K, T, len(xs))
    out = Measurement(K.size)
    s.reset(xs[0], out)
    res = [out.buf.copy()]
    for k in range(1, len(xs)):
        s.measure(xs[k], k, out)
        res.append(out.buf.copy())
    return np.array(res)


def _x_from(theta, q, dtheta=None, dq=None):
    n = theta.size
    x = np.zeros(5 * n)
    x[:n], x[2 * n : 3 * n] = theta, q
    if dtheta is not None:
        x[n : 2 * n], x[3 * n : 4 * n] = dtheta, dq
    return x


def test_encoder_quantisation_and_torque_noise():
    K = np.array([1e4])
    qe = 2 * np.pi / (2**16 * 160)
    cfg = SensorConfig(encoder_quantum=qe, torque_noise_std=0.01, torque_quantum=0.005, seed=3)
    rng = np.random.default_rng(0)
    xs = [_x_from(np.array([th]), np.array([th - 2.0 / K[0]])) for th in rng.uniform(-1, 1, 20000)]
    y = _chain(cfg, K, xs)
    th = np.array([x[0] for x in xs])
    # encoder: multiples of the quantum, error within half a step, uniform
    np.testing.assert_allclose(y[:, 0, 0] / qe, np.round(y[:, 0, 0] / qe), atol=1e-6)
    assert np.max(np.abs(y[:, 0, 0] - th)) <= 0.5 * qe * (1 + 1e-9)
    # torque: multiples of 0.005 Nm; error std = sqrt(σ² + Δ²/12)
    tau_m = y[:, 1, 0]
    np.testing.assert_allclose(tau_m / 0.005, np.round(tau_m / 0.005), atol=1e-6)
    err = tau_m - 2.0
    assert abs(np.mean(err)) < 3 * 0.0101 / np.sqrt(err.size)
    assert np.std(err) == pytest.approx(np.sqrt(0.01**2 + 0.005**2 / 12), rel=0.03)
    # seeded: the same seed gives the same noise, another seed another
    assert np.array_equal(_chain(cfg, K, xs[:100]), _chain(cfg, K, xs[:100]))
    cfg2 = SensorConfig(encoder_quantum=qe, torque_noise_std=0.01, torque_quantum=0.005, seed=4)
    assert not np.array_equal(_chain(cfg, K, xs[:100]), _chain(cfg2, K, xs[:100]))


@pytest.mark.parametrize("which,fc", [("theta", 200.0), ("tau", 100.0)])
def test_derivative_filter_cutoff(which, fc):
    """A sine at the cut-off comes out at the discrete filter's gain, ≈ 1/√2 of the derivative."""
    K = np.array([1e4])
    w = 2 * np.pi * fc
    A = 1e-3
    ts = np.arange(6000) * T
    if which == "theta":
        xs = [_x_from(np.array([A * np.sin(w * t)]), np.array([0.0])) for t in ts]
        row, amp_true = 2, A * w
    else:
        xs = [_x_from(np.array([A * np.sin(w * t)]), np.array([0.0])) for t in ts]
        row, amp_true = 3, K[0] * A * w
    y = _chain(SensorConfig(), K, xs)[3000:, row, 0]
    amp = np.sqrt(2) * np.std(y)
    a = lowpass_alpha(fc, T)
    zinv = np.exp(-1j * w * T)
    H = (1 - zinv) / T * a / (1 - (1 - a) * zinv)  # backward difference · matched low-pass
    assert amp == pytest.approx(abs(H) * A * (K[0] if which == "tau" else 1.0), rel=2e-3)
    assert amp / amp_true == pytest.approx(1 / np.sqrt(2), rel=0.03)  # -3 dB at the cut-off
    # and far below the cut-off the derivative passes
    w2 = 2 * np.pi * 2.0
    xs2 = [_x_from(np.array([A * np.sin(w2 * t)]), np.array([0.0])) for t in ts]
    y2 = _chain(SensorConfig(), K, xs2)[3000:, row, 0]
    assert np.sqrt(2) * np.std(y2) == pytest.approx(A * w2 * (K[0] if which == "tau" else 1.0), rel=0.01)


def test_delay():
    K = np.array([1e4])
    xs = [_x_from(np.array([0.001 * k]), np.array([0.0])) for k in range(50)]
    y0 = _chain(SensorConfig(), K, xs)
    y3 = _chain(SensorConfig(delay_samples=3), K, xs)
    np.testing.assert_allclose(y3[3:, 0, 0], y0[:-3, 0, 0])
    np.testing.assert_allclose(y3[:3, 0, 0], 0.0)


def test_loop_tracks_and_result_roundtrip(tmp_path, miro3):
    plant = Plant(miro3)
    traj = periodic(miro3.q_home, duration=2.0)
    res = simulate(plant, GravityPD(miro3), traj, 2.0, sensors=get_scenario("paper").sensors)
    assert res.ok and res.n_samples == 6000
    for k in ("q", "dq", "theta", "dtheta", "tau", "u", "z", "q_d", "dq_d", "e_q", "e_theta", "theta_d"):
        assert res[k].shape == (6000, 3) and np.all(np.isfinite(res[k]))
    np.testing.assert_allclose(res.t[1] - res.t[0], T)
    # a PD with gravity feed-forward follows the slow trajectory to within a few degrees
    assert np.all(np.rad2deg(res.rmse("e_q", 0.5, 2.0)) < 3.0)
    np.testing.assert_allclose(res["tau"], miro3.K * (res["theta"] - res["q"]))
    d = res.save(tmp_path / "run")
    back = RunResult.load(d)
    assert back.status == "ok" and back.meta["robot"] == "miro3"
    for k, v in res.signals.items():
        np.testing.assert_array_equal(back[k], v)
    np.testing.assert_allclose(back.rmse("e_q", 0.5, 2.0), res.rmse("e_q", 0.5, 2.0))


def test_divergence_stops_cleanly(miro3):
    class Crazy(GravityPD):
        def step(self, t, meas, ref):
            return -5e4 * (ref[0] + 0.1 - meas.theta) - 100 * meas.dtheta  # positive feedback

    res = simulate(Plant(miro3), Crazy(miro3), periodic(miro3.q_home, duration=5.0), 5.0, u_max=np.inf)
    assert res.status == "diverged"
    assert "diverged" in res.message and "t = " in res.message
    assert 0 < res.n_samples < 15000
    assert np.all(np.isfinite(res["q"][:-1]))


def test_nan_command_is_reported(miro3):
    class NaNCtrl(GravityPD):
        def step(self, t, meas, ref):
            return np.full(3, np.nan) if t > 0.01 else super().step(t, meas, ref)

    res = simulate(Plant(miro3), NaNCtrl(miro3), periodic(miro3.q_home, duration=1.0), 1.0)
    assert res.status == "diverged" and "non-finite torque" in res.message
    assert res.n_samples == 32


def test_interrupt_keeps_samples(miro3):
    class Interrupting(GravityPD):
        def step(self, t, meas, ref):
            if t > 0.0999:
                raise KeyboardInterrupt
            return super().step(t, meas, ref)

    res = simulate(Plant(miro3), Interrupting(miro3), periodic(miro3.q_home, duration=1.0), 1.0)
    assert res.status == "interrupted" and res.n_samples == 300
    assert "interrupted" in res.message


def test_saturation(miro3):
    res = simulate(Plant(miro3), GravityPD(miro3, kp=1e5), periodic(miro3.q_home, duration=0.5), 0.5, u_max=5.0)
    assert np.max(np.abs(res["u"])) <= 5.0
    assert np.max(np.abs(res["u_cmd"])) > 5.0


def test_paper_scenario_plant_differs(miro3):
    sc = get_scenario("paper")
    true = sc.plant_model(miro3)
    np.testing.assert_allclose(true.J, 1.1 * miro3.J)
    np.testing.assert_allclose(true.friction.f_c, 1.2 * miro3.friction.f_c)
    np.testing.assert_allclose(true.friction.f_s, 1.5 * true.friction.f_c)
    np.testing.assert_allclose(true.friction.sigma1, 0.9 * miro3.friction.sigma1)
    assert true.payload == 0.5
    assert not np.allclose(true.g(miro3.q_home), miro3.g(miro3.q_home))
    with pytest.raises(ValueError, match="unknown scenario 'nope'"):
        get_scenario("nope")


def test_compiled_loop_equals_python_loop(miro3):
    from flexjoint.control.simple import ConstantGravityPD

    sc = get_scenario("paper")
    plant = Plant(sc.plant_model(miro3))
    traj = periodic(miro3.q_home, duration=0.5)
    a = simulate(plant, ConstantGravityPD(miro3), traj, 0.5, sensors=sc.sensors, compiled=False)
    b = simulate(plant, ConstantGravityPD(miro3), traj, 0.5, sensors=sc.sensors, compiled=True)
    assert a.meta["compiled_loop"] is False and b.meta["compiled_loop"] is True
    for k in a.signals:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


@pytest.mark.parametrize("name", ["pid", "cascaded", "adaptive"])
def test_compiled_loop_equals_python_loop_for_paper_controllers(miro3, name):
    from flexjoint.control import make_controller

    sc = get_scenario("paper")
    plant = Plant(sc.plant_model(miro3))
    traj = periodic(miro3.q_home, duration=0.3)
    opts = {"monitor": True} if name == "cascaded" else {}
    a = simulate(plant, make_controller(name, miro3, **opts), traj, 0.3, sensors=sc.sensors, compiled=False)
    b = simulate(plant, make_controller(name, miro3, **opts), traj, 0.3, sensors=sc.sensors, compiled=True)
    assert b.meta["compiled_loop"] is True
    assert set(a.signals) == set(b.signals)
    for k in a.signals:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_the_controller_owns_the_rate(miro3):
    """One timebase: a controller built for 3 kHz in a 1 kHz loop is refused (its states would
    integrate with the wrong period); without rate_hz the loop runs at the controller's rate, and
    the plant's sub-steps follow from it."""
    from flexjoint.control import make_controller

    traj = periodic(miro3.q_home, duration=0.02)
    pid = make_controller("pid", miro3, rate_hz=3000.0)
    with pytest.raises(ValueError, match=r"rate mismatch: controller 'pid' was built for 3000 Hz .* 1000 Hz"):
        simulate(Plant(miro3), pid, traj, 0.02, rate_hz=1000.0)
    r = simulate(Plant(miro3), make_controller("pid", miro3, rate_hz=1000.0), traj, 0.02, compiled=False)
    assert r.ok and r.meta["rate_hz"] == 1000.0 and r.n_samples == 20
    plant = Plant(miro3)
    assert r.signals["n_sub"].min() >= plant.sub_steps(1000.0) > plant.sub_steps(3000.0)
    assert Plant(miro3, n_sub=2).sub_steps(1000.0) == 2
