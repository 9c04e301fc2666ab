"""Sampled-data-aware gain design (control/robust_gains.py, issue 7 part C)."""

import numpy as np
import pytest

from flexjoint import load_robot
from flexjoint.control import gains as G
from flexjoint.control import make_controller
from flexjoint.control.robust_gains import ROBUST_DERATING, _ladder, robust_check, robust_gains


@pytest.fixture(scope="module")
def miro3():
    return load_robot("miro3")


@pytest.mark.parametrize("robot", ["miro3", "panda"])
def test_every_derating_level_keeps_condition25(robot):
    m = load_robot(robot)
    M = m.M(m.q_home)
    for i in range(m.n):
        lad = _ladder(m.J[i], m.K[i], M[i, i], 10.0, 5.0)
        assert [x[0] for x in lad] == list(ROBUST_DERATING)
        ratios = [G.condition25(G.CascadedGains.from_joints([x[2]]), [m.K[i]]).ratio[0] for x in lad]
        assert min(ratios) >= 1.25
        # rhs(25) scales with beta: the ratio grows as the gains are derated
        assert np.all(np.diff(ratios) > 0)


def test_robust_design_two_samples_feasible_where_table2_is_not(miro3):
    r = robust_gains(miro3, delay_max=2)
    assert r.feasible
    assert sorted(r.rho_by_delay()) == [0, 1, 2]
    assert all(c["ok"] and c["rho"] < 1 for c in r.checks)
    assert r.condition25.all_hold
    # the same checks on the paper's Table II gains: C3 (recommended form) fails at 2 samples, 1 rad/s
    t2 = robust_check(miro3, G.table2_gains(miro3.K), delays=[2], velocities=(1.0,), laws=("C3",))
    assert t2[0]["rho"] > 1.0 and not t2[0]["ok"]


def test_three_samples_infeasible_on_miro3_is_reported(miro3):
    r = robust_gains(miro3, delay_max=3)
    assert not r.feasible
    assert "INFEASIBLE" in r.text
    assert any(not c["ok"] for c in r.checks)


def test_gains_robust_choice_and_bad_name(miro3):
    c = make_controller("adaptive", miro3, "robust")
    r = robust_gains(miro3, delay_max=2)
    assert c.gains == r.gains
    assert c.describe()["gains_source"].startswith("gains='robust': robust pole placement")
    with pytest.raises(ValueError, match="unknown gain design 'fast'"):
        make_controller("cascaded", miro3, "fast")


def test_bad_options(miro3):
    with pytest.raises(ValueError, match="delay_max"):
        robust_gains(miro3, delay_max=-1)
    with pytest.raises(ValueError, match="laws: unknown law"):
        robust_check(miro3, G.table2_gains(miro3.K), laws=("C9",), delays=[0])


@pytest.mark.parametrize("delay, speed, stable", [(2, 1.0, True), (3, 0.3, True), (3, 1.0, False)])
def test_robust_gains_prediction_agrees_with_simulation(miro3, delay, speed, stable):
    """Both sides of the predicted boundary of the miro3 robust design (feasible to 2 samples):
    with 3 samples the recommended C3 form without its predictor is stable at 0.3 rad/s, unstable at
    1 rad/s (ρ ≈ 1.009, a 109 Hz mode of joint 3); paper scenario, estimates frozen, constant velocity
    on joints 2–3."""
    import dataclasses

    from flexjoint.control.robust_gains import cached_robust_gains
    from flexjoint.control.stability import constant_velocity_trajectory, sampled_loop
    from flexjoint.sim import Plant, get_scenario, simulate

    sc = get_scenario("paper")
    pm = sc.plant_model(miro3)
    g = cached_robust_gains(miro3).gains
    opts = dict(adaptation=False, z1_observer="scaled", z1_kappa=1000.0, friction_injection=0.5, delay_samples=0)
    v = np.array([0.0, speed, speed])
    L = sampled_loop(make_controller("adaptive", miro3, g, **opts), pm, dtheta0=v, sensors=sc.sensors,
                     delay_samples=delay)
    assert L.stable == stable, L.rho
    traj = constant_velocity_trajectory(miro3.q_home, v, t_ramp=0.5, duration=3.0)
    res = simulate(Plant(pm), make_controller("adaptive", miro3, g, **opts), traj, 3.0, rate_hz=sc.rate_hz,
                   sensors=dataclasses.replace(sc.sensors, delay_samples=delay), u_max=sc.u_max(miro3))
    late = np.degrees(np.abs(res.signals["e_theta"][res.t > 2.5])).max(axis=0)
    if stable:
        assert res.status == "ok", res.message
        assert np.all(late[1:] < 0.05), late
    else:  # the growing ~109 Hz mode ends at the torque limit: either symptom of sim.health
        assert res.status in ("oscillating", "saturated"), (res.status, late)
        h = res.meta["health"]
        assert h["saturated_fraction"][2] > 0.01 or h["hf_level"][2] > 0.02, h


def test_panda_default_is_robust_and_stable_in_paper_like_run():
    """panda (no gains table) gets the robust design by default. Paper-like run (``paper``'s
    differences applied to panda): noise-free sensors → the robust gains are "ok", the resonance
    design they replace is not (joint 7 limit cycle, ρ = 1.059 predicted). With the paper's noise
    the robust run's high-frequency torque stays below the sustained-oscillation level on every
    joint (joint 7: ≈ 1 % of its 12 Nm limit, noise; sim.health's burst rule may still flag it)."""
    import dataclasses

    from flexjoint.control.gains.defaults import resonance_cascaded_gains
    from flexjoint.sim import Plant, get_scenario, simulate
    from flexjoint.sim.health import OSC_LEVEL
    from flexjoint.trajectory import get_trajectory

    panda = load_robot("panda")
    sc = get_scenario("paper")
    pm = sc.plant_model(panda)
    c = make_controller("cascaded", panda)
    assert "robust pole placement" in c.describe()["gains_source"]
    checks = robust_check(panda, c.gains, plant_model=pm, laws=("C2",), delays=[0])
    assert all(ch["rho"] < 1 for ch in checks)
    traj = get_trajectory("point_to_point", panda.q_home, delta=np.radians([20.0, 0, 20.0, 0, 20.0, 0, 20.0]))
    quiet = dataclasses.replace(sc.sensors, torque_noise_std=0.0, torque_quantum=0.0, encoder_quantum=0.0)
    out = {}
    for name, g in (("robust", c.gains), ("resonance", resonance_cascaded_gains(panda)[0])):
        for sn, sens in (("quiet", quiet), ("paper", sc.sensors)):
            res = simulate(Plant(pm), make_controller("cascaded", panda, g), traj, 4.0, rate_hz=sc.rate_hz,
                           sensors=sens, u_max=sc.u_max(panda))
            out[name, sn] = (res.status, np.asarray(res.meta["health"]["hf_level"]))
    assert out["robust", "quiet"][0] == "ok", out
    assert out["resonance", "quiet"][0] != "ok", out
    assert np.all(out["robust", "paper"][1] < OSC_LEVEL), out
    assert out["resonance", "paper"][1][6] > 10 * OSC_LEVEL, out


def test_cli_gains_robust(cli):
    import json

    r = cli("gains", "--robot", "miro3", "--robust", "--delay", "2", "--json")
    assert r.code == 0, r.err
    d = json.loads(r.out)
    assert d["robust"]["feasible"] and set(d["robust"]["rho_by_delay"]) == {"0", "1", "2"}
    assert all(v < 1 for v in d["robust"]["rho_by_delay"].values())
    assert all(j["condition25_holds"] for j in d["joints"])
    code, text = cli("gains", "--robot", "miro3", "--robust", "--delay", "-1")
    assert code == 2 and "--delay must be an integer >= 0" in text


def test_run_config_gains_robust(tmp_path):
    from flexjoint.experiments.config import ConfigError, load_config, resolve_config

    p = tmp_path / "run.toml"
    p.write_text('robot = "miro3"\nscenario = "paper"\nduration = 1.0\n[controller]\nname = "cascaded"\n'
                 'gains = "robust"\n[trajectory]\nname = "step"\n')
    exp, job, _, _ = resolve_config(load_config(p), str(p), tmp_path)
    assert job.gains == "robust"
    p.write_text(p.read_text().replace('name = "cascaded"', 'name = "pid"'))
    with pytest.raises(ConfigError, match="controller.gains: 'robust'"):
        resolve_config(load_config(p), str(p), tmp_path)
    p.write_text(p.read_text().replace('gains = "robust"', 'gains = "fast"'))
    with pytest.raises(ConfigError, match="gains"):
        load_config(p)


def test_design_sensors_are_the_paper_scenarios():
    """The robust design assumes the paper scenario's sensors without reading the scenario (control
    sits below sim): the constant must be that scenario's."""
    from flexjoint.control.robust_gains import DESIGN_SENSORS
    from flexjoint.sim import get_scenario

    assert DESIGN_SENSORS == get_scenario("paper").sensors
