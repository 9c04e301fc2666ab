"""Physics of the elastic-joint plant: energy, LuGre, equilibrium, integration accuracy."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import flexjoint
from flexjoint.robot.friction import LuGreParams, lugre_psi, lugre_tau_f, lugre_z_step_exact
from flexjoint.sim import Plant

T = 1.0 / 3000


@pytest.fixture(scope="module")
def miro3():
    return flexjoint.load_robot("miro3")


@pytest.mark.parametrize("name", ["miro3", "panda"])
def test_energy_conserved_without_friction_and_input(name):
    m = flexjoint.load_robot(name)
    p = Plant(m, friction=False)
    n = m.n
    x = p.initial_state()
    x[0:n] += 2e-3  # spring deflected by 2 mrad: 8..28 Nm, not an equilibrium
    x[n : 2 * n] = 0.5
    x[3 * n : 4 * n] = 0.5
    E0 = p.energy(x)
    worst = 0.0
    for _ in range(int(2.0 / T)):
        p.step(x, np.zeros(n), T)
        worst = max(worst, abs(p.energy(x) - E0))
    assert worst / abs(E0) < 1e-6
    # and the state did move a lot (the test is not vacuous)
    assert np.max(np.abs(x[2 * n : 3 * n] - m.q_home)) > 0.05


def _fp(m):
    return m.friction.packed()


def test_lugre_steady_state(miro3):
    fp = _fp(miro3)
    for i in range(3):
        for dth in (-1.3, -0.05, 0.02, 0.7):
            tau = 25.0
            z = 0.0
            for _ in range(200000):
                psi = lugre_psi(fp, i, dth, tau)
                z = lugre_z_step_exact(z, dth, psi, T)
                if abs(dth - psi * z) < 1e-14:
                    break
            tf = lugre_tau_f(fp, i, z, dth, tau)
            h = miro3.friction.f_c[i] + miro3.friction.f_l[i] * abs(tau)
            assert tf == pytest.approx(np.sign(dth) * h + miro3.friction.f_v[i] * dth, abs=1e-6)


def test_lugre_exact_step_matches_ode():
    # dz/dt = v - psi z with psi, v fixed: closed form
    z0, v, psi, h = 1e-3, 0.4, 700.0, 1e-3
    z = lugre_z_step_exact(z0, v, psi, h)
    ref = z0 * np.exp(-psi * h) + v / psi * (1 - np.exp(-psi * h))
    assert z == pytest.approx(ref, rel=1e-14)
    assert lugre_z_step_exact(z0, v, 0.0, h) == pytest.approx(z0 + v * h, rel=1e-14)


def test_lugre_presliding_is_a_spring(miro3):
    fp = _fp(miro3)
    sigma0 = miro3.friction.sigma0
    for i in range(3):
        A, w = 1e-7, 2 * np.pi * 2.0
        z = 0.0
        ts = np.arange(0, 1.0, T)
        ratios = []
        for t in ts:
            dth = A * w * np.cos(w * (t + 0.5 * T))  # midpoint velocity over the step
            psi = lugre_psi(fp, i, dth, 0.0)
            z = lugre_z_step_exact(z, dth, psi, T)
            theta = A * np.sin(w * (t + T))
            if abs(theta) > 0.5 * A:
                ratios.append(z / theta)
        # z follows theta: the bristle force sigma0 z is a spring of stiffness sigma0
        np.testing.assert_allclose(ratios, 1.0, atol=2e-3)


def test_no_chattering_at_standstill(miro3):
    """Below the breakaway torque the motor sticks: a spring-like creep, no sign flipping."""
    p = Plant(miro3)
    x = p.initial_state()
    g = miro3.g(miro3.q_home)
    u = g + 0.5 * miro3.friction.f_c * np.array([1, -1, 1])
    dth = []
    for _ in range(int(3.0 / T)):
        p.step(x, u, T)
        dth.append(x[3:6].copy())
    dth = np.array(dth)
    late = dth[2 * len(dth) // 3 :]  # joint 1's soft bristles creep with a 0.14 s time constant
    assert np.max(np.abs(late)) < 1e-5  # practically at rest
    # no chattering: what is left is a vanishing ringing of the undamped link mode, not a
    # friction limit cycle (a static sign(θ̇) model would switch ±f_c here every sample)
    assert np.max(np.abs(late[-300:])) < 1e-7
    # the bristles carry the extra torque as a presliding deflection z ≈ Δu / σ0
    z = x[12:15]
    np.testing.assert_allclose(miro3.friction.sigma0 * z, 0.5 * miro3.friction.f_c * np.array([1, -1, 1]), rtol=0.05)


def test_static_equilibrium_stays_put(miro3):
    p = Plant(miro3)
    for q0 in (miro3.q_home, np.array([0.3, 0.5, -0.8])):
        x = p.initial_state(q0)
        x0 = x.copy()
        u = miro3.g(q0)
        for _ in range(int(1.0 / T)):
            p.step(x, u, T)
        assert np.max(np.abs(x[0:9] - x0[0:9])) < 1e-9


def test_integration_matches_radau(miro3):
    """1 s of a forced plant with LuGre vs solve_ivp Radau (rtol 1e-10) with the same ZOH input."""
    p = Plant(miro3)
    x0 = p.initial_state()
    g = miro3.g(miro3.q_home)
    hold = 30  # input changes every 10 ms (piecewise constant, like a slow controller)
    xr = x0.copy()
    x = x0.copy()
    for seg in range(100):
        t = seg * hold * T
        u = g + np.array([3 * np.sin(4.4 * t), 15 * np.sin(3.1 * t + 0.3), 12 * np.sin(5.7 * t + 1)])
        sol = solve_ivp(lambda t, y: p.derivative(t, y, u), (0, hold * T), xr, method="Radau", rtol=1e-10, atol=1e-12)
        xr = sol.y[:, -1]
        for _ in range(hold):
            p.step(x, u, T)
    assert np.max(np.abs(x - xr)) < 1e-6
    assert np.max(np.abs(x[3:6])) > 0.01  # it moved, with friction active


def test_coulomb_viscous_option(tmp_path, miro3):
    """The static model gives the same steady sliding friction as LuGre (h_z sign + f_v v)."""
    from dataclasses import replace
    m = replace(miro3, friction_kind=np.array([1, 1, 1]))
    p = Plant(m)
    x = p.initial_state()
    x[3:6] = 0.5
    dx = p.derivative(0.0, x, np.zeros(3))
    tau = miro3.K * (x[0:3] - x[6:9])
    h = miro3.friction.f_c + miro3.friction.f_l * np.abs(tau)
    tau_f = h * np.tanh(0.5 / 1e-3) + miro3.friction.f_v * 0.5
    np.testing.assert_allclose(dx[3:6], (-tau - tau_f) / miro3.J, rtol=1e-12)
