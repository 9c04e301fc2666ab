"""The compiled loop: ONE numba runner per controller kernel, from one template.

A controller that offers a compiled step gives a :class:`CompiledStep` (its step kernel and its
state); the simulator gives its per-sample advance kernel (log sample k, hold the command,
integrate the plant, measure sample k+1) and the factory of that kernel's scratch.
:func:`compiled_runner` binds the three into a copy of :func:`_run_template`, so that the whole
sampled-data loop runs inside numba without either side importing the other.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from .warmup import claim_compiles

__all__ = ["CompiledStep", "compiled_runner", "bound_copy"]


class CompiledStep(NamedTuple):
    """A controller's compiled step, for the fully compiled loop (optional protocol).

    ``kernel(t, meas, ref, u, state)`` is a numba ``@njit`` function: ``meas`` (4, n) rows
    θ, τ, θ̇, τ̇; ``ref`` (5, n); it writes the command into ``u`` (n,) and updates the arrays
    of the tuple ``state`` in place (the controller's whole state). ``internals`` (m, n) is a
    buffer the kernel writes every step, whose rows are named by ``names`` (``""``: not logged)
    and logged; ``scalars`` lists ``(name, row)`` of scalar internals (column 0 of that row). A
    controller's Python ``step`` must call the same kernel, so both loops give identical runs.

    ``runner`` (optional) is a runner made by :func:`compiled_runner` for this kernel; without
    it the simulator makes it (the same thing), so a controller need not give one.
    """

    kernel: object
    state: tuple
    internals: np.ndarray
    names: tuple
    scalars: tuple = ()
    runner: object = None


def _run_template(cstate, ibuf, k0, k1, t, refs, x, u, u_max, tree, J, K, fp, fkind, fric, T, n_min,
                  noise, sparams, ring, sstate, meas, log, ilog):
    """Samples k0..k1-1 of the compiled loop with the globals ``kernel``, ``advance`` and
    ``workspace`` (bound per copy by :func:`compiled_runner`)."""
    pw = workspace(J.shape[0])  # noqa: F821
    for k in range(k0, k1):
        kernel(t[k], meas, refs[k], u, cstate)  # noqa: F821
        for a in range(ibuf.shape[0]):  # a loop, not ilog[k] = ibuf: slice assignment compiles
            for b in range(ibuf.shape[1]):  # numba's shape-error formatting (~1 s cold)
                ilog[k, a, b] = ibuf[a, b]
        r = advance(k, x, u, u_max, tree, J, K, fp, fkind, fric, T, n_min, noise, sparams, ring, sstate,  # noqa: F821
                    meas, log, pw)
        if r >= 0:
            return k, r
    return k1, -1


_RUNNERS: dict = {}


def compiled_runner(kernel, advance, workspace):
    """The compiled loop (:func:`_run_template`) with ``kernel``, ``advance`` and ``workspace`` fixed.

    ``kernel`` is a controller's step kernel (:class:`CompiledStep`); ``advance(k, x, u, u_max,
    tree, J, K, fp, fkind, fric, T, n_min, noise, sparams, ring, sstate, meas, log, pw)`` the
    plant's per-sample kernel (returns -1, or the failed joint); ``workspace(n)`` makes its
    scratch ``pw`` once per call of the runner. Returns ``run(cstate, ibuf, k0, k1, t, refs, x, u,
    u_max, tree, J, K, fp, fkind, fric, T, n_min, noise, sparams, ring, sstate, meas, log, ilog)
    -> (k, failed joint or -1)``.

    numba cannot cache a function that takes a jitted function as an argument (it would compile
    the loop anew in every process), nor a closure over one (the closure's pickle holds a random
    id). So the runner is a copy of :func:`_run_template` whose globals are bound to the given
    functions and whose code object is filed under the kernel's module and name
    (``_run_<kernel name>``): numba caches it next to that module and drops the cache when that
    module's source changes. A kernel that is not a module-level function of a source file (a
    closure, a notebook cell) gets an uncached runner. One runner per (kernel, advance,
    workspace) per process (memoised).

    Parameters
    ----------
    kernel : numba dispatcher
        The controller's step kernel.
    advance : numba dispatcher
        The plant's per-sample kernel.
    workspace : numba dispatcher
        Makes ``advance``'s scratch for ``n`` joints.
    """
    key = (kernel, advance, workspace)
    run = _RUNNERS.get(key)
    if run is not None:
        return run
    fn, cacheable = bound_copy(_run_template, kernel, "_run_" + kernel.py_func.__name__.strip("_"),
                               {"kernel": kernel, "advance": advance, "workspace": workspace})
    fn.__doc__ = (f"Compiled loop of {kernel.py_func.__module__}.{kernel.py_func.__name__} "
                  "(flexjoint.compiler.runner.compiled_runner).")
    run = njit(cache=cacheable)(fn)
    if cacheable:
        claim_compiles(run)  # processes share a cold compile (compiler/warmup.py)
    _RUNNERS[key] = run
    return run


def bound_copy(template, home, name: str, bound: dict):
    """A copy of the Python function ``template`` whose globals ``bound`` are fixed, filed as
    ``name`` under the module of ``home`` (a numba dispatcher) when that can be cached there.

    numba caches a function by its file, qualified name and bytecode, so the copy caches next to
    ``home``'s module and is dropped with that module's cache when its source changes (as a
    hand-written copy there would be). Returns ``(function, cacheable)``: not cacheable when
    ``home`` is not a module-level function of a source file (a closure, a notebook cell); the
    copy then keeps the template's module.

    Parameters
    ----------
    template : function
        The Python function to copy.
    home : numba dispatcher
        A module-level compiled function of the module the copy is filed under.
    name : str
        The copy's name (and qualified name).
    bound : dict
        Globals of the copy that replace the template's.
    """
    import inspect
    import os
    import sys
    import types

    py = home.py_func
    mod = sys.modules.get(py.__module__)
    src = getattr(mod, "__file__", None)
    cacheable = (py.__closure__ is None and getattr(mod, py.__name__, None) is home and src is not None
                 and os.path.exists(src) and inspect.getfile(py) == src)
    code = template.__code__
    g = dict(template.__globals__)
    g.update(bound)
    if cacheable:
        code = code.replace(co_filename=src, co_name=name, co_qualname=name, co_firstlineno=py.__code__.co_firstlineno)
        g["__name__"] = py.__module__
    fn = types.FunctionType(code, g, name)
    fn.__qualname__ = name
    return fn, cacheable
