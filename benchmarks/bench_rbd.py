"""Per-call time of the flexjoint.robot.rbd kernels vs Pinocchio (n = 3 and n = 7).

Run: ``python benchmarks/bench_rbd.py [--quick]``.

Columns (median over repeats of batches, after warm-up, µs per call):
  py    the numba kernel called from Python (includes dispatch/unboxing of the Tree)
  njit  the kernel called inside an njit loop (the hot-path cost in the simulator/controllers)
  pin   the Pinocchio Python call of the same quantity (see the "pinocchio reference" column)
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
import pinocchio as pin
from numba import njit

from flexjoint.robot import rbd


# ----------------------------------------------------------------------------------------------
def chain_model(n: int, seed: int) -> pin.Model:
    """Random revolute chain with RX/RY/RZ/unaligned axes (a stand-in for miro3 / panda)."""
    rng = np.random.default_rng(seed)
    model = pin.Model()
    parent = 0
    kinds = ["RZ", "RY", "RY", "RX", "U", "RY", "RZ"]
    for i in range(n):
        kind = kinds[i % len(kinds)]
        if kind == "U":
            ax = rng.normal(size=3)
            jm = pin.JointModelRevoluteUnaligned(ax / np.linalg.norm(ax))
        else:
            jm = getattr(pin, "JointModel" + kind)()
        R = pin.Quaternion(rng.normal(size=4)).normalized().matrix()
        parent = model.addJoint(parent, jm, pin.SE3(R, rng.normal(size=3) * 0.2), f"j{i}")
        A = rng.normal(size=(3, 3)) * 0.2
        model.appendBodyToJoint(parent, pin.Inertia(rng.uniform(0.5, 3), rng.normal(size=3) * 0.1,
                                                    A @ A.T + 0.02 * np.eye(3)),
                                pin.SE3.Identity())
    return model


def robot_models():
    """(label, pinocchio model) for n = 3 and n = 7: project robots if available, else random."""
    out = []
    try:
        from flexjoint.robot import load_robot  # type: ignore[attr-defined]

        for name in ("miro3", "panda"):
            out.append((name, load_robot(name).pin_model))
    except Exception:  # noqa: BLE001 - the loader is optional here
        out = [("chain3", chain_model(3, 1)), ("chain7", chain_model(7, 2))]
    return out


# ----------------------------------------------------------------------------------------------
# njit loops: call the kernel N times and accumulate one output entry (keeps it alive)
# ----------------------------------------------------------------------------------------------
@njit
def loop1(f, tree, x1, N):
    s = 0.0
    for _ in range(N):
        s += np.ravel(np.asarray(f(tree, x1)))[0]
    return s


@njit
def loop2(f, tree, x1, x2, N):
    s = 0.0
    for _ in range(N):
        s += np.ravel(np.asarray(f(tree, x1, x2)))[0]
    return s


@njit
def loop3(f, tree, x1, x2, x3, N):
    s = 0.0
    for _ in range(N):
        s += np.ravel(np.asarray(f(tree, x1, x2, x3)))[0]
    return s


@njit
def loop4(f, tree, x1, x2, x3, x4, N):
    s = 0.0
    for _ in range(N):
        s += np.ravel(np.asarray(f(tree, x1, x2, x3, x4)))[0]
    return s


@njit
def loop5(f, tree, x1, x2, x3, x4, x5, N):
    s = 0.0
    for _ in range(N):
        r = f(tree, x1, x2, x3, x4, x5)
        s += r.ravel()[0]
    return s


LOOPS = {1: loop1, 2: loop2, 3: loop3, 4: loop4, 5: loop5}


def time_call(fn, n_inner, repeats):
    """Median µs per call of fn() (fn runs n_inner calls itself when n_inner is given)."""
    fn()
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append((time.perf_counter() - t0) / n_inner)
    return 1e6 * float(np.median(ts))


def py_batch(f, args, N):
    def run():
        for _ in range(N):
            f(*args)
    return run


def bench_robot(label, model, quick):
    data = model.createData()
    tree = rbd.tree_from_pinocchio(model)
    n = model.nv
    rng = np.random.default_rng(0)
    q, w, v, a, dtau = (np.ascontiguousarray(rng.normal(size=n)) for _ in range(5))
    K = 2
    qj, wj, vj, aj = (np.ascontiguousarray(rng.normal(size=(K + 1, n))) for _ in range(4))
    z = np.zeros(n)
    out1 = np.empty(n)
    outM = np.empty((n, n))
    outJ = np.empty((K + 1, n))
    outYJ = np.empty((K + 1, n, 10 * n))

    def pin_slotine():
        # polarisation with 3 RNEA calls (SPEC §3.5)
        return pin.rnea(model, data, q, z, a) + 0.25 * (
            pin.rnea(model, data, q, w + v, z) - pin.rnea(model, data, q, w - v, z))

    def pin_slotine_reg():
        return pin.computeJointTorqueRegressor(model, data, q, z, a) + 0.25 * (
            pin.computeJointTorqueRegressor(model, data, q, w + v, z)
            - pin.computeJointTorqueRegressor(model, data, q, w - v, z))

    h = 2e-3

    def pin_stencil(F):
        # F, F', F'' by a 5-point stencil in time along the Taylor curve (SPEC §3.6)
        def run():
            vals = []
            for j in (-2, -1, 0, 1, 2):
                t = j * h
                qq = qj[0] + t * qj[1] + t * t * qj[2]
                ww = wj[0] + t * wj[1] + t * t * wj[2]
                vv = vj[0] + t * vj[1] + t * t * vj[2]
                aa = aj[0] + t * aj[1] + t * t * aj[2]
                vals.append(F(qq, ww, vv, aa))
            return vals
        return run

    def pin_F(qq, ww, vv, aa):
        return pin.rnea(model, data, qq, z, aa) + 0.25 * (
            pin.rnea(model, data, qq, ww + vv, z) - pin.rnea(model, data, qq, ww - vv, z))

    def pin_Y(qq, ww, vv, aa):
        return pin.computeJointTorqueRegressor(model, data, qq, z, aa) + 0.25 * (
            pin.computeJointTorqueRegressor(model, data, qq, ww + vv, z)
            - pin.computeJointTorqueRegressor(model, data, qq, ww - vv, z))

    def pin_link_jerk():
        pin.computeRNEADerivatives(model, data, q, v, a)
        rhs = dtau - data.dtau_dq @ v - data.dtau_dv @ a
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        return np.linalg.solve(M, rhs)

    cases = [
        # name, kernel, args, pinocchio label, pinocchio callable
        ("rnea", rbd.rnea, (q, v, a), "rnea", lambda: pin.rnea(model, data, q, v, a)),
        ("rnea_into", rbd.rnea_into, (q, v, a, out1), "rnea", None),
        ("crba", rbd.crba, (q,), "crba", lambda: pin.crba(model, data, q)),
        ("crba_into", rbd.crba_into, (q, outM), "crba", None),
        ("bias", rbd.bias, (q, v), "nonLinearEffects",
         lambda: pin.nonLinearEffects(model, data, q, v)),
        ("gravity_torque", rbd.gravity_torque, (q,), "computeGeneralizedGravity",
         lambda: pin.computeGeneralizedGravity(model, data, q)),
        ("forward_dynamics", rbd.forward_dynamics, (q, v, a), "aba",
         lambda: pin.aba(model, data, q, v, a)),
        ("forward_dynamics_into", rbd.forward_dynamics_into, (q, v, a, out1), "aba", None),
        ("forward_dynamics_ws (ABA)", rbd.forward_dynamics_ws,
         (q, v, a, out1, rbd.fd_workspace(n)), "aba", None),
        ("fd_crba_ws (previous)", rbd.forward_dynamics_crba_ws,
         (q, v, a, out1, rbd.fd_crba_workspace(n)), "aba", None),
        ("kinetic_energy", rbd.kinetic_energy, (q, v), "computeKineticEnergy",
         lambda: pin.computeKineticEnergy(model, data, q, v)),
        ("potential_energy", rbd.potential_energy, (q,), "computePotentialEnergy",
         lambda: pin.computePotentialEnergy(model, data, q)),
        ("slotine_li", rbd.slotine_li, (q, w, v, a), "3 x rnea (polarisation)", pin_slotine),
        ("link_jerk", rbd.link_jerk, (q, v, a, dtau), "RNEADerivatives+crba+solve",
         pin_link_jerk),
        ("rnea_jet K=2", rbd.rnea_jet, (qj, vj, aj), "-", None),
        ("slotine_li_jet K=2", rbd.slotine_li_jet, (qj, wj, vj, aj),
         "5-pt stencil x 3 rnea", pin_stencil(pin_F)),
        ("slotine_li_jet_into K=2", rbd.slotine_li_jet_into, (qj, wj, vj, aj, outJ),
         "", None),
        ("regressor", rbd.regressor, (q, v, a), "computeJointTorqueRegressor",
         lambda: pin.computeJointTorqueRegressor(model, data, q, v, a)),
        ("slotine_li_regressor", rbd.slotine_li_regressor, (q, w, v, a),
         "3 x JointTorqueRegressor", pin_slotine_reg),
        ("sl_regressor_jet K=2", rbd.slotine_li_regressor_jet, (qj, wj, vj, aj),
         "5-pt stencil x 3 regressor", pin_stencil(pin_Y)),
        ("sl_regressor_jet_into K=2", rbd.slotine_li_regressor_jet_into,
         (qj, wj, vj, aj, outYJ), "", None),
    ]
    N = 200 if quick else 2000
    reps = 5 if quick else 15
    rows = []
    for name, f, args, plabel, pfn in cases:
        t_py = time_call(py_batch(f, (tree,) + args, N), N, reps)
        loop = LOOPS[len(args)]
        t_nj = time_call(lambda: loop(f, tree, *args, N * 5), N * 5, reps)
        t_pin = time_call(py_batch(pfn, (), N), N, reps) if pfn is not None else math.nan
        rows.append((name, t_py, t_nj, t_pin, plabel))
    print(f"\n{label}: n = {n}   (µs per call, median of {reps} batches)")
    print(f"{'kernel':28s} {'py':>8s} {'njit':>8s} {'pin':>8s}  pinocchio reference")
    for name, t_py, t_nj, t_pin, plabel in rows:
        ptxt = f"{t_pin:8.2f}" if not math.isnan(t_pin) else f"{'':8s}"
        print(f"{name:28s} {t_py:8.2f} {t_nj:8.2f} {ptxt}  {plabel}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer calls (smoke run)")
    args = ap.parse_args()
    for label, model in robot_models():
        bench_robot(label, model, args.quick)


if __name__ == "__main__":
    from _results import capture

    with capture("bench_rbd"):
        main()
