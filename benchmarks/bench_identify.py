"""Identification: speed and accuracy on simulated logs, and closing the loop with C2.

1. *Friction*: the ``flexjoint excite friction`` design of miro3 simulated in the ``paper``
   scenario (C2 tracking it, the scenario's sensors and noise), logged at 1 kHz as
   ``simulate --log-format identify`` writes it; all three joints identified. Prints the wall
   time (warm numba cache) and the error of every parameter against the true plant's
   (nominal Table I × the scenario's factors, Stribeck f_s = 1.5 f_c, v_s = 0.02). Baseline from
   the same run: one evaluation of the simulate-and-fit residual as a plain Python loop vs the
   numba kernel.
2. *Rigid body*: a 7-joint rigid-joint log of 20 000 samples (``identify.synthetic``: panda with
   perturbed inertials, payload, Coulomb/viscous/offset, noise, jitter, drops); wall time of the
   full identification (base + consistent + joint terms) and the held-out NRMSE per joint vs the
   URDF model's. Baseline: stacking the regressor with Pinocchio's
   ``computeJointTorqueRegressor`` per sample vs the numba ``stacked_regressor``.
3. *Closing the loop*: the ``excite rigid`` design simulated (paper scenario), the payload
   identified from it on top of the identified friction and J, then C2 on the periodic
   trajectory (40 s, RMSE over 5–40 s) with (a) the true plant parameters, (b) the identified
   robot file, (c) the nominal model — e_θ RMSE per joint and the ratio (b)/(a).

Run: ``python benchmarks/bench_identify.py [--skip-loop]`` (~2 min on 2 cores).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np


def simulate_design(model, design, out_dir, name):
    from flexjoint.experiments.runner import store_result
    from flexjoint.identify.logs import log_from_run, write_log
    from flexjoint.control import make_controller
    from flexjoint.sim import Plant, RunResult, get_scenario, simulate
    from flexjoint.trajectory import get_trajectory

    sc = get_scenario("paper")
    traj = get_trajectory(design.kind, model.q_home, **design.params)
    t0 = time.perf_counter()
    res = simulate(Plant(sc.plant_model(model)), make_controller("cascaded", model, rate_hz=sc.rate_hz), traj,
                   design.duration, rate_hz=sc.rate_hz, sensors=sc.sensors, u_max=sc.u_max(model))
    ts = time.perf_counter() - t0
    d = store_result(res, Path(out_dir) / name, store_rate_hz=1000.0, rate_hz=sc.rate_hz,
                     keep=("theta_m", "tau_m", "dtheta_m", "dtau_m"))
    p = write_log(Path(out_dir) / f"{name}.parquet", log_from_run(RunResult.load(d), model.K))
    return p, ts


def python_residual(seg, p):
    J, f_c, f_l, f_v, s0, s1, dfs, v_s = p
    z = 0.0
    out = np.empty(seg.y.size)
    for k in range(seg.y.size):
        v = seg.dtheta[k]
        h = f_c + dfs * np.exp(-(v / v_s) ** 2) + f_l * seg.tau_abs[k]
        psi = s0 * abs(v) / h
        out[k] = J * seg.ddtheta[k] + s0 * z + s1 * (v - psi * z) + f_v * v
        x = psi * seg.T
        z = z * (1 - x) + v * seg.T if x < 1e-8 else np.exp(-x) * z + (1 - np.exp(-x)) * v / psi
    return out - seg.y


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--skip-loop", action="store_true")
    args = ap.parse_args()
    from flexjoint import load_robot
    from flexjoint.identify.excite import friction_excitation, rigid_excitation
    from flexjoint.identify.friction import FrictionOptions, _prepare, _residuals, identify_friction
    from flexjoint.identify.logs import load_log
    from flexjoint.identify.rigid import RigidOptions, identify_rigid, stacked_regressor
    from flexjoint.identify.synthetic import rigid_joint_log
    from flexjoint.sim import get_scenario

    tmp = Path(tempfile.mkdtemp(prefix="bench_identify_"))
    m = load_robot("miro3")
    sc = get_scenario("paper")
    true = sc.plant_model(m)
    # ---- 1. friction
    d = friction_excitation(m)
    plog, ts = simulate_design(m, d, tmp, "friction")
    lg = load_log(plog, 3, require_motor=True)
    print(f"[friction] log: {lg.N} samples ({lg.t[-1]:.1f} s at 1 kHz), simulated in {ts:.1f} s")
    identify_friction(lg, m.J, joints=[0])  # warm the kernels
    t0 = time.perf_counter()
    res = identify_friction(lg, m.J)
    tf = time.perf_counter() - t0
    print(f"[friction] all 3 joints identified in {tf:.2f} s (target <= 30 s); command delay identified "
          f"{1e3 * res.u_delay_s:.3f} ms (zero-order hold of the 3 kHz loop: 0.167 ms)")
    tv = {"J": true.J, **{k: getattr(true.friction, k) for k in ("f_c", "f_l", "f_v", "sigma0", "sigma1", "f_s", "v_s")}}
    print("  param    " + "".join(f"{'joint ' + str(i + 1):>30s}" for i in range(3)))
    for k in ("J", "f_c", "f_l", "f_v", "sigma0", "sigma1", "f_s", "v_s"):
        cells = []
        for i, j in enumerate(res.joints):
            v, s = j.values[k], j.se[k]
            cells.append(f"{v:10.5g} ±{s:8.2g} ({100 * (v / tv[k][i] - 1):+6.2f}%)")
        print(f"  {k:8s} " + "".join(f"{c:>30s}" for c in cells))
    r0 = identify_friction(lg, m.J, FrictionOptions(u_delay=0.0))
    print("  f_l error without the delay estimate [%]: " + ", ".join(
        f"{100 * (j.values['f_l'] / tv['f_l'][i] - 1):+.2f}" for i, j in enumerate(r0.joints)))
    rj = identify_friction(lg, m.J, FrictionOptions(fit_J=False))
    print("  with the robot file's J (--fix-J), errors [%]: " + "; ".join(
        f"{k} " + ", ".join(f"{100 * (j.values[k] / tv[k][i] - 1):+.1f}" for i, j in enumerate(rj.joints))
        for k in ("f_c", "f_l", "f_v", "sigma0", "sigma1")))
    seg = _prepare([lg], 1, FrictionOptions())[0]
    p = np.array([1.6, 12.6, 0.18, 12.4, 5500, 285, 6.3, 0.02])
    t0 = time.perf_counter()
    python_residual(seg, p)
    tpy = time.perf_counter() - t0
    buf = [np.empty_like(seg.y)]
    t0 = time.perf_counter()
    for _ in range(20):
        _residuals(p, [seg], buf)
    tnb = (time.perf_counter() - t0) / 20
    print(f"[friction] one residual evaluation ({seg.y.size} samples): numba {1e3 * tnb:.2f} ms, "
          f"plain Python loop {1e3 * tpy:.0f} ms ({tpy / tnb:.0f}x)")

    # ---- 2. rigid, 7 joints, 20 000 samples
    panda = load_robot("panda")
    rlog, truth = rigid_joint_log(panda, duration=20.2 / 0.99, seed=0)
    rlog = rlog.slice(slice(0, 20000))
    identify_rigid(rlog.slice(slice(0, 2000)), panda)  # warm
    t0 = time.perf_counter()
    rr = identify_rigid(rlog, panda, RigidOptions(holdout=0.25))
    tr = time.perf_counter() - t0
    print(f"[rigid] panda, {rlog.N} samples x 7 joints: identified in {tr:.2f} s (target <= 20 s)")
    print("  held-out NRMSE identified [%]: " + ", ".join(f"{100 * x:.2f}" for x in rr.validation["nrmse_per_joint"]))
    print("  held-out NRMSE URDF       [%]: " + ", ".join(f"{100 * x:.1f}" for x in rr.validation["nominal_nrmse_per_joint"]))
    import pinocchio as pin

    q, dq, ddq = rlog.q[:2000], rlog.q[:2000] * 0 + 0.1, rlog.q[:2000] * 0 + 0.2
    tn = tp = np.inf
    data = panda.pin_model.createData()
    for _ in range(3):  # best of 3 (shared machine)
        t0 = time.perf_counter()
        stacked_regressor(panda.tree, q, dq, ddq)
        tn = min(tn, time.perf_counter() - t0)
        t0 = time.perf_counter()
        np.vstack([pin.computeJointTorqueRegressor(panda.pin_model, data, q[k], dq[k], ddq[k]).copy()
                   for k in range(2000)])
        tp = min(tp, time.perf_counter() - t0)
    print(f"[rigid] stacked regressor of 2000 samples: numba {1e3 * tn:.1f} ms, Pinocchio per-sample calls "
          f"{1e3 * tp:.1f} ms ({tp / tn:.1f}x)")
    if args.skip_loop:
        return

    # ---- 3. closing the loop
    from flexjoint.control import make_controller
    from flexjoint.identify.report import write_identified_robot
    from flexjoint.sim import Plant, simulate
    from flexjoint.trajectory import get_trajectory

    fr_tab = res.table("values")
    p1 = write_identified_robot(m, tmp / "idf", friction=fr_tab, J=fr_tab["J"])
    m1 = load_robot(p1)
    rd = rigid_excitation(m)
    rpath, _ = simulate_design(m, rd, tmp, "rigid")
    pay = identify_rigid(load_log(rpath, 3), m1, RigidOptions(mode="payload", holdout=0.3))
    print(f"[loop] payload identified: {pay.payload_kg:.4f} ± {pay.payload_se:.1g} kg (true 0.5); held-out NRMSE "
          + ", ".join(f"{100 * x:.2f} %" for x in pay.validation["nrmse_per_joint"]))
    p2 = write_identified_robot(m1, tmp / "idr", pi=pay.pi)
    ident = load_robot(p2)
    traj = get_trajectory("periodic", m.q_home)
    out = {}
    for lab, mdl in (("true plant parameters", true), ("identified.toml", ident), ("nominal (robot file)", m)):
        r = simulate(Plant(true), make_controller("cascaded", mdl, rate_hz=sc.rate_hz), traj, 40.0, rate_hz=sc.rate_hz,
                     sensors=sc.sensors, u_max=sc.u_max(true))
        out[lab] = np.rad2deg(r.rmse("e_theta", 5, 40))
        print(f"[loop] C2 periodic, paper scenario, model = {lab:22s}: e_theta RMSE [deg] "
              + ", ".join(f"{x:.3g}" for x in out[lab]))
    ratio = out["identified.toml"] / out["true plant parameters"]
    print("[loop] ratio identified / true per joint: " + ", ".join(f"{x:.3f}" for x in ratio) + " (target <= 1.2)")


if __name__ == "__main__":
    from _results import capture

    with capture("bench_identify"):
        main()
