"""C3's adapted model, its gain metric and its physical-consistency projection (issue 7, items 2–3).

References are independent of the code under test: Pinocchio (ABA, RNEA derivatives, CRBA) for the
dynamics, numpy eigenvalues of a pseudo-inertia built here from its definition, and closed-loop
runs of the simulator.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

import flexjoint
from flexjoint.control import make_controller
from flexjoint.control import inertial as IN
from flexjoint.robot import rbd
from flexjoint.sim import Measurement, Plant, get_scenario, simulate
from flexjoint.trajectory import periodic, point_to_point


@pytest.fixture(scope="module")
def miro3():
    return flexjoint.load_robot("miro3")


def _pseudo(p):
    """Pseudo-inertia J = [[Σ, h], [hᵀ, m]] of parameters p (10,), from its definition."""
    Io = np.array([[p[4], p[5], p[7]], [p[5], p[6], p[8]], [p[7], p[8], p[9]]])
    S = 0.5 * np.trace(Io) * np.eye(3) - Io
    J = np.zeros((4, 4))
    J[:3, :3] = S
    J[:3, 3] = J[3, :3] = p[1:4]
    J[3, 3] = p[0]
    return J


def _measurement(model, q, dq, tau, dtau):
    K = np.asarray(model.K, float)
    m = Measurement(model.n)
    m.theta[:] = q + tau / K
    m.tau[:] = tau
    m.dtheta[:] = dq + dtau / K
    m.dtau[:] = dtau
    return m


def _true_ddq_d3q(pm, q, dq, tau, dtau):
    """q̈ = ABA(q, q̇, τ); M q⃛ = τ̇ − ∂RNEA/∂q q̇ − ∂RNEA/∂v q̈ (SPEC §3.3), with Pinocchio."""
    data = pm.createData()
    ddq = pin.aba(pm, data, q, dq, tau).copy()
    dq_, dv_, M = pin.computeRNEADerivatives(pm, data, q, dq, ddq)
    M = np.triu(M) + np.triu(M, 1).T
    d3q = np.linalg.solve(M, dtau - dq_ @ dq - dv_ @ ddq)
    return ddq, d3q


@pytest.mark.parametrize("robot_name", ["miro3", "panda"])
def test_adapted_model_qdd_equals_true(robot_name):
    """γ̂_q = true parameters (plant with payload) ⇒ C3's q̈ and q⃛ are the true ones."""
    model = flexjoint.load_robot(robot_name)
    true = model.with_payload(0.8, point=np.asarray(model.tool_point) + [0.03, -0.02, 0.01])
    pi_true = rbd.tree_params(true.tree)
    rng = np.random.default_rng(3)
    n = model.n
    ref = np.zeros((5, n))
    ref[0] = model.q_home
    for mode in ("payload", "all"):
        c = make_controller("adaptive", model, gamma_q_init=pi_true, adapt_params=mode)
        nom = make_controller("adaptive", model, model_terms="nominal")
        for _ in range(3):
            q = np.asarray(model.q_home) + 0.3 * rng.standard_normal(n)
            dq = rng.standard_normal(n)
            tau = 5.0 * rng.standard_normal(n)
            dtau = 20.0 * rng.standard_normal(n)
            meas = _measurement(model, q, dq, tau, dtau)
            ddq, d3q = _true_ddq_d3q(true.pin_model, q, dq, tau, dtau)
            s = c.derivatives_at(meas, ref)
            np.testing.assert_allclose(s["ddq"], ddq, rtol=1e-10, atol=1e-10 * np.max(np.abs(ddq)))
            np.testing.assert_allclose(s["d3q"], d3q, rtol=1e-9, atol=1e-9 * np.max(np.abs(d3q)))
            # the nominal model is measurably wrong here (so the comparison above can fail)
            sn = nom.derivatives_at(meas, ref)
            assert np.max(np.abs(sn["ddq"] - ddq)) > 1e-3 * np.max(np.abs(ddq))
        # the kernel's own model tree (used by step) is the one of γ̂_q after reset
        c.reset()
        t = c.model_tree()
        np.testing.assert_allclose(rbd.tree_params(t), pi_true, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(rbd.crba(t, q), pin.crba(true.pin_model, true.pin_model.createData(), q),
                                   atol=1e-12)


def test_step_uses_adapted_model_and_payload_internals(miro3):
    """One step with γ̂_q = nominal + payload: internals report that payload; u differs from nominal."""
    true = miro3.with_payload(0.5)
    c = make_controller("adaptive", miro3, gamma_q_init=rbd.tree_params(true.tree), adaptation=False)
    c0 = make_controller("adaptive", miro3, adaptation=False)
    c.reset()
    c0.reset()
    assert abs(float(c.internals["payload_mass"]) - 0.5) < 1e-12
    np.testing.assert_allclose([float(c.internals[f"payload_com_{a}"]) for a in "xyz"], miro3.tool_point,
                               atol=1e-12)
    assert c.payload_estimate()["mass"] == pytest.approx(0.5)
    q = np.asarray(miro3.q_home)
    tau = np.asarray(true.g(q))
    meas = _measurement(miro3, q, np.zeros(3), tau, np.zeros(3))
    ref = np.zeros((5, 3))
    ref[0] = q
    u = c.step(0.0, meas, ref)
    u0 = c0.step(0.0, meas, ref)
    # at rest in the true equilibrium the adapted model predicts q̈ = 0 and θ̂_d = θ: τ̂_d = τ
    np.testing.assert_allclose(c.internals["tau_d"], tau, atol=1e-9)
    assert np.max(np.abs(c0.internals["tau_d"] - tau)) > 1.0
    assert np.max(np.abs(u - u0)) > 1.0


def test_frobenius_gain_metric_and_scales(miro3):
    """Γ_b⁻¹ = (AᵀA)/Γ_q: ½γ̃ᵀΓ_b⁻¹γ̃ = ‖D J(γ̃) D / m_ref‖²_F / (2Γ_q) for any γ̃."""
    pi0 = rbd.tree_params(miro3.tree)
    mref, L = IN.body_scales(pi0)
    np.testing.assert_allclose(mref, miro3.tree.mass)
    GB = IN.frobenius_gain_blocks(2.0, mref, L)
    rng = np.random.default_rng(0)
    D = lambda Lb: np.diag([1 / Lb, 1 / Lb, 1 / Lb, 1.0])
    for b in range(3):
        for _ in range(5):
            g = rng.standard_normal(10)
            lhs = g @ np.linalg.solve(GB[b], g)
            Pb = D(L[b]) @ _pseudo(g) @ D(L[b]) / mref[b]
            assert lhs == pytest.approx(np.sum(Pb * Pb) / 2.0, rel=1e-10)
    # L is the RMS distance of the nominal mass from the joint origin (body 3: COM at 0.35 m)
    assert 0.35 < L[2] < 0.40


def test_projection_is_frobenius_nearest_and_nonexpansive():
    rng = np.random.default_rng(1)
    mref, L, delta = 4.0, 0.37, 1e-4
    P = np.empty((4, 4))
    W = np.empty((4, 4))
    D = np.diag([1 / L, 1 / L, 1 / L, 1.0])
    nbar = lambda p: D @ _pseudo(p) @ D / mref
    n_proj = 0
    for _ in range(200):
        # random consistent "true" body: a cloud of point masses
        pts = 0.3 * rng.standard_normal((5, 3))
        ms = rng.random(5)
        true = np.zeros(10)
        for m, r in zip(ms, pts):
            Io = m * (r @ r * np.eye(3) - np.outer(r, r))
            true += np.r_[m, m * r, Io[0, 0], Io[0, 1], Io[1, 1], Io[0, 2], Io[1, 2], Io[2, 2]]
        x = true + 0.5 * rng.standard_normal(10) * np.r_[1, 0.3, 0.3, 0.3, [0.1] * 6]
        y = x.copy()
        changed = IN.project_body(y, mref, L, delta, P, W)
        ev = np.linalg.eigvalsh(nbar(y))
        assert ev[0] >= delta * (1 - 1e-9)
        if not changed:
            np.testing.assert_array_equal(y, x)
            assert np.linalg.eigvalsh(nbar(x))[0] > delta
            continue
        n_proj += 1
        assert np.linalg.eigvalsh(nbar(x))[0] < delta
        # non-expansive towards any consistent point (here: the true body, if it is in the set)
        if np.linalg.eigvalsh(nbar(true))[0] >= delta:
            assert np.linalg.norm(nbar(y) - nbar(true)) <= np.linalg.norm(nbar(x) - nbar(true)) + 1e-12
        # nearest: no random consistent perturbation of y is closer to x
        for _ in range(10):
            z = y + 1e-3 * rng.standard_normal(10)
            if np.linalg.eigvalsh(nbar(z))[0] >= delta:
                assert np.linalg.norm(nbar(z) - nbar(x)) >= np.linalg.norm(nbar(y) - nbar(x)) - 1e-12
    assert n_proj > 20


def test_write_body_inertial_inverts_tree_params(miro3):
    t = miro3.with_payload(0.7, point=[0.05, 0.02, 0.5]).tree
    pi = rbd.tree_params(t)
    mass, com, Ic = np.zeros(3), np.zeros((3, 3)), np.zeros((3, 3, 3))
    for b in range(3):
        IN.write_body_inertial(pi[10 * b:10 * b + 10], b, mass, com, Ic)
    np.testing.assert_allclose(mass, t.mass, rtol=1e-14)
    np.testing.assert_allclose(com, t.com, atol=1e-14)
    np.testing.assert_allclose(Ic, t.Ic, atol=1e-13)


class _Recorder:
    """Wraps a controller; records γ̂_q every ``every`` samples (Python loop)."""

    def __init__(self, c, every):
        self.c, self.every, self.k, self.log = c, every, 0, []
        self.internals = c.internals

    def reset(self, t0=0.0, measurement=None):
        self.c.reset(t0, measurement)

    def step(self, t, m, r):
        u = self.c.step(t, m, r)
        if self.k % self.every == 0:
            self.log.append(self.c.state["gamma_q_hat"].copy())
        self.k += 1
        return u

    def describe(self):
        return self.c.describe()


def _noisy_run(model, consistency, duration, noise_factor=3.0, **opts):
    sc = get_scenario("paper")
    sens = replace(sc.sensors, torque_noise_std=noise_factor * sc.sensors.torque_noise_std)
    c = make_controller("adaptive", model, z1_observer="paper", consistency=consistency, **opts)
    rec = _Recorder(c, 150)
    res = simulate(Plant(sc.plant_model(model)), rec, periodic(model.q_home), duration, sensors=sens,
                   u_max=sc.u_max(model), compiled=False)
    return c, rec, res


def _min_eig_and_M(model, log):
    rng = np.random.default_rng(5)
    qs = [np.asarray(model.q_home) + rng.uniform(-np.pi, np.pi, model.n) for _ in range(4)]
    worst_J, worst_M = np.inf, np.inf
    pm = pin.Model(model.pin_model)
    for g in log:
        for b in range(model.n):
            worst_J = min(worst_J, np.linalg.eigvalsh(_pseudo(g[10 * b:10 * b + 10]))[0])
        for b in range(model.n):
            pm.inertias[b + 1] = pin.Inertia.FromDynamicParameters(g[10 * b:10 * b + 10])
        data = pm.createData()
        for q in qs:
            M = pin.crba(pm, data, q)
            M = np.triu(M) + np.triu(M, 1).T
            worst_M = min(worst_M, np.linalg.eigvalsh(M)[0])
    return worst_J, worst_M


def test_estimate_stays_consistent_along_noisy_run(miro3):
    """paper scenario with torque noise ×3, default C3 (payload on the tool body, Table III Γ_q):
    every recorded γ̂_q has positive definite pseudo-inertias (numpy, independent of inertial.py)
    and M̂(q) > 0 (Pinocchio, random q); the projection was active, and without it the same run
    leaves the physically consistent set within a second (mass added without its inertia)."""
    c, rec, res = _noisy_run(miro3, True, 8.0)
    assert res.status == "ok"
    assert float(c._MO[3]) > 100  # projections made
    wJ, wM = _min_eig_and_M(miro3, rec.log)
    assert wJ > 0 and wM > 0
    c2, rec2, res2 = _noisy_run(miro3, False, 2.0)
    wJ2, _ = _min_eig_and_M(miro3, rec2.log)
    assert wJ2 < 0  # the unprojected law leaves the physically consistent set


@pytest.mark.slow
@pytest.mark.parametrize("opts", [{}, {"adapt_params": "all", "gamma_q": 20.0, "init_scale": {"gamma_q": 0.6}}])
def test_estimate_stays_consistent_along_long_noisy_run(miro3, opts):
    """40 s; also every body adapted with 10× Γ_q from estimates 40 % low (diverges without the
    projection)."""
    c, rec, res = _noisy_run(miro3, True, 40.0, **opts)
    assert res.status == "ok"
    wJ, wM = _min_eig_and_M(miro3, rec.log)
    assert wJ > 0 and wM > 0


def test_adapted_model_removes_p2p_bias_without_integrator(miro3):
    """Unknown 0.5 kg payload, exact sensors: the nominal-model C3 keeps a steady-state e_θ on
    joint 2; the adapted model (default) removes it without ``integrator="e_theta"``."""
    traj = point_to_point(miro3.q_home, duration=8.0)
    sens = get_scenario("ideal").sensors
    heavy = Plant(miro3.with_payload(0.5))
    late = {}
    for mt in ("nominal", "adapted"):
        r = simulate(heavy, make_controller("adaptive", miro3, z1_observer="paper", model_terms=mt), traj, 8.0,
                     sensors=sens)
        late[mt] = np.abs(r["e_theta"][-3000:]).mean(0)
    assert np.rad2deg(late["nominal"][1]) > 0.01
    assert np.all(late["adapted"][1:] < 0.1 * late["nominal"][1:]), late


def test_payload_learned_in_paper_scenario(miro3):
    """paper scenario, fig8 trajectory, 40 s, the gradient law: the learned payload approaches the
    true 0.5 kg at the tool point (0, 0, 0.6) m, and C3 meets the 0.006° e_θ RMSE on joints 2 and 3
    (the composite law's convergence: tests/test_composite.py)."""
    sc = get_scenario("paper")
    c = make_controller("adaptive", miro3, z1_observer="paper", adaptation_law="gradient")
    res = simulate(Plant(sc.plant_model(miro3)), c, periodic(miro3.q_home), 40.0, sensors=sc.sensors,
                   u_max=sc.u_max(miro3))
    m = res["payload_mass"]
    assert abs(m[-1] - 0.5) < 0.1, m[-1]
    assert abs(res["payload_com_z"][-1] - 0.6) < 0.05
    assert abs(m[0]) < 1e-4  # starts at the nominal model (no payload; m[0] is after one sample)
    assert np.all(np.rad2deg(res.rmse("e_theta", 5, 40))[1:] < 0.006)


@pytest.mark.parametrize("law", ["corrected", "paper"])
def test_gamma_dot_uses_gain_blocks_of_adapted_bodies(miro3, law):
    """γ̂̇_q = Γ_b Y_bᵀ w s_q on the tool body only (payload mode), 0 elsewhere; w = 1 (SPEC) or
    K/(K_T + K) (the paper's A⁻¹K weighting)."""
    c = make_controller("adaptive", miro3, gamma_q_law=law)
    rng = np.random.default_rng(2)
    q = np.asarray(miro3.q_home) + 0.2 * rng.standard_normal(3)
    meas = _measurement(miro3, q, rng.standard_normal(3), 5 * rng.standard_normal(3), 10 * rng.standard_normal(3))
    ref = np.zeros((5, 3))
    ref[0] = q + 0.01
    ref[1] = 0.3
    s = c.derivatives_at(meas, ref)
    K = np.asarray(miro3.K, float)
    w = np.ones(3) if law == "corrected" else K / (c.gains.k_T + K)
    Y = s["Y"][0]
    mref, L = IN.body_scales(c.nominal["gamma_q"])
    GB = IN.frobenius_gain_blocks(2.0, mref, L)
    expect = GB[2] @ (Y[:, 20:30].T @ (w * s["s_q"][0]))
    np.testing.assert_allclose(s["gamma_q_dot"][20:30], expect, rtol=1e-12, atol=1e-14 * np.abs(expect).max())
    assert np.abs(expect).max() > 0
    assert np.all(s["gamma_q_dot"][:20] == 0.0)


def test_options_are_validated_and_described(miro3):
    import json

    for opt, bad in (("adapt_params", "links"), ("gamma_q_metric", "kg"), ("gamma_q_law", "spec"),
                     ("model_terms", "true")):
        with pytest.raises(ValueError, match=opt):
            make_controller("adaptive", miro3, **{opt: bad})
    with pytest.raises(ValueError, match="gamma_q_init"):
        make_controller("adaptive", miro3, gamma_q_init=np.zeros(10))
    d = make_controller("adaptive", miro3).describe()
    json.dumps(d)
    o = d["options"]
    assert (o["adapt_params"], o["gamma_q_metric"], o["model_terms"], o["consistency"], o["tool_body"]) == \
        ("payload", "pseudo_inertia", "adapted", True, 2)
    assert any("pseudo-inertia" in p for p in d["projection"])


def test_reproduction_runs_new_c3_beside_the_papers_law():
    from flexjoint.experiments.paper import ADAPTIVE, ADAPTIVE_PAPER, get_experiments

    paper = dict(ADAPTIVE_PAPER.options)
    assert paper == {"z1_observer": "paper", "friction_injection": 1.0, "gamma_q_law": "paper",
                     "gamma_q_metric": "identity", "adapt_params": "all", "model_terms": "nominal",
                     "consistency": False, "friction_gain_metric": "raw", "delay_samples": 0,
                     "adaptation_law": "gradient"}
    # the new C3 takes its rigid-body and friction-gain options from the defaults
    assert not {"adapt_params", "gamma_q_metric", "model_terms", "consistency",
                "friction_gain_metric", "delay_samples"} & set(dict(ADAPTIVE.options))
    for e in get_experiments(["fig7", "fig8", "fig10"]):
        keys = [r.key for r in e.runs]
        assert "adaptive" in keys and "adaptive_paper_law" in keys
