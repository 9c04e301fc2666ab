"""Speed of ``Controller.step()`` called from Python, and a plain-Pinocchio baseline.

Run:  python benchmarks/bench_controllers.py [--n 20000] [--robots miro3 panda]

For every registered controller on miro3 and panda: median and 99th percentile of the wall time
of one ``step()`` (perf_counter_ns around the call, after a warm-up), over a stream of varying
measurements and references. Targets (task brief): cascaded ≤ 15 µs, adaptive ≤ 30 µs on miro3;
≤ 30 / 80 µs on panda.

Baseline (measured in the same run): the same cascaded law (SPEC §3) written straightforwardly
with Pinocchio calls — q̈ from ``crba`` + ``nonLinearEffects`` and a dense solve, q⃛ from
``computeRNEADerivatives``, F = M a + C(q,w) v + g from ``crba``, ``computeCoriolisMatrix``,
``computeGeneralizedGravity``, and τ̇_d, τ̈_d by the 5-point finite-difference stencil along the
Taylor curve of SPEC §3.6 (h = 2 ms; 4 extra evaluations of F). The ratio baseline / numba is
reported, and the two torques are compared (they implement the same law).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import pinocchio as pin

import flexjoint
from flexjoint.control import controller_names, make_controller
from flexjoint.sim import Measurement


class PinocchioCascaded:
    """Controller 2 with plain Pinocchio calls and finite differences (benchmark baseline)."""

    def __init__(self, model, gains, T):
        self.m = model
        self.pm = model.pin_model
        self.d = self.pm.createData()
        self.g = gains
        self.T = T
        self.K = np.asarray(model.K)
        self.J = np.asarray(model.J)
        fr = model.friction
        self.fr = fr
        self.phi = np.zeros(model.n)
        self.z = np.zeros(model.n)

    def reset(self):
        self.phi[:] = 0.0
        self.z[:] = 0.0

    def _F(self, q, w, v, a):
        M = pin.crba(self.pm, self.d, q)
        M = np.triu(M) + np.triu(M, 1).T
        C = pin.computeCoriolisMatrix(self.pm, self.d, q, w)
        gq = pin.computeGeneralizedGravity(self.pm, self.d, q)
        return M @ a + C @ v + gq

    def step(self, t, meas, r):
        g, K, lam = self.g, self.K, self.g.lam
        th, tau, dth, dtau = meas.theta, meas.tau, meas.dtheta, meas.dtau
        q = th - tau / K
        dq = dth - dtau / K
        M = pin.crba(self.pm, self.d, q)
        M = np.triu(M) + np.triu(M, 1).T
        nle = pin.nonLinearEffects(self.pm, self.d, q, dq)
        ddq = np.linalg.solve(M, tau - nle)
        dtdq, dtdv, _ = pin.computeRNEADerivatives(self.pm, self.d, q, dq, ddq)
        d3q = np.linalg.solve(M, dtau - dtdq @ dq - dtdv @ ddq)
        e = [r[0] - q, r[1] - dq, r[2] - ddq, r[3] - d3q]
        v = [r[i + 1] + lam * e[i] for i in range(4)]
        s = [e[i + 1] + lam * e[i] for i in range(3)]
        h = 2e-3
        Fs = []
        for k in (-2, -1, 0, 1, 2):
            x = k * h
            qc = q + x * dq + x * x / 2 * ddq + x**3 / 6 * d3q
            wc = dq + x * ddq + x * x / 2 * d3q
            vc = v[0] + x * v[1] + x * x / 2 * v[2]
            ac = v[1] + x * v[2] + x * x / 2 * v[3]
            Fs.append(self._F(qc, wc, vc, ac))
        F = Fs[2]
        dF = (Fs[0] - 8 * Fs[1] + 8 * Fs[3] - Fs[4]) / (12 * h)
        ddF = (-Fs[0] + 16 * Fs[1] - 30 * Fs[2] + 16 * Fs[3] - Fs[4]) / (12 * h * h)
        tau_d = F + g.k_q * s[0]
        dtau_d = dF + g.k_q * s[1]
        ddtau_d = ddF + g.k_q * s[2]
        thd, dthd, ddthd = r[0] + tau_d / K, r[1] + dtau_d / K, r[2] + ddtau_d / K
        eth = thd - th
        deth = dthd - dth
        sth = deth + lam * eth
        dvth = ddthd + lam * deth
        self.phi += self.T * sth
        fr = self.fr
        hz = fr.f_c + fr.f_l * np.abs(tau)
        psi = fr.sigma0 * np.abs(dth) / hz
        x = psi * self.T
        with np.errstate(divide="ignore", invalid="ignore"):
            ex = np.exp(-x)
            zn = np.where(x < 1e-8, self.z * (1 - x) + dth * self.T * (1 - 0.5 * x), ex * self.z + (1 - ex) * dth / psi)
        self.z = zn
        tf = fr.sigma0 * zn + fr.sigma1 * (dth - psi * zn) + fr.f_v * dth
        return (self.J * dvth + g.k_I * self.phi + g.k_P * eth + g.k_D * deth + g.k_T / K * (tau_d - tau)
                + g.k_S / K * (dtau_d - dtau) + tau_d + tf)


def _inputs(model, N, seed=0):
    rng = np.random.default_rng(seed)
    n = model.n
    q0 = np.asarray(model.q_home)
    g = model.g(q0)
    th0 = q0 + g / np.asarray(model.K)
    meas, refs = [], []
    for k in range(N):
        t = k / 3000.0
        meas.append(Measurement.from_arrays(th0 + 1e-3 * rng.standard_normal(n), g + 0.5 * rng.standard_normal(n),
                                            0.2 * rng.standard_normal(n), 5 * rng.standard_normal(n), t))
        r = np.zeros((5, n))
        for d in range(5):
            r[d] = 0.1 * 2.0**d * np.sin(2.0 * t + d * np.pi / 2)
        r[0] += q0
        refs.append(r)
    return meas, refs


def _time(step, meas, refs, warm=200):
    M = len(meas)
    for k in range(warm):
        step(k / 3000.0, meas[k % M], refs[k % M])
    ts = np.empty(M)
    pc = time.perf_counter_ns
    for k in range(M):
        m, r = meas[k], refs[k]
        t0 = pc()
        step(k / 3000.0, m, r)
        ts[k] = pc() - t0
    return np.median(ts) / 1e3, np.percentile(ts, 99) / 1e3, ts.min() / 1e3


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=20000, help="timed calls per controller")
    ap.add_argument("--robots", nargs="+", default=["miro3", "panda"])
    args = ap.parse_args(argv)
    targets = {("miro3", "cascaded"): 15, ("miro3", "adaptive"): 30, ("panda", "cascaded"): 30,
               ("panda", "adaptive"): 80}
    rows = []
    for rname in args.robots:
        model = flexjoint.load_robot(rname)
        meas, refs = _inputs(model, args.n)
        for cname in controller_names():
            c = make_controller(cname, model)
            c.reset(0.0, meas[0])
            med, p99, mn = _time(c.step, meas, refs)
            rows.append((rname, cname, med, p99, mn, targets.get((rname, cname))))
        casc = make_controller("cascaded", model)
        base = PinocchioCascaded(model, casc.gains, casc.T)
        nb = max(2000, args.n // 10)
        med_b, p99_b, mn_b = _time(base.step, meas[:nb], refs[:nb], warm=50)
        rows.append((rname, "baseline (pinocchio + FD)", med_b, p99_b, mn_b, None))
        # same law: compare the torques of one fresh step
        casc.reset(0.0)
        base.reset()
        u1 = casc.step(0.0, meas[0], refs[0])
        u2 = base.step(0.0, meas[0], refs[0])
        rel = np.max(np.abs(u1 - u2)) / np.max(np.abs(u1))
        med_c = [r[2] for r in rows if r[0] == rname and r[1] == "cascaded"][0]
        rows.append((rname, f"  ratio baseline/cascaded (medians) = {med_b / med_c:.1f}x; same law: |du|/|u| = {rel:.1e}",
                     None, None, None, None))
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = float("nan")
    print(f"load average {load:.2f} on {os.cpu_count()} CPUs (timings on a busy machine are inflated; "
          "'min' approximates the uncontended cost)")
    print(f"{'robot':8s} {'controller':28s} {'median us':>10s} {'p99 us':>10s} {'min us':>8s} {'target':>8s}")
    for rname, cname, med, p99, mn, tgt in rows:
        if med is None:
            print(f"{rname:8s} {cname}")
            continue
        flag = "" if tgt is None else (f"{tgt:>6d}  {'ok' if med <= tgt else 'SLOW'}")
        print(f"{rname:8s} {cname:28s} {med:10.2f} {p99:10.2f} {mn:8.2f} {flag:>8s}")


if __name__ == "__main__":
    from _results import capture

    with capture("bench_controllers"):
        main()
