"""Robot files: shipped robots load and match Pinocchio; bad files give clear errors."""

import re
import shutil
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import flexjoint
from flexjoint.robot import RobotFileError
from flexjoint.robot.model import DATA_DIR


def test_shipped_robots_listed():
    assert {"miro3", "panda"} <= set(flexjoint.shipped_robots())


def test_miro3_matches_spec_and_pinocchio():
    m = flexjoint.load_robot("miro3")
    assert m.n == 3 and m.joint_names == ("joint1", "joint2", "joint3")
    np.testing.assert_allclose(m.J, [0.42, 1.50, 0.70])
    np.testing.assert_allclose(m.K, [14000, 6500, 16000])
    np.testing.assert_allclose(m.friction.sigma0, [278.8535, 5033.382, 5423.556])
    q = m.q_home
    np.testing.assert_allclose(np.rad2deg(q), [0, -20, 70])
    M = m.M(q)
    np.testing.assert_allclose(np.diag(M), [0.156, 1.751, 0.590], atol=1e-3)
    assert abs(M[1, 2] - 0.782) < 1e-3
    np.testing.assert_allclose(m.g(q), [0, -3.5, -10.5], atol=0.03)
    # independent reference: Pinocchio on the URDF itself
    pm = pin.buildModelFromUrdf(str(DATA_DIR / "miro3.urdf"))
    d = pm.createData()
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(-1, 1, 3)
        dq = rng.uniform(-1, 1, 3)
        Mr = pin.crba(pm, d, q)
        Mr = np.triu(Mr) + np.triu(Mr, 1).T
        np.testing.assert_allclose(m.M(q), Mr, atol=1e-12)
        np.testing.assert_allclose(m.C(q, dq), pin.computeCoriolisMatrix(pm, d, q, dq), atol=1e-12)
        np.testing.assert_allclose(m.g(q), pin.computeGeneralizedGravity(pm, d, q), atol=1e-12)
        # C is Christoffel-consistent: Mdot - 2C skew
        h = 1e-6
        Md = (m.M(q + h * dq) - m.M(q - h * dq)) / (2 * h)
        S = Md - 2 * m.C(q, dq)
        np.testing.assert_allclose(S, -S.T, atol=1e-7)
    # tool point: arm straight up at q = 0 -> (0, 0, 0.2 + 0.4 + 0.6)
    np.testing.assert_allclose(m.tool_position(np.zeros(3)), [0, 0, 1.2], atol=1e-12)


def test_panda_loads_and_matches_pinocchio():
    m = flexjoint.load_robot("panda")
    assert m.n == 7
    pm = pin.buildModelFromUrdf(str(DATA_DIR / "panda.urdf"))
    d = pm.createData()
    q = m.q_home
    Mr = pin.crba(pm, d, q)
    Mr = np.triu(Mr) + np.triu(Mr, 1).T
    np.testing.assert_allclose(m.M(q), Mr, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(m.M(q)) > 0)
    assert np.all(m.K > 1000) and np.all(m.J > 0)


def test_immutable():
    m = flexjoint.load_robot("miro3")
    with pytest.raises(Exception):
        m.K[0] = 1.0
    with pytest.raises(Exception):
        m.n = 4


def test_payload_variant():
    m = flexjoint.load_robot("miro3")
    mp = m.with_payload(0.5)
    assert mp.payload == 0.5 and m.payload == 0.0
    # gravity torque of joint 3 grows by m g r sin at the tool point
    q = m.q_home
    dg = mp.g(q) - m.g(q)
    # tool at 0.6 m from joint 3 along its z axis; joint-3 absolute angle q2 + q3
    np.testing.assert_allclose(dg[2], -0.5 * 9.81 * 0.6 * np.sin(q[1] + q[2]), rtol=1e-9)


# --- bad files -------------------------------------------------------------------------------

def _copy(tmp_path):
    for f in ("miro3.toml", "miro3.urdf"):
        shutil.copy(DATA_DIR / f, tmp_path / f)
    return tmp_path / "miro3.toml"


def _edit(path: Path, old: str, new: str, count=1):
    s = path.read_text()
    assert old in s
    path.write_text(s.replace(old, new, count))


def _err(path):
    with pytest.raises(RobotFileError) as ei:
        flexjoint.load_robot(path)
    return str(ei.value)


def test_missing_field(tmp_path):
    p = _copy(tmp_path)
    _edit(p, "stiffness = 6500.0\n", "")
    msg = _err(p)
    assert "miro3.toml" in msg and "joints[2].stiffness" in msg and "required" in msg


def test_negative_stiffness(tmp_path):
    p = _copy(tmp_path)
    _edit(p, "stiffness = 16000.0", "stiffness = -6500")
    msg = _err(p)
    assert "miro3.toml: joints[3].stiffness must be > 0, got -6500" in msg


def test_unknown_key(tmp_path):
    p = _copy(tmp_path)
    _edit(p, "stiffness = 14000.0", "stiffness = 14000.0\nstifness = 3.0")
    msg = _err(p)
    assert "joints[1].stifness" in msg and "not a known key" in msg


def test_wrong_length(tmp_path):
    p = _copy(tmp_path)
    _edit(p, "q_home_deg = [0.0, -20.0, 70.0]", "q_home_deg = [0.0, -20.0]")
    msg = _err(p)
    assert "robot.q_home_deg must have 3 entries" in msg and "got 2" in msg
    p = _copy(tmp_path)
    _edit(p, "k_q = [5.0, 5.0, 5.0]", "k_q = [5.0]")
    assert "gains.k_q must have 3 entries" in _err(p)


def test_missing_urdf(tmp_path):
    p = _copy(tmp_path)
    (tmp_path / "miro3.urdf").unlink()
    msg = _err(p)
    assert "robot.urdf" in msg and "does not exist" in msg


def test_wrong_type_and_friction_model(tmp_path):
    p = _copy(tmp_path)
    _edit(p, "motor_inertia = 0.42", 'motor_inertia = "heavy"')
    assert "joints[1].motor_inertia" in _err(p)
    p = _copy(tmp_path)
    _edit(p, 'model = "lugre"', 'model = "dahl"')
    assert "joints[1].friction" in _err(p)


def test_joint_name_not_in_urdf(tmp_path):
    p = _copy(tmp_path)
    _edit(p, 'name = "joint2"', 'name = "elbow"')
    msg = _err(p)
    assert "joints[2].name 'elbow' is not a joint of miro3.urdf" in msg


def test_unknown_robot_name():
    with pytest.raises(RobotFileError, match="unknown robot 'nosuchbot'.*miro3"):
        flexjoint.load_robot("nosuchbot")


def test_coulomb_viscous_joint(tmp_path):
    p = _copy(tmp_path)
    _edit(p, 'friction = { model = "lugre", f_c = 2.451, f_l = 0.1263, f_v = 9.2123, sigma0 = 278.8535, sigma1 = 28.29 }',
          'friction = { model = "coulomb_viscous", f_c = 2.451, f_v = 9.2123 }')
    m = flexjoint.load_robot(p)
    assert m.friction_kind.tolist() == [1, 0, 0]


def test_numbers_are_strict(tmp_path):
    """A string or a boolean where a number is expected is refused, naming the field (lax parsing
    read "6500" as 6500 and true as 1); an integer is a number."""
    p = _copy(tmp_path)
    _edit(p, "stiffness = 14000.0", 'stiffness = "14000"')
    msg = _err(p)
    assert "joints[1].stiffness" in msg
    p = _copy(tmp_path)
    _edit(p, "stiffness = 14000.0", "stiffness = true")
    assert "joints[1].stiffness" in _err(p)
    p = _copy(tmp_path)
    _edit(p, "stiffness = 14000.0", "stiffness = 14000")
    assert flexjoint.load_robot(p).K[0] == 14000.0
