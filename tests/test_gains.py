"""Tests of flexjoint.control.gains: pole placement, condition (25), linear loop, PID rule."""

import json

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from flexjoint.control.gains import (
    GAIN_FIELDS,
    CascadedGains,
    GainDesignError,
    JointGains,
    characteristic_polynomial,
    closed_loop_matrix,
    closed_loop_poles,
    condition25,
    gains_report,
    joint_poles,
    lyapunov_dissipation,
    lyapunov_H,
    lyapunov_W,
    pid_elastic_matrix,
    pid_gains,
    place_joint_poles,
    place_poles,
    table2_gains,
)

# miro3 (SPEC §7). M(q_home) computed from the SPEC §7 body table with an independent
# Jacobian-based sum  Σ m Jvᵀ Jv + Jωᵀ R I Rᵀ Jω  at q_home = (0°, −20°, 70°).
K3 = np.array([14000.0, 6500.0, 16000.0])
J3 = np.array([0.42, 1.50, 0.70])
M_HOME = np.array([
    [0.1557446336455677, 0.0, 0.0],
    [0.0, 1.7505625605247486, 0.7815312802623743],
    [0.0, 0.7815312802623743, 0.5900000000000000],
])


def _match_rel(a, b):
    """Max relative distance between two pole sets after optimal matching."""
    a, b = np.asarray(a, complex), np.asarray(b, complex)
    cost = np.abs(a[:, None] - b[None, :])
    r, c = linear_sum_assignment(cost)
    return float(np.max(cost[r, c] / np.abs(a[r])))


def _random_gains(rng, n, K):
    return CascadedGains(
        k_I=rng.uniform(100, 3000, n), k_P=rng.uniform(1000, 10000, n),
        k_D=rng.uniform(50, 500, n), k_T=rng.uniform(0.5, 4, n) * K,
        k_S=rng.uniform(0.002, 0.03, n) * K, k_q=rng.uniform(1, 20, n),
        lam=rng.uniform(2, 30, n),
    )


# ---------------------------------------------------------------------------- containers
def test_table2_and_dict_roundtrip():
    g = table2_gains(K3)
    assert g.n == 3
    norm = g.normalised(K3)
    np.testing.assert_allclose(norm["k_T_over_k"], [1.590, 2.966, 3.461], rtol=1e-12)
    np.testing.assert_allclose(norm["k_S_over_k"], [0.0068798, 0.0182072, 0.0083539], rtol=1e-12)
    np.testing.assert_allclose(g.k_T, [22260.0, 19279.0, 55376.0])
    d = json.loads(json.dumps(g.to_dict()))
    assert CascadedGains.from_dict(d) == g
    with pytest.raises(ValueError, match="unknown keys"):
        CascadedGains.from_dict({**d, "k_X": [1, 2, 3]})


def test_validation_messages():
    g = table2_gains(K3).to_dict()
    g["k_P"] = [8443.0, -3.0, 7714.0]
    with pytest.raises(ValueError, match=r"k_P\[2\] \(joint 2\) must be > 0, got -3"):
        CascadedGains.from_dict(g)
    g["k_P"] = [1.0, 2.0]
    with pytest.raises(ValueError, match="same shape"):
        CascadedGains.from_dict(g)
    g["k_P"] = [1.0, np.nan, 3.0]
    with pytest.raises(ValueError, match=r"k_P\[2\] \(joint 2\) must be finite"):
        CascadedGains.from_dict(g)
    with pytest.raises(ValueError):
        table2_gains(K3).k_P[0] = 1.0  # read-only


# ---------------------------------------------------------------------------- polynomial
def test_polynomial_equals_state_matrix_determinant():
    rng = np.random.default_rng(0)
    for _ in range(20):
        Jv, Kv, m = rng.uniform(0.1, 2), rng.uniform(1e3, 2e4), rng.uniform(0.05, 3)
        g = _random_gains(rng, 1, np.array([Kv]))
        F = closed_loop_matrix([[m]], [Jv], [Kv], g)
        det_poly = Jv * m * np.real(np.poly(F))  # J m det(sI − F)
        P = characteristic_polynomial(Jv, Kv, m, g.joint(0))
        assert P[0] == pytest.approx(Jv * m)  # leading coefficient J m s⁵
        np.testing.assert_allclose(det_poly, P, rtol=1e-9, atol=0)


# ---------------------------------------------------------------------------- pole placement
def test_pole_placement_round_trip_table2():
    g = table2_gains(K3)
    m = np.diag(M_HOME)
    for i in range(3):
        p = joint_poles(J3[i], K3[i], m[i], g.joint(i))
        d = place_joint_poles(J3[i], K3[i], m[i], p, lam=10.0, kq=5.0)
        for f in ("k_I", "k_P", "k_D", "k_T", "k_S"):
            assert getattr(d, f) == pytest.approx(getattr(g, f)[i], rel=1e-8), f
        assert d.k_q == 5.0 and d.lam == 10.0 and len(d.poles) == 5
    # all joints at once
    poles = [joint_poles(J3[i], K3[i], m[i], g.joint(i)) for i in range(3)]
    g2 = place_poles(J3, K3, m, poles, lam=10.0, kq=5.0)
    for f in GAIN_FIELDS:
        np.testing.assert_allclose(getattr(g2, f), getattr(g, f), rtol=1e-8)


def test_pole_placement_round_trip_random():
    rng = np.random.default_rng(1)
    for _ in range(10):
        Jv, Kv, m = rng.uniform(0.2, 2), rng.uniform(3e3, 2e4), rng.uniform(0.1, 2)
        g = _random_gains(rng, 1, np.array([Kv])).joint(0)
        want = joint_poles(Jv, Kv, m, g)
        d = place_joint_poles(Jv, Kv, m, want, lam=g.lam, kq=g.k_q)
        got = joint_poles(Jv, Kv, m, d)
        assert _match_rel(want, got) < 1e-8
        assert _match_rel(want, np.array(d.poles)) < 1e-12


@pytest.mark.parametrize(
    "poles, match",
    [
        ([-10, -20, -30, -40], "exactly 5"),
        ([-10, -20, -30, -40, -50, -60], "exactly 5"),
        ([-10, -20, -30, -40 + 5j, -40 + 6j], "conjugation"),
        ([-10, -20, -30, 1 + 5j, 1 - 5j], "left half plane"),
        ([-10, -20, -30, -40, 0.0], "left half plane"),
    ],
)
def test_pole_placement_refuses_bad_poles(poles, match):
    with pytest.raises(GainDesignError, match=match):
        place_joint_poles(1.5, 6500.0, 1.75, poles)


def test_pole_placement_refuses_negative_gain():
    assert issubclass(GainDesignError, ValueError)
    with pytest.raises(GainDesignError, match=r"k_T = -[0-9.e+]+ .*resonance") as exc:
        place_joint_poles(1.5, 6500.0, 1.7505625605247486, [-5] * 5)
    assert "89.7" in str(exc.value)  # sqrt(K (1/J + 1/m)) for joint 2
    with pytest.raises(GainDesignError, match=r"joint 2: .*k_P = -"):
        g = table2_gains(K3)
        ok = joint_poles(J3[0], K3[0], M_HOME[0, 0], g.joint(0))
        place_poles(J3, K3, np.diag(M_HOME), [ok, [-50] * 5, [-50] * 5])


# ---------------------------------------------------------------------------- condition (25)
def test_condition25_miro3_table2():
    c = condition25(table2_gains(K3), K3)
    np.testing.assert_allclose(c.rhs, [4.46, 3.32, 3.46], atol=0.006)
    assert c.all_hold and np.all(c.holds)
    np.testing.assert_allclose(c.margin, 5.0 - c.rhs)
    np.testing.assert_allclose(c.ratio, 5.0 / c.rhs)
    # (25) is an upper bound on K for fixed normalised gains: doubling K at fixed
    # normalised gains scales the rhs ~ K, so it fails.
    g2 = table2_gains(2 * K3)
    assert not condition25(g2, 2 * K3).holds[0]


def test_H_positive_definite_iff_condition25():
    rng = np.random.default_rng(2)
    seen = set()
    for _ in range(200):
        Kv = rng.uniform(3e3, 2e4, 1)
        g = _random_gains(rng, 1, Kv)
        rhs = condition25(g, Kv).rhs[0]
        g = CascadedGains.from_dict({**g.to_dict(), "k_q": [rhs * rng.uniform(0.3, 3.0)]})
        holds = bool(condition25(g, Kv).holds[0])
        H = lyapunov_H(g, Kv)
        assert np.allclose(H, H.T)
        pd = bool(np.linalg.eigvalsh(H).min() > 0)
        assert pd == holds
        seen.add(holds)
    assert seen == {True, False}
    # per-joint structure for n = 3: H > 0 iff every joint satisfies (25)
    g = table2_gains(K3)
    assert np.linalg.eigvalsh(lyapunov_H(g, K3)).min() > 0


def test_lyapunov_W_derivative_along_full_loop():
    """Ẇ = −ξᵀHξ − (e_θ−e_q)ᵀKΛ(e_θ−e_q) along the linear full loop with coupled M."""
    g = table2_gains(K3)
    F = closed_loop_matrix(M_HOME, J3, K3, g)
    rng = np.random.default_rng(3)
    x0 = rng.normal(size=15) * np.repeat([1e-2, 1e-3, 1e-2, 1e-3, 1e-2], 3)
    # W is quadratic in x, so the central difference along x' = F x is exact for any h
    h = 1e-3
    xs = np.stack([x0 - h * F @ x0, x0, x0 + h * F @ x0])  # (3, 15)
    b = xs.reshape(3, 5, 3)
    W = lyapunov_W(g, J3, K3, S=b[:, 0], e_theta=b[:, 1], de_theta=b[:, 2], e_q=b[:, 3],
                   de_q=b[:, 4], M=np.broadcast_to(M_HOME, (3, 3, 3)))
    assert W.shape == (3,) and np.all(W > 0)
    dW = (W[2] - W[0]) / (2 * h)
    diss = lyapunov_dissipation(g, K3, e_theta=b[1, 1], de_theta=b[1, 2], e_q=b[1, 3],
                                de_q=b[1, 4])
    assert diss > 0
    assert dW == pytest.approx(-diss, rel=1e-10)
    # single sample and explicit sliding variables give the same value
    lam = g.lam
    W1 = lyapunov_W(g, J3, K3, S=b[1, 0], e_theta=b[1, 1], de_theta=b[1, 2], e_q=b[1, 3],
                    de_q=b[1, 4], M=M_HOME, s_theta=b[1, 2] + lam * b[1, 1],
                    s_q=b[1, 4] + lam * b[1, 3])
    assert np.ndim(W1) == 0 and W1 == pytest.approx(W[1], rel=1e-12)


# ---------------------------------------------------------------------------- full loop
def test_full_loop_diagonal_M_matches_per_joint_roots():
    g = table2_gains(K3)
    Md = np.diag(np.diag(M_HOME))
    full = closed_loop_poles(Md, J3, K3, g)
    per = np.concatenate([joint_poles(J3[i], K3[i], Md[i, i], g.joint(i)) for i in range(3)])
    assert full.shape == (15,)
    assert _match_rel(per, full) < 1e-9


def test_full_loop_miro3_home_stable():
    g = table2_gains(K3)
    p = closed_loop_poles(M_HOME, J3, K3, g)
    assert np.all(p.real < 0)
    assert p[0].real == pytest.approx(-1.30, abs=0.05)  # slowest: the integrators
    assert np.all(p.real <= p[0].real)
    # coupling M23 moves joints 2-3 poles away from the decoupled design
    per = np.concatenate([joint_poles(J3[i], K3[i], M_HOME[i, i], g.joint(i)) for i in range(3)])
    assert _match_rel(per, p) > 1e-3


def test_gains_report():
    g = table2_gains(K3)
    r = gains_report(J3, K3, M_HOME, g, ["j1", "j2", "j3"])
    r = json.loads(json.dumps(r))
    assert [j["name"] for j in r["joints"]] == ["j1", "j2", "j3"]
    assert len(r["closed_loop_poles"]) == 15 and r["stable"]
    assert sum(len(j["poles"]) for j in r["joints"]) == 15
    assert len(r["joints"][0]["poles"]) == 5  # joint 1 is decoupled at q_home
    assert r["joints"][1]["condition25_rhs"] == pytest.approx(3.32, abs=0.006)
    assert all(j["condition25_holds"] for j in r["joints"])
    assert r["joints"][2]["gains"]["k_T_over_k"] == pytest.approx(3.461)
    with pytest.raises(ValueError, match="joint_names"):
        gains_report(J3, K3, M_HOME, g, ["a"])


# ---------------------------------------------------------------------------- PID baseline
def test_pid_gains_rule_and_elastic_stability():
    g = table2_gains(K3)
    m = np.diag(M_HOME)
    pid = pid_gains(J3, m, K3, g)
    assert pid.n == 3 and "J+m" in pid.rule
    for i in range(3):
        cp = joint_poles(J3[i], K3[i], m[i], g.joint(i))
        wI, wb = abs(cp[0]), abs(cp[1])
        assert pid.integrator_pole[i] == pytest.approx(wI)
        assert pid.bandwidth[i] == pytest.approx(wb)  # no reduction was needed on miro3
        # rigid-body pole placement: (J+m)s³ + k_D s² + k_P s + k_I = (J+m)(s+w_I)(s+w_b)²
        want = (J3[i] + m[i]) * np.poly([-wI, -wb, -wb])
        got = np.array([J3[i] + m[i], pid.k_D[i], pid.k_P[i], pid.k_I[i]])
        np.testing.assert_allclose(got, want, rtol=1e-12)
        # elastic single-joint loop (PID on θ only) is stable
        ev = np.linalg.eigvals(pid_elastic_matrix(J3[i], K3[i], m[i], pid.k_P[i], pid.k_I[i],
                                                  pid.k_D[i]))
        assert np.all(ev.real < 0)
        assert _match_rel(ev, pid.elastic_poles[i]) < 1e-12
    json.dumps(pid.to_dict())


def test_pid_gains_reduces_bandwidth_when_elastic_loop_unstable(monkeypatch):
    # Collocated PID is stable on every realistic joint, so emulate an elastic loop that is
    # unstable above k_P = 2000 Nm/rad to exercise the documented reduction step.
    import flexjoint.control.gains.pid_rule as G  # the module whose pid_gains calls it

    real = G.pid_elastic_matrix

    def fake(J, K, m, k_P, k_I, k_D):
        F = real(J, K, m, k_P, k_I, k_D)
        if k_P > 2000.0:
            F = F + 10.0 * np.eye(5)
        return F

    monkeypatch.setattr(G, "pid_elastic_matrix", fake)
    g = CascadedGains.from_dict({f: [v[0]] for f, v in table2_gains(K3).to_dict().items()})
    pid = pid_gains([0.42], [0.156], [14000.0], g)
    assert "reduced to w_b" in pid.rule
    assert pid.k_P[0] <= 2000.0
    assert pid.bandwidth[0] < 78.0
    with pytest.raises(GainDesignError, match="unstable"):
        pid_gains([0.42], [0.156], [14000.0], g, max_reductions=1)


def test_jointgains_validation():
    with pytest.raises(ValueError, match="k_D must be > 0"):
        JointGains(1.0, 1.0, 0.0, 1.0, 1.0, 1.0, 1.0)


# ---------------------------------------------------------------------------- default design
def test_panda_default_gains_feasible_condition25_and_stable():
    import flexjoint
    from flexjoint.control.gains.defaults import DEFAULT_C25_FACTOR, default_cascaded_gains, resonance_cascaded_gains

    model = flexjoint.load_robot("panda")
    g, src = resonance_cascaded_gains(model)
    g2, src2 = resonance_cascaded_gains(model)
    assert g == g2 and src == src2  # deterministic
    assert g.n == 7
    for f in GAIN_FIELDS:
        assert np.all(getattr(g, f) > 0), f
    K, J = np.asarray(model.K, float), np.asarray(model.J, float)
    M = model.M(model.q_home)
    md = np.diag(M)
    c = condition25(g, K)
    for i in range(7):
        if not c.ratio[i] >= DEFAULT_C25_FACTOR:
            assert f"joint {i + 1} (best ratio" in src, (i, c.ratio[i], src)
    assert c.all_hold or "FAILS" in src
    assert "fallback" not in src  # on panda every joint meets the 1.25 margin
    assert np.all(c.ratio >= DEFAULT_C25_FACTOR)
    # the full 35-state linearised loop at q_home is stable
    p = closed_loop_poles(M, J, K, g)
    assert p.shape == (35,) and np.all(p.real < 0)
    assert "stable" in src and "UNSTABLE" not in src
    # bandwidth comparable to miro3's Table II relative to the resonance (0.13-0.38 w_r)
    for i in range(7):
        wr = np.sqrt(K[i] * (1 / J[i] + 1 / md[i]))
        sp = joint_poles(J[i], K[i], md[i], g.joint(i))
        assert 0.1 <= abs(sp[1]) / wr <= 0.45, (i, sp / wr)
        assert np.all(sp.real < 0)
    # miro3 keeps its Table II gains
    miro = flexjoint.load_robot("miro3")
    gm, srcm = default_cascaded_gains(miro)
    assert gm == table2_gains(np.asarray(miro.K, float)) or np.allclose(
        [getattr(gm, f) for f in GAIN_FIELDS],
        [getattr(table2_gains(np.asarray(miro.K, float)), f) for f in GAIN_FIELDS])
    assert "[gains] table" in srcm
