"""Identification: log validation, excitation trajectories, friction, rigid body, outputs, CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
from numba import njit

from flexjoint import load_robot
from flexjoint.identify.friction import FrictionOptions, identify_friction
from flexjoint.identify.logs import Log, LogError, load_log, write_log
from flexjoint.identify.rigid import (RigidOptions, identify_rigid, logchol_to_params, min_pseudo_eig,
                                      params_to_logchol, stacked_regressor, base_map)
from flexjoint.identify.synthetic import rigid_joint_log
from flexjoint.robot import rbd
from flexjoint.robot.friction import LuGreParams, lugre_z_step_exact
from flexjoint.trajectory import check_c4, get_trajectory




# -- logs -------------------------------------------------------------------------------------
def _small_log(n=2, N=200):
    t = np.arange(N) * 1e-3
    q = np.sin(t[:, None] * np.arange(1, n + 1))
    return Log(t, q, np.cos(q), theta=q + 0.01, u=np.cos(q) + 1.0)


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_log_roundtrip(tmp_path, suffix):
    lg = _small_log()
    p = write_log(tmp_path / f"a{suffix}", lg)
    back = load_log(p, 2, require_motor=True)
    np.testing.assert_allclose(back.q, lg.q)
    np.testing.assert_allclose(back.u, lg.u)
    assert back.has_motor and back.dq is None


def _csv(tmp_path, header, rows):
    p = tmp_path / "bad.csv"
    p.write_text(",".join(header) + "\n" + "\n".join(",".join(str(v) for v in r) for r in rows) + "\n")
    return p


def test_log_errors_name_column_and_row(tmp_path):
    hdr = ["t", "q1", "tau1"]
    rows = [[k * 1e-3, 0.1 * k, 1.0] for k in range(100)]
    with pytest.raises(LogError, match=r"column 'q2' is missing"):
        load_log(_csv(tmp_path, hdr, rows), 2)
    with pytest.raises(LogError, match=r"column 'theta1' is missing"):
        load_log(_csv(tmp_path, hdr, rows), 1, require_motor=True)
    bad = [r[:] for r in rows]
    bad[17][2] = "nan"
    with pytest.raises(LogError, match=r"row 17, column 'tau1'"):
        load_log(_csv(tmp_path, hdr, bad), 1)
    bad = [r[:] for r in rows]
    bad[40][0] = bad[39][0]
    with pytest.raises(LogError, match=r"row 40: t = .* does not increase"):
        load_log(_csv(tmp_path, hdr, bad), 1)
    bad = [r[:] for r in rows]
    bad[5][1] = "abc"
    with pytest.raises(LogError, match=r"row 5, column 'q1': not a number"):
        load_log(_csv(tmp_path, hdr, bad), 1)
    with pytest.raises(LogError, match=r"too few samples: 10 rows"):
        load_log(_csv(tmp_path, hdr, rows[:10]), 1)
    with pytest.raises(LogError, match=r"column 't'"):
        load_log(_csv(tmp_path, ["time", "q1", "tau1"], rows), 1)


def test_cli_bad_log_exit_2(tmp_path, cli):
    p = _csv(tmp_path, ["t", "q1", "q2", "tau1", "tau2"], [[k * 1e-3, 0, 0, 0, 0] for k in range(100)])
    code, out = cli("identify", "friction", str(p), "--robot", "miro3", "--out", str(tmp_path / "o"))
    assert code == 2
    assert "column 'q3' is missing" in out and "Traceback" not in out
    code, out = cli("identify", "rigid", str(tmp_path / "nope.csv"), "--robot", "miro3",
                     "--out", str(tmp_path / "o"))
    assert code == 2 and "not found" in out
    code, out = cli("identify", "rigid", str(p), "--robot", "miro3", "--holdout", "1.5",
                     "--out", str(tmp_path / "o"))
    assert code == 2 and "--holdout" in out


# -- excitation trajectories -------------------------------------------------------------------
def test_segments_constant_velocity_and_c4():
    q0 = np.array([0.0, 0.5])
    tr = get_trajectory("segments", q0, times=[1.0, 3.0, 4.0], offsets=[0, 0, 0.4, -0.2, 0.1, 0.0], blend=0.4)
    check_c4(tr, 0.0, 5.0)
    r = tr.evaluate_many(np.array([2.0, 2.5, 3.5, 4.5]))
    np.testing.assert_allclose(r[:2, 1], [[0.2, -0.1]] * 2, atol=1e-12)  # constant velocity in segment 0
    np.testing.assert_allclose(r[:2, 2:], 0.0, atol=1e-12)
    np.testing.assert_allclose(r[0, 0], q0 + [0.2, -0.1], atol=1e-12)  # on the straight line between knots
    np.testing.assert_allclose(r[2, 1], [-0.3, 0.2], atol=1e-12)
    np.testing.assert_allclose(r[3, 0], q0 + [0.1, 0.0], atol=1e-12)
    np.testing.assert_allclose(r[3, 1:], 0.0, atol=1e-12)
    # velocity is the derivative of position across a blend (finite differences)
    ts = np.linspace(2.7, 3.3, 7)
    h = 1e-5
    fd = (tr.evaluate_many(ts + h)[:, 0] - tr.evaluate_many(ts - h)[:, 0]) / (2 * h)
    np.testing.assert_allclose(fd, tr.evaluate_many(ts)[:, 1], atol=1e-7)


def test_fourier_c4_and_derivatives():
    q0 = np.zeros(2)
    tr = get_trajectory("fourier", q0, a=[0.1, 0.05, 0.0, 0.2], b=[0.0, 0.02, 0.1, 0.0], period=4.0, ramp=1.0)
    check_c4(tr, 0.0, 9.0)
    ts = np.array([2.3, 5.1])
    h = 1e-4
    r = tr.evaluate_many(ts)
    for k in range(4):
        fd = (tr.evaluate_many(ts + h)[:, k] - tr.evaluate_many(ts - h)[:, k]) / (2 * h)
        np.testing.assert_allclose(fd, r[:, k + 1], rtol=1e-5, atol=1e-6)


def test_excite_configs_are_valid_run_configs(tmp_path, cli):
    from flexjoint.experiments.config import load_config, resolve_config

    code, out = cli("excite", "friction", "--robot", "miro3", "--out", str(tmp_path))
    assert code == 0, out
    code, out = cli("excite", "rigid", "--robot", "miro3", "--iters", "2", "--out", str(tmp_path))
    assert code == 0, out
    for name, kind in (("friction.toml", "segments"), ("rigid.toml", "fourier")):
        cfg = load_config(tmp_path / name)
        assert cfg.trajectory.name == kind and cfg.scenario == "paper"
        exp, job, _, model = resolve_config(cfg, name, base_dir=tmp_path)
        traj = exp.trajectory.build(model.q_home)
        r = traj.evaluate_many(np.linspace(0, exp.duration, 3000))
        assert np.all(r[:, 0] >= model.q_min) and np.all(r[:, 0] <= model.q_max)
    d = json.loads((tmp_path / "rigid_design.json").read_text())["identifiability"]
    assert d["base_parameters"] == 15 and d["condition_number_scaled"] < d["condition_number_start"] * 1.0001
    d = json.loads((tmp_path / "friction_design.json").read_text())["identifiability"]
    speeds = [lv["speed_rad_s"][0] for lv in d["levels"]]
    assert min(speeds) <= 0.03 and max(speeds) >= 0.5  # logarithmic range of speeds


# -- friction ----------------------------------------------------------------------------------
@njit(cache=True)
def _lugre_z_path(dth, psi, dt):
    """LuGre's z at every sample from z = 0, stepped with the plant's exact z step (θ̇, Ψ held over
    each step): z[k + 1] = lugre_z_step_exact(z[k], θ̇[k], Ψ[k], dt)."""
    z = np.zeros(dth.shape)
    for k in range(dth.shape[0] - 1):
        for i in range(dth.shape[1]):
            z[k + 1, i] = lugre_z_step_exact(z[k, i], dth[k, i], psi[k, i], dt)
    return z


def _motor_log(fr: LuGreParams, J, seed=0, noise=0.01):
    """Motor-side data generated independently of the identification code: θ(t) from the friction
    excitation of miro3, a load τ(t) varying with posture, LuGre integrated at 10 kHz with the
    exact z step (the plant's kernel), u = Jθ̈ + τ + τ_f + noise, sampled at 1 kHz."""
    from flexjoint.identify.excite import friction_excitation
    from flexjoint.trajectory.excite import segments

    m = load_robot("miro3")
    d = friction_excitation(m)
    tr = segments(m.q_home, **d.params)
    dt = 1e-4
    tf = np.arange(0, d.duration, dt)
    r = tr.evaluate_many(tf)
    th, dth, ddth = r[:, 0], r[:, 1], r[:, 2]
    tau = 8.0 * np.sin(th - m.q_home) + np.array([0.5, 6.0, 3.0]) * np.cos(2 * th)  # varies with posture
    fp = fr.packed()[:, None, :]  # (field, 1, joint): broadcast over the samples
    x = dth / fp[6]
    h = fp[0] + (fp[5] - fp[0]) * np.exp(-x * x) + fp[1] * np.abs(tau)
    psi = fp[3] * np.abs(dth) / h
    z = _lugre_z_path(dth, psi, dt)
    tauf = fp[3] * z + fp[4] * (dth - psi * z) + fp[2] * dth
    u = J * ddth + tau + tauf
    rng = np.random.default_rng(seed)
    s = slice(None, None, 10)
    taum = tau[s] + rng.normal(0, noise, tau[s].shape)
    um = u[s] + rng.normal(0, noise, u[s].shape)
    thm = np.round(th[s] / 6e-7) * 6e-7
    return Log(tf[s], thm - taum / 7000.0, taum, theta=thm, u=um)


@pytest.fixture(scope="module")
def true_friction():
    m = load_robot("miro3")
    fr = m.friction.scaled(f_c=1.2, f_l=1.2, f_v=0.85, sigma0=1.1, sigma1=0.9)
    from dataclasses import replace

    return replace(fr, f_s=1.5 * fr.f_c, v_s=np.full(3, 0.02)), 1.1 * np.asarray(m.J)


@pytest.fixture(scope="module")
def motor_log(true_friction):
    return _motor_log(*true_friction)


def test_friction_recovers_true_parameters(motor_log, true_friction):
    fr, J = true_friction
    res = identify_friction(motor_log, J / 1.1)  # starts from the nominal J, identifies it
    for i, j in enumerate(res.joints):
        v = j.values
        for key, tol in (("f_c", 0.05), ("f_l", 0.05), ("f_v", 0.05), ("sigma0", 0.25), ("sigma1", 0.25),
                         ("f_s", 0.05), ("v_s", 0.25)):
            true = getattr(fr, key)[i]
            assert abs(v[key] / true - 1) < tol, (i, key, v[key], true)
            assert np.isfinite(j.se[key]) and j.se[key] > 0
        assert abs(v["J"] / J[i] - 1) < 0.05
        assert j.rms_residual < 0.2 * j.rms_y


def test_friction_says_unidentifiable(motor_log):
    """Constant |τ| (no load variation) ⇒ f_l cannot be separated from f_c: NaN with a reason."""
    lg = Log(motor_log.t, motor_log.q, np.full_like(motor_log.tau, 5.0), theta=motor_log.theta,
             u=motor_log.u - motor_log.tau + 5.0)
    res = identify_friction(lg, load_robot("miro3").J, joints=[1])
    j = res.joints[0]
    assert np.isnan(j.values["f_l"])
    assert any("f_l" in x and "not identifiable" in x for x in j.notes)
    assert np.isfinite(j.values["f_c"])


def test_friction_needs_motor_columns():
    lg = _small_log()
    lg = Log(lg.t, lg.q, lg.tau)
    with pytest.raises(LogError, match="theta1"):
        identify_friction(lg, [1.0, 1.0])


# -- rigid body --------------------------------------------------------------------------------
def test_logcholesky_roundtrip_and_consistency():
    m = load_robot("panda")
    pi = np.asarray(rbd.tree_params(m.tree))
    for b in range(m.n):
        p = pi[10 * b:10 * b + 10]
        np.testing.assert_allclose(logchol_to_params(params_to_logchol(p)), p, atol=1e-9 * max(1, abs(p).max()))
    rng = np.random.default_rng(1)
    for _ in range(20):  # any θ gives a physically consistent body
        p = logchol_to_params(rng.standard_normal(10))
        assert p[0] > 0 and min_pseudo_eig(p)[0] > -1e-12


def test_base_parameters_reproduce_regressor():
    m = load_robot("miro3")
    ind, Kd, dep = base_map(m.tree)
    pi = np.asarray(rbd.tree_params(m.tree))
    beta = pi[ind] + Kd @ pi[dep]
    rng = np.random.default_rng(2)
    q, dq, ddq = (rng.standard_normal((30, 3)) for _ in range(3))
    W = stacked_regressor(m.tree, q, dq, ddq)
    np.testing.assert_allclose(W[:, ind] @ beta, W @ pi, atol=1e-10)
    assert ind.size == 15


@pytest.fixture(scope="module")
def panda_log():
    return rigid_joint_log(load_robot("panda"), duration=12.0, seed=3)


def test_rigid_real_like_log_beats_nominal_on_every_joint(panda_log, tmp_path):
    lg, truth = panda_log
    m = load_robot("panda")
    assert lg.dt_stats()["jitter_rel"] > 0.05 and lg.dt_stats()["max_gap_steps"] > 1.5  # jitter and drops
    res = identify_rigid(lg, m, RigidOptions(holdout=0.25))
    nr = np.array(res.validation["nrmse_per_joint"])
    nn = np.array(res.validation["nominal_nrmse_per_joint"])
    assert np.all(nr < 0.5 * nn), (nr, nn)
    assert np.all(nr < 0.1)
    assert min(res.min_pseudo_eig) > -1e-9  # physically consistent bodies
    np.testing.assert_allclose(res.joint_terms["offset"], truth["offset"], atol=0.1)
    np.testing.assert_allclose(res.joint_terms["f_c"], truth["f_c"], rtol=0.2, atol=0.1)
    # identified.toml loads and holds exactly the identified parameters
    from flexjoint.identify.report import write_identified_robot

    p = write_identified_robot(m, tmp_path, pi=res.pi)
    m2 = load_robot(p)
    np.testing.assert_allclose(rbd.tree_params(m2.tree), res.pi, atol=1e-9)


def test_payload_only():
    m = load_robot("miro3")
    lg, truth = rigid_joint_log(m, duration=8.0, seed=4, payload=0.5, body_scale=0.0, period=4.0)
    res = identify_rigid(lg, m, RigidOptions(mode="payload", holdout=0.3))
    assert abs(res.payload_kg - 0.5) < 0.02
    nr = np.array(res.validation["nrmse_per_joint"])
    assert np.all(nr < np.array(res.validation["nominal_nrmse_per_joint"]))


# -- the whole loop on the simulator (paper scenario), CLI ------------------------------------
@pytest.mark.slow
def test_paper_scenario_friction_and_rigid_loop(tmp_path, cli):
    from flexjoint.sim import get_scenario

    ex = tmp_path / "exc"
    assert cli("excite", "friction", "--robot", "miro3", "--out", str(ex))[0] == 0
    assert cli("excite", "rigid", "--robot", "miro3", "--out", str(ex))[0] == 0
    for name in ("friction", "rigid"):
        code, out = cli("simulate", str(ex / f"{name}.toml"), "--log-format", "identify", "--no-progress",
                         "--out", str(tmp_path / f"run_{name}"))
        assert code == 0, out
    code, out = cli("identify", "friction", str(tmp_path / "run_friction" / "identify.parquet"),
                     "--robot", "miro3", "--out", str(tmp_path / "idf"))
    assert code == 0, out
    d = json.loads((tmp_path / "idf" / "identification.json").read_text())
    true = get_scenario("paper").plant_model(load_robot("miro3")).friction
    for key, tol in (("f_c", 0.05), ("f_l", 0.05), ("f_v", 0.05), ("sigma0", 0.25), ("sigma1", 0.25)):
        for i in range(3):
            assert abs(d["friction"][key][i] / getattr(true, key)[i] - 1) < tol, (key, i)
    code, out = cli("identify", "rigid", str(tmp_path / "run_rigid" / "identify.parquet"), "--robot",
                     "miro3", "--holdout", "0.3", "--out", str(tmp_path / "idr"))
    assert code == 0, out
    d = json.loads((tmp_path / "idr" / "identification.json").read_text())
    assert max(d["validation"]["nrmse_per_joint"]) < 0.02
    load_robot(tmp_path / "idr" / "identified.toml")


def test_simulate_log_format_identify(tmp_path, cli):
    cfg = tmp_path / "run.toml"
    cfg.write_text('robot = "miro3"\nscenario = "paper"\nduration = 0.3\n[controller]\nname = "cascaded"\n'
                   '[trajectory]\nname = "segments"\nparams = { times = [0.1, 0.25], offsets_deg = [0, 0, 0, 1, 1, 1], '
                   'blend = 0.1 }\n')
    code, out = cli("simulate", str(cfg), "--log-format", "identify-csv", "--no-progress",
                     "--out", str(tmp_path / "run"))
    assert code == 0, out
    lg = load_log(tmp_path / "run" / "identify.csv", 3, require_motor=True)
    K = load_robot("miro3").K
    np.testing.assert_allclose(lg.q, lg.theta - lg.tau / K, atol=1e-12)
    assert lg.N == 300 and lg.dq is not None and lg.dtheta is not None
    # measured, not true: the torque sensor is quantised to 0.005 Nm in the paper scenario
    np.testing.assert_allclose(lg.tau / 0.005, np.round(lg.tau / 0.005), atol=1e-6)
    code, out = cli("simulate", str(cfg), "--log-format", "xyz", "--out", str(tmp_path / "r2"))
    assert code == 2 and "--log-format" in out


def test_config_plant_robot(tmp_path, cli):
    """Controllers may use an identified robot file while the scenario's plant stays the original robot."""
    from flexjoint.experiments.config import load_config, resolve_config
    from flexjoint.experiments.runner import build_run
    from flexjoint.identify.report import write_identified_robot

    m = load_robot("miro3")
    write_identified_robot(m.with_payload(0.5), tmp_path / "idr")
    cfg = tmp_path / "run.toml"
    cfg.write_text('robot = "idr/identified.toml"\nplant_robot = "miro3"\nscenario = "paper"\nduration = 0.1\n'
                   '[controller]\nname = "cascaded"\n[trajectory]\nname = "periodic"\n')
    exp, job, _, model = resolve_config(load_config(cfg), "run.toml", base_dir=tmp_path)
    assert job.plant_robot == "miro3" and "plant built from miro3" in exp.title
    plant, ctrl, *_ = build_run(job)
    # the plant is the paper scenario's miro3 (payload 0.5 kg once), not the identified file + another payload
    assert abs(plant.model.payload - 0.5) < 1e-12
    np.testing.assert_allclose(rbd.tree_params(plant.model.tree), rbd.tree_params(model.tree), atol=1e-12)
    cfg.write_text(cfg.read_text().replace('plant_robot = "miro3"', 'plant_robot = "nope"'))
    code, out = cli("simulate", str(cfg), "--out", str(tmp_path / "o"))
    assert code == 2 and "plant_robot" in out and "unknown robot" in out


def test_payload_unidentifiable_without_motion():
    """A log at rest near one posture cannot separate a payload from noise: null, not a number."""
    m = load_robot("miro3")
    lg, _ = rigid_joint_log(m, duration=3.0, seed=5, payload=0.0, body_scale=0.0, amplitude=0.02,
                            tau_noise=2.0)
    res = identify_rigid(lg, m, RigidOptions(mode="payload"))
    assert np.isnan(res.payload_kg) and any("not identifiable" in x for x in res.notes)
    assert res.to_dict()["payload_kg"] is None


def test_friction_estimates_command_delay(motor_log, true_friction):
    """A log whose u acts 0.6 ms after its time stamp (as a held command does): the delay is found from
    the residual and the fit stays right."""
    fr, J = true_friction
    t = motor_log.t
    u_stamped = np.stack([np.interp(t + 0.6e-3, t, motor_log.u[:, i]) for i in range(3)], axis=1)
    lg = Log(t, motor_log.q, motor_log.tau, theta=motor_log.theta, u=u_stamped)
    res = identify_friction(lg, J / 1.1, joints=[2])
    assert abs(res.u_delay_s - 0.6e-3) < 0.1e-3, res.u_delay_s
    j = res.joints[0]
    for key in ("f_c", "f_l", "f_v"):
        assert abs(j.values[key] / getattr(fr, key)[2] - 1) < 0.05, key
    assert any("delay" in x for x in j.notes)
