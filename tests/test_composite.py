"""C3's composite adaptation (control/composite.py): filters, regressor, the least-squares step's
Lyapunov properties, convergence and no drift on a hold."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pytest

import flexjoint
from flexjoint.control import composite as CM
from flexjoint.control import make_controller
from flexjoint.robot import rbd
from flexjoint.sim import Plant, get_scenario, simulate
from flexjoint.trajectory import periodic
from flexjoint.trajectory.base import Trajectory, fade_in

T = 1.0 / 3000.0


@pytest.fixture(scope="module")
def miro3():
    return flexjoint.load_robot("miro3")


def _co(a):
    Ad, Bd = CM.svf_matrices(a, T)
    co = np.zeros(CM.N_CO)
    co[CM.CO_.a00:CM.CO_.a11 + 1] = Ad.ravel()
    co[CM.CO_.b0], co[CM.CO_.b1] = Bd
    co[CM.CO_.a2], co[CM.CO_.a2x] = a * a, 2 * a
    return co


def test_svf_matrices_are_the_exact_discretisation():
    from scipy.linalg import expm

    a = 2 * np.pi * 5.0
    A = np.array([[0.0, 1.0], [-a * a, -2 * a]])
    B = np.array([0.0, a * a])
    M = expm(np.block([[A, B[:, None]], [np.zeros((1, 3))]]) * T)
    Ad, Bd = CM.svf_matrices(a, T)
    np.testing.assert_allclose(Ad, M[:2, :2], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(Bd, M[:2, 2], rtol=1e-10, atol=1e-14)


def test_filter_states_are_derivatives_of_the_filtered_signal():
    """ẋ_f and ẍ_f of the state-variable filter (with the half-sample correction) are the time
    derivatives of x_f by finite differences; without the correction ẍ_f is off by a²u̇T/2."""
    a = 2 * np.pi * 5.0
    co = _co(a)
    ts = np.arange(6000) * T
    u = np.sin(1.3 * ts) + 0.4 * np.cos(0.7 * ts)
    X = np.zeros((2, 1))
    X[0, 0] = u[0]
    x1, x2, x3, x3raw = [], [], [], []
    for k in range(ts.size):
        if k:
            CM._svf(co, X, 0, 0, u[k])
        x1.append(X[0, 0])
        x2.append(X[1, 0])
        x3.append(CM._svf_dd(co, X, 0, 0, u[k], u[k - 1] if k else u[0]))
        x3raw.append(a * a * (u[k] - X[0, 0]) - 2 * a * X[1, 0])
    x1, x2, x3, x3raw = map(np.asarray, (x1, x2, x3, x3raw))
    k = slice(3000, 5990)
    d1 = np.gradient(x1, T)[k]
    d2 = np.gradient(x2, T)[k]
    assert np.max(np.abs(d1 - x2[k])) < 1e-3 * np.max(np.abs(x2[k]))
    err = np.max(np.abs(d2 - x3[k]))
    assert err < 1e-3 * np.max(np.abs(x3[k]))
    assert np.max(np.abs(d2 - x3raw[k])) > 20 * err  # the correction is what makes it consistent


def test_regressor_ws_equals_regressor_and_rnea(miro3):
    rng = np.random.default_rng(4)
    tr = miro3.tree
    n = miro3.n
    q, v, a = (rng.standard_normal(n) for _ in range(3))
    out = np.zeros((1, n, 10 * n))
    wk = np.zeros(rbd.regressor_jet_work_size(n, 1))
    rbd.regressor_ws(tr, q[None], v[None], a[None], out, wk)
    np.testing.assert_allclose(out[0], rbd.regressor(tr, q, v, a), rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(out[0] @ rbd.tree_params(tr), rbd.rnea(tr, q, v, a), rtol=1e-12, atol=1e-12)


def _spd(rng, m, scale):
    A = rng.standard_normal((m, m))
    return (A @ A.T + m * np.eye(m)) * scale


@pytest.mark.parametrize("lam0", [0.0, 1.0, 200.0])
def test_link_step_decreases_the_lyapunov_term(lam0):
    """One least-squares step with exact data (ε = Wγ̃, no tracking term): ½γ̃ᵀΛγ̃ does not
    increase (Λ⁺ after, Λ before), Λ⁺ ⪰ Λ₀ (so P ⪯ Γ), and P = Λ⁻¹ (control/composite.py)."""
    rng = np.random.default_rng(1)
    n, m = 3, 10
    p = 10 * n
    L0 = _spd(rng, m, 0.1)
    Lam = L0 + _spd(rng, m, 0.5)
    co = np.zeros(CM.N_CO)
    co[CM.CO_.m], co[CM.CO_.rq], co[CM.CO_.lam0] = m, 3.0, lam0
    cf = np.zeros((CM.N_CF, n))
    cf[CM.CF_.gate_q, 0] = 1.0
    aix = np.zeros(p)
    aix[:m] = 20 + np.arange(10)
    WY = np.zeros((1, n, p))
    WY[0] = 5 * rng.standard_normal((n, p))
    gt = rng.standard_normal(p)  # γ̃ on the adapted columns only
    gt[:20] = 0.0
    cf[CM.CF_.eps] = WY[0] @ gt
    PL, PL0 = np.zeros((p, p)), np.zeros((p, p))
    PL[:m, :m], PL0[:m, :m] = Lam, L0
    PT = np.zeros((p, p))
    CV = np.zeros((4, p))
    CV[1, :m] = co[CM.CO_.rq] * WY[0][:, 20:30].T @ cf[CM.CF_.eps]
    g = gt.copy()
    r_minus = (CV[0, :m] - CV[1, :m]).copy()
    CM.link_update(co, cf, WY, PL, PL0, aix, PT, CV, g, 50 * T)  # a large step: no step-size limit
    V0 = gt[20:] @ Lam @ gt[20:]
    V1 = g[20:] @ PL[:m, :m] @ g[20:]
    assert V1 < V0
    assert np.min(np.linalg.eigvalsh(PL[:m, :m] - L0)) > -1e-12
    Lf = np.tril(PT[:m, :m])  # the factor of the updated Λ, and the step T Λ⁻¹(r − Wᵀ R ε) through it
    np.testing.assert_allclose(Lf @ Lf.T, PL[:m, :m], rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(g[20:] - gt[20:], 50 * T * np.linalg.solve(PL[:m, :m], r_minus), rtol=1e-9)
    assert np.all(g[:20] == 0.0)


def test_motor_step_decreases_the_lyapunov_term_and_freezes_zero_gains():
    rng = np.random.default_rng(2)
    n = 3
    d = np.array([0.0, 7.6e7, 3.0e5, 3.3e5])  # Γ_eff of (J, Φ₀, Φ₁, Φ₂); Γ_θ = 0: Ĵ frozen
    co = np.zeros(CM.N_CO)
    co[CM.CO_.lam0], co[CM.CO_.phi1] = 1.0, 1.0
    cf = np.zeros((CM.N_CF, n))
    cf[CM.CF_.gate_m] = 1.0
    w = np.array([0.3, 2e-3, -0.2, 0.21])
    for k, r in enumerate((CM.CF_.wm0, CM.CF_.wm1, CM.CF_.wm2, CM.CF_.wm3)):
        cf[r, 1] = w[k]
    xt = np.array([0.0, 500.0, 20.0, -15.0])  # x̂ − x on the regressed parameters
    cf[CM.CF_.eps_m, 1] = w[1:] @ xt[1:]
    cr = np.full((1, n), 0.45)
    L0 = np.diag([1.0, *(1.0 / d[1:])])
    PFL = np.zeros((n, 4, 4))
    PFL[1] = L0 + np.outer(w * [0, 1, 1, 1], w * [0, 1, 1, 1]) * 2.0
    PF = np.zeros((n, 4, 4))
    dx = np.zeros(4)
    CM.motor_update(co, cf, cr, PF, PFL, 1, 20 * T, 0.0, 0.0, 0.0, 0.0, *d, dx, np.zeros((4, 4)), np.zeros(4))
    assert dx[0] == 0.0
    x1 = xt + dx
    V0 = xt[1:] @ (L0[1:, 1:] + 2.0 * np.outer(w[1:], w[1:])) @ xt[1:]
    V1 = x1[1:] @ PFL[1][1:, 1:] @ x1[1:]
    assert V1 < V0
    assert np.min(np.linalg.eigvalsh(PFL[1] - L0)) > -1e-9 * np.abs(PFL[1]).max()


def test_directional_forgetting_forgets_only_along_the_regressor():
    """Motor side, directional forgetting: Δ = Λ − Λ₀ loses the fraction Tλ along w only
    (wᵀΔ⁺w = (1 − Tλ)wᵀΔw + T r|w|⁴), a direction v with vᵀΔw = vᵀw = 0 keeps vᵀΔv exactly
    (the uniform form shrinks it by 1 − Tλ), Λ⁺ ⪰ Λ₀ and the Lyapunov term decreases."""
    rng = np.random.default_rng(5)
    n = 3
    d = np.array([0.0, 7.6e7, 3.0e5, 3.3e5])
    L0 = np.diag([1.0, *(1.0 / d[1:])])
    w = np.array([0.0, 2e-3, -0.2, 0.21])
    B = rng.normal(size=(3, 3)) * np.sqrt(np.diag(L0)[1:])[:, None] * 50.0
    Dl = np.zeros((4, 4))
    Dl[1:, 1:] = B @ B.T
    v = np.zeros(4)
    v[1:] = np.cross(Dl[1:, 1:] @ w[1:], w[1:])
    xt = np.array([0.0, 400.0, 25.0, -10.0])
    h = 20 * T
    lam, rr = 40.0, 0.45
    out = {}
    for mode in (1.0, 0.0):
        co = np.zeros(CM.N_CO)
        co[CM.CO_.lam0], co[CM.CO_.phi1], co[CM.CO_.dirf] = lam, 1.0, mode
        cf = np.zeros((CM.N_CF, n))
        cf[CM.CF_.gate_m] = 1.0
        for k, r in enumerate((CM.CF_.wm0, CM.CF_.wm1, CM.CF_.wm2, CM.CF_.wm3)):
            cf[r, 1] = w[k]
        cf[CM.CF_.eps_m, 1] = w[1:] @ xt[1:]
        PFL = np.zeros((n, 4, 4))
        PFL[1] = L0 + Dl
        PF = np.zeros((n, 4, 4))
        PF[1] = np.linalg.inv(PFL[1])
        dx = np.zeros(4)
        CM.motor_update(co, cf, np.full((1, n), rr), PF, PFL, 1, h, 0.0, 0.0, 0.0, 0.0, *d, dx, np.zeros((4, 4)),
                        np.zeros(4))
        D1 = PFL[1] - L0
        out[mode] = v @ D1 @ v
        if mode == 1.0:
            np.testing.assert_allclose(w @ D1 @ w, (1 - h * lam) * (w @ Dl @ w) + h * rr * (w @ w) ** 2, rtol=1e-9)
            assert np.min(np.linalg.eigvalsh(D1)) > -1e-9 * np.abs(D1).max()
            x1 = xt + dx
            assert x1[1:] @ PFL[1][1:, 1:] @ x1[1:] < xt[1:] @ (L0 + Dl)[1:, 1:] @ xt[1:]
    np.testing.assert_allclose(out[1.0], v @ Dl @ v, rtol=1e-9)
    np.testing.assert_allclose(out[0.0], (1 - h * lam) * (v @ Dl @ v), rtol=1e-9)


@dataclass(frozen=True, eq=False)
class _ThenHold(Trajectory):
    base: object
    t_stop: float
    ramp: float
    duration: float

    @property
    def n(self):
        return self.base.n

    def _evaluate_many(self, ts):
        out = self.base.evaluate_many(ts)
        out[:, 0] -= self.base.q_home
        late = out.copy()
        fade_in(late, ts - self.t_stop, self.ramp)
        out -= late
        out[:, 0] += self.base.q_home
        return out

    def describe(self):
        return {"kind": "then_hold"}


def _paper_run(miro3, payload, traj, duration, **opts):
    sc = replace(get_scenario("paper"), payload_kg=payload)
    c = make_controller("adaptive", miro3, **opts)
    res = simulate(Plant(sc.plant_model(miro3)), c, traj, duration, rate_hz=sc.rate_hz, sensors=sc.sensors,
                   u_max=sc.u_max(miro3))
    return c, res


def _at(res, t):
    return int(np.searchsorted(res.t, t) - 1)


def test_payload_and_friction_learned_in_seconds_then_held(miro3):
    """`paper` scenario, 1.1 kg at the tool point, fig8 for 12 s, then 3 s to rest and 5 s holding
    still. Payload mass within 5 % at 5 s (measured 1.101 kg), centre of mass within 2 cm at 12 s;
    Φ̂₀ of joints 2–3 within 2 % of their 12 s value from 3 s on (they reach the plant's Coulomb
    level 1.2 × nominal within a second); e_θ RMSE 5–12 s below 0.003° on joints 2–3 (0.0015
    measured; the gradient law: 0.005/0.011° over 5–25 s). Over the hold no estimate moves by 0.1 %
    (measured < 0.01 %), Λ ⪰ Λ₀ (P ⪯ Γ) and the consistency projection has stopped acting."""
    base = periodic(miro3.q_home, duration=12.0)
    traj = _ThenHold(base, 12.0, 3.0, 20.0)
    c, res = _paper_run(miro3, 1.1, traj, 20.0)
    assert res.status == "ok", res.message
    m = res["payload_mass"]
    assert abs(m[_at(res, 5.0)] - 1.1) < 0.05 * 1.1, m[_at(res, 5.0)]
    k12 = _at(res, 12.0)
    assert abs(res["payload_com_z"][k12] - 0.6) < 0.02 and abs(res["payload_com_x"][k12]) < 0.02
    p0 = res["Phi0_hat"][:, 1:]
    assert np.all(np.abs(p0[_at(res, 3.0):k12] / p0[k12] - 1.0) < 0.02)
    assert np.all(np.abs(p0[k12] / c.nominal["Phi0"][1:] - 1.2) < 0.03)
    assert np.all(np.rad2deg(res.rmse("e_theta", 5.0, 12.0))[1:] < 0.003)
    kh = _at(res, 15.0)
    for key in ("J_hat", "Phi0_hat", "Phi1_hat", "Phi2_hat"):
        x = res[key][kh:]
        assert np.all(np.ptp(x, axis=0) < 1e-3 * np.abs(x[0])), key
    assert np.ptp(m[kh:]) < 1e-3 * 1.1
    V = c._pk.views
    mm = c._P0_link.shape[0]
    assert np.min(np.linalg.eigvalsh(V["PL"][:mm, :mm] - V["PL0"][:mm, :mm])) > -1e-9 * np.abs(V["PL0"]).max()
    nproj = c._MO[3]
    c2, res2 = _paper_run(miro3, 1.1, traj, 15.0)
    assert c2._MO[3] == nproj  # no projection after 15 s (the payload's second moments caught up)


def test_composite_estimates_bounded_on_noisy_run(miro3):
    """`paper` scenario with torque noise ×3, 20 s: healthy, e_θ < 0.006°; Ĵ, Φ̂₀, Φ̂₂ strictly
    inside [0.6, 1.6] × identified. Φ̂₁ is the weakly excited direction (in sliding −Ψz ≈ −θ̇, only
    the reversals tell Φ₁ from Φ₂) that absorbs what the model cannot represent (the Stribeck bump):
    with Ψ from the learned Coulomb level it goes to 0.87–0.93 × identified (the plant's 0.9), with
    the identified one to 0.5–0.75 (joint 1 to the box's lower bound 0.5), and Φ̂₂ with it
    (measured)."""
    P = get_scenario("paper")
    sc = replace(P, sensors=replace(P.sensors, torque_noise_std=0.03))
    c = make_controller("adaptive", miro3)
    res = simulate(Plant(sc.plant_model(miro3)), c, periodic(miro3.q_home), 20.0, rate_hz=sc.rate_hz,
                   sensors=sc.sensors, u_max=sc.u_max(miro3))
    assert res.status == "ok", res.message
    assert np.max(np.rad2deg(res.rmse("e_theta", 5.0, 20.0))) < 0.006
    nom = c.nominal
    for sig, key in (("J_hat", "J"), ("Phi0_hat", "Phi0")):
        x = res[sig]
        assert np.all(np.isfinite(x)) and np.all(x > 0.6 * nom[key]) and np.all(x < 1.6 * nom[key]), sig
    for sig, key in (("Phi1_hat", "Phi1"), ("Phi2_hat", "Phi2")):
        x = res[sig]
        assert np.all(np.isfinite(x)) and np.all(x >= 0.5 * nom[key] - 1e-9) and np.all(x < 1.6 * nom[key]), sig
    # what sliding identifies, Φ̂₂ − Φ̂₁ (the viscous f_v), is the plant's (0.85 × identified) within 25 %
    fv = res["Phi2_hat"][-1] - res["Phi1_hat"][-1]
    assert np.all(np.abs(fv[1:] / (0.85 * miro3.friction.f_v[1:]) - 1.0) < 0.25), fv


def test_gradient_law_leaves_the_composite_state_alone(miro3):
    """adaptation_law="gradient": the composite segments are not touched (Λ's factor stays Γ⁻¹'s)."""
    c = make_controller("adaptive", miro3, adaptation_law="gradient")
    sc = get_scenario("paper")
    simulate(Plant(sc.plant_model(miro3)), c, periodic(miro3.q_home), 0.2, rate_hz=sc.rate_hz,
             sensors=sc.sensors, u_max=sc.u_max(miro3))
    V = c._pk.views
    mm = c._P0_link.shape[0]
    Lf = np.tril(V["PT"][:mm, :mm])  # the factor of Λ₀ = P₀⁻¹, as reset left it
    np.testing.assert_allclose(Lf @ Lf.T @ c._P0_link, np.eye(mm), atol=1e-9)
    assert np.all(V["CF"] == 0.0)
    assert c.describe()["options"]["adaptation_law"] == "gradient"


def test_second_moment_projection_keeps_mass_and_first_moments(miro3):
    """A payload estimate with mass and first moments but no second moments (what the data give
    first) is made consistent by raising Σ only: m, h unchanged, P̄ ⪰ δ1 after, and Σ's change is
    the PSD clipping of the Schur complement (numpy eigh), i.e. the least in Frobenius norm."""
    from flexjoint.control import inertial as IN

    pi0 = rbd.tree_params(miro3.tree)
    mref, L = IN.body_scales(pi0)
    b = 2
    delta = float(IN.consistency_margins(pi0, mref, L)[b])
    p = pi0[10 * b:10 * b + 10].copy()
    p[0] += 1.1
    p[3] += 1.1 * 0.6  # 1.1 kg at z = 0.6 m, without its 1.1·0.36 kg m² of second moment
    Pb = np.zeros((4, 4))
    IN.pseudo_inertia(p, mref[b], L[b], Pb)
    assert not IN.is_consistent(Pb, delta, np.zeros((4, 4)))
    q = p.copy()
    P, W = np.zeros((4, 4)), np.zeros((4, 4))
    assert IN.project_body_second_moments(q, mref[b], L[b], delta, P, W)
    np.testing.assert_array_equal(q[:4], p[:4])
    assert IN.min_pseudo_inertia_eig(np.tile(q, 3), np.full(3, mref[b]), np.full(3, L[b]))[0] >= delta * (1 - 1e-9)
    # reference: numpy
    P0 = np.zeros((4, 4))
    IN.pseudo_inertia(p, mref[b], L[b], P0)
    md = P0[3, 3] - delta
    C = P0[:3, :3] - np.outer(P0[:3, 3], P0[:3, 3]) / md - delta * np.eye(3)
    lam, V = np.linalg.eigh(C)
    S = V @ np.diag(np.maximum(lam, 0)) @ V.T + np.outer(P0[:3, 3], P0[:3, 3]) / md + delta * np.eye(3)
    P1 = np.zeros((4, 4))
    IN.pseudo_inertia(q, mref[b], L[b], P1)
    np.testing.assert_allclose(P1[:3, :3], S, atol=1e-10)
    q2 = q.copy()  # on the set's boundary now: projecting again changes nothing (to rounding)
    IN.project_body_second_moments(q2, mref[b], L[b], delta, P, W)
    np.testing.assert_allclose(q2, q, rtol=1e-12, atol=1e-14)


def test_coulomb_transfer_keeps_the_friction_torque_and_the_information_bound():
    """coulomb_level="adapted": the step that moves Φ̂₀'s Coulomb scale s = Φ̂₀/σ₀ into Ψ
    (ĉ ← ĉ s, Φ̂₀ ← σ₀) leaves Φ̂₀ẑ₀, Ψẑ₁ and Φ̂₀z_m unchanged, scales the data part of Λ by
    S = diag(1, s, 1, 1) on both sides (Λ ⪰ Λ₀ kept) and sets P = Λ⁻¹; a clipped ĉ keeps the rest
    in Φ̂₀."""
    from flexjoint.control import adaptive_law as AL

    rng = np.random.default_rng(3)
    n, i = 3, 1
    fp = np.abs(rng.normal(1.0, 0.1, (7, n)))
    fp[3] = 5000.0
    X = np.zeros((AL.N_X, n))
    X[AL.X_CS] = 1.05
    X[AL.X_Z0, i], X[AL.X_Z1, i] = 1.3e-3, -0.7e-3
    X[AL.X_LO + 1] = 0.5 * fp[3]
    X[AL.X_HI + 1] = 2.0 * fp[3]
    CF = rng.normal(size=(CM.N_CF, n))
    g0 = 3.0 * fp[3, i] ** 2
    L0 = np.diag([0.5, 1.0 / g0, 1.0, 1.0])
    A = rng.normal(size=(4, 4))
    D = A @ A.T * 1e-6
    D[0] = D[:, 0] = 0.0
    PFL = np.zeros((n, 4, 4))
    PFL[i] = L0 + D
    PF = np.zeros((n, 4, 4))
    a0 = 1.15 * fp[3, i]
    before = (a0 * X[AL.X_Z0, i], X[AL.X_Z1, i] / X[AL.X_CS, i], a0 * CF[CM.CF_.zm, i], a0 * CF[CM.CF_.z, i])
    X0, CF0, PFL0 = X.copy(), CF.copy(), PFL.copy()
    a0n = AL._coulomb_transfer(X, CF, PF, PFL, fp, i, a0, 2.0, g0, 1.0, 1.0, 0.0, np.zeros((4, 4)), np.zeros(4), True)
    s = 1.15
    assert a0n == pytest.approx(fp[3, i], rel=1e-14) and X[AL.X_CS, i] == pytest.approx(1.05 * s, rel=1e-14)
    after = (a0n * X[AL.X_Z0, i], X[AL.X_Z1, i] / X[AL.X_CS, i], a0n * CF[CM.CF_.zm, i], a0n * CF[CM.CF_.z, i])
    np.testing.assert_allclose(after, before, rtol=1e-13)
    S = np.diag([1.0, s, 1.0, 1.0])
    np.testing.assert_allclose(PFL[i], L0 + S @ D @ S, rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(PF[i] @ PFL[i], np.eye(4), atol=1e-9)
    assert X[AL.X_CS, 0] == 1.05  # other joints untouched
    # clipped: ĉ stops at the box (2 × 1), Φ̂₀ keeps the factor that did not move
    a0n = AL._coulomb_transfer(X, CF, PF, PFL, fp, i, 1.9 * fp[3, i], 2.0, g0, 1.0, 1.0, 0.0, np.zeros((4, 4)),
                               np.zeros(4), True)
    assert X[AL.X_CS, i] == pytest.approx(2.0) and a0n == pytest.approx(1.9 * 1.05 * s / 2.0 * fp[3, i])
    # composite_coulomb_forgetting κ: the data part is also × β = exp(−κ|ln s|), toward Λ₀
    kap = 4.0
    a0n = AL._coulomb_transfer(X0, CF0, PF, PFL0, fp, i, a0, 2.0, g0, 1.0, 1.0, kap, np.zeros((4, 4)),
                               np.zeros(4), True)
    beta = np.exp(-kap * np.log(s))
    assert a0n == pytest.approx(fp[3, i], rel=1e-14)
    np.testing.assert_allclose(PFL0[i], L0 + beta * (S @ D @ S), rtol=1e-12, atol=1e-18)
    assert np.all(np.linalg.eigvalsh(PFL0[i] - L0) > -1e-18)  # Λ ⪰ Λ₀ kept
    np.testing.assert_allclose(PF[i] @ PFL0[i], np.eye(4), atol=1e-9)


def test_coulomb_level_adapted_moves_the_coulomb_scale_into_psi(miro3):
    """fig8 in `paper` for 4 s: with coulomb_level="adapted" (default) Φ̂₀ stays at σ₀ and the
    Coulomb scale ĉ of joints 2–3 reaches the plant's 1.2 × identified (measured 1.20); the internal
    Phi0_hat is ĉΦ̂₀ (the learned Coulomb level × σ₀, as with "identified", where ĉ stays 1)."""
    traj = periodic(miro3.q_home, duration=4.0)
    c, res = _paper_run(miro3, 0.5, traj, 4.0)
    assert res.status == "ok", res.message
    st = c.state
    np.testing.assert_allclose(st["Phi0_hat"], c.nominal["Phi0"], rtol=1e-9)
    assert np.all(np.abs(st["coulomb_scale"][1:] - 1.2) < 0.03), st["coulomb_scale"]
    np.testing.assert_allclose(res["Phi0_hat"][-1], st["coulomb_scale"] * st["Phi0_hat"], rtol=1e-12)
    c2, res2 = _paper_run(miro3, 0.5, traj, 4.0, coulomb_level="identified")
    assert np.all(c2.state["coulomb_scale"] == 1.0)
    assert np.all(np.abs(res2["Phi0_hat"][-1][1:] / c2.nominal["Phi0"][1:] - 1.2) < 0.03)


def test_composite_rates_of_the_link_and_the_motor_side():
    """R = rate/τ_ref² (link), R = motor_rate/f_c² per joint (motor; None: the link's rate)."""
    f_c = np.array([2.0, 4.0])
    rq, rm = CM.composite_rates(500.0, 10.0, f_c, 5000.0)
    assert rq == pytest.approx(5.0)
    np.testing.assert_allclose(rm, [1250.0, 312.5])
    np.testing.assert_allclose(CM.composite_rates(500.0, 10.0, f_c)[1], [125.0, 31.25])


def test_motor_rate_lets_the_reversals_outweigh_the_friction_prior(miro3):
    """fig8 in `paper` with 1.1 kg for 25 s. Along σ₁ the first 5 s give data information comparable
    to the prior Λ₀ = 1/Γ (1.4–3.4 against 1/3 with the motor rate 500, whose Φ̂₁ at 5 s is a
    compromise between the identified σ₁ and the data). With the default motor rate 5000 Φ̂₁, Φ̂₂ of
    joints 2–3 stay within 1.8 % of their 25 s value from 5 s on (measured 1.39/0.60 %); with 500
    joint 2 does not (measured 2.68 %, Φ̂₂ 2.58 %). The composite_weights report the motor R."""
    traj = periodic(miro3.q_home, duration=25.0)
    out = {}
    for rate in (None, 500.0):
        opts = {} if rate is None else {"composite_motor_rate": rate}
        c, res = _paper_run(miro3, 1.1, traj, 25.0, **opts)
        assert res.status == "ok", res.message
        k5, k25 = _at(res, 5.0), _at(res, 25.0)
        out[rate] = {k: np.max(np.abs(res[k][k5:k25 + 1] / res[k][k25] - 1.0), axis=0)
                     for k in ("Phi1_hat", "Phi2_hat")}
        np.testing.assert_allclose(c.composite_weights["R_motor"],
                                   (5000.0 if rate is None else rate) / miro3.friction.f_c ** 2)
    for k in ("Phi1_hat", "Phi2_hat"):
        assert np.all(out[None][k][1:] < 0.018), (k, out[None][k])
        assert out[500.0][k][1] > 0.022, (k, out[500.0][k])


def test_motor_gate_exponent(miro3):
    """The motor side's excitation gate is min(1, |θ̇_f/v_g|^p) with p = composite_gate_exponent
    (2 by default): below v_g a larger p weights the data less, above v_g it is 1."""
    fp = miro3.friction.packed()
    g = {}
    for p in (2.0, 3.0):
        co = _co(2 * np.pi * 5.0)
        co[CM.CO_.vgate], co[CM.CO_.gexp] = 0.15, p
        for v in (0.03, 0.1, 0.4):
            cf = np.zeros((CM.N_CF, 3))
            cf[CM.CF_.started, 0] = 1.0
            cf[CM.CF_.th1, 0] = v
            raw = np.zeros((4, 3))
            raw[2, 0] = v
            CM.motor_prediction(co, cf, fp, raw, 0, T, 1.0, 1.0, 1.0, 1.0, 1.0)
            vf = cf[CM.CF_.th1, 0]
            g[p, v] = cf[CM.CF_.gate_m, 0]
            assert g[p, v] == pytest.approx(min(1.0, abs(vf / 0.15) ** p), rel=1e-12)
    assert g[3.0, 0.03] < 0.5 * g[2.0, 0.03] and g[3.0, 0.4] == g[2.0, 0.4] == 1.0
    assert make_controller("adaptive", miro3)._pk.views["CO"][CM.CO_.gexp] == 2.0
    assert make_controller("adaptive", miro3, composite_gate_exponent=3.0)._pk.views["CO"][CM.CO_.gexp] == 3.0


def test_coulomb_forgetting_drops_the_data_fitted_while_the_coulomb_level_moved(miro3):
    """A plant whose friction the model can represent (`paper` without its Stribeck bump and with
    the model's σ₀; f_c, f_l 1.2 ×, σ₁ 0.9 ×, f_v 0.85 × stay), fig8 with 1.1 kg for 12 s. While ĉ
    moves from 1 to 1.2 (the first 2 s) the σ₁ data are fitted with the wrong Ψ; kept, they hold
    Φ̂₁ of joint 1 off for tens of seconds (with κ = 0 it climbs by 2.3 % over 5–12 s, 4.8 % below its
    40 s value at 5 s: measured). composite_coulomb_forgetting = 20 discounts them as ĉ moves, and
    Φ̂₁ of every joint moves by < 1 % over 5–12 s (measured 0.2 % on joint 1), and < 1.5 % from the
    plant's σ₁ at 12 s (measured 0.5/0.6/0.7 %)."""
    sc = replace(get_scenario("paper"), payload_kg=1.1, stribeck_ratio=None)
    sc = replace(sc, friction=replace(sc.friction, sigma0=1.0))
    plant_model = sc.plant_model(miro3)
    traj = periodic(miro3.q_home, duration=12.0)
    span = {}
    for kap in (0.0, 20.0):
        c = make_controller("adaptive", miro3, composite_coulomb_forgetting=kap)
        res = simulate(Plant(plant_model), c, traj, 12.0, rate_hz=sc.rate_hz, sensors=sc.sensors,
                       u_max=sc.u_max(miro3))
        assert res.status == "ok", res.message
        x = res["Phi1_hat"][_at(res, 5.0):]
        span[kap] = np.ptp(x, axis=0) / np.abs(x[-1])
        if kap > 0:
            np.testing.assert_allclose(x[-1], plant_model.friction.sigma1, rtol=0.015)
    assert np.all(span[20.0] < 0.01), span
    assert span[0.0][0] > 0.015, span
    assert make_controller("adaptive", miro3)._pk.views["CO"][CM.CO_.cforget] == 0.0


def test_start_ramp_keeps_the_first_commands_small(miro3):
    """`paper` with 1.1 kg, fig8 for 2 s. At the start the payload's gravity is a prediction error of
    3.5 Nm on joint 2 with P = Γ, and the link side's least-squares step would learn it within a few
    samples: τ̂_d moves by ~1 Nm per sample, and θ̂̇_d = q̇_d + K⁻¹τ̂̇_d asks the motor for −0.7 rad/s
    at rest (the first command −418 Nm on joint 2: measured with composite_start_s = 0). With the
    default ramp of R over 0.1 s the commands of the first 0.1 s stay near the robot's holding
    torque (measured 15.8/16.4 Nm on joints 2/3; 11.6/12.6 Nm with C2), and the mass is learned as
    fast (1.094 kg at 2 s, as without the ramp)."""
    traj = periodic(miro3.q_home, duration=2.0)
    out = {}
    for ts in (None, 0.0):
        c, res = _paper_run(miro3, 1.1, traj, 2.0, **({} if ts is None else {"composite_start_s": ts}))
        assert res.status == "ok", res.message
        early = res.t < 0.1
        out[ts] = (np.abs(res["u_cmd"][early]).max(axis=0), res["payload_mass"][-1])
    assert np.all(out[None][0][1:] < 20.0), out[None][0]
    assert out[0.0][0][1] > 200.0, out[0.0][0]
    assert abs(out[None][1] - 1.1) < 0.055 and abs(out[0.0][1] - 1.1) < 0.055, (out[None][1], out[0.0][1])
    assert make_controller("adaptive", miro3)._pk.views["CO"][CM.CO_.nstart] == 300.0
