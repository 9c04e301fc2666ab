"""The one compiled-loop runner (flexjoint.compiler.runner.compiled_runner) and the cold-start rules."""

import numpy as np
from numba import njit
from numba.core.caching import FunctionCache

from flexjoint.control import adaptive, adaptive_law, cascaded, pid, simple
from flexjoint.robot import load_robot
from flexjoint.sim import Plant, simulate
from flexjoint.compiler.runner import CompiledStep, compiled_runner
from flexjoint.sim.loop import runner_for
from flexjoint.trajectory import periodic


def test_shipped_runners_are_cached_under_their_kernel_module():
    """Each controller's runner is the one template, filed under the kernel's module (so numba
    caches it there and drops the cache when that module changes)."""
    for mod, kernel in ((cascaded, cascaded._cascaded_compiled), (pid, pid._pid_compiled),
                        (adaptive_law, adaptive._adaptive_compiled), (simple, simple._pd_kernel)):
        run = runner_for(kernel)
        assert run is runner_for(kernel)  # one runner per kernel
        code = run.py_func.__code__
        assert code.co_filename == mod.__file__
        assert run.py_func.__qualname__.startswith("_run_")
        assert isinstance(run._cache, FunctionCache)  # cache=True took (with compile claims: a subclass)
        assert code.co_code == compiled_runner.__globals__["_run_template"].__code__.co_code


def _closure_pd(k_P, k_D):
    @njit
    def kernel(t, meas, ref, u, state):
        p, ibuf = state  # rows: g0, theta0, q0
        for i in range(u.shape[0]):
            th_d = p[1, i] + ref[0, i] - p[2, i]
            u[i] = p[0, i] + k_P * (th_d - meas[0, i]) + k_D * (ref[1, i] - meas[2, i])
            ibuf[0, i] = th_d

    return kernel


class _ClosurePD:
    """A user controller whose kernel is a closure: its runner cannot be cached (uncached copy)."""

    def __init__(self, model):
        g0 = model.g(model.q_home)
        self._p = np.ascontiguousarray(np.stack([g0, model.q_home + g0 / model.K, model.q_home]))
        self._ibuf = np.zeros((1, model.n))
        self.internals = {"theta_d": self._ibuf[0]}
        self._u = np.zeros(model.n)
        self._kernel = _closure_pd(800.0, 40.0)

    def reset(self, t0, measurement):
        pass

    def step(self, t, measurement, reference):
        self._kernel(t, measurement.buf, reference, self._u, (self._p, self._ibuf))
        return self._u

    def compiled(self):
        return CompiledStep(self._kernel, (self._p, self._ibuf), self._ibuf, ("theta_d",))


def test_closure_kernel_gets_an_uncached_runner_with_the_python_loop_result():
    m = load_robot("miro3")
    c = _ClosurePD(m)
    run = runner_for(c._kernel)
    assert type(run._cache).__name__ == "NullCache"
    traj = periodic(m.q_home, a=np.deg2rad([5.0, 5.0, 5.0]), c=np.zeros(3), phi=np.zeros(3), duration=0.05)
    a = simulate(Plant(m), c, traj, compiled=True)
    b = simulate(Plant(m), _ClosurePD(m), traj, compiled=False)
    assert a.ok and b.ok
    for k in ("q", "u", "theta_d"):
        np.testing.assert_array_equal(a.signals[k], b.signals[k])


def test_shared_kernels_compile_once_for_constant_flags():
    """A literal True/False argument makes numba compile a shared kernel once per constant: the
    callers route such flags through runtime values (rbd._nl, base.runtime_flag), except the jet
    kernel's sym, specialised on purpose (RNEA / Slotine-Li)."""
    from flexjoint.control.kernels import runtime_flag
    from flexjoint.robot.rbd import fused_jet
    from flexjoint.robot import rbd

    @njit
    def both(tree, q, out, wk):  # not cached: compiling it resolves the callees' signatures
        fused_jet(tree, q, q, q, q, False, out, wk)
        fused_jet(tree, q, q, q, q, True, out, wk)
        rbd.rnea_jet_into(tree, q, q, q, out)
        rbd.slotine_li_jet_into(tree, q, q, q, q, out)
        return runtime_flag(True), runtime_flag(False)

    m = load_robot("miro3")
    n = m.n
    # (a call from Python, as in test_controllers, compiles a plain `bool` one earlier in the process)
    before = {str(sig[5]) for sig in fused_jet.signatures}
    both(m.tree, np.zeros((3, n)), np.zeros((3, n)), np.zeros(rbd.fused_jet_work_size(n)))
    after = {str(sig[5]) for sig in fused_jet.signatures}
    # the jet kernel from jitted callers: exactly its two deliberate specialisations (RNEA, Slotine-Li)
    literal = {"Literal[bool](False)", "Literal[bool](True)"}
    assert literal <= after and after - before <= literal, (before, after)
