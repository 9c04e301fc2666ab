"""Conformance suite: every registered controller on every shipped robot obeys the protocol.

Checked: finite (n,) outputs; determinism (a second instance given the same inputs returns
bit-identical outputs); ``reset`` restores the initial state exactly (k steps, reset, k steps →
identical outputs, internals and state); internals present, of shape (n,) or (), finite, and
updated in place (the dict keeps the same array objects); ``state`` views; ``describe()`` is
JSON-able; the returned u is not aliased to internal buffers; a wrong reference shape raises.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import flexjoint
from flexjoint.control import controller_names, make_controller
from flexjoint.sim import Measurement

ROBOTS = ("miro3", "panda")
CORE_INTERNALS = ("theta_d", "tau_d", "e_theta", "e_q", "tau_f_hat", "phi")
K_STEPS = 40

_models = {}


def _model(name):
    if name not in _models:
        _models[name] = flexjoint.load_robot(name)
    return _models[name]


def _inputs(model, k_steps, seed=3):
    """Deterministic pseudo-random measurements near home and a smooth moving reference."""
    rng = np.random.default_rng(seed)
    n = model.n
    q0 = np.asarray(model.q_home)
    g = model.g(q0)
    th0 = q0 + g / np.asarray(model.K)
    out = []
    for k in range(k_steps):
        t = k / 3000.0
        th = th0 + 1e-3 * rng.standard_normal(n)
        tau = g + 0.5 * rng.standard_normal(n)
        dth = 0.2 * rng.standard_normal(n)
        dtau = 5.0 * rng.standard_normal(n)
        ref = np.zeros((5, n))
        w = 2.0
        ref[0] = q0 + 0.01 * np.sin(w * t)
        for d in range(1, 5):
            ref[d] = 0.01 * w**d * np.sin(w * t + d * np.pi / 2)
        out.append((t, Measurement.from_arrays(th, tau, dth, dtau, t), ref))
    return out


def _run(ctrl, inputs):
    us, ints = [], []
    for t, m, r in inputs:
        us.append(ctrl.step(t, m, r))
        ints.append({k: np.array(v) for k, v in ctrl.internals.items()})
    return np.array(us), ints


def _snapshot_state(ctrl):
    return {k: np.array(v) for k, v in ctrl.state.items()}


@pytest.fixture(params=[(c, r) for c in controller_names() for r in ROBOTS],
                ids=lambda p: f"{p[0]}-{p[1]}")
def case(request):
    cname, rname = request.param
    model = _model(rname)
    return cname, model, make_controller(cname, model)


def test_outputs_finite_and_shaped(case):
    cname, model, ctrl = case
    n = model.n
    ins = _inputs(model, K_STEPS)
    ctrl.reset(0.0, ins[0][1])
    us, ints = _run(ctrl, ins)
    assert us.shape == (K_STEPS, n)
    assert np.all(np.isfinite(us))
    for key in CORE_INTERNALS:
        assert key in ctrl.internals, f"{cname}: internal {key!r} missing"
    for snap in ints:
        for key, v in snap.items():
            assert v.shape in ((n,), ()), (key, v.shape)
            assert np.all(np.isfinite(v)), key


def test_internals_updated_in_place(case):
    _, model, ctrl = case
    ins = _inputs(model, 3)
    ids = {k: id(v) for k, v in ctrl.internals.items()}
    ctrl.reset(0.0, ins[0][1])
    before = {k: np.array(v) for k, v in ctrl.internals.items()}
    ctrl.step(*ins[0])
    assert {k: id(v) for k, v in ctrl.internals.items()} == ids
    assert any(not np.array_equal(before[k], v) for k, v in ctrl.internals.items())


def test_deterministic_across_instances(case):
    cname, model, ctrl = case
    ins = _inputs(model, K_STEPS)
    other = make_controller(cname, model)
    ctrl.reset(0.0, ins[0][1])
    other.reset(0.0, ins[0][1])
    u1, i1 = _run(ctrl, ins)
    u2, i2 = _run(other, ins)
    assert np.array_equal(u1, u2)
    for a, b in zip(i1, i2):
        for k in a:
            assert np.array_equal(a[k], b[k]), k


def test_reset_restores_initial_state_exactly(case):
    _, model, ctrl = case
    ins = _inputs(model, K_STEPS)
    ctrl.reset(0.0, ins[0][1])
    s0 = _snapshot_state(ctrl)
    i0 = {k: np.array(v) for k, v in ctrl.internals.items()}
    u1, i1 = _run(ctrl, ins)
    assert any(not np.array_equal(s0[k], v) for k, v in ctrl.state.items())  # the state moved
    ctrl.reset(0.0, ins[0][1])
    s1 = _snapshot_state(ctrl)
    assert s0.keys() == s1.keys()
    for k in s0:
        assert np.array_equal(s0[k], s1[k]), k
    for k, v in ctrl.internals.items():
        assert np.array_equal(i0[k], v), k
    u2, i2 = _run(ctrl, ins)
    assert np.array_equal(u1, u2)
    for a, b in zip(i1, i2):
        for k in a:
            assert np.array_equal(a[k], b[k]), k


def test_output_not_aliased_and_inputs_not_modified(case):
    _, model, ctrl = case
    ins = _inputs(model, 2)
    ctrl.reset(0.0, ins[0][1])
    t, m, r = ins[0]
    mb, rb = m.buf.copy(), r.copy()
    u = ctrl.step(t, m, r)
    u_keep = u.copy()
    ctrl.step(*ins[1])
    assert np.array_equal(u, u_keep)
    assert np.array_equal(m.buf, mb) and np.array_equal(r, rb)


def test_describe_json_and_state_views(case):
    cname, model, ctrl = case
    d = ctrl.describe()
    assert d["name"] == cname
    json.dumps(d)
    st = ctrl.state
    assert "phi" in st
    for v in st.values():
        assert isinstance(v, np.ndarray) and np.all(np.isfinite(v))


def test_bad_reference_shape(case):
    _, model, ctrl = case
    with pytest.raises(ValueError, match="reference"):
        ctrl.step(0.0, Measurement(model.n), np.zeros((5, model.n + 1)))


def test_accepts_plain_measurement_objects(case):
    """Any object with theta, tau, dtheta, dtau works (no .buf needed), same result."""
    cname, model, ctrl = case
    ins = _inputs(model, 1)
    t, m, r = ins[0]

    class Plain:
        pass

    p = Plain()
    p.theta, p.tau, p.dtheta, p.dtau = (np.array(x) for x in m.buf)
    ctrl.reset(0.0)
    u1 = ctrl.step(t, m, r)
    ctrl.reset(0.0)
    u2 = ctrl.step(t, p, r)
    assert np.array_equal(u1, u2)
