"""The default C3 on random variations of ``paper`` that no table and no choice used.

Run:  python studies/c3_random_variations.py [--seed 7] [--runs 12] [--duration 30] [--controller adaptive]
      [--options "{...}"]

Each run draws, independently: payload U(0, 1.5) kg at the tool, the plant's J × U(0.85, 1.15)
per joint, the five friction factors (f_c, f_l, f_v, σ₀, σ₁) × U(0.7, 1.3), the torque noise
× U(0.5, 3), an undeclared delay of 0–3 samples, a new noise seed, and a periodic trajectory with
amplitudes U(5°, 30°), period U(4, 15) s and phases U(0, π) per joint. Prints each case, its
run-health status and the e_θ RMSE over 5 s..end [deg], and the number of runs that are not ``ok``.
``--options`` gives the controller options (a Python dict literal), the draws stay the same.
"""

from __future__ import annotations

import argparse
import ast
from dataclasses import replace

import numpy as np

import flexjoint
from flexjoint.control import make_controller
from flexjoint.sim import Plant, get_scenario, simulate
from flexjoint.sim.scenario import FrictionScale
from flexjoint.trajectory import periodic


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--runs", type=int, default=12)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--controller", default="adaptive")
    ap.add_argument("--options", default="{}", help="controller options (a Python dict literal)")
    a = ap.parse_args(argv)
    opts = ast.literal_eval(a.options)
    m = flexjoint.load_robot("miro3")
    P = get_scenario("paper")
    S = P.sensors
    rng = np.random.default_rng(a.seed)
    bad = 0
    E = np.zeros((a.runs, 3))
    for i in range(a.runs):
        f = rng.uniform(0.7, 1.3, 5)
        sc = replace(P, payload_kg=float(rng.uniform(0, 1.5)), J_scale=tuple(rng.uniform(0.85, 1.15, 3)),
                     friction=FrictionScale(*f),
                     sensors=replace(S, torque_noise_std=float(S.torque_noise_std * rng.uniform(0.5, 3)),
                                     delay_samples=int(rng.integers(0, 4)), seed=int(rng.integers(1000))))
        amp = np.deg2rad(rng.uniform(5, 30, 3))
        per = float(rng.uniform(4, 15))
        phi = rng.uniform(0, np.pi, 3)
        res = simulate(Plant(sc.plant_model(m)), make_controller(a.controller, m, **opts),
                       periodic(m.q_home, a=amp, period=per, phi=phi), a.duration, rate_hz=sc.rate_hz,
                       sensors=sc.sensors, u_max=sc.u_max(m))
        e = np.rad2deg(res.rmse("e_theta", 5.0, a.duration)) if res.completed else [np.nan] * 3
        E[i] = e
        bad += res.status != "ok"
        print(f"{i:2d} payload {sc.payload_kg:.2f} kg, J x{np.round(sc.J_scale, 2)}, friction x{np.round(f, 2)}, "
              f"noise x{sc.sensors.torque_noise_std / S.torque_noise_std:.1f}, delay {sc.sensors.delay_samples}, "
              f"a {np.round(np.rad2deg(amp), 0)} deg, T {per:.1f} s: {res.status:11s} e_th "
              + " ".join(f"{x:.4f}" for x in e), flush=True)
    print(f"not ok: {bad} of {a.runs}")
    if np.isfinite(E).all():
        print("e_th RMSE joints 2/3: mean " + "/".join(f"{x:.4f}" for x in E.mean(0)[1:])
              + ", max " + "/".join(f"{x:.4f}" for x in E.max(0)[1:]))


if __name__ == "__main__":
    main()
