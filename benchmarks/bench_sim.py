"""Simulator speed: plant + sensors + a trivial controller at 3 kHz, vs a solve_ivp baseline.

Prints, per robot: wall time of a 40 s run with the compiled loop, the real-time factor, the
per-sample cost of the same run with the Python-level loop, and the ratio against a
straightforward baseline measured in the same run (scipy ``solve_ivp`` (RK45, rtol 1e-8)
restarted every sample with the same controller and ZOH; timed over a shorter horizon and
scaled per sample). Run: ``python benchmarks/bench_sim.py [--duration 40]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.integrate import solve_ivp

import flexjoint
from flexjoint.control.simple import ConstantGravityPD
from flexjoint.sim import Measurement, Plant, get_scenario, simulate
from flexjoint.trajectory import periodic


def TrivialPD(model):
    """Motor PD + constant gravity feed-forward (no model calls): the loop's own cost shows."""
    return ConstantGravityPD(model)


def trajectory_for(model, duration):
    n = model.n
    a = np.deg2rad(np.full(n, 10.0))
    return periodic(model.q_home, a=a, c=np.zeros(n), phi=np.zeros(n), duration=duration)


def baseline(model, duration):
    """solve_ivp restarted every sample (same plant equations, same controller, exact sensors)."""
    plant = Plant(model)
    ctrl = TrivialPD(model)
    T = 1 / 3000
    x = plant.initial_state()
    n = model.n
    meas = Measurement(n)
    N = int(duration * 3000)
    traj = trajectory_for(model, duration)
    plant.derivative(0.0, x, np.zeros(n))  # compile outside the timing
    t0 = time.perf_counter()
    for k in range(N):
        t = k * T
        meas.buf[0] = x[:n]
        meas.buf[1] = model.K * (x[:n] - x[2 * n : 3 * n])
        meas.buf[2] = x[n : 2 * n]
        u = ctrl.step(t, meas, traj.evaluate(t)).copy()
        sol = solve_ivp(lambda tt, y: plant.derivative(tt, y, u), (t, t + T), x, method="RK45", rtol=1e-8, atol=1e-10)
        x = sol.y[:, -1]
    return (time.perf_counter() - t0) / N


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=40.0)
    ap.add_argument("--baseline-duration", type=float, default=0.2)
    args = ap.parse_args()
    print(f"{'robot':8s} {'scenario':8s} {'n_sub':>5s} {'wall [s]':>9s} {'x real time':>11s} {'us/sample':>10s} {'python-loop us':>14s} {'baseline us/sample':>19s} {'speed-up':>9s}")
    for name in ("miro3", "panda"):
        model = flexjoint.load_robot(name)
        for scen in ("ideal", "paper"):
            sc = get_scenario(scen)
            pm = sc.plant_model(model)
            plant = Plant(pm)
            traj = trajectory_for(model, args.duration)
            rows = {}
            for compiled in (False, True):
                simulate(plant, TrivialPD(model), traj, 0.01, sensors=sc.sensors, compiled=compiled)  # warm up
                t0 = time.perf_counter()
                res = simulate(plant, TrivialPD(model), traj, args.duration, sensors=sc.sensors, u_max=sc.u_max(pm),
                               compiled=compiled)
                rows[compiled] = time.perf_counter() - t0
            wall = rows[True]
            py_per = rows[False] / res.n_samples
            assert res.ok, res.message
            per = wall / res.n_samples
            base = baseline(pm, args.baseline_duration) if scen == "ideal" else float("nan")
            print(f"{name:8s} {scen:8s} {plant.sub_steps(sc.rate_hz):5d} {wall:9.3f} {args.duration / wall:11.1f} {per * 1e6:10.2f} "
                  f"{py_per * 1e6:14.2f} {base * 1e6:19.1f} {base / per:9.1f}")


if __name__ == "__main__":
    from _results import capture

    with capture("bench_sim"):
        main()
