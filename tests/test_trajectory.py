"""Tests of flexjoint.trajectory: analytic derivatives, C⁴ blends, refusals."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from flexjoint.trajectory import (
    CallableTrajectory,
    TrajectoryError,
    ViaPointSpline,
    check_c4,
    deg,
    get_trajectory,
    periodic,
    point_to_point,
    smoothstep,
    step,
)

Q3 = np.array([0.1, -0.2, 0.3])
Q7 = np.linspace(-0.5, 0.5, 7)

# 9-point central first-derivative stencil (order 8).
_W1 = np.array([1 / 280, -4 / 105, 1 / 5, -4 / 5, 0, 4 / 5, -1 / 5, 4 / 105, -1 / 280])
_OFF = np.arange(-4, 5)


def fd_derivative(traj, ts, h=1e-3):
    """d/dt of every row by an order-8 central difference, shape (N, 5, n)."""
    R = traj.evaluate_many((ts[:, None] + _OFF * h).reshape(-1)).reshape(ts.size, 9, 5, traj.n)
    return np.einsum("j,Njkn->Nkn", _W1, R) / h


def spline_example():
    times = np.array([0.0, 1.0, 2.5, 3.0, 5.0])
    points = np.array([[0, 0, 0], [0.3, -0.2, 0.1], [0.5, 0.1, -0.4], [0.4, 0.2, -0.3], [0, 0.5, 0]])
    return ViaPointSpline(times, points)


def poly_sin(t):
    """Row k = k-th derivative of (sin(w t), t⁵/10), n = 2."""
    w = 2 * np.pi / 3.0
    p = [t**5 / 10, t**4 / 2, 2 * t**3, 6 * t**2, 12 * t]
    return np.array([[math.sin(w * t + k * math.pi / 2) * w**k, p[k]] for k in range(5)])


KINDS = {
    "periodic": lambda: periodic(Q3),
    "periodic7": lambda: periodic(Q7, a=np.full(7, 0.2), c=np.full(7, -0.05), phi=np.linspace(0, 3, 7)),
    "point_to_point": lambda: point_to_point(Q3),
    "spline": spline_example,
    "callable": lambda: CallableTrajectory(poly_sin, 2, 4.0),
}


# ---------------------------------------------------------------- smoothstep
def test_smoothstep_end_conditions():
    B = smoothstep(np.array([-1.0, 0.0, 1.0, 2.0]))
    assert B.shape == (5, 4)
    np.testing.assert_array_equal(B[0], [0, 0, 1, 1])
    np.testing.assert_array_equal(B[1:], 0.0)
    # One-sided limits of the polynomial: derivatives 1..4 vanish at both ends.
    eps = 1e-4
    Bin = smoothstep(np.array([eps, 1 - eps]))
    assert np.all(np.abs(Bin[1:, 0]) < 2e4 * eps ** (5 - np.arange(1, 5)))
    assert np.all(np.abs(Bin[1:, 1]) < 2e4 * eps ** (5 - np.arange(1, 5)))
    assert abs(smoothstep(0.5)[0] - 0.5) < 1e-15  # symmetric


def test_smoothstep_derivatives_and_order():
    x = np.linspace(0.05, 0.95, 19)
    h = 1e-4
    B = smoothstep(x)
    Bp = smoothstep(x + h)
    Bm = smoothstep(x - h)
    np.testing.assert_allclose((Bp[:4] - Bm[:4]) / (2 * h), B[1:], rtol=1e-6, atol=1e-6)
    assert smoothstep(x, order=2).shape == (3, 19)
    with pytest.raises(TrajectoryError, match="order"):
        smoothstep(x, order=5)


# ---------------------------------------------------------------- derivatives
@pytest.mark.parametrize("kind", sorted(KINDS))
def test_derivatives_match_finite_differences(kind):
    traj = KINDS[kind]()
    ts = np.linspace(0.05, min(traj.duration, 12.0) - 0.05, 97)
    R = traj.evaluate_many(ts)
    D = fd_derivative(traj, ts)
    for k in range(4):
        scale = np.max(np.abs(R[:, k + 1]))
        assert scale > 0
        err = np.max(np.abs(D[:, k] - R[:, k + 1]))
        assert err < 1e-6 * scale, f"{kind}: d/dt of row {k} vs row {k + 1}: {err:.3e} / {scale:.3e}"


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_evaluate_many_equals_evaluate(kind):
    traj = KINDS[kind]()
    rng = np.random.default_rng(0)
    ts = np.concatenate([rng.uniform(-1.0, traj.duration + 1.0, 50), [0.0, 3.0, 0.5, 5.0]])
    R = traj.evaluate_many(ts)
    assert R.shape == (ts.size, 5, traj.n)
    for t, r in zip(ts, R):
        np.testing.assert_allclose(traj.evaluate(t), r, rtol=0, atol=1e-13)


def test_periodic_formula():
    traj = periodic(Q3)
    t = 7.3  # after the ramp: q = q_home + c + a sin(ωt + φ)
    w = 2 * np.pi / 10
    a, c, phi = deg(10, 25, 25), deg(0, -5, -5), np.array([0, 0, np.pi / 3])
    r = traj.evaluate(t)
    np.testing.assert_allclose(r[0], Q3 + c + a * np.sin(w * t + phi), atol=1e-15)
    np.testing.assert_allclose(r[4], a * w**4 * np.sin(w * t + phi), atol=1e-15)
    np.testing.assert_array_equal(traj.evaluate(-0.1), np.vstack([Q3, np.zeros((4, 3))]))
    d = traj.describe()
    json.dumps(d)
    assert d["kind"] == "periodic" and d["period"] == 10.0 and traj.duration == 40.0


def test_point_to_point_and_step_values():
    p = point_to_point(Q3)
    np.testing.assert_allclose(p.evaluate(3.0)[0], Q3 + deg(0, 30, 30), atol=1e-15)
    np.testing.assert_allclose(p.evaluate(1.75)[0], Q3 + 0.5 * deg(0, 30, 30), atol=1e-15)
    s = step(Q3)
    assert not s.is_c4
    np.testing.assert_array_equal(s.evaluate(3.99)[0], Q3)
    np.testing.assert_allclose(s.evaluate(4.0)[0], Q3 + [deg(2)[0], 0, 0])
    np.testing.assert_array_equal(s.evaluate_many(np.linspace(0, 5, 11))[:, 1:], 0.0)
    json.dumps(p.describe()), json.dumps(s.describe())


# ---------------------------------------------------------------- C⁴ blends
def _assert_continuous_at(traj, tb, eps=1e-7):
    left, right = traj.evaluate(tb - eps), traj.evaluate(tb + eps)
    scale = np.max(np.abs(traj.evaluate_many(np.linspace(tb - 1, tb + 1, 201))), axis=0) + 1e-12
    jump = np.abs(right - left) / scale
    assert np.all(jump < 1e-5), f"jump at t = {tb}: {jump}"
    check_c4(traj, tb - 0.3, tb + 0.3, samples=301)


@pytest.mark.parametrize(
    "kind,tb",
    [
        ("periodic", 0.0),
        ("periodic", 3.0),
        ("point_to_point", 0.5),
        ("point_to_point", 3.0),
        ("spline", 0.0),
        ("spline", 1.0),
        ("spline", 2.5),
        ("spline", 3.0),
        ("spline", 5.0),
    ],
)
def test_c4_at_blends(kind, tb):
    _assert_continuous_at(KINDS[kind](), tb)


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_check_c4_accepts_shipped(kind):
    traj = KINDS[kind]()
    check_c4(traj, -0.5, min(traj.duration, 12.0) + 0.5)


def test_check_c4_refuses_step():
    with pytest.raises(TrajectoryError, match=r"position \(derivative 0\).*t ≈ 4"):
        check_c4(step(Q3), 0.0, 5.0)


# ---------------------------------------------------------------- spline
def test_spline_interpolates_and_holds():
    s = spline_example()
    np.testing.assert_allclose(s.evaluate_many(s.times)[:, 0], s.points, atol=1e-12)
    before, after = s.evaluate(-2.0), s.evaluate(9.0)
    np.testing.assert_array_equal(before[0], s.points[0])
    np.testing.assert_array_equal(after[0], s.points[-1])
    np.testing.assert_array_equal(before[1:], 0)
    np.testing.assert_array_equal(after[1:], 0)
    assert s.duration == 5.0
    json.dumps(s.describe())
    # Two via-points reduce to the smoothstep.
    two = ViaPointSpline([1.0, 3.0], [[0.0], [2.0]])
    ts = np.linspace(1, 3, 11)
    np.testing.assert_allclose(two.evaluate_many(ts)[:, 0, 0], 2 * smoothstep((ts - 1) / 2)[0], atol=1e-12)


@pytest.mark.parametrize(
    "times,points,reason",
    [
        ([0.0], [[0.0, 1.0]], "too few via-points"),
        ([0.0, 2.0, 1.0], np.zeros((3, 2)), "strictly increasing"),
        ([0.0, 1.0, 1.0], np.zeros((3, 2)), "strictly increasing"),
        ([0.0, np.nan, 2.0], np.zeros((3, 2)), "NaN"),
        ([0.0, 1.0, 2.0], [[0, 0], [np.nan, 0], [0, 0]], "NaN"),
        ([0.0, 1.0, 2.0], np.zeros((2, 2)), "shape"),
        ([[0.0, 1.0]], np.zeros((2, 2)), "1-D"),
    ],
)
def test_spline_refusals(times, points, reason):
    with pytest.raises(TrajectoryError, match=reason):
        ViaPointSpline(times, points)


def test_spline_from_file(tmp_path):
    f = tmp_path / "via.csv"
    f.write_text("# via-points\nt, q1_deg, q2\n0, 0, 0\n\n1.0, 10, 0.1\n2.0, 20, 0.0\n")
    s = ViaPointSpline.from_file(f)
    np.testing.assert_allclose(s.points, [[0, 0], [deg(10)[0], 0.1], [deg(20)[0], 0]])
    s2 = ViaPointSpline.from_file(f, angle_unit="deg")
    np.testing.assert_allclose(s2.points[:, 1], deg(0, 0.1, 0))

    bad = tmp_path / "bad.csv"
    bad.write_text("t, q1\n0, 0\n2, 1\n1, 0\n")
    with pytest.raises(TrajectoryError, match=r"bad\.csv:4: .*not greater"):
        ViaPointSpline.from_file(bad)
    bad.write_text("t, q1\n0, 0\n1, x\n")
    with pytest.raises(TrajectoryError, match=r"bad\.csv:3: not a number"):
        ViaPointSpline.from_file(bad)
    bad.write_text("t, q1\n0, 0, 1\n")
    with pytest.raises(TrajectoryError, match=r"bad\.csv:2: expected 2 fields"):
        ViaPointSpline.from_file(bad)
    bad.write_text("time, q1\n0, 0\n")
    with pytest.raises(TrajectoryError, match=r"bad\.csv:1: the first header column"):
        ViaPointSpline.from_file(bad)
    bad.write_text("t, q1\n0, 0\n")
    with pytest.raises(TrajectoryError, match=r"bad\.csv: too few via-points"):
        ViaPointSpline.from_file(bad)
    with pytest.raises(TrajectoryError, match="missing.csv"):
        ViaPointSpline.from_file(tmp_path / "missing.csv")


# ---------------------------------------------------------------- callables
def _cube_kink(t):
    """|t − 1|³ with exact derivatives: the jerk jumps from −6 to 6 at t = 1 s."""
    x = t - 1.0
    return np.array([[abs(x) ** 3], [3 * x * abs(x)], [6 * abs(x)], [6 * np.sign(x)], [0.0]])


def test_callable_refuses_non_c4():
    with pytest.raises(TrajectoryError, match=r"not C⁴.*jerk \(derivative 3\).*t ≈ 1"):
        CallableTrajectory(_cube_kink, 1, 3.0)


def test_callable_refuses_inconsistent_rows():
    def f(t):  # velocity row missing the chain-rule factor 2
        return np.array([[math.sin(2 * t)], [math.cos(2 * t)], [-4 * math.sin(2 * t)],
                         [-8 * math.cos(2 * t)], [16 * math.sin(2 * t)]])

    with pytest.raises(TrajectoryError, match=r"row 1 \(velocity\).*not the time derivative"):
        CallableTrajectory(f, 1, 3.0)


def test_callable_refuses_bad_shape():
    with pytest.raises(TrajectoryError, match=r"expected \(5, n\)"):
        CallableTrajectory(lambda t: np.zeros((4, 2)), 2, 1.0)


def test_from_position_accuracy_and_refusal():
    w = 2 * np.pi / 2.0
    c = CallableTrajectory.from_position(lambda ts: np.sin(w * ts)[:, None], 1, 4.0, vectorized=True)
    ts = np.linspace(0, 4, 41)
    R = c.evaluate_many(ts)[:, :, 0]
    exact = np.array([w**k * np.sin(w * ts + k * np.pi / 2) for k in range(5)]).T
    for k in range(5):
        assert np.max(np.abs(R[:, k] - exact[:, k])) < 1e-6 * w**k
    # scalar (non-vectorised) function works too
    c1 = CallableTrajectory.from_position(lambda t: [math.sin(w * t)], 1, 1.0, check_samples=201)
    np.testing.assert_allclose(c1.evaluate(0.3), c.evaluate(0.3), atol=1e-12)
    # |t − 1|⁵ is C⁴ (its 5th derivative jumps): accepted; |t − 1|³ is not: refused.
    CallableTrajectory.from_position(lambda ts: np.abs(ts - 1)[:, None] ** 5, 1, 3.0, vectorized=True)
    with pytest.raises(TrajectoryError, match=r"not C⁴.*jerk \(derivative 3\)"):
        CallableTrajectory.from_position(lambda ts: np.abs(ts - 1)[:, None] ** 3, 1, 3.0, vectorized=True)


# ---------------------------------------------------------------- construction errors, registry
def test_defaults_for_any_n_follow_the_limits():
    p = periodic(Q7)  # no limits known: 15 deg on every joint, in phase, no offset
    np.testing.assert_allclose(p.a, np.deg2rad(15.0))
    assert np.all(p.c == 0) and np.all(p.phi == 0)
    q_min = Q7 - np.deg2rad([90, 10, 90, 90, 0, 90, 90])
    q_max = Q7 + np.deg2rad([90, 90, 20, 90, 90, 90, 90])
    p = get_trajectory("periodic", Q7, q_min=q_min, q_max=q_max)
    np.testing.assert_allclose(np.rad2deg(p.a), [15, 4, 8, 15, 0, 15, 15])  # 0.4 x room, at most 15
    r = p.evaluate_many(np.linspace(0, p.duration, 2001))[:, 0]
    assert np.all(r >= q_min - 1e-12) and np.all(r <= q_max + 1e-12)
    m = get_trajectory("point_to_point", Q7, q_min=q_min, q_max=q_max)
    np.testing.assert_allclose(np.rad2deg(m.delta), [20, 20, -20, 20, 20, 20, 20])  # towards the farther limit
    assert point_to_point(Q7).delta.tolist() == [np.deg2rad(20.0)] * 7
    # n = 3 keeps the paper's values whatever the limits
    np.testing.assert_allclose(get_trajectory("periodic", Q3, q_min=Q3 - 0.01, q_max=Q3 + 0.01).a, np.deg2rad([10, 25, 25]))
    from flexjoint.trajectory import trajectory_parameters

    assert trajectory_parameters("periodic") == ["a", "c", "phi", "period", "ramp", "duration"]


def test_construction_errors():
    with pytest.raises(TrajectoryError, match="length n = 3"):
        periodic(Q3, a=[0.1, 0.2])
    with pytest.raises(TrajectoryError, match="ramp"):
        periodic(Q3, ramp=0.0)
    with pytest.raises(TrajectoryError, match=r"joint must be a joint number in 1\.\.3"):
        step(Q3, joint=4)  # joints are numbered from 1
    with pytest.raises(TrajectoryError, match="joint"):
        step(Q3, joint=0)


def test_registry():
    assert get_trajectory("periodic", Q3, duration=80.0).duration == 80.0
    assert get_trajectory("point_to_point", Q3).describe()["kind"] == "point_to_point"
    assert get_trajectory("step", Q3, joint=2).joint == 2
    np.testing.assert_allclose(get_trajectory("step", Q3, joint=2).evaluate(4.5)[0] - Q3,
                               [0.0, np.deg2rad(2.0), 0.0], atol=1e-15)  # joint 2 is the second
    with pytest.raises(TrajectoryError, match="known trajectories: fourier, periodic, point_to_point, segments, step"):
        get_trajectory("circle", Q3)
    with pytest.raises(TrajectoryError, match="unknown parameter"):
        get_trajectory("step", Q3, amplitude_deg=2)


def test_immutable():
    for traj in (periodic(Q3), spline_example(), CallableTrajectory(poly_sin, 2, 4.0)):
        with pytest.raises(AttributeError):
            traj.duration = 1.0
    p = periodic(Q3)
    with pytest.raises(ValueError):
        p.a[0] = 1.0
