"""Cheaper levers against 3 samples of delay, by analysis and simulation (compare delay_compensation.py).

Run:  python studies/delay_levers.py [--duration 40]

miro3, ``paper`` scenario with ``delay_samples = 3`` (only that changed), C2 and the default C3,
no predictor: ρ of the sampled-data loop (estimates frozen) at 0.27 and 1 rad/s and fig8's e_θ
RMSE [deg] (5–40 s) for: the paper's filters (200/100 Hz); faster θ̇ filter (400, 1000 Hz);
faster τ̇ filter (200, 400 Hz); both (400/200 Hz); gains from ``robust_gains(delay_max=3)``;
and the predictor (``delay_samples=3``) for reference. The filter cut-offs are properties of the
sensor chain (a lever a user has on a real robot), not of the ``paper`` scenario, which stays
as it is.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

import flexjoint
from flexjoint.control import make_controller
from flexjoint.control.robust_gains import CHECK_LAWS, robust_gains
from flexjoint.control.stability import sampled_loop
from flexjoint.sim import Plant, get_scenario, simulate
from flexjoint.trajectory import periodic


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=40.0)
    a = ap.parse_args(argv)
    m = flexjoint.load_robot("miro3")
    P = get_scenario("paper")
    S3 = replace(P.sensors, delay_samples=3)
    rg = robust_gains(m, delay_max=3, laws=("C2", "C3"), sensors=P.sensors, plant_model=P.plant_model(m))
    print(f"robust_gains(delay_max=3): feasible={rg.feasible}, worst rho by delay {rg.rho_by_delay()}")
    levers = {
        "paper filters 200/100 Hz": (S3, None, 0),
        "dtheta filter 400 Hz": (replace(S3, dtheta_cutoff_hz=400.0), None, 0),
        "dtheta filter 1000 Hz": (replace(S3, dtheta_cutoff_hz=1000.0), None, 0),
        "dtau filter 200 Hz": (replace(S3, dtau_cutoff_hz=200.0), None, 0),
        "dtau filter 400 Hz": (replace(S3, dtau_cutoff_hz=400.0), None, 0),
        "filters 400/200 Hz": (replace(S3, dtheta_cutoff_hz=400.0, dtau_cutoff_hz=200.0), None, 0),
        "robust gains (delay_max=3)": (S3, rg.gains, 0),
        "predictor (delay_samples=3)": (S3, None, 3),
    }
    for name, (s, gains, comp) in levers.items():
        sc = replace(P, sensors=s)
        pm = sc.plant_model(m)
        row = []
        for cname, ctrl, law in (("C2", "cascaded", CHECK_LAWS["C2"]), ("C3", "adaptive", {})):
            c = make_controller("adaptive", m, gains, adaptation=False, delay_samples=comp, **law)
            rho = [sampled_loop(c, pm, dtheta0=v, sensors=s).rho for v in (0.27, 1.0)]
            res = simulate(Plant(pm), make_controller(ctrl, m, gains, delay_samples=comp), periodic(m.q_home),
                           a.duration, rate_hz=sc.rate_hz, sensors=s, u_max=sc.u_max(m))
            e = np.rad2deg(res.rmse("e_theta", 5.0, a.duration)) if res.completed else [np.nan] * 3
            row.append(f"{cname}: rho {rho[0]:.5f}/{rho[1]:.5f} {res.status:11s} e_th " + " ".join(f"{x:.5f}" for x in e))
        print(f"{name:30s} " + " | ".join(row), flush=True)


if __name__ == "__main__":
    main()
