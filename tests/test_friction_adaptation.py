"""C3's J/friction adaptation gains relative to the identified values (issue 7, part A).

``friction_gain_metric="relative"`` (default): Γ_eff = Γ · x_nom² on Ĵ, Φ̂₀, Φ̂₁, Φ̂₂;
``"raw"``: Table III's Γ on the raw parameters (the paper's literal reading, C3-paper).
References: the plant's own LuGre state ``z`` logged by the simulator (true friction torque
σ₀z + σ₁ż + f_vθ̇ rebuilt here), and closed-loop runs.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import flexjoint
from flexjoint.control import make_controller
from flexjoint.control.adaptive_options import FRICTION_GAIN_RELATIVE, TABLE3
from flexjoint.sim import Plant, get_scenario, simulate
from flexjoint.sim.scenario import FrictionScale
from flexjoint.trajectory import periodic

KEYS = (("gamma_theta", "J_hat"), ("gamma_0", "Phi0_hat"), ("gamma_1", "Phi1_hat"), ("gamma_2", "Phi2_hat"))


@pytest.fixture(scope="module")
def miro3():
    return flexjoint.load_robot("miro3")


def _nominals(m):
    f = m.friction
    return {"gamma_theta": np.asarray(m.J, float), "gamma_0": f.sigma0, "gamma_1": f.sigma1,
            "gamma_2": f.sigma1 + f.f_v}


@pytest.mark.parametrize("robot_name", ["miro3", "panda"])
def test_effective_gains_are_table3_on_relative_estimates(robot_name):
    """Γ_eff = Γ·x_nom² (relative) / Γ (raw), in describe() and in the kernel's gain rows."""
    m = flexjoint.load_robot(robot_name)
    nom = _nominals(m)
    rel = make_controller("adaptive", m)
    raw = make_controller("adaptive", m, friction_gain_metric="raw")
    mine = make_controller("adaptive", m, gamma_theta=0.5, gamma_0=7.0, gamma_1=np.arange(1.0, m.n + 1), gamma_2=0.0)
    d_rel, d_raw = rel.describe(), raw.describe()
    assert d_rel["options"]["friction_gain_metric"] == "relative"
    assert d_raw["options"]["friction_gain_metric"] == "raw"
    for row, (k, _) in zip(range(10, 14), KEYS):
        g_rel = (TABLE3[k] if k == "gamma_theta" else FRICTION_GAIN_RELATIVE) * nom[k] ** 2
        np.testing.assert_allclose(d_rel["adaptation_gains_effective"][k], g_rel, rtol=1e-12)
        np.testing.assert_allclose(rel._P[row], g_rel, rtol=1e-12)  # what the update laws use
        np.testing.assert_allclose(d_raw["adaptation_gains_effective"][k], TABLE3[k], rtol=1e-12)
        np.testing.assert_allclose(raw._P[row], TABLE3[k], rtol=1e-12)
        np.testing.assert_allclose(mine._P[row], mine.Gamma[k] * nom[k] ** 2, rtol=1e-12)
    np.testing.assert_allclose(mine.Gamma["gamma_1"], np.arange(1.0, m.n + 1))
    assert np.all(mine._P[13] == 0.0)
    # Table III's raw Γ₀ = 1000 is ~1e-5 of the relative one on miro3's σ₀ ≈ 5000 Nm/rad
    if robot_name == "miro3":
        assert d_rel["adaptation_gains_effective"]["gamma_0"][1] == pytest.approx(3.0 * 5033.382 ** 2)
    with pytest.raises(ValueError, match="friction_gain_metric"):
        make_controller("adaptive", m, friction_gain_metric="log")


def _true_friction(res, fr, T):
    """σ₀z + σ₁ż + f_vθ̇ of the plant from its logged LuGre state z (ż by central differences)."""
    z = res["z"]
    dz = np.gradient(z, T, axis=0)
    return fr.sigma0 * z + fr.sigma1 * dz + fr.f_v * res["dtheta"]


def _friction_run(miro3, fs, metric, duration=20.0, law="gradient", **opts):
    sc = replace(get_scenario("ideal"), friction=fs)
    pm = sc.plant_model(miro3)
    c = make_controller("adaptive", miro3, friction_gain_metric=metric, adaptation_law=law, **opts)
    res = simulate(Plant(pm), c, periodic(miro3.q_home), duration, sensors=sc.sensors, u_max=sc.u_max(miro3))
    assert res.status == "ok", res.message
    err = _true_friction(res, pm.friction, 1.0 / 3000.0) - res["tau_f_hat"]
    t = res.t

    def rms(a, b):
        k = (t >= a) & (t < b)
        return np.sqrt(np.mean(err[k] ** 2, axis=0))

    return res, rms(5.0, 10.0), rms(15.0, 20.0)  # same phase of the 10 s period


@pytest.mark.parametrize("factor", [1.3, 0.7])
def test_friction_estimate_reduces_friction_torque_error(miro3, factor):
    """Plant friction (Coulomb and bristle stiffness) × factor vs the model: with the relative
    gains Φ̂₀ moves in the direction of the mismatch and the friction-torque error |τ_f − τ̂_f|
    (true τ_f from the plant's LuGre state) falls from the first to the second period on
    joints 2–3; with Table III's raw gains Φ̂₀ does not move (< 1e-4 relative) and the error in
    the second period is more than twice as large (measured at ×1.3: 0.71/0.97 Nm vs 2.56/2.67 Nm)."""
    fs = FrictionScale(f_c=factor, sigma0=factor)
    res, first, last = _friction_run(miro3, fs, "relative")
    # the composite law learns from the motor equation within the first period: its error there
    # is already below a quarter of the gradient law's second-period error (measured at ×1.3:
    # 0.110/0.146 Nm on joints 2/3 in the first period, 0.108/0.160 Nm in the second). f_c and σ₀ scaled together leave the identified
    # Ψ exact, so this is the case of coulomb_level="identified" (the default's cost here:
    # test_coulomb_level_assumption)
    rc, fc, lc = _friction_run(miro3, fs, "relative", law="composite", coulomb_level="identified")
    assert np.all(fc[1:] < 0.25 * last[1:]) and np.all(lc[1:] < 0.25 * last[1:]), (fc, lc, last)
    p0 = res["Phi0_hat"]
    rel_change = p0[-1] / p0[0] - 1.0
    assert np.all(np.sign(rel_change[1:]) == np.sign(factor - 1.0)), rel_change
    assert np.all(np.abs(rel_change[1:]) > 0.02), rel_change
    assert np.all(last[1:] < 0.95 * first[1:]), (first, last)
    res_raw, first_raw, last_raw = _friction_run(miro3, fs, "raw")
    assert np.all(np.abs(res_raw["Phi0_hat"][-1] / res_raw["Phi0_hat"][0] - 1.0) < 1e-4)
    assert np.all(last[1:] < 0.5 * last_raw[1:]), (last, last_raw)


@pytest.mark.parametrize("scale_sigma0", [False, True])
def test_coulomb_level_assumption(miro3, scale_sigma0):
    """Which of Ψ's parameters a plant's Coulomb mismatch sits in decides which ``coulomb_level``
    predicts its friction torque better (`ideal`, plant f_c × 0.7, composite law, |τ_f − τ̂_f| RMS
    over 15–20 s on joints 2–3). f_c alone: the plant's Ψ = σ₀|θ̇|/h_z is the model's with the
    learned Coulomb scale, and "adapted" (default) wins (measured 0.120/0.164 against
    0.137/0.197 Nm). f_c and σ₀ together: the identified Ψ is exact, and "identified" wins
    (0.135/0.167 against 0.205/0.215 Nm)."""
    fs = FrictionScale(f_c=0.7, sigma0=0.7 if scale_sigma0 else 1.0)
    _, _, adapted = _friction_run(miro3, fs, "relative", law="composite", coulomb_level="adapted")
    _, _, ident = _friction_run(miro3, fs, "relative", law="composite", coulomb_level="identified")
    if scale_sigma0:
        assert np.all(ident[1:] < 0.95 * adapted[1:]), (ident, adapted)
    else:
        assert np.all(adapted[1:] < 0.95 * ident[1:]), (adapted, ident)


def test_estimates_stay_bounded_and_physical_on_long_noisy_run(miro3):
    """`paper` scenario with torque noise ×3, 40 s: every Ĵ, Φ̂ finite and strictly inside the
    default projection box [0.5, 2] × identified (physically meaningful: J > 0, σ₀ > 0, σ₁ > 0;
    strictly: the box is not what keeps them there); the run is healthy."""
    P = get_scenario("paper")
    sc = replace(P, sensors=replace(P.sensors, torque_noise_std=0.03))
    c = make_controller("adaptive", miro3, adaptation_law="gradient")
    res = simulate(Plant(sc.plant_model(miro3)), c, periodic(miro3.q_home), 40.0, rate_hz=sc.rate_hz,
                   sensors=sc.sensors, u_max=sc.u_max(miro3))
    assert res.status == "ok", res.message
    nom = _nominals(miro3)
    for k, sig in KEYS:
        x = res[sig]
        assert np.all(np.isfinite(x))
        assert np.all(x > 0.6 * nom[k]) and np.all(x < 1.6 * nom[k]), (sig, x.min(0), x.max(0))
    assert np.max(np.abs(np.rad2deg(res.rmse("e_theta", 5.0, 40.0)))) < 0.006
    assert c.describe()["options"]["estimate_bounds"] == [0.5, 2.0]


def test_projection_box_holds_under_delay_burst(miro3):
    """3 samples of delay undeclared and no predictor (every controller oscillates there): the
    estimates drift, but never leave the box [0.5, 2] × identified."""
    P = get_scenario("paper")
    sc = replace(P, sensors=replace(P.sensors, delay_samples=3))
    res = simulate(Plant(sc.plant_model(miro3)), make_controller("adaptive", miro3, delay_samples=0),
                   periodic(miro3.q_home), 10.0, rate_hz=sc.rate_hz, sensors=sc.sensors, u_max=sc.u_max(miro3))
    assert res.completed
    nom = _nominals(miro3)
    moved = False
    for k, sig in KEYS:
        x = res[sig]
        assert np.all(np.isfinite(x))
        assert np.all(x >= 0.5 * nom[k] * (1 - 1e-6)) and np.all(x <= 2.0 * nom[k] * (1 + 1e-6)), sig
        moved |= bool(np.any(x.max(0) > 1.5 * nom[k]) or np.any(x.min(0) < 0.7 * nom[k]))
    assert moved  # the drift is real (so the box is what bounds it)
