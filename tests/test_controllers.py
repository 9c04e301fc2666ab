"""Tests of flexjoint.control controllers: derivatives vs finite differences, Slotine–Li identities,
closed-loop behaviour on the ``ideal`` scenario, adaptation, options and errors.

Derivative tests use an *analytic* plant curve: q(t) = q_home + a ⊙ sin(ωt + φ) (all derivatives
known), τ = M q̈ + C q̇ + g (Pinocchio rnea), τ̇ = ∂τ/∂q q̇ + ∂τ/∂v q̈ + M q⃛ (Pinocchio
computeRNEADerivatives), θ = q + K⁻¹τ, θ̇ = q̇ + K⁻¹τ̇; these are fed as measurements. The
reference is another analytic curve, so the errors (and s_q, γ̂̇_q) are far from zero.
"""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

import flexjoint
from flexjoint.control import make_controller
from flexjoint.control.kernels import saturate_phi
from flexjoint.robot import rbd
from flexjoint.sim import Measurement, Plant, get_scenario, simulate
from flexjoint.trajectory import periodic

ROBOTS = ("miro3", "panda")

# 9-point central stencils (O(h^8))
_D1 = np.array([1 / 280, -4 / 105, 1 / 5, -4 / 5, 0.0, 4 / 5, -1 / 5, 4 / 105, -1 / 280])
_D2 = np.array([-1 / 560, 8 / 315, -1 / 5, 8 / 5, -205 / 72, 8 / 5, -1 / 5, 8 / 315, -1 / 560])
_OFF = np.arange(-4, 5)
H = 2e-3  # s


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    return flexjoint.load_robot(request.param)


def _sines(n, seed, amp):
    rng = np.random.default_rng(seed)
    a = amp * (0.5 + rng.random(n))
    w = 1.0 + 2.0 * rng.random(n)
    ph = 2 * np.pi * rng.random(n)
    return a, w, ph


def _sine_jet(t, c, a, w, ph, order):
    """(order+1, n): derivatives 0..order of c + a sin(w t + ph)."""
    out = np.empty((order + 1, a.size))
    for k in range(order + 1):
        out[k] = a * w**k * np.sin(w * t + ph + k * np.pi / 2)
    out[0] += c
    return out


class Curve:
    """Analytic plant motion and reference for a robot."""

    def __init__(self, model):
        self.m = model
        n = model.n
        self.qa = _sines(n, 1, 0.3)
        self.ra = _sines(n, 2, 0.25)
        self.rc = np.asarray(model.q_home) + 0.05
        self.data = model.pin_model.createData()

    def link(self, t):
        return _sine_jet(t, np.asarray(self.m.q_home), *self.qa, 3)

    def measurement(self, t):
        m, d = self.m, self.data
        q, dq, ddq, d3q = self.link(t)
        tau = pin.rnea(m.pin_model, d, q, dq, ddq).copy()
        dtau_dq, dtau_dv, Mu = (x.copy() for x in pin.computeRNEADerivatives(m.pin_model, d, q, dq, ddq))
        M = np.triu(Mu) + np.triu(Mu, 1).T
        dtau = dtau_dq @ dq + dtau_dv @ ddq + M @ d3q
        K = np.asarray(m.K)
        return Measurement.from_arrays(q + tau / K, tau, dq + dtau / K, dtau, t)

    def reference(self, t):
        return np.ascontiguousarray(_sine_jet(t, self.rc, *self.ra, 4))


def _rel(a, b):
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def _fd(f, t0):
    vals = np.array([f(t0 + k * H) for k in _OFF])
    d1 = np.tensordot(_D1, vals, axes=1) / H
    d2 = np.tensordot(_D2, vals, axes=1) / H**2
    return d1, d2


# ---------------------------------------------------------------------------------------------
# Slotine–Li identities against Pinocchio
# ---------------------------------------------------------------------------------------------
def test_slotine_li_and_regressor_match_pinocchio(robot):
    rng = np.random.default_rng(0)
    n = robot.n
    pi = rbd.tree_params(robot.tree)
    for _ in range(3):
        q, w, v, a = (rng.standard_normal(n) for _ in range(4))
        F = rbd.slotine_li(robot.tree, q, w, v, a)
        ref = robot.M(q) @ a + robot.C(q, w) @ v + robot.g(q)
        assert _rel(F, ref) < 1e-10
        Y = rbd.slotine_li_regressor(robot.tree, q, w, v, a)
        assert Y.shape == (n, 10 * n)
        assert _rel(Y @ pi, ref) < 1e-10


def test_fused_jet_equals_regressor_jets(robot):
    """The one jet kernel (rbd.fused_jet, used by the controllers and by rbd.slotine_li_jet /
    rbd.rnea_jet) agrees with the independent regressor path: Y_q(q, w, v, a) π = F and, with
    v = w, Y_q(q, w, w, a) π = RNEA(q, w, a), for every jet coefficient."""
    from flexjoint.robot.rbd import fused_jet, fused_jet_work_size

    rng = np.random.default_rng(1)
    n = robot.n
    pi = rbd.tree_params(robot.tree)
    wk = np.zeros(fused_jet_work_size(n))
    for K1 in (1, 2, 3):
        qj, wj, vj, aj = (rng.standard_normal((K1, n)) for _ in range(4))
        a = np.zeros((K1, n))
        fused_jet(robot.tree, qj, wj, vj, aj, True, a, wk)  # a kernel: writes, returns nothing
        assert _rel(a, rbd.slotine_li_regressor_jet(robot.tree, qj, wj, vj, aj) @ pi) < 1e-12
        assert np.array_equal(a, rbd.slotine_li_jet(robot.tree, qj, wj, vj, aj))
        b = np.zeros((K1, n))
        fused_jet(robot.tree, qj, wj, wj, aj, False, b, wk)
        assert _rel(b, rbd.slotine_li_regressor_jet(robot.tree, qj, wj, wj, aj) @ pi) < 1e-12
        assert np.array_equal(b, rbd.rnea_jet(robot.tree, qj, wj, aj))


# ---------------------------------------------------------------------------------------------
# derivatives against finite differences in time
# ---------------------------------------------------------------------------------------------
def test_cascaded_derivatives_match_finite_differences(robot):
    cv = Curve(robot)
    c = make_controller("cascaded", robot)
    t0 = 0.7
    sig = lambda t: c.derivatives_at(cv.measurement(t), cv.reference(t))  # noqa: E731
    s0 = sig(t0)
    q, dq, ddq, d3q = cv.link(t0)
    assert _rel(s0["q"], q) < 1e-12
    assert _rel(s0["dq"], dq) < 1e-10
    assert _rel(s0["ddq"], ddq) < 1e-9
    assert _rel(s0["d3q"], d3q) < 1e-8
    for key in ("tau_d", "theta_d"):
        d1, d2 = _fd(lambda t: sig(t)[key][0], t0)
        assert _rel(d1, s0[key][1]) < 1e-6, key
        assert _rel(d2, s0[key][2]) < 1e-6, key
    # s_q and v_q rows are consistent derivatives as well
    d1, d2 = _fd(lambda t: sig(t)["s_q"][0], t0)
    assert _rel(d1, s0["s_q"][1]) < 1e-6 and _rel(d2, s0["s_q"][2]) < 1e-6
    # model_scale scales only F
    c2 = make_controller("cascaded", robot, model_scale=0.6)
    s2 = c2.derivatives_at(cv.measurement(t0), cv.reference(t0))
    kq = c.gains.k_q[None, :]
    F = s0["tau_d"] - kq * s0["s_q"]
    assert _rel(s2["tau_d"], 0.6 * F + kq * s0["s_q"]) < 1e-12


def test_adaptive_derivatives_include_estimate_derivatives(robot):
    """τ̂_d(t) = Y_q(t) γ̂(t) + K_q s_q(t) with γ̂̇ = Γ_q Y_qᵀ s_q integrated exactly (Gauss)."""
    cv = Curve(robot)
    # raw-parameter law on every body, nominal q̈/q⃛ (the adapted-model and pseudo-inertia-metric
    # defaults are tested in test_adaptive_model.py)
    c = make_controller("adaptive", robot, gamma_q=500.0, gamma_q_metric="identity", adapt_params="all",
                        model_terms="nominal")
    t0 = 0.7
    gam0 = c.state["gamma_q_hat"].copy() * 1.1
    xg, wg = np.polynomial.legendre.leggauss(16)

    def integrand(t):
        s = c.derivatives_at(cv.measurement(t), cv.reference(t))
        return 500.0 * s["Y"][0].T @ s["s_q"][0]

    def gamma(t):
        if t == t0:
            return gam0
        a, b = t0, t
        nodes = 0.5 * (b - a) * xg + 0.5 * (a + b)
        return gam0 + 0.5 * (b - a) * sum(w * integrand(x) for w, x in zip(wg, nodes))

    def sig(t):
        c.state["gamma_q_hat"][:] = gamma(t)
        return c.derivatives_at(cv.measurement(t), cv.reference(t))

    s0 = sig(t0)
    # the estimate terms matter in this set-up (otherwise the test would not test them)
    Y = s0["Y"]
    assert np.max(np.abs(Y[0] @ s0["gamma_q_dot"])) > 1e-3 * np.max(np.abs(s0["tau_d"][1]))
    d1, d2 = _fd(lambda t: gamma(t), t0)
    assert _rel(d1, s0["gamma_q_dot"]) < 1e-6
    assert _rel(d2, s0["gamma_q_ddot"]) < 1e-6
    for key in ("tau_d", "theta_d"):
        d1, d2 = _fd(lambda t: sig(t)[key][0], t0)
        assert _rel(d1, s0[key][1]) < 1e-6, key
        assert _rel(d2, s0[key][2]) < 1e-6, key
    # regressor jet rows are the derivatives of Y_q
    c.state["gamma_q_hat"][:] = gam0
    d1, d2 = _fd(lambda t: c.derivatives_at(cv.measurement(t), cv.reference(t))["Y"][0], t0)
    assert _rel(d1, Y[1]) < 1e-6 and _rel(d2, Y[2]) < 1e-6


def test_pid_theta_d_rate_is_exact(robot):
    cv = Curve(robot)
    c = make_controller("pid", robot)
    K = np.asarray(robot.K)

    def thd(t):
        r = cv.reference(t)
        return r[0] + robot.g(r[0]) / K

    t0 = 0.4
    c.step(t0, cv.measurement(t0), cv.reference(t0))
    d1, _ = _fd(thd, t0)
    assert _rel(c.internals["theta_d"], thd(t0)) < 1e-12
    assert _rel(c.internals["dtheta_d"], d1) < 1e-6
    assert _rel(c.internals["tau_d"], robot.g(cv.reference(t0)[0])) < 1e-12


# ---------------------------------------------------------------------------------------------
# closed loop on the ideal scenario (miro3)
# ---------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def miro3():
    return flexjoint.load_robot("miro3")


def _run(model, ctrl, duration, x0=None, traj=None):
    sc = get_scenario("ideal")
    plant = Plant(sc.plant_model(model))
    tr = periodic(model.q_home) if traj is None else traj
    res = simulate(plant, ctrl, tr, duration, sensors=sc.sensors, u_max=sc.u_max(model), x0=x0)
    assert res.status == "ok", res.message
    return res


@pytest.fixture(scope="module")
def cascaded_ideal(miro3):
    """10 s of the periodic trajectory (window [5, 10] s)."""
    return _run(miro3, make_controller("cascaded", miro3), 10.0)


def test_cascaded_ideal_tracking(cascaded_ideal):
    rmse = np.rad2deg(cascaded_ideal.rmse("e_theta", 5.0, 10.0))
    assert np.all(rmse < 1e-4), rmse
    assert np.all(np.rad2deg(cascaded_ideal.rmse("e_q", 5.0, 10.0)) < 1e-4)


def test_cascaded_lyapunov_W_non_increasing(miro3):
    """From an initial error (q 0.5° off, at rest), W decays; increases only at rounding level."""
    plant = Plant(get_scenario("ideal").plant_model(miro3))
    x0 = plant.initial_state(q0=np.asarray(miro3.q_home) + np.deg2rad([0.5, -0.5, 0.5]))
    res = _run(miro3, make_controller("cascaded", miro3, monitor=True), 3.0, x0=x0)
    W = res.signals["W"]
    assert W.shape == (res.t.size,)
    assert W[0] > 0.1
    assert np.all(np.diff(W) <= 1e-7 * W[0]), np.max(np.diff(W))
    assert W[-1] < 1e-3 * W[0]  # slowest poles ≈ −1.3 rad/s


def test_cascaded_monitor_matches_gains_lyapunov_W(miro3, cascaded_ideal):
    """The kernel's W equals gains.lyapunov_W on logged signals (one sample)."""
    from flexjoint.control import gains as G

    c = make_controller("cascaded", miro3, monitor=True)
    cv = Curve(miro3)
    meas, ref = cv.measurement(0.3), cv.reference(0.3)
    c.step(0.3, meas, ref)
    s = c.derivatives_at(meas, ref)
    I = c.internals
    W = G.lyapunov_W(c.gains, miro3.J, miro3.K, e_theta=I["e_theta"], de_theta=I["dtheta_d"] - meas.dtheta,
                     e_q=s["e_q"][0], de_q=s["e_q"][1], S=I["phi"], M=miro3.M(s["q"]))
    assert abs(float(I["W"]) - float(W)) < 1e-9 * abs(float(W))


def test_numerical_derivatives_option_tracks(miro3):
    res = _run(miro3, make_controller("cascaded", miro3, derivatives="numerical"), 6.0)
    rmse = np.rad2deg(res.rmse("e_theta", 4.0, 6.0))
    assert np.all(np.isfinite(rmse)) and np.all(rmse < 5e-3), rmse


def test_model_and_friction_scale_degrade_tracking(miro3, cascaded_ideal):
    base = np.linalg.norm(cascaded_ideal.rmse("e_theta", 5.0, 10.0))
    r_m = _run(miro3, make_controller("cascaded", miro3, model_scale=0.6), 10.0)
    r_f = _run(miro3, make_controller("cascaded", miro3, friction_scale=0.3), 10.0)
    assert np.linalg.norm(r_m.rmse("e_theta", 5.0, 10.0)) > 3 * base
    assert np.linalg.norm(r_f.rmse("e_theta", 5.0, 10.0)) > 3 * base


@pytest.mark.parametrize("law, factor", [("gradient", 1.5), ("composite", 2.5)])
def test_adaptive_exact_parameters_as_good_as_cascaded(miro3, cascaded_ideal, law, factor):
    """C3 with exact parameters (no delay, so without the predictor, as C2) as good as C2. The
    composite law regresses a filtered equation that holds to ~0.002 Nm (control/composite.py), so
    with exact parameters its estimates wander by that much: e_θ ≈ 2 × C2's, 4e-5° (measured)."""
    res = _run(miro3, make_controller("adaptive", miro3, delay_samples=0, adaptation_law=law), 10.0)
    ra = res.rmse("e_theta", 5.0, 10.0)
    rc = cascaded_ideal.rmse("e_theta", 5.0, 10.0)
    assert np.all(np.rad2deg(ra) < 1e-4)
    assert np.linalg.norm(ra) <= factor * np.linalg.norm(rc)
    assert np.all(np.rad2deg(res.rmse("e_q", 5.0, 10.0)) < 1e-4)


@pytest.mark.parametrize("law", ["gradient", "composite"])
def test_adaptive_wrong_parameters_error_decreases_and_estimates_bounded(miro3, law):
    """Estimates 30 % low; Table III gains. Same phase of the 10 s period: [5,10] vs [15,20] s.
    Gradient law: the error falls from the first window to the second. Composite law: it has
    learned before the first window (e_θ, e_q ≤ 2.6e-4° there; the gradient law 0.013/0.015°, measured), so the second is
    no worse."""
    c = make_controller("adaptive", miro3, init_scale=0.7, adaptation_law=law)
    res = _run(miro3, c, 20.0)
    if law == "composite":
        for name in ("e_theta", "e_q"):
            assert np.all(np.rad2deg(res.rmse(name, 5.0, 10.0)) < 5e-4), name
    for name, factor in ((("e_theta", 0.95), ("e_q", 0.8)) if law == "gradient" else
                         (("e_theta", 1.1), ("e_q", 1.1))):
        first = np.linalg.norm(res.rmse(name, 5.0, 10.0))
        last = np.linalg.norm(res.rmse(name, 15.0, 20.0))
        assert last < factor * first, (name, first, last)
    for key, nom in (("J_hat", miro3.J), ("Phi0_hat", miro3.friction.sigma0),
                     ("Phi1_hat", miro3.friction.sigma1), ("Phi2_hat", miro3.friction.sigma2)):
        x = res.signals[key]
        assert np.all(np.isfinite(x)) and np.all(x >= 0.05 * nom - 1e-12) and np.all(x <= 20 * nom)
    g = c.state["gamma_q_hat"]
    pi0 = c.nominal["gamma_q"]
    assert np.all(np.isfinite(g)) and np.max(np.abs(g - pi0)) < 2 * np.max(np.abs(pi0))


def test_adaptive_frozen_without_injection_is_cascaded(robot):
    """adaptation=False, friction_injection=0: τ̂_f = σ₀ẑ − σ₁Ψẑ + σ₂θ̇ and Y_q π = F, i.e. C2 (with
    the same delay predictor: C3's default 3 samples)."""
    from flexjoint.control.adaptive_options import DEFAULT_DELAY_SAMPLES

    cv = Curve(robot)
    a = make_controller("adaptive", robot, adaptation=False, friction_injection=0.0)
    c = make_controller("cascaded", robot, delay_samples=DEFAULT_DELAY_SAMPLES)
    for k in range(20):
        t = 0.3 + k / 3000.0
        m, r = cv.measurement(t), cv.reference(t)
        ua, uc = a.step(t, m, r), c.step(t, m, r)
        assert _rel(ua, uc) < 1e-9
        assert _rel(a.internals["tau_f_hat"], c.internals["tau_f_hat"]) < 1e-9


@pytest.mark.slow
def test_adaptive_paper_law_unstable_with_filtered_velocity(miro3):
    """Documents a finding: the paper's observer injection + 200 Hz velocity filter is unstable."""
    from dataclasses import replace

    S = replace(get_scenario("paper").sensors, encoder_quantum=0.0, torque_noise_std=0.0, torque_quantum=0.0)
    plant = Plant(miro3)
    out = {}
    for inj in (1.0, 0.0):
        c = make_controller("adaptive", miro3, adaptation=False, friction_injection=inj, z1_observer="corrected",
                            z1_kappa=1.0)
        res = simulate(plant, c, periodic(miro3.q_home), 3.0, sensors=S)
        out[inj] = np.rad2deg(np.abs(res.signals["e_theta"][6000:]).max())
    assert out[1.0] > 0.1 and out[0.0] < 0.01, out


@pytest.mark.slow
def test_adaptive_wrong_parameters_long_run(miro3):
    c = make_controller("adaptive", miro3, init_scale=1.3)
    res = _run(miro3, c, 40.0)
    first = np.linalg.norm(res.rmse("e_q", 5.0, 10.0))
    last = np.linalg.norm(res.rmse("e_q", 35.0, 40.0))
    assert last < 0.7 * first


# ---------------------------------------------------------------------------------------------
# options, gains and errors
# ---------------------------------------------------------------------------------------------
def test_saturation_function():
    assert saturate_phi(0.3, np.inf, 0) == 0.3
    assert saturate_phi(0.3, 0.5, 1) == 0.3 and saturate_phi(0.6, 0.5, 1) == 0.0
    assert saturate_phi(-0.6, 0.5, 1) == 0.0
    assert abs(saturate_phi(0.6, 0.5, 2) - 0.5 * np.tanh(1.2)) < 1e-15
    assert abs(saturate_phi(1e-6, 0.5, 2) - 1e-6) < 1e-15


def test_errors(miro3):
    with pytest.raises(ValueError, match="registered controllers: pid, cascaded, adaptive"):
        make_controller("lqr", miro3)
    with pytest.raises(ValueError, match="unknown option"):
        make_controller("cascaded", miro3, gain_boost=2)
    with pytest.raises(ValueError, match="derivatives"):
        make_controller("cascaded", miro3, derivatives="fd")
    with pytest.raises(ValueError, match="eps"):
        make_controller("cascaded", miro3, eps=-1.0)
    with pytest.raises(ValueError, match="saturation"):
        make_controller("cascaded", miro3, eps=1.0, saturation="hard")
    with pytest.raises(ValueError, match="init_scale"):
        make_controller("adaptive", miro3, init_scale={"mass": 0.7})
    with pytest.raises(ValueError, match="estimate_bounds"):
        make_controller("adaptive", miro3, estimate_bounds=(2.0, 1.0))
    g = dict(miro3.default_gains)
    g["k_P"] = np.array([1.0, -2.0, 3.0])
    with pytest.raises(ValueError, match="k_P"):
        make_controller("cascaded", miro3, g)
    g = dict(miro3.default_gains)
    del g["k_D"]
    with pytest.raises(ValueError, match="k_D"):
        make_controller("adaptive", miro3, g)
    with pytest.raises(ValueError, match="k_I"):
        make_controller("pid", miro3, {"k_P": 1.0, "k_D": 1.0})
    c = make_controller("cascaded", miro3)
    with pytest.raises(ValueError, match="reference"):
        c.step(0.0, Measurement(3), np.zeros((4, 3)))


def test_gains_sources(miro3):
    from flexjoint.control import gains as G

    c = make_controller("cascaded", miro3)
    assert c.gains == G.table2_gains(miro3.K)
    c2 = make_controller("cascaded", miro3, G.table2_gains(miro3.K), eps=0.1, saturation="smooth")
    d = c2.describe()
    assert d["options"]["saturation"] == "smooth" and d["condition25"]["holds"]
    p = make_controller("pid", miro3)
    assert "rule" in p.describe()["gains"] and "w_b" in p.describe()["gains"]["rule"]
    panda = flexjoint.load_robot("panda")
    cp = make_controller("cascaded", panda)
    assert cp.gains.n == 7 and "pole placement" in cp.describe()["gains_source"]
    poles = G.closed_loop_poles(panda.M(panda.q_home), panda.J, panda.K, cp.gains)
    assert np.all(poles.real < 0)
    json.dumps(make_controller("adaptive", panda).describe())


def test_adaptive_observer_forms_under_filtered_velocity():
    """The SPEC-corrected ẑ₁ observer is unstable with the paper's 200 Hz velocity filter, the
    paper's form is not (diagnosis of the paper-scenario instability; see adaptive.py)."""
    from flexjoint.control import make_controller
    from flexjoint.sim import Plant, SensorConfig, simulate
    from flexjoint.trajectory import periodic

    m = flexjoint.load_robot("miro3")
    traj = periodic(m.q_home, duration=3.0)
    sens = SensorConfig(derivatives="filtered")
    out = {}
    for z1 in ("corrected", "paper"):
        r = simulate(Plant(m), make_controller("adaptive", m, z1_observer=z1), traj, 3.0, sensors=sens,
                     u_max=np.full(3, 200.0))
        out[z1] = np.rad2deg(r.max_abs("e_theta", 2.0, 3.0))
    assert np.all(out["paper"] < 0.01)  # tracks to hundredths of a degree
    assert np.max(out["corrected"]) > 10 * np.max(out["paper"])


@pytest.mark.parametrize("name", ["cascaded", "adaptive"])
def test_e_theta_integrator_option(name):
    """integrator="e_theta" equals the paper's ∫s_θ with exact signals, and removes the
    steady-state e_θ that a wrong model (unknown payload) leaves with ∫s_θ."""
    from flexjoint.control import make_controller
    from flexjoint.sim import Plant, get_scenario, simulate
    from flexjoint.trajectory import point_to_point

    m = flexjoint.load_robot("miro3")
    traj = point_to_point(m.q_home, duration=8.0)
    # adaptive: the old nominal-model C3 (the adapted model removes this bias by itself,
    # test_adaptive_model.py::test_adapted_model_removes_p2p_bias_without_integrator)
    opts = ({"z1_observer": "paper", "friction_injection": 0.0, "model_terms": "nominal",
             "adapt_params": "all", "gamma_q_metric": "identity"} if name == "adaptive" else {})
    ideal = get_scenario("ideal")
    a = simulate(Plant(m), make_controller(name, m, **opts), traj, 8.0, sensors=ideal.sensors)
    b = simulate(Plant(m), make_controller(name, m, integrator="e_theta", **opts), traj, 8.0, sensors=ideal.sensors)
    # same law up to the discretisation of ∫ė_θ (T·ė_θ vs the exact difference of e_θ)
    np.testing.assert_allclose(b["e_theta"], a["e_theta"], rtol=0, atol=0.05 * np.max(np.abs(a["e_theta"])))
    heavy = Plant(m.with_payload(0.5))
    a = simulate(heavy, make_controller(name, m, **opts), traj, 8.0, sensors=ideal.sensors)
    b = simulate(heavy, make_controller(name, m, integrator="e_theta", **opts), traj, 8.0, sensors=ideal.sensors)
    late_a = np.abs(a["e_theta"][-3000:]).mean(0)
    late_b = np.abs(b["e_theta"][-3000:]).mean(0)
    assert np.rad2deg(late_a[1]) > 0.01  # the bias of the model-based θ̇_d
    assert np.all(late_b[1:] < 0.1 * late_a[1:])
