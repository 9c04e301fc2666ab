"""Tests of flexjoint.robot.rbd against Pinocchio and against finite differences in time."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from flexjoint.robot import rbd

TOL = 1e-10


# ----------------------------------------------------------------------------------------------
# Random robots built with Pinocchio
# ----------------------------------------------------------------------------------------------
def random_model(n: int, branched: bool, rng: np.random.Generator) -> pin.Model:
    """Random revolute tree (RX/RY/RZ/unaligned axes, random placements and inertias).

    Joints are added in depth-first order (Pinocchio's crba needs contiguous subtrees): the
    parent of a new joint is the base or an ancestor-or-self of the previously added joint.
    """
    model = pin.Model()
    kinds = ["RX", "RY", "RZ", "U"]
    last = 0
    for i in range(n):
        if branched and i > 0:
            chain = [last]
            while chain[-1] != 0:
                chain.append(model.parents[chain[-1]])
            # strict ancestor of the last joint (a new branch) or the last joint (extend)
            parent = int(chain[1 + rng.integers(len(chain) - 1)]) if rng.random() < 0.5 else last
        else:
            parent = last
        kind = kinds[i % 4] if i < 4 else kinds[rng.integers(4)]
        if kind == "U":
            ax = rng.normal(size=3)
            jm = pin.JointModelRevoluteUnaligned(ax / np.linalg.norm(ax))
        else:
            jm = getattr(pin, "JointModel" + kind)()
        R = pin.Quaternion(rng.normal(size=4)).normalized().matrix()
        placement = pin.SE3(R, rng.normal(size=3) * 0.3)
        jid = model.addJoint(parent, jm, placement, f"j{i}")
        A = rng.normal(size=(3, 3)) * 0.3
        inertia = pin.Inertia(rng.uniform(0.5, 3.0), rng.normal(size=3) * 0.2,
                              A @ A.T + 0.05 * np.eye(3))
        model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
        last = jid
    return model


URDF = """<?xml version="1.0"?>
<robot name="two">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0 0 0.1" rpy="0 0 0"/><mass value="2.0"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.006"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.05 0 0.2" rpy="0.1 0.2 0.3"/><mass value="2.5"/>
    <inertia ixx="0.0375" ixy="0.001" ixz="0" iyy="0.0375" iyz="0" izz="0.004"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="100" velocity="3"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0 0.2" rpy="0.3 0 0"/><axis xyz="0 0.6 0.8"/>
    <limit lower="-3" upper="3" effort="100" velocity="3"/></joint>
</robot>
"""


def _models():
    rng = np.random.default_rng(1234)
    out = {
        "chain3": random_model(3, False, rng),
        "tree6": random_model(6, True, rng),
        "tree7": random_model(7, True, rng),
        "urdf2": pin.buildModelFromXML(URDF),
    }
    return out


MODELS = _models()
NAMES = list(MODELS)


@pytest.fixture(params=NAMES)
def robot(request):
    model = MODELS[request.param]
    return model, model.createData(), rbd.tree_from_pinocchio(model)


def full(M):
    return np.triu(M) + np.triu(M, 1).T


def test_random_tree_is_branched():
    for name in ("tree6", "tree7"):
        parents = list(MODELS[name].parents)[1:]  # a chain has parents[i] == i
        assert any(p != i for i, p in enumerate(parents)), (name, parents)


# ----------------------------------------------------------------------------------------------
# Plain kernels vs Pinocchio
# ----------------------------------------------------------------------------------------------
def test_plain_kernels_match_pinocchio(robot):
    model, data, tree = robot
    n = model.nv
    rng = np.random.default_rng(7)
    for _ in range(5):
        q, v, a, tau = (rng.normal(size=n) * 2 for _ in range(4))
        np.testing.assert_allclose(rbd.rnea(tree, q, v, a), pin.rnea(model, data, q, v, a),
                                   rtol=0, atol=TOL)
        np.testing.assert_allclose(rbd.crba(tree, q), full(pin.crba(model, data, q)),
                                   rtol=0, atol=TOL)
        np.testing.assert_allclose(rbd.bias(tree, q, v),
                                   pin.nonLinearEffects(model, data, q, v), rtol=0, atol=TOL)
        np.testing.assert_allclose(rbd.gravity_torque(tree, q),
                                   pin.computeGeneralizedGravity(model, data, q), rtol=0, atol=TOL)
        np.testing.assert_allclose(rbd.forward_dynamics(tree, q, v, tau),
                                   pin.aba(model, data, q, v, tau), rtol=0, atol=1e-9)
        assert abs(rbd.kinetic_energy(tree, q, v)
                   - pin.computeKineticEnergy(model, data, q, v)) < TOL
        assert abs(rbd.potential_energy(tree, q)
                   - pin.computePotentialEnergy(model, data, q)) < TOL


def test_aba_matches_pinocchio(robot):
    model, data, tree = robot
    n = model.nv
    rng = np.random.default_rng(11)
    ws = rbd.fd_workspace(n)
    wsc = rbd.fd_crba_workspace(n)
    out = np.empty(n)
    outc = np.empty(n)
    for _ in range(10):
        q, v, tau = (rng.normal(size=n) * 2 for _ in range(3))
        ref = pin.aba(model, data, q, v, tau)
        np.testing.assert_allclose(rbd.aba(tree, q, v, tau), ref, rtol=0, atol=TOL)
        np.testing.assert_allclose(rbd.forward_dynamics_ws(tree, q, v, tau, out, ws), ref,
                                   rtol=0, atol=TOL)
        np.testing.assert_allclose(rbd.forward_dynamics_crba_ws(tree, q, v, tau, outc, wsc),
                                   ref, rtol=0, atol=1e-9)
        np.testing.assert_array_equal(rbd.forward_dynamics(tree, q, v, tau),
                                      rbd.aba(tree, q, v, tau))


@pytest.mark.parametrize("name", ["miro3", "panda"])
def test_aba_project_robots(name):
    fr = pytest.importorskip("flexjoint.robot")
    robot = fr.load_robot(name)
    model = robot.pin_model
    data = model.createData()
    tree = robot.tree
    n = model.nv
    rng = np.random.default_rng(12)
    for _ in range(10):
        q, v, tau = (rng.normal(size=n) * 2 for _ in range(3))
        np.testing.assert_allclose(rbd.aba(tree, q, v, tau), pin.aba(model, data, q, v, tau),
                                   rtol=0, atol=TOL)


def test_into_variants(robot):
    model, data, tree = robot
    n = model.nv
    rng = np.random.default_rng(8)
    q, v, a, w = (rng.normal(size=n) for _ in range(4))
    out = np.empty(n)
    np.testing.assert_array_equal(rbd.rnea_into(tree, q, v, a, out), rbd.rnea(tree, q, v, a))
    np.testing.assert_array_equal(rbd.bias_into(tree, q, v, out), rbd.bias(tree, q, v))
    np.testing.assert_array_equal(rbd.gravity_torque_into(tree, q, out),
                                  rbd.gravity_torque(tree, q))
    np.testing.assert_array_equal(rbd.forward_dynamics_into(tree, q, v, a, out),
                                  rbd.forward_dynamics(tree, q, v, a))
    np.testing.assert_array_equal(rbd.slotine_li_into(tree, q, w, v, a, out),
                                  rbd.slotine_li(tree, q, w, v, a))
    np.testing.assert_array_equal(rbd.link_jerk_into(tree, q, v, a, w, out),
                                  rbd.link_jerk(tree, q, v, a, w))
    M = np.full((n, n), np.nan)
    np.testing.assert_array_equal(rbd.crba_into(tree, q, M), rbd.crba(tree, q))


def test_potential_energy_gradient_is_gravity(robot):
    model, data, tree = robot
    n = model.nv
    q = np.random.default_rng(3).normal(size=n)
    h = 1e-6
    grad = np.array([(rbd.potential_energy(tree, q + h * e) - rbd.potential_energy(tree, q - h * e))
                     / (2 * h) for e in np.eye(n)])
    np.testing.assert_allclose(grad, rbd.gravity_torque(tree, q), rtol=0, atol=1e-7)


def test_slotine_li_matches_coriolis_matrix(robot):
    model, data, tree = robot
    n = model.nv
    rng = np.random.default_rng(11)
    for _ in range(5):
        q, w, v, a = (rng.normal(size=n) * 2 for _ in range(4))
        M = full(pin.crba(model, data, q))
        C = pin.computeCoriolisMatrix(model, data, q, w).copy()
        g = pin.computeGeneralizedGravity(model, data, q)
        F = M @ a + C @ v + g
        np.testing.assert_allclose(rbd.slotine_li(tree, q, w, v, a), F, rtol=0, atol=TOL)
        # polarisation identity with the plain RNEA
        pol = rbd.rnea(tree, q, 0 * v, a) + 0.25 * (rbd.rnea(tree, q, w + v, 0 * a)
                                                     - rbd.rnea(tree, q, w - v, 0 * a))
        np.testing.assert_allclose(rbd.slotine_li(tree, q, w, v, a), pol, rtol=0, atol=TOL)
    # w = v reduces to RNEA
    np.testing.assert_allclose(rbd.slotine_li(tree, q, v, v, a), rbd.rnea(tree, q, v, a),
                               rtol=0, atol=TOL)


def test_regressor_matches_pinocchio(robot):
    model, data, tree = robot
    n = model.nv
    rng = np.random.default_rng(12)
    pi = rbd.tree_params(tree)
    pi_pin = np.concatenate([model.inertias[i].toDynamicParameters()
                             for i in range(1, model.njoints)])
    np.testing.assert_allclose(pi, pi_pin, rtol=0, atol=1e-14)
    for _ in range(3):
        q, w, v, a = (rng.normal(size=n) * 2 for _ in range(4))
        Y = rbd.regressor(tree, q, v, a)
        np.testing.assert_allclose(Y, pin.computeJointTorqueRegressor(model, data, q, v, a),
                                   rtol=0, atol=TOL)
        np.testing.assert_allclose(Y @ pi, rbd.rnea(tree, q, v, a), rtol=0, atol=TOL)
        Yq = rbd.slotine_li_regressor(tree, q, w, v, a)
        Ypol = rbd.regressor(tree, q, 0 * v, a) + 0.25 * (rbd.regressor(tree, q, w + v, 0 * a)
                                                         - rbd.regressor(tree, q, w - v, 0 * a))
        np.testing.assert_allclose(Yq, Ypol, rtol=0, atol=TOL)
        np.testing.assert_allclose(Yq @ pi, rbd.slotine_li(tree, q, w, v, a), rtol=0, atol=TOL)


# ----------------------------------------------------------------------------------------------
# Tree utilities
# ----------------------------------------------------------------------------------------------
def test_params_round_trip(robot):
    _, _, tree = robot
    pi = rbd.tree_params(tree)
    tree2 = rbd.tree_from_params(tree, pi)
    np.testing.assert_allclose(tree2.mass, tree.mass, atol=1e-14)
    np.testing.assert_allclose(tree2.com, tree.com, atol=1e-13)
    np.testing.assert_allclose(tree2.Ic, tree.Ic, atol=1e-13)
    np.testing.assert_allclose(rbd.tree_params(tree2), pi, atol=1e-13)


def test_point_mass_matches_pinocchio(robot):
    model, _, tree = robot
    n = model.nv
    body, mass, point = n - 1, 0.5, np.array([0.1, -0.05, 0.6])
    m2 = model.copy()
    m2.inertias[body + 1] = m2.inertias[body + 1] + pin.Inertia(mass, point, np.zeros((3, 3)))
    t2 = rbd.tree_with_point_mass(tree, body, mass, point)
    ref = rbd.tree_from_pinocchio(m2)
    np.testing.assert_allclose(t2.mass, ref.mass, atol=1e-14)
    np.testing.assert_allclose(t2.com, ref.com, atol=1e-14)
    np.testing.assert_allclose(t2.Ic, ref.Ic, atol=1e-13)
    assert tree.mass[body] == model.inertias[body + 1].mass  # original untouched
    d2 = m2.createData()
    q, v, a = (np.random.default_rng(5).normal(size=n) for _ in range(3))
    np.testing.assert_allclose(rbd.rnea(t2, q, v, a), pin.rnea(m2, d2, q, v, a), atol=TOL)
    with pytest.raises(ValueError):
        rbd.tree_with_point_mass(tree, n, 1.0, point)


def test_unsupported_joint_raises():
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelRX(), pin.SE3.Identity(), "ok")
    model.addJoint(j, pin.JointModelPZ(), pin.SE3.Identity(), "slider")
    with pytest.raises(ValueError, match="slider.*is prismatic"):
        rbd.tree_from_pinocchio(model)
    model = pin.Model()
    model.addJoint(0, pin.JointModelRUBX(), pin.SE3.Identity(), "wheel")
    with pytest.raises(ValueError, match="wheel"):
        rbd.tree_from_pinocchio(model)


# ----------------------------------------------------------------------------------------------
# Jets vs finite differences in time
# ----------------------------------------------------------------------------------------------
class Curve:
    """x(t) = c0 + c1 t + c2 t² + A sin(ω t + φ) per joint, with exact Taylor coefficients."""

    def __init__(self, n, rng, scale=1.0):
        self.c = rng.normal(size=(3, n)) * scale
        self.A = rng.normal(size=n) * scale
        self.w = rng.uniform(0.5, 2.0, size=n)
        self.phi = rng.uniform(0, 2 * np.pi, size=n)

    def __call__(self, t):
        return (self.c[0] + self.c[1] * t + self.c[2] * t * t
                + self.A * np.sin(self.w * t + self.phi))

    def deriv(self, t, k):
        d = self.A * self.w ** k * np.sin(self.w * t + self.phi + k * np.pi / 2)
        if k == 0:
            d = d + self.c[0] + self.c[1] * t + self.c[2] * t * t
        elif k == 1:
            d = d + self.c[1] + 2 * self.c[2] * t
        elif k == 2:
            d = d + 2 * self.c[2]
        return d

    def jet(self, t, K):
        return np.ascontiguousarray(
            np.array([self.deriv(t, k) / math.factorial(k) for k in range(K + 1)]))


def fd_derivatives(f, t0, kmax=3, h=0.04, m=6):
    """Derivatives 0..kmax of f at t0 by a degree-2m polynomial fit on 2m+1 points."""
    js = np.arange(-m, m + 1)
    vals = np.array([np.asarray(f(t0 + h * j), dtype=float) for j in js])
    V = np.vander(js.astype(float), 2 * m + 1, increasing=True)
    coef = np.linalg.solve(V, vals.reshape(len(js), -1))
    return [coef[k].reshape(vals.shape[1:]) * math.factorial(k) / h ** k
            for k in range(kmax + 1)]


def rel_err(x, ref):
    return np.linalg.norm(x - ref) / max(np.linalg.norm(ref), 1e-12)


def check_jet(jet, f, t0, K):
    ders = fd_derivatives(f, t0, kmax=K)
    for k in range(K + 1):
        assert rel_err(math.factorial(k) * jet[k], ders[k]) < 1e-6, (k, rel_err(
            math.factorial(k) * jet[k], ders[k]))


@pytest.mark.parametrize("K", [0, 1, 2, 3])
def test_rnea_jet_vs_fd(robot, K):
    model, _, tree = robot
    n = model.nv
    rng = np.random.default_rng(20 + K)
    qc, vc, ac = Curve(n, rng), Curve(n, rng), Curve(n, rng)
    t0 = 0.3
    jet = rbd.rnea_jet(tree, qc.jet(t0, K), vc.jet(t0, K), ac.jet(t0, K))
    assert jet.shape == (K + 1, n)
    np.testing.assert_allclose(jet[0], rbd.rnea(tree, qc(t0), vc(t0), ac(t0)), atol=TOL)
    check_jet(jet, lambda t: rbd.rnea(tree, qc(t), vc(t), ac(t)), t0, K)


@pytest.mark.parametrize("K", [1, 2, 3])
def test_slotine_li_jet_vs_fd(robot, K):
    model, _, tree = robot
    n = model.nv
    rng = np.random.default_rng(30 + K)
    qc, wc, vc, ac = (Curve(n, rng) for _ in range(4))
    t0 = -0.2
    jet = rbd.slotine_li_jet(tree, qc.jet(t0, K), wc.jet(t0, K), vc.jet(t0, K), ac.jet(t0, K))
    np.testing.assert_allclose(jet[0], rbd.slotine_li(tree, qc(t0), wc(t0), vc(t0), ac(t0)),
                               atol=TOL)
    check_jet(jet, lambda t: rbd.slotine_li(tree, qc(t), wc(t), vc(t), ac(t)), t0, K)


def test_slotine_li_jet_gravity_once(robot):
    """With zero velocity and acceleration jets the Slotine–Li jet is the gravity jet."""
    model, _, tree = robot
    n = model.nv
    rng = np.random.default_rng(40)
    qc = Curve(n, rng)
    t0, K = 0.1, 2
    z = np.zeros((K + 1, n))
    jet = rbd.slotine_li_jet(tree, qc.jet(t0, K), z, z, z)
    check_jet(jet, lambda t: rbd.gravity_torque(tree, qc(t)), t0, K)
    np.testing.assert_allclose(jet, rbd.rnea_jet(tree, qc.jet(t0, K), z, z), atol=TOL)


def test_link_jerk_vs_fd_of_forward_dynamics(robot):
    """Along q(t) with τ(t) = RNEA(q, q̇, q̈): FD(q, q̇, τ) = q̈, d/dt FD = link_jerk = q⃛."""
    model, _, tree = robot
    n = model.nv
    rng = np.random.default_rng(50)
    qc = Curve(n, rng)
    t0 = 0.4

    def tau(t):
        return rbd.rnea(tree, qc(t), qc.deriv(t, 1), qc.deriv(t, 2))

    dtau = fd_derivatives(tau, t0, kmax=1)[1]
    d3q = rbd.link_jerk(tree, qc(t0), qc.deriv(t0, 1), qc.deriv(t0, 2), dtau)
    fd = fd_derivatives(lambda t: rbd.forward_dynamics(tree, qc(t), qc.deriv(t, 1), tau(t)),
                        t0, kmax=1)[1]
    assert rel_err(d3q, fd) < 1e-6
    assert rel_err(d3q, qc.deriv(t0, 3)) < 1e-6


@pytest.mark.parametrize("K", [1, 2, 3])
def test_regressor_jet_vs_fd(robot, K):
    model, _, tree = robot
    n = model.nv
    rng = np.random.default_rng(60 + K)
    qc, wc, vc, ac = (Curve(n, rng) for _ in range(4))
    t0 = 0.7
    Yj = rbd.slotine_li_regressor_jet(tree, qc.jet(t0, K), wc.jet(t0, K), vc.jet(t0, K),
                                      ac.jet(t0, K))
    assert Yj.shape == (K + 1, n, 10 * n)
    np.testing.assert_allclose(
        Yj[0], rbd.slotine_li_regressor(tree, qc(t0), wc(t0), vc(t0), ac(t0)), atol=TOL)
    Fj = rbd.slotine_li_jet(tree, qc.jet(t0, K), wc.jet(t0, K), vc.jet(t0, K), ac.jet(t0, K))
    np.testing.assert_allclose(Yj @ rbd.tree_params(tree), Fj, atol=1e-9)
    check_jet(Yj, lambda t: rbd.slotine_li_regressor(tree, qc(t), wc(t), vc(t), ac(t)), t0, K)


def test_jets_accept_independent_curves(robot):
    """v need not be dq/dt: order-1 coefficient must include the q-dependence only via qj."""
    model, _, tree = robot
    n = model.nv
    rng = np.random.default_rng(70)
    q, v, a = (rng.normal(size=n) for _ in range(3))
    qj = np.array([q, np.zeros(n)])
    vj = np.array([v, np.zeros(n)])
    aj = np.array([a, np.ones(n)])
    jet = rbd.rnea_jet(tree, qj, vj, aj)
    # only a moves: dτ/dt = M · 1
    np.testing.assert_allclose(jet[1], rbd.crba(tree, q) @ np.ones(n), atol=TOL)


# ----------------------------------------------------------------------------------------------
# Project robots (if the robot loader exists)
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["miro3", "panda"])
def test_project_robots(name):
    import flexjoint.robot as fr

    load_robot = getattr(fr, "load_robot", None)
    if load_robot is None:
        import flexjoint

        load_robot = getattr(flexjoint, "load_robot", None)
    if load_robot is None:
        pytest.skip("flexjoint.load_robot not available yet")
    try:
        robot = load_robot(name)
    except Exception as exc:  # robot files are another engineer's work in progress
        pytest.skip(f"load_robot({name!r}) failed: {exc}")
    model = robot.pin_model
    data = model.createData()
    tree = robot.tree
    n = model.nv
    rng = np.random.default_rng(80)
    q, v, a, w = (rng.normal(size=n) for _ in range(4))
    np.testing.assert_allclose(rbd.rnea(tree, q, v, a), pin.rnea(model, data, q, v, a),
                               atol=TOL)
    np.testing.assert_allclose(rbd.crba(tree, q), full(pin.crba(model, data, q)), atol=TOL)
    C = pin.computeCoriolisMatrix(model, data, q, w).copy()
    F = full(pin.crba(model, data, q)) @ a + C @ v + pin.computeGeneralizedGravity(model, data, q)
    np.testing.assert_allclose(rbd.slotine_li(tree, q, w, v, a), F, atol=TOL)
    np.testing.assert_allclose(rbd.regressor(tree, q, v, a),
                               pin.computeJointTorqueRegressor(model, data, q, v, a), atol=TOL)
