"""Delay compensation (control/delay.py) on the ``paper`` scenario with 0–4 samples of delay.

Run:  python studies/delay_compensation.py [--duration 40] [--delays 0 1 2 3 4] [--json out.json]
      python studies/delay_compensation.py --mismatch [--horizons 0 1 2 3]   (declared vs true delay)

fig8-like periodic trajectory (5–40 s window), C2 and the default C3, each without
(``delay_samples=0``) and with the predictor declared for the sensors' delay
(``delay_samples=d``); e_θ / e_q RMSE [deg] per joint and the run status. The ``paper``
scenario itself is not changed: only its sensors' ``delay_samples`` is varied.
Also prints ρ of the sampled-data loop (control/stability.py, estimates frozen) at 0, 0.27,
1 rad/s for each case. ``--mismatch``: the predictor's horizon d (0 = none; C3's default is 2)
against the true delay 0–4, C2 and C3, fig8 e_θ RMSE and status, and ρ (largest over 0, 0.27,
1 rad/s).
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace

import numpy as np

import flexjoint
from flexjoint.control import make_controller
from flexjoint.control.robust_gains import CHECK_LAWS
from flexjoint.control.stability import sampled_loop
from flexjoint.sim import Plant, get_scenario, simulate
from flexjoint.trajectory import periodic

CTRL = {"C2": ("cascaded", {}, CHECK_LAWS["C2"]), "C3": ("adaptive", {}, {})}


def rho_table(delays, velocities=(0.0, 0.27, 1.0)):
    m = flexjoint.load_robot("miro3")
    sc = get_scenario("paper")
    pm = sc.plant_model(m)
    out = {}
    for name, (_, _, law) in CTRL.items():
        c = make_controller("adaptive", m, adaptation=False, **law)
        for d in delays:
            for comp in sorted({0, d}):
                key = f"{name} d={d} comp={comp}"
                out[key] = [sampled_loop(c, pm, dtheta0=v, sensors=sc.sensors, delay_samples=d,
                                         compensation=comp).rho for v in velocities]
                print(f"rho {key:22s} " + " ".join(f"{r:.6f}" for r in out[key]), flush=True)
    return out


def runs(delays, duration):
    m = flexjoint.load_robot("miro3")
    P = get_scenario("paper")
    out = {}
    for d in delays:
        sc = replace(P, sensors=replace(P.sensors, delay_samples=d))
        pm = sc.plant_model(m)
        for name, (ctrl, opts, _) in CTRL.items():
            for comp in sorted({0, d}):
                c = make_controller(ctrl, m, delay_samples=comp, **opts)
                t0 = time.process_time()
                res = simulate(Plant(pm), c, periodic(m.q_home), duration, rate_hz=sc.rate_hz,
                               sensors=sc.sensors, u_max=sc.u_max(m))
                cpu = time.process_time() - t0
                r = {"status": res.status, "cpu_s": cpu}
                if res.completed:
                    r["rmse_e_theta_deg"] = np.rad2deg(res.rmse("e_theta", 5.0, duration)).tolist()
                    r["rmse_e_q_deg"] = np.rad2deg(res.rmse("e_q", 5.0, duration)).tolist()
                key = f"{name} d={d} comp={comp}"
                out[key] = r
                print(f"run {key:22s} {r['status']:12s} e_th " + " ".join(f"{x:.5f}" for x in r.get("rmse_e_theta_deg", []))
                      + "  e_q " + " ".join(f"{x:.5f}" for x in r.get("rmse_e_q_deg", [])) + f"  ({cpu:.1f} s CPU)",
                      flush=True)
    return out


def mismatch(delays, horizons, duration):
    """Predictor horizon (declared delay) vs true delay: ρ and the fig8 run of C2 and C3."""
    m = flexjoint.load_robot("miro3")
    P = get_scenario("paper")
    pm = P.plant_model(m)
    out = {}
    for name, (ctrl, opts, law) in CTRL.items():
        lin = make_controller("adaptive", m, adaptation=False, **law)
        for h in horizons:
            for d in delays:
                sc = replace(P, sensors=replace(P.sensors, delay_samples=d))
                rho = max(sampled_loop(lin, pm, dtheta0=v, sensors=sc.sensors, delay_samples=d, compensation=h).rho
                          for v in (0.0, 0.27, 1.0))
                res = simulate(Plant(pm), make_controller(ctrl, m, delay_samples=h, **opts), periodic(m.q_home),
                               duration, rate_hz=sc.rate_hz, sensors=sc.sensors, u_max=sc.u_max(m))
                r = {"rho": rho, "status": res.status}
                if res.completed:
                    r["rmse_e_theta_deg"] = np.rad2deg(res.rmse("e_theta", 5.0, duration)).tolist()
                key = f"{name} predictor={h} true={d}"
                out[key] = r
                print(f"mismatch {key:26s} rho {rho:.5f} {r['status']:12s} e_th "
                      + " ".join(f"{x:.5f}" for x in r.get("rmse_e_theta_deg", [])), flush=True)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=40.0)
    ap.add_argument("--delays", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--no-rho", action="store_true")
    ap.add_argument("--no-runs", action="store_true")
    ap.add_argument("--mismatch", action="store_true", help="predictor horizon vs true delay table")
    ap.add_argument("--horizons", type=int, nargs="+", default=[0, 1, 2, 3])
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    out = {}
    if a.mismatch:
        out["mismatch"] = mismatch(a.delays, a.horizons, a.duration)
        a.no_rho = a.no_runs = True
    if not a.no_rho:
        out["rho"] = rho_table(a.delays)
    if not a.no_runs:
        out["runs"] = runs(a.delays, a.duration)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
