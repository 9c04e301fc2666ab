"""Sampled-data-aware gains (``gains="robust"``) against the defaults: prediction and simulation.

Not a timing benchmark: a study printed as two tables (a few minutes on one core).

1. ``analysis`` — largest spectral radius ρ of the sampled-data linearisation
   (:func:`flexjoint.control.stability.sampled_loop`, estimates frozen, plant = ``paper``'s true
   robot) over motor velocities 0 / 0.3 / 1 rad/s, per delay 0–3 samples, for C2 and the
   recommended C3 form, with the gains table (miro3: Table II, its default) or the former
   default (panda: resonance pole placement) and with ``gains="robust"`` (panda's new default).
2. ``sim`` — status (``sim.health``), max-over-joints e_θ RMSE [deg] and the largest
   high-frequency torque level of ``sim.health`` [% of the torque limit; a limit cycle is tens of
   %, sensor noise ≲ 1 %] of short runs (10 s, RMSE from 3 s) of ``paper``-like scenarios: delay 0–3 samples, payload 0/2 kg, torque noise
   ×0.3/×5, friction ±30 %, a 2× faster periodic and point-to-point; C2, C3 recommended
   (``z1_observer="scaled", z1_kappa=1000, friction_injection=0.5``) and C3 with its current
   default options; for miro3 and panda (panda: ``paper``'s differences applied to panda,
   built in Python, its own torque limits).

Usage: ``python studies/robust_gains.py [--part analysis|sim|all] [--robot miro3|panda|both]
[--duration 10]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from flexjoint import load_robot
from flexjoint.control import make_controller
from flexjoint.control.gains.defaults import resonance_cascaded_gains
from flexjoint.control.robust_gains import cached_robust_gains
from flexjoint.control.stability import sampled_loop
from flexjoint.sim import Plant, get_scenario, simulate
from flexjoint.sim.scenario import FrictionScale
from flexjoint.trajectory import get_trajectory

REC = {"z1_observer": "scaled", "z1_kappa": 1000.0, "friction_injection": 0.5}
LAWS = {"C2": {"friction_injection": 0.0}, "C3 rec": REC}


def _gainsets(model):
    """Robots with a gains table (miro3): "table" = the default (Table II) vs "robust"; robots
    without (panda): "resonance" = the former default vs "robust" = the new default."""
    r = cached_robust_gains(model)
    if model.default_gains is not None:
        return {"table": None, "robust": r.gains}, r
    return {"resonance": resonance_cascaded_gains(model)[0], "robust": r.gains}, r


def part_analysis(robots):
    sc = get_scenario("paper")
    print("\n== 1. max rho over motor velocities 0/0.3/1 rad/s (paper's true plant, 200/100 Hz filters; >= 1 unstable) ==")
    print(f"{'robot':8s}{'gains':11s}{'law':8s}" + "".join(f"{'d=' + str(d):>12s}" for d in range(4)))
    for name in robots:
        model = load_robot(name)
        pm = sc.plant_model(model)
        gs, r = _gainsets(model)
        print(f"{name}: robust design: {r.text}")
        for gname, g in gs.items():
            for law, o in LAWS.items():
                c = make_controller("adaptive", model, g, adaptation=False, **o)
                row = ""
                for d in range(4):
                    rho = max(sampled_loop(c, pm, dtheta0=v, sensors=sc.sensors, delay_samples=d).rho
                              for v in (0.0, 0.3, 1.0))
                    row += f"{rho:>11.6f}" + ("*" if rho >= 1 else " ")
                print(f"{name:8s}{gname:11s}{law:8s}{row}", flush=True)


def _trajs(model):
    n = model.n
    if n == 3:
        per = get_trajectory("periodic", model.q_home)
        fast = get_trajectory("periodic", model.q_home, period=5.0)
        p2p = get_trajectory("point_to_point", model.q_home)
    else:
        a = np.radians(np.where(np.arange(n) % 2, 15.0, 10.0))
        kw = dict(a=a, c=np.zeros(n), phi=np.linspace(0, np.pi, n))
        per = get_trajectory("periodic", model.q_home, **kw)
        fast = get_trajectory("periodic", model.q_home, period=5.0, **kw)
        p2p = get_trajectory("point_to_point", model.q_home,
                             delta=np.radians(np.where(np.arange(n) % 2, 0.0, 20.0)))
    return per, fast, p2p


def part_sim(robots, T):
    base = get_scenario("paper")
    s = base.sensors
    ctrls = [("C2", "cascaded", {}), ("C3 rec", "adaptive", REC), ("C3 default", "adaptive", {})]
    print(f"\n== 2. simulation, {T:g} s runs: status (first 5 letters), max e_theta RMSE over joints from 3 s [deg], "
          "max high-frequency torque level of sim.health [% of the limit] ==")
    for name in robots:
        model = load_robot(name)
        per, fast, p2p = _trajs(model)
        cases = [("paper", base, per)]
        cases += [(f"delay {d}", dataclasses.replace(base, sensors=dataclasses.replace(s, delay_samples=d)), per)
                  for d in (1, 2, 3)]
        cases += [
            ("payload 0 kg", dataclasses.replace(base, payload_kg=0.0), per),
            ("payload 2 kg", dataclasses.replace(base, payload_kg=2.0), per),
            ("noise x0.3", dataclasses.replace(base, sensors=dataclasses.replace(s, torque_noise_std=0.003)), per),
            ("noise x5", dataclasses.replace(base, sensors=dataclasses.replace(s, torque_noise_std=0.05)), per),
            ("friction -30%", dataclasses.replace(base, friction=FrictionScale(0.7, 0.7, 0.7, 0.7, 0.7)), per),
            ("friction +30%", dataclasses.replace(base, friction=FrictionScale(1.3, 1.3, 1.3, 1.3, 1.3)), per),
            ("periodic 2x faster", base, fast),
            ("point-to-point", base, p2p),
            ("p2p, delay 2", dataclasses.replace(base, sensors=dataclasses.replace(s, delay_samples=2)), p2p),
        ]
        gs, _ = _gainsets(model)
        cols = [(g, c) for g in gs for c in ctrls]
        print(f"\n{name}")
        print(f"{'variation':22s}" + "".join(f"{g + ' ' + c[0]:>26s}" for g, c in cols))
        for label, sc, traj in cases:
            row = ""
            for gname, (cl, cname, o) in cols:
                t0 = time.perf_counter()
                try:
                    r = simulate(Plant(sc.plant_model(model)), make_controller(cname, model, gs[gname], **o), traj, T,
                                 rate_hz=sc.rate_hz, sensors=sc.sensors, u_max=sc.u_max(model))
                    e = np.degrees(r.rmse("e_theta", 3.0, T)).max()
                    hf = 100 * max(r.meta["health"]["hf_level"])
                    row += f"{r.status[:5] + ' ' + format(e, '.3g') + ' ' + format(hf, '.2g') + '%':>26s}"
                except Exception as ex:  # noqa: BLE001 - report, do not stop the table
                    row += f"{'error ' + type(ex).__name__:>26s}"
                _ = time.perf_counter() - t0
            print(f"{label:22s}{row}", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", default="all", choices=["analysis", "sim", "all"])
    ap.add_argument("--robot", default="both", choices=["miro3", "panda", "both"])
    ap.add_argument("--duration", type=float, default=10.0)
    a = ap.parse_args()
    robots = ["miro3", "panda"] if a.robot == "both" else [a.robot]
    t0 = time.perf_counter()
    if a.part in ("analysis", "all"):
        part_analysis(robots)
    if a.part in ("sim", "all"):
        part_sim(robots, a.duration)
    print(f"\n({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
