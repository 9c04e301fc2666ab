"""The rules of flexjoint.compiler.kernels's kernels (compiled without reference counting) hold.

A kernel that broke them would not give wrong numbers but a use after free or a leak, which
no numeric test sees reliably; so the rules are checked on the code itself, and the reference
counts of a run's arrays are checked after real runs of every controller.
"""

from __future__ import annotations

import ast
import gc
import inspect
import sys
import textwrap
import types

import numpy as np
import pytest
from numba import njit
from numba.core.registry import CPUDispatcher

import flexjoint
import flexjoint.control.adaptive  # noqa: F401  (registers the kernels of every controller)
import flexjoint.control.cascaded  # noqa: F401
import flexjoint.control.pid  # noqa: F401
import flexjoint.sim.loop  # noqa: F401
from flexjoint.compiler import kernels as J


def _is_inline(d) -> bool:
    return d.targetoptions.get("inline") == "always"


def _callees(d):
    """The compiled functions ``d``'s code names: globals, and attributes of global modules."""
    f = d.py_func
    g = f.__globals__
    names = set()
    stack = [f.__code__]
    while stack:
        c = stack.pop()
        names.update(c.co_names)
        stack.extend(k for k in c.co_consts if isinstance(k, types.CodeType))
    out = []
    for nm in names:
        v = g.get(nm)
        if isinstance(v, CPUDispatcher):
            out.append(v)
        elif isinstance(v, types.ModuleType):
            for nm2 in names:
                w = getattr(v, nm2, None)
                if isinstance(w, CPUDispatcher):
                    out.append(w)
    return [c for c in out if c is not d]


def _violations(roots, kernels, allocating):
    """(caller, callee) pairs where a kernel (or what is inlined into one) calls a compiled
    function that is neither a kernel, nor inlined, nor explicitly allocating."""
    kset, aset = set(map(id, kernels)), set(map(id, allocating))
    bad, seen, stack = [], set(), list(roots)
    while stack:
        d = stack.pop()
        if id(d) in seen:
            continue
        seen.add(id(d))
        for c in _callees(d):
            if id(c) in kset or id(c) in aset:
                continue
            if _is_inline(c):
                stack.append(c)  # its code becomes the kernel's: the same rules
                continue
            bad.append((d.py_func.__qualname__, c.py_func.__qualname__))
    return bad


def _returned_arguments(d):
    """Array arguments (indexed or ``.shape``-d in the body) a function returns, as in
    ``return out`` or ``return a, out[1:]``."""
    src = textwrap.dedent(inspect.getsource(d.py_func))
    fn = ast.parse(src).body[0]
    params = {a.arg for a in fn.args.args}
    arrays = set()
    for node in ast.walk(fn):
        if isinstance(node, ast.Subscript) and isinstance(node.value, ast.Name):
            arrays.add(node.value.id)
        elif isinstance(node, ast.Attribute) and node.attr == "shape" and isinstance(node.value, ast.Name):
            arrays.add(node.value.id)
    arrays &= params
    found = []
    for node in ast.walk(fn):
        if isinstance(node, ast.Return) and node.value is not None:
            vals = node.value.elts if isinstance(node.value, ast.Tuple) else [node.value]
            for v in vals:
                if isinstance(v, ast.Name) and v.id in arrays:
                    found.append(v.id)
                elif (isinstance(v, ast.Subscript) and isinstance(v.value, ast.Name) and v.value.id in arrays
                      and (isinstance(v.slice, ast.Slice) or isinstance(v.slice, ast.Tuple)
                           and any(isinstance(e, ast.Slice) for e in v.slice.elts))):
                    found.append(v.value.id)
    return found


def test_kernels_are_registered_and_compiled_without_the_runtime():
    names = {d.py_func.__qualname__ for d in J.KERNELS}
    # the per-sample chain of a run: plant, loop, sensors, ABA, jets, each controller's step
    for must in ("aba_core", "plant_step_ws", "_plant_rhs_ws", "_advance", "sensors_measure", "fused_jet",
                 "_pid_entry0", "_cascaded_entry0", "link_signals", "_adaptive_entry0", "_adaptive_signals"):
        assert must in names
    for d in J.KERNELS:
        assert d.targetoptions["_nrt"] is False, d
    for d in J.ALLOCATING:
        assert d.targetoptions["_nrt"] is True, d


def test_kernels_call_only_kernels_inlined_or_allocating_functions():
    assert _violations(J.KERNELS, J.KERNELS, J.ALLOCATING) == []


def test_the_call_rule_check_finds_a_plain_njit_callee():
    # the check must be able to fail: a kernel calling a plain @njit helper (which would be
    # compiled without the runtime the first time, and shared with every other caller)
    mod = types.ModuleType("fake_kernels")
    exec(textwrap.dedent("""
        from numba import njit
        from flexjoint.compiler.kernels import kernel
        @njit
        def helper(a):
            return a
        @njit(inline="always")
        def inl(a):
            helper(a)
        @kernel(cache=False)
        def k(a):
            inl(a)
    """), mod.__dict__)
    try:
        assert _violations([mod.k], [mod.k], []) == [("inl", "helper")]
    finally:
        J.KERNELS.remove(mod.k)


def test_no_kernel_or_allocating_function_returns_an_argument_array():
    # a kernel returning an argument would hand a caller that counts references a reference
    # it never took (use after free); an allocating one would leak it
    for d in J.KERNELS + J.ALLOCATING:
        assert _returned_arguments(d) == [], d.py_func.__qualname__
    # ... and the check sees one
    @njit
    def returns_out(a, out):
        out[0] = a[0]
        return out

    assert _returned_arguments(returns_out) == ["out"]


def _arrays_of(obj, depth=0):
    if isinstance(obj, np.ndarray):
        yield obj
    elif isinstance(obj, (tuple, list)) and depth < 4:
        for o in obj:
            yield from _arrays_of(o, depth + 1)


@pytest.mark.parametrize("name", ["pid", "cascaded", "adaptive"])
def test_runs_leave_the_reference_counts_of_their_arrays_as_they_were(name):
    from flexjoint.control import make_controller
    from flexjoint.sim import Plant, get_scenario, simulate
    from flexjoint.trajectory import periodic

    m = flexjoint.load_robot("miro3")
    sc = get_scenario("paper")
    plant = Plant(sc.plant_model(m))
    ctrl = make_controller(name, m)
    held = list(_arrays_of(plant.args())) + [ctrl._pk.buf, ctrl._pk.ints]
    kwargs = dict(rate_hz=sc.rate_hz, sensors=sc.sensors, u_max=sc.u_max(m))
    simulate(plant, ctrl, periodic(m.q_home), 0.05, **kwargs)  # first use: caches, compiles
    gc.collect()
    before = [sys.getrefcount(a) for a in held]
    r1 = simulate(plant, ctrl, periodic(m.q_home), 0.2, **kwargs)
    del r1
    gc.collect()
    after = [sys.getrefcount(a) for a in held]
    assert after == before


@pytest.mark.parametrize("robot_name", ["miro3", "panda"])
def test_work_buffer_kernels_equal_the_allocating_functions_bit_for_bit(robot_name):
    """The allocation-free kernels of the per-sample path (work carved from a buffer of exactly
    the documented size, filled with NaN first: nothing may be read before it is written) give
    the very numbers of the functions that allocate their work."""
    from flexjoint.robot import rbd

    m = flexjoint.load_robot(robot_name)
    n = m.n
    rng = np.random.default_rng(7)
    q, v = m.q_home + 0.3 * rng.standard_normal(n), rng.standard_normal(n)
    M, b = np.empty((n, n)), np.empty(n)
    wk = np.full(rbd.mass_bias_work_size(n), np.nan)
    rbd.mass_bias_ws(m.tree, q, v, M, b, wk)
    assert np.array_equal(M, rbd.crba(m.tree, q)) and np.array_equal(b, rbd.bias(m.tree, q, v))
    for K1 in (1, 3):
        qj, wj, vj, aj = (rng.standard_normal((K1, n)) for _ in range(4))
        Y = np.full((K1, n, 10 * n), np.nan)
        rbd.slotine_li_regressor_jet_ws(m.tree, qj, wj, vj, aj, Y, np.full(rbd.regressor_jet_work_size(n, K1), np.nan))
        assert np.array_equal(Y, rbd.slotine_li_regressor_jet(m.tree, qj, wj, vj, aj))
