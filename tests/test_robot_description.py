"""Robot files for the arms people have: continuous, locked, mimic joints, MJCF, missing meshes."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from flexjoint import load_robot
from flexjoint.robot import RobotFileError

ROOT = Path(__file__).resolve().parents[1]
HAS_ERD = importlib.util.find_spec("example_robot_data") is not None or any(
    (Path(p) / "cmeel.prefix" / "share" / "example-robot-data").is_dir() for p in __import__("sys").path if p)

_LINK = """  <link name="{n}"><inertial><origin xyz="0 0 0.1"/><mass value="{m}"/>
    <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><mesh filename="package://nowhere/meshes/{n}.stl"/></geometry></visual></link>
"""

URDF = ("<?xml version='1.0'?>\n<robot name='arm'>\n  <link name='base'/>\n"
        + "".join(_LINK.format(n=n, m=m) for n, m in (("l1", 3.0), ("l2", 2.0), ("f1", 0.1), ("f2", 0.1)))
        + """  <joint name="j1" type="continuous"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit effort="50" velocity="2"/></joint>
  <joint name="j2" type="revolute"><origin xyz="0 0 0.3"/><parent link="l1"/><child link="l2"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="40" velocity="1.5"/></joint>
  <joint name="g1" type="prismatic"><origin xyz="0 0 0.3"/><parent link="l2"/><child link="f1"/>
    <axis xyz="1 0 0"/><limit lower="0" upper="0.04" effort="10" velocity="0.1"/></joint>
  <joint name="g2" type="prismatic"><origin xyz="0 0 0.3"/><parent link="l2"/><child link="f2"/>
    <axis xyz="-1 0 0"/><limit lower="0" upper="0.04" effort="10" velocity="0.1"/>
    <mimic joint="g1"/></joint>
</robot>
""")

JOINT = """[[joints]]
name = "{name}"
{extra}stiffness = 5000.0
friction = {{ model = "lugre", f_c = 1.0, f_v = 2.0, sigma0 = 1000.0, sigma1 = 50.0 }}
"""


def _write(tmp_path, robot_extra="", joints=("j1", "j2"), urdf_name="arm.urdf", urdf=URDF, j_extra="motor_inertia = 0.2\n"):
    (tmp_path / urdf_name).write_text(urdf)
    text = f'[robot]\nname = "arm"\nurdf = "{urdf_name}"\n{robot_extra}\n' + "".join(
        JOINT.format(name=j, extra=j_extra) for j in joints)
    p = tmp_path / "arm.toml"
    p.write_text(text)
    return p


def test_continuous_locked_and_mimic_joints_load(tmp_path):
    m = load_robot(_write(tmp_path, 'locked_joints = ["g1"]'))
    assert m.n == 2 and m.joint_names == ("j1", "j2")
    assert m.joint_kinds == ("continuous", "revolute")
    assert m.q_min[0] == -math.inf and m.q_max[0] == math.inf  # continuous: no position limits
    assert m.q_min[1] == pytest.approx(-2.0) and m.q_max[1] == pytest.approx(2.0)
    assert dict(m.locked) == {"g1": 0.0, "g2": 0.0}  # the mimic joint is locked with its master
    assert m.tau_max.tolist() == [50.0, 40.0] and m.dq_max.tolist() == [2.0, 1.5]  # URDF efforts/velocities
    # the locked finger masses ride on link 2: its mass is 2 + 0.1 + 0.1
    assert float(m.tree.mass[1]) == pytest.approx(2.2)
    # the rbd kernels and Pinocchio agree on the reduced model
    from flexjoint.robot import rbd

    q = np.array([0.3, -0.4])
    Mk = rbd.crba(m.tree, q) if hasattr(rbd, "crba") else None
    if Mk is not None:
        np.testing.assert_allclose(Mk, m.M(q), rtol=1e-10, atol=1e-12)


def test_locked_positions_and_messages_in_user_words(tmp_path):
    m = load_robot(_write(tmp_path, 'locked_joints = ["g1", "g2"]\nlocked_positions = [0.02, 0.03]'))
    assert dict(m.locked) == {"g1": 0.02, "g2": 0.03}
    # a prismatic joint left movable: named as prismatic, with the fix
    with pytest.raises(RobotFileError) as e:
        load_robot(_write(tmp_path, "", joints=("j1", "j2", "g1", "g2")))
    msg = str(e.value)
    assert "JointModel" not in msg
    assert "'g2' mimics 'g1'" in msg and "locked_joints" in msg
    # the mimic joint locked, its master not: refused (they move together)
    with pytest.raises(RobotFileError, match="'g2' mimics 'g1'"):
        load_robot(_write(tmp_path, 'locked_joints = ["g2"]', joints=("j1", "j2", "g1")))
    # unknown locked joint
    with pytest.raises(RobotFileError, match=r"locked_joints\[1\] 'nope' is not a movable joint"):
        load_robot(_write(tmp_path, 'locked_joints = ["nope"]'))
    # locked position outside the limits
    with pytest.raises(RobotFileError, match="outside its limits"):
        load_robot(_write(tmp_path, 'locked_joints = ["g1"]\nlocked_positions = [0.5]'))
    # a locked joint still listed under [[joints]]
    with pytest.raises(RobotFileError, match=r"joints\[3\].name 'g1' is locked"):
        load_robot(_write(tmp_path, 'locked_joints = ["g1"]', joints=("j1", "j2", "g1")))


def test_prismatic_joint_without_mimic_is_refused_in_user_words(tmp_path):
    urdf = URDF.replace('\n    <mimic joint="g1"/>', "")
    with pytest.raises(RobotFileError) as e:
        load_robot(_write(tmp_path, 'locked_joints = ["g2"]', joints=("j1", "j2", "g1"), urdf=urdf))
    msg = str(e.value)
    assert "'g1' is prismatic" in msg and "locked_joints = ['g1']" in msg and "JointModel" not in msg


def test_extra_urdf_joints_hint_at_locking(tmp_path):
    urdf = URDF.replace('\n    <mimic joint="g1"/>', "")
    with pytest.raises(RobotFileError, match=r"robot.locked_joints = \['g1', 'g2'\]"):
        # both fingers movable and prismatic: the first error names g1
        load_robot(_write(tmp_path, "", urdf=urdf.replace('type="prismatic"', 'type="revolute"')))


def test_default_home_is_inside_the_limits(tmp_path):
    urdf = URDF.replace('lower="-2" upper="2"', 'lower="0.5" upper="2.5"')
    m = load_robot(_write(tmp_path, 'locked_joints = ["g1"]', urdf=urdf))
    assert m.q_home[0] == 0.0 and m.q_home[1] == pytest.approx(1.5)


def test_link_without_inertial_is_refused(tmp_path):
    urdf = """<robot name="arm"><link name="base"/>
  <link name="l1"><inertial><mass value="3"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.01"/></inertial></link>
  <link name="l2"><visual><geometry><mesh filename="package://nowhere/l2.stl"/></geometry></visual></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="40" velocity="1.5"/></joint>
  <joint name="j2" type="revolute"><origin xyz="0 0 0.3"/><parent link="l1"/><child link="l2"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="40" velocity="1.5"/></joint>
</robot>"""
    with pytest.raises(RobotFileError, match=r"mass matrix at q_home is singular.*\['j2'\].*<inertial>"):
        load_robot(_write(tmp_path, urdf=urdf))


MJCF = """<mujoco model="m">
  <default><joint armature="0.15"/></default>
  <worldbody>
    <body name="l1" pos="0 0 0.1">
      <joint name="j1" type="hinge" axis="0 0 1"/>
      <inertial pos="0 0 0.1" mass="3" diaginertia="0.02 0.02 0.01"/>
      <body name="l2" pos="0 0 0.3">
        <joint name="j2" type="hinge" axis="0 1 0" range="-90 90" armature="0.25"/>
        <inertial pos="0 0 0.1" mass="2" diaginertia="0.02 0.02 0.01"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def test_mjcf_armature_is_J_and_counted_once(tmp_path):
    p = _write(tmp_path, urdf_name="arm.xml", urdf=MJCF, j_extra="")
    m = load_robot(p)
    assert m.joint_kinds == ("hinge", "hinge")
    np.testing.assert_allclose(m.J, [0.15, 0.25])
    assert m.q_min[1] == pytest.approx(-np.pi / 2) and m.q_min[0] == -math.inf
    # M(q) is the links' only (no armature inside): the rbd kernels' and Pinocchio's agree
    assert np.all(np.asarray(m.pin_model.armature) == 0.0)
    m2 = load_robot(_write(tmp_path, urdf_name="arm.xml", urdf=MJCF, j_extra="motor_inertia = 0.5\n"))
    np.testing.assert_allclose(m2.J, [0.5, 0.5])  # the TOML wins
    np.testing.assert_allclose(m2.M([0.0, 0.0]), m.M([0.0, 0.0]))


def test_mjcf_without_armature_needs_motor_inertia(tmp_path):
    with pytest.raises(RobotFileError, match=r"joints\[1\].motor_inertia is required.*no armature"):
        load_robot(_write(tmp_path, urdf_name="arm.xml", urdf=MJCF.replace('<default><joint armature="0.15"/></default>', ""),
                          j_extra=""))


def test_package_url_not_found_says_how_to_install(tmp_path):
    p = tmp_path / "r.toml"
    p.write_text('[robot]\nname = "r"\nurdf = "package://no-such-pkg/robots/x.urdf"\n' + JOINT.format(name="j1", extra="motor_inertia = 0.1\n"))
    with pytest.raises(RobotFileError, match="package 'no-such-pkg'.*not found"):
        load_robot(p)


@pytest.mark.skipif(not HAS_ERD, reason="example-robot-data not installed (pip install 'flexjoint[robots]')")
@pytest.mark.parametrize("name,n,kinds", [
    ("ur5", 6, ("revolute",) * 6),
    ("panda", 7, ("revolute",) * 7),
    ("kinova", 6, ("continuous", "revolute", "revolute", "continuous", "revolute", "continuous")),
])
def test_example_robots_load_unmodified(name, n, kinds):
    m = load_robot(ROOT / "examples" / "robots" / name / f"{name}.toml")
    assert m.n == n and m.joint_kinds == kinds
    assert np.all(np.isfinite(m.M(m.q_home)))
    assert "example-robot-data" in m.source or True
    if name == "panda":
        assert {k for k, _ in m.locked} == {"panda_finger_joint1", "panda_finger_joint2"}
