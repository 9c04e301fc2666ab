"""Scenario files: the shipped `ideal`/`paper` files, the file format, config integration."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from flexjoint import load_robot
from flexjoint.control import make_controller
from flexjoint.robot import rbd
from flexjoint.sim import Plant, RunResult, SensorConfig, simulate
from flexjoint.sim.scenario import SCENARIOS, FrictionScale, Scenario, ScenarioError, get_scenario, load_scenario
from flexjoint.trajectory import get_trajectory

# The definitions that were in sim/scenario.py before the scenarios became files (copied verbatim).
OLD_PAPER = Scenario(
    name="paper",
    description=(
        "nominal model known to the controllers; the plant differs as a real robot would: 0.5 kg payload at the tool, "
        "J +10 %, friction f_c/f_l +20 %, f_v -15 %, sigma0 +10 %, sigma1 -10 %, Stribeck bump f_s = 1.5 f_c (v_s = 0.02 rad/s); "
        "16-bit encoder behind 1:160 gear, torque noise 0.01 Nm + 0.005 Nm quantisation, filtered derivatives (200/100 Hz), |u| <= 200 Nm"
    ),
    payload_kg=0.5, J_scale=1.1, friction=FrictionScale(f_c=1.2, f_l=1.2, f_v=0.85, sigma0=1.1, sigma1=0.9),
    stribeck_ratio=1.5, v_s=0.02,
    sensors=SensorConfig(encoder_quantum=2 * np.pi / (2**16 * 160), torque_noise_std=0.01, torque_quantum=0.005,
                         derivatives="filtered", dtheta_cutoff_hz=200.0, dtau_cutoff_hz=100.0, delay_samples=0, seed=1),
    torque_limit=True,
)
OLD_IDEAL = Scenario(
    name="ideal",
    description="plant = nominal model (paper's LuGre, Table I), exact sensors and derivatives, no delay, no saturation; for verification",
)


@pytest.fixture(scope="module")
def miro():
    return load_robot("miro3")


def _same_model(a, b):
    for k in ("J", "K", "tau_max"):
        assert np.array_equal(getattr(a, k), getattr(b, k)), k
    assert a.friction.to_dict() == b.friction.to_dict()
    for f in a.tree._fields:
        assert np.array_equal(getattr(a.tree, f), getattr(b.tree, f)), f


def test_shipped_files_equal_the_old_definitions(miro):
    assert SCENARIOS["paper"] == OLD_PAPER
    # ideal's plant and sensors are unchanged; it also declares its (zero) delay to the controllers
    assert dataclasses.replace(SCENARIOS["ideal"], delay_declared=False) == OLD_IDEAL
    assert SCENARIOS["ideal"].delay_declared and not SCENARIOS["paper"].delay_declared
    for old in (OLD_PAPER, OLD_IDEAL):
        new = get_scenario(old.name)
        _same_model(new.plant_model(miro), old.plant_model(miro))
        assert np.array_equal(new.u_max(miro), old.u_max(miro))


def _run(sc, miro, duration=0.15, name="cascaded"):
    return simulate(Plant(sc.plant_model(miro)), make_controller(name, miro, rate_hz=sc.rate_hz),
                    get_trajectory("periodic", miro.q_home), duration, rate_hz=sc.rate_hz, sensors=sc.sensors,
                    u_max=sc.u_max(miro))


def test_paper_file_run_is_bit_identical(miro):
    a, b = _run(OLD_PAPER, miro), _run(get_scenario("paper"), miro)
    for k in ("theta", "q", "u", "tau_m", "e_theta"):
        assert np.array_equal(a[k], b[k]), k


def test_roundtrip_and_extends(tmp_path):
    for sc in SCENARIOS.values():
        assert Scenario.from_dict(sc.to_dict()) == sc
    f = tmp_path / "heavy.toml"
    f.write_text('extends = "paper"\npayload_kg = 1.0\n[friction]\nf_c = [1.0, 1.3, 1.1]\n[sensors]\ndelay_samples = 2\n')
    s = load_scenario(f)
    assert s.name == "heavy" and s.payload_kg == 1.0 and s.J_scale == 1.1
    assert s.friction.f_c == (1.0, 1.3, 1.1) and s.friction.f_l == 1.2
    assert s.sensors.delay_samples == 2 and s.sensors.torque_noise_std == 0.01 and s.stribeck_ratio == 1.5


def test_per_joint_factors_and_torque_limit(miro):
    s = Scenario(name="x", J_scale=(1.0, 1.2, 0.9), friction=FrictionScale(f_c=(1.0, 2.0, 3.0), f_v=0.5),
                 stribeck_ratio=(1.5, 1.0, 2.0), torque_limit=(100.0, 150.0, 50.0))
    m = s.plant_model(miro)
    assert np.allclose(m.J, miro.J * [1.0, 1.2, 0.9])
    assert np.allclose(m.friction.f_c, miro.friction.f_c * [1, 2, 3])
    assert np.allclose(m.friction.f_s, m.friction.f_c * [1.5, 1.0, 2.0])
    assert np.allclose(m.friction.f_v, miro.friction.f_v * 0.5)
    assert np.array_equal(s.u_max(miro), [100.0, 150.0, 50.0])
    with pytest.raises(ScenarioError, match="J_scale: expected one number or 3 values"):
        Scenario(name="y", J_scale=(1.0, 1.0)).plant_model(miro)


def test_payload_body_point_inertia_against_pinocchio(miro):
    q = np.array([0.3, -0.7, 1.1])
    base = Scenario(name="a", payload_kg=0.8).plant_model(miro)
    same = Scenario(name="b", payload_kg=0.8, payload_body=3, payload_point=tuple(miro.tool_point)).plant_model(miro)
    for f in base.tree._fields:
        assert np.allclose(getattr(base.tree, f), getattr(same.tree, f), rtol=0, atol=1e-15), f
    Ic = np.array([[0.01, 0.001, 0.0], [0.001, 0.02, 0.0], [0.0, 0.0, 0.005]])
    wi = Scenario(name="c", payload_kg=0.8, payload_body=3, payload_point=tuple(miro.tool_point),
                  payload_inertia=tuple(map(tuple, Ic))).plant_model(miro)
    # the numba tree and Pinocchio agree on the new model
    assert np.allclose(rbd.crba(wi.tree, q), wi.M(q), atol=1e-12)
    # the rotational inertia adds J_w^T Ic J_w (angular Jacobian of body 3 in its own frame)
    d = miro.pin_model.createData()
    Jb = pin.computeJointJacobian(miro.pin_model, d, q, 3)
    assert np.allclose(wi.M(q) - base.M(q), Jb[3:].T @ Ic @ Jb[3:], atol=1e-12)
    # a payload on body 2 by joint number
    b2 = Scenario(name="d", payload_kg=1.0, payload_body=2, payload_point=(0.0, 0.0, 0.1)).plant_model(miro)
    assert np.isclose(b2.tree.mass[1], miro.tree.mass[1] + 1.0) and np.array_equal(b2.tree.mass[2], miro.tree.mass[2])
    assert np.allclose(rbd.crba(b2.tree, q), b2.M(q), atol=1e-12)
    with pytest.raises(ScenarioError, match="payload_body"):
        Scenario(name="e", payload_kg=1.0, payload_body=7).plant_model(miro)


@pytest.mark.parametrize("text, match", [
    ("payload_kg = -1.0\n", r"bad\.toml: payload_kg: must be >= 0"),
    ("J_scale = 0.0\n", r"bad\.toml: J_scale: must be > 0"),
    ("wrong = 1\n", r"bad\.toml: wrong: unknown key; valid keys here: name, description"),
    ("[friction]\nf_c = [1.0, -2.0, 1.0]\n", r"bad\.toml: friction\.f_c\[2\]: must be > 0"),
    ("[sensors]\nderivatives = \"magic\"\n", r"bad\.toml: sensors\.derivatives"),
    ("[sensors]\ndelay_samples = -1\n", r"bad\.toml: sensors\.delay_samples: must be >= 0"),
    ("payload_inertia = [[1, 2, 0], [0, 1, 0], [0, 0, 1]]\n", r"bad\.toml: payload_inertia: must be symmetric"),
    ("extends = \"nope\"\n", r"bad\.toml: extends: unknown scenario 'nope'"),
    ("payload_kg = \n", r"bad\.toml: TOML syntax error"),
])
def test_bad_scenario_files(tmp_path, text, match):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ScenarioError, match=match):
        load_scenario(f)


RUN = """robot = "miro3"
{scenario}
duration = 0.1
store_rate_hz = 0
[controller]
name = "cascaded"
[trajectory]
name = "periodic"
"""


def test_simulate_with_scenario_file_equals_python_api(tmp_path, miro, cli):
    (tmp_path / "plant.toml").write_text(
        'extends = "paper"\npayload_kg = 1.2\nJ_scale = [1.0, 1.2, 0.8]\n[friction]\nf_v = [0.7, 1.0, 1.3]\n'
        '[sensors]\ndelay_samples = 1\nseed = 7\n')
    (tmp_path / "run.toml").write_text(RUN.format(scenario='scenario = "plant.toml"'))
    (tmp_path / "inline.toml").write_text(RUN.format(scenario="").replace(
        '[controller]', '[scenario]\nextends = "paper"\npayload_kg = 1.2\nJ_scale = [1.0, 1.2, 0.8]\n'
        'friction = { f_v = [0.7, 1.0, 1.3] }\nsensors = { delay_samples = 1, seed = 7 }\n[controller]'))
    ref = Scenario(name="plant", description="", payload_kg=1.2, J_scale=(1.0, 1.2, 0.8),
                   friction=FrictionScale(f_c=1.2, f_l=1.2, f_v=(0.7, 1.0, 1.3), sigma0=1.1, sigma1=0.9),
                   stribeck_ratio=1.5, v_s=0.02,
                   sensors=SensorConfig(encoder_quantum=2 * np.pi / (2**16 * 160), torque_noise_std=0.01,
                                        torque_quantum=0.005, delay_samples=1, seed=7),
                   torque_limit=True)
    api = _run(ref, miro, duration=0.1)
    for cfg in ("run.toml", "inline.toml"):
        out = tmp_path / f"out_{cfg}"
        code, text = cli("simulate", tmp_path / cfg, "--out", out, "--no-progress")
        assert code == 0, text
        (d,) = [p for p in (out / "runs").iterdir()]
        res = RunResult.load(d)
        for k in ("theta", "q", "u", "tau", "e_theta"):
            assert np.array_equal(res[k], api[k]), (cfg, k)
        meta = json.loads((d / "meta.json").read_text())
        assert meta["scenario"]["payload_kg"] == 1.2


def test_simulate_bad_scenario_exit_2(tmp_path, cli):
    (tmp_path / "run.toml").write_text(RUN.format(scenario="scenario = { payload_kg = -2.0 }"))
    r = cli("simulate", tmp_path / "run.toml", "--no-progress")
    assert r.code == 2 and "run.toml: scenario.payload_kg: must be >= 0" in r.err and "Traceback" not in r.err
    (tmp_path / "run2.toml").write_text(RUN.format(scenario='scenario = "missing.toml"'))
    r = cli("simulate", tmp_path / "run2.toml", "--no-progress")
    assert r.code == 2 and "missing.toml: scenario file not found" in r.err
    (tmp_path / "run3.toml").write_text(RUN.format(scenario='scenario = { J_scale = [1.0, 2.0] }'))
    r = cli("simulate", tmp_path / "run3.toml", "--no-progress")
    assert r.code == 2 and "run3.toml: scenario: scenario J_scale: expected one number or 3 values" in r.err
