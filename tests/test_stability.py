"""The sampled-data linearisation of C3 (control/stability.py) against closed forms and simulation.

The observer-form analysis is of C3 without its delay predictor (``delay_samples=0``, the loop the
forms were chosen on); the default C3 (3-sample predictor) is checked in test_delay.py and by the
robust cases at the end."""

import dataclasses

import numpy as np
import pytest

from flexjoint import load_robot
from flexjoint.control import gains as G
from flexjoint.control import make_controller
from flexjoint.control.stability import constant_velocity_trajectory, find_boundary, sampled_loop
from flexjoint.sim import Plant, SensorConfig, get_scenario, simulate

#: SPEC §4's corrected observer with the full injection (the default before issue 7)
SPEC_FORM = dict(z1_observer="corrected", z1_kappa=1.0, friction_injection=1.0)


@pytest.fixture(scope="module")
def miro():
    model = load_robot("miro3")
    sc = get_scenario("paper")
    return model, sc, sc.plant_model(model)


def test_reduces_to_continuous_loop_of_gains():
    """Ideal plant, exact derivatives, no injection, fast sampling: poles → exp(T·eig(F)) of gains.py."""
    model = load_robot("miro3")
    pm = get_scenario("ideal").plant_model(model)
    F = G.closed_loop_matrix(model.M(model.q_home), model.J, model.K, make_controller("cascaded", model).gains)
    pc = np.linalg.eigvals(F)
    errs = []
    for rate in (3000.0, 30000.0):
        c = make_controller("adaptive", model, delay_samples=0, rate_hz=rate, adaptation=False, friction_injection=0.0)
        L = sampled_loop(c, pm, sensors=SensorConfig(derivatives="exact"))
        p = L.continuous_poles()
        errs.append(max(np.min(np.abs(p - x)) / abs(x) for x in pc))
    # first order in T (the held command acts half a sample late on average): 15 % → 1.3 %
    assert errs[1] < 0.02 and errs[1] < errs[0] / 5, errs


def test_velocity_boundary_of_corrected_form(miro):
    """SPEC's corrected observer: stable at rest and slow motion, unstable at the paper's speed."""
    model, sc, pm = miro
    c = make_controller("adaptive", model, delay_samples=0, adaptation=False, **SPEC_FORM)
    assert sampled_loop(c, pm, dtheta0=0.0, sensors=sc.sensors).stable
    assert not sampled_loop(c, pm, dtheta0=0.27, sensors=sc.sensors).stable
    vb = find_boundary(lambda v: sampled_loop(c, pm, dtheta0=v, sensors=sc.sensors).rho, 0.02, 0.27)
    assert 0.05 < vb < 0.2
    # with exact derivatives the same law is stable at that speed (the filter is the cause)
    assert sampled_loop(c, pm, dtheta0=0.27, sensors=SensorConfig(derivatives="exact")).stable


@pytest.mark.parametrize("opts, delay, speed, stable", [
    (dict(z1_observer="scaled", z1_kappa=3.0, friction_injection=1.0), 0, 0.27, False),
    (dict(z1_observer="scaled", z1_kappa=12.0, friction_injection=1.0), 0, 0.27, True),
    (dict(z1_observer="paper", friction_injection=1.0), 1, 0.27, True),
    (dict(z1_observer="paper", friction_injection=1.0), 2, 0.27, False),
    (SPEC_FORM, 0, 0.08, True),
    (SPEC_FORM, 0, 0.14, False),
])
def test_prediction_agrees_with_simulation(miro, opts, delay, speed, stable):
    """Both sides of three predicted boundaries (κ ≈ 5.9 1/s and delay between 1 and 2 samples
    at 0.27 rad/s; SPEC's form at ≈ 0.108 rad/s) on joints 2–3, paper scenario, estimates frozen."""
    model, sc, pm = miro
    v = np.array([0.0, speed, speed])
    L = sampled_loop(make_controller("adaptive", model, delay_samples=0, adaptation=False, **opts), pm, dtheta0=v,
                     sensors=sc.sensors, delay_samples=delay)
    assert L.stable == stable, L.rho
    traj = constant_velocity_trajectory(model.q_home, v, t_ramp=0.5, duration=4.0)
    res = simulate(Plant(pm), make_controller("adaptive", model, delay_samples=0, adaptation=False, **opts), traj, 4.0,
                   rate_hz=sc.rate_hz, sensors=dataclasses.replace(sc.sensors, delay_samples=delay),
                   u_max=sc.u_max(model))
    late = np.degrees(np.abs(res.signals["e_theta"][res.t > 3.0])).max(axis=0)
    if stable:
        assert res.status == "ok", res.message
        assert np.all(late[1:] < 0.05), late
    else:
        assert res.status == "oscillating", (res.status, late)


def test_scaled_form_margin_and_boundary(miro):
    """The recommended scaled form keeps a margin up to 1 rad/s and 2 samples of delay."""
    model, sc, pm = miro
    c = make_controller("adaptive", model, delay_samples=0, adaptation=False, z1_observer="scaled", z1_kappa=1000.0,
                        friction_injection=0.5)
    for v in (0.0, 0.27, 1.0):
        for d in (0, 1, 2):
            assert sampled_loop(c, pm, dtheta0=v, sensors=sc.sensors, delay_samples=d).stable, (v, d)
    kb = find_boundary(lambda k: sampled_loop(make_controller("adaptive", model, delay_samples=0, adaptation=False,
                                                              z1_observer="scaled", z1_kappa=k), pm,
                                              dtheta0=1.0, sensors=sc.sensors).rho, 1.0, 1e4)
    assert 20 < kb < 200


def test_bad_input(miro):
    model, sc, pm = miro
    with pytest.raises(TypeError):
        sampled_loop(make_controller("cascaded", model), pm)
    with pytest.raises(ValueError, match="z1_kappa"):
        make_controller("adaptive", model, z1_observer="scaled", z1_kappa=0.0)
    with pytest.raises(ValueError, match="psi_source"):
        make_controller("adaptive", model, psi_source="guess")


def test_new_observer_options_in_both_loops():
    """The observer options run identically in the compiled and the Python loop; κ = 1 is SPEC's form."""
    model = load_robot("miro3")
    sc = get_scenario("paper")
    plant = Plant(sc.plant_model(model))
    traj = constant_velocity_trajectory(model.q_home, [0.1, 0.2, 0.2], t_ramp=0.1, duration=0.3)
    opts = dict(z1_observer="scaled", z1_kappa=50.0, injection_cutoff_hz=30.0, injection_bound=0.01,
                psi_source="desired", observer_velocity="desired", friction_injection=0.7)
    a = simulate(plant, make_controller("adaptive", model, **opts), traj, 0.3, sensors=sc.sensors, compiled=False)
    b = simulate(plant, make_controller("adaptive", model, **opts), traj, 0.3, sensors=sc.sensors, compiled=True)
    assert b.meta["compiled_loop"] and not a.meta["compiled_loop"]
    np.testing.assert_array_equal(a.signals["u"], b.signals["u"])
    c = simulate(plant, make_controller("adaptive", model, **SPEC_FORM), traj, 0.3, sensors=sc.sensors)
    d = simulate(plant, make_controller("adaptive", model, z1_observer="scaled", z1_kappa=1.0,
                                        friction_injection=1.0, injection_bound=1e12), traj, 0.3, sensors=sc.sensors)
    np.testing.assert_array_equal(c.signals["u"], d.signals["u"])
    assert not np.array_equal(a.signals["u"], c.signals["u"])


RECOMMENDED = dict(z1_observer="scaled", z1_kappa=1000.0, friction_injection=0.5)


@pytest.mark.parametrize("change", ["delay2", "delay3", "payload2_noise5", "friction-30", "fast_periodic"])
def test_recommended_form_robust_cases(change):
    """Representative variations of ``paper`` the form was not tuned on (full table:
    studies/observer_forms.py --part robust): the run stays healthy."""
    from flexjoint.sim.scenario import FrictionScale
    from flexjoint.trajectory import get_trajectory

    model = load_robot("miro3")
    sc = get_scenario("paper")
    traj = get_trajectory("periodic", model.q_home)
    if change in ("delay2", "delay3"):  # not declared to the controller (its default predictor: 3)
        sc = dataclasses.replace(sc, sensors=dataclasses.replace(sc.sensors, delay_samples=int(change[-1])))
    elif change == "payload2_noise5":
        sc = dataclasses.replace(sc, payload_kg=2.0, sensors=dataclasses.replace(sc.sensors, torque_noise_std=0.05))
    elif change == "friction-30":
        sc = dataclasses.replace(sc, friction=FrictionScale(0.7, 0.7, 0.7, 0.7, 0.7))
    else:
        traj = get_trajectory("periodic", model.q_home, period=5.0)
    res = simulate(Plant(sc.plant_model(model)), make_controller("adaptive", model, **RECOMMENDED), traj, 8.0,
                   rate_hz=sc.rate_hz, sensors=sc.sensors, u_max=sc.u_max(model))
    assert res.status == "ok", res.message
    assert np.all(np.degrees(res.rmse("e_theta", 4, 8)) < 0.1)


def test_panda_wrist_auto_kappa_prediction_agrees_with_simulation():
    """panda, paper-like scenario, joint 7 at 1 rad/s: κ = 1000 injects 5.6 k_D on the light wrist
    (predicted unstable, simulated oscillating); z1_kappa="auto" (κ₇ ≈ 1.1e4) is stable and ok."""
    model = load_robot("panda")
    sc = get_scenario("paper")
    pm = sc.plant_model(model)
    v = np.zeros(7)
    v[6] = 1.0
    traj = constant_velocity_trajectory(model.q_home, v, t_ramp=0.5, duration=3.0)
    for opts, stable in (({"z1_kappa": 1000.0}, False), ({}, True)):
        L = sampled_loop(make_controller("adaptive", model, delay_samples=0, adaptation=False, **opts), pm, dtheta0=v,
                         sensors=sc.sensors)
        assert L.stable == stable, L.rho
        res = simulate(Plant(pm), make_controller("adaptive", model, delay_samples=0, adaptation=False, **opts), traj, 3.0,
                       rate_hz=sc.rate_hz, sensors=sc.sensors, u_max=sc.u_max(model))
        assert res.status == ("ok" if stable else "oscillating"), res.message
    k = make_controller("adaptive", model).z1_kappa
    assert k[6] > 1e4 and k[0] == 1000.0
    assert np.all(make_controller("adaptive", load_robot("miro3")).z1_kappa == 1000.0)  # miro3 unchanged
