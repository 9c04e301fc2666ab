"""Ahead-of-time compiled kernels (flexjoint.compiler.aot): used when built from these sources, for exactly
the argument types they were built for, bit-identical to the JIT; anything else falls back to the JIT.

The modules are built by ``pip install`` (setup.py). In a source tree without them the tests that
need them are skipped, unless ``FLEXJOINT_REQUIRE_AOT=1`` (set by .ci/run, which installs with pip):
then a missing build fails.
"""

import os

import numpy as np
import pytest

from flexjoint.compiler import aot
from flexjoint.sim.loop import simulate
from flexjoint.sim.plant import Plant
from flexjoint.sim.scenario import get_scenario
from flexjoint.sim.sensors import sensors_measure
from flexjoint.trajectory import periodic


@pytest.fixture(scope="module")
def miro3():
    from flexjoint import load_robot

    return load_robot("miro3")


def _measure_args(n):
    """Arguments of sensors_measure with the types a run gives it: x, K, noise row, params, ring,
    state, out (K read-only, as the plant model's: numba's types include that)."""
    K = np.ones(n)
    K.flags.writeable = False
    return (np.zeros(4 * n), K, np.zeros(n), np.zeros(7), np.zeros((1, 4, n)), np.zeros((5, n)), np.zeros((4, n)))


def _require_built():
    st = aot.status()
    built = all(v.endswith("entry points") for v in st.values())
    if not built:
        if os.environ.get("FLEXJOINT_REQUIRE_AOT") == "1":
            pytest.fail(f"ahead-of-time kernels required (FLEXJOINT_REQUIRE_AOT=1) but: {st}")
        pytest.skip(f"ahead-of-time kernels not built here: {st}")


@pytest.fixture
def resolved(monkeypatch):
    """``(kernel name, AOT entry used)`` of every ``aot.resolve`` call while the test runs."""
    picked = []
    orig = aot.resolve

    def spy(d, args):
        f = orig(d, args)
        picked.append((d.py_func.__name__, f is not d))
        return f

    monkeypatch.setattr(aot, "resolve", spy)
    return picked


@pytest.mark.parametrize("name", ["pid", "cascaded", "adaptive"])
def test_paper_runs_use_the_aot_kernels_and_equal_the_python_loop(miro3, name, resolved):
    """The compiled loop of a `paper` run resolves to the AOT runner, and its run equals the
    Python loop (JIT kernels per step) to the last bit."""
    _require_built()
    from flexjoint.control import make_controller

    picked = resolved
    sc = get_scenario("paper")
    plant = Plant(sc.plant_model(miro3))
    traj = periodic(miro3.q_home, duration=0.3)
    a = simulate(plant, make_controller(name, miro3), traj, 0.3, sensors=sc.sensors, compiled=False)
    picked.clear()
    b = simulate(plant, make_controller(name, miro3), traj, 0.3, sensors=sc.sensors, compiled=True)
    runners = [aot_used for fn, aot_used in picked if fn.startswith("_run_")]
    assert runners == [True], picked
    assert b.status == "ok"
    assert set(a.signals) == set(b.signals)
    for k in a.signals:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_other_argument_types_fall_back_to_the_jit():
    _require_built()
    n = 3
    args = _measure_args(n)
    good = aot.resolve(sensors_measure, args)
    assert good is not sensors_measure  # the paper's chain was built for these types
    bad = (args[0].astype(np.float32),) + args[1:]  # float32 state: not built for it
    assert aot.resolve(sensors_measure, bad) is sensors_measure


def test_stale_modules_are_not_used(monkeypatch):
    """Built from other sources (an edited file, another numba, another CPU): ignored."""
    monkeypatch.setattr(aot, "_TABLE", None)
    monkeypatch.setattr(aot, "_STATUS", {})
    monkeypatch.setattr(aot, "source_key", lambda: "not-the-build-key")
    st = aot.status()
    assert all(v in ("not built",) or v.startswith("stale") for v in st.values()), st
    args = _measure_args(3)
    assert aot.resolve(sensors_measure, args) is sensors_measure


def test_source_key_follows_every_kernel_source_file(tmp_path, monkeypatch):
    for d in aot.KERNEL_DIRS:
        (tmp_path / d / "sub").mkdir(parents=True)
        (tmp_path / d / "a.py").write_text("x = 1\n")
    (tmp_path / "cli.py").write_text("z = 0\n")
    monkeypatch.setattr(aot, "_PKG", tmp_path)
    k0 = aot.source_key()
    assert aot.source_key() == k0
    (tmp_path / "cli.py").write_text("z = 1\n")  # not kernel code: same key
    (tmp_path / "compiler" / "aot.py").write_text("# this module\n")
    assert aot.source_key() == k0
    (tmp_path / "robot" / "a.py").write_text("x = 2\n")
    k1 = aot.source_key()
    assert k1 != k0
    (tmp_path / "sim" / "sub" / "c.py").write_text("")
    assert aot.source_key() != k1


def test_switch_off(monkeypatch):
    monkeypatch.setenv("FLEXJOINT_AOT", "0")
    args = _measure_args(3)
    assert aot.resolve(sensors_measure, args) is sensors_measure
    assert all("switched off" in v for v in aot.status().values())


def test_build_mode_records_the_calls(monkeypatch):
    monkeypatch.setattr(aot, "_RECORD", [])
    args = _measure_args(3)
    assert aot.resolve(sensors_measure, args) is sensors_measure  # runs with the JIT
    (d, types), = aot._RECORD
    assert d is sensors_measure and len(types) == 7 and str(types[0]) == "array(float64, 1d, C)"
    assert str(types[1]) == "readonly array(float64, 1d, C)"


def test_argument_key_is_numbas_type_also_when_remembered():
    """The remembered key of an argument fingerprint is numba's type of those arguments: arrays
    that differ in dtype, layout, writeability or class, ints by range, tuples by class."""
    from collections import namedtuple

    e = np.zeros(10)
    ro = e.copy()
    ro.flags.writeable = False
    Pair = namedtuple("Pair", "a b")
    cases = [(e,), (ro,), (e[::2],), (np.asfortranarray(np.zeros((3, 2))),), (np.zeros((3, 2)),),
             (e.astype(np.float32),), (5,), (2**63,), (True,), (1.0,), (np.float32(1),),
             ((e, ro),), (Pair(e, ro),), (Pair(e, e),), ("text",)]
    for args in cases + cases:  # the second pass takes the remembered keys
        assert aot._argkey(args) == repr(aot._argtypes(args)), args
    # numba cannot type it: the dispatcher (which then says so itself)
    assert aot.resolve(sensors_measure, (np.ma.zeros(3),)) is sensors_measure



@pytest.mark.parametrize("name", ["pid", "cascaded", "adaptive"])
def test_controller_step_uses_the_aot_entry_and_equals_the_jit(miro3, name, monkeypatch):
    """``Controller.step()`` from Python calls the ahead-of-time entry for the measurement and
    reference types flexjoint makes, with the JIT's result to the last bit; a reference of another
    layout (a Fortran-ordered copy) goes to the JIT (numba's dispatcher), the next one of the
    built layout to the ahead-of-time entry again."""
    _require_built()
    from flexjoint.control import make_controller
    from flexjoint.sim import Measurement

    traj = periodic(miro3.q_home, duration=1.0)
    q0 = np.asarray(miro3.q_home, float)
    rng = np.random.default_rng(3)
    meas = [Measurement.from_arrays(q0 + 1e-3 * rng.standard_normal(3), rng.standard_normal(3),
                                    0.1 * rng.standard_normal(3), rng.standard_normal(3), k / 3000) for k in range(30)]
    aot_c, jit_c = make_controller(name, miro3), make_controller(name, miro3)
    aot_c.reset(0.0)
    jit_c.reset(0.0)
    jit_c._step_fn = type(jit_c)._entry  # the JIT entry
    for k, m in enumerate(meas):
        r = traj.evaluate(k / 3000)
        np.testing.assert_array_equal(aot_c.step(k / 3000, m, r), jit_c.step(k / 3000, m, r))
    assert aot_c._step_fn is not type(aot_c)._entry
    # another layout: numba's dispatcher (the JIT entry), not the ahead-of-time entry (what it is
    # given is not run here: the JIT's compile for that layout is numba's; the step's values are
    # checked above)
    called = []
    monkeypatch.setattr(type(aot_c), "_entry", lambda *a: called.append(a[3].flags.c_contiguous))
    aot_c.step(1.0, meas[0], np.asfortranarray(traj.evaluate(0.0)[:, ::-1])[:, ::-1])
    assert called == [False]
    aot_c.step(1.0, meas[0], traj.evaluate(0.0))  # the built layout again: the resolved entry
    assert called == [False]


def test_a_number_as_torque_limit_uses_the_aot_runner(miro3, resolved):
    """``u_max`` given as one number reaches the compiled loop with the type of the per-joint
    default, so the prebuilt runner is used (no compile)."""
    _require_built()
    from flexjoint.control import make_controller

    picked = resolved
    sc = get_scenario("paper")
    plant = Plant(sc.plant_model(miro3))
    res = simulate(plant, make_controller("pid", miro3), periodic(miro3.q_home, duration=0.05), 0.05,
                   sensors=sc.sensors, u_max=200.0)
    assert res.status == "ok"
    assert [used for fn, used in picked if fn.startswith("_run_")] == [True], picked
