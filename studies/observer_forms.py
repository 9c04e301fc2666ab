"""C3's friction-observer forms: predicted stability, accuracy on fig8, robustness.

Three tables, printed (not a timing benchmark; a study that takes a few minutes):

1. ``analysis`` — spectral radius ρ of the sampled-data linearisation
   (:func:`flexjoint.control.stability.sampled_loop`, estimates frozen) of every form, at rest
   and in steady motion (motor velocity per joint), 0–3 samples of delay, ``paper`` sensors;
   plus the predicted boundaries (velocity of the corrected form, κ of the scaled form).
2. ``fig8`` — e_θ and e_q RMSE [deg] on the periodic trajectory, ``paper`` scenario, 5–40 s,
   adaptation on (as the reproduction runs it), with the run-health status.
3. ``robust`` — the recommended form (and C2, C3'' beside it) under variations of ``paper``
   none of the forms was tuned on: payload 0–2 kg, torque noise ×0.3 and ×5, friction ±30 %,
   1–3 samples of delay, a 2× faster and a larger periodic, point-to-point, and panda.
   Stable = the run completes with ``status == "ok"`` (no saturation, no oscillation).

Usage: ``python studies/observer_forms.py [--part analysis|fig8|robust|all] [--quick]``
(``--quick``: 10 s runs instead of 40/20 s).
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from flexjoint import load_robot
from flexjoint.control import make_controller
from flexjoint.control.stability import find_boundary, sampled_loop
from flexjoint.sim import Plant, get_scenario, simulate
from flexjoint.sim.scenario import FrictionScale
from flexjoint.trajectory import get_trajectory

RECOMMENDED = {"z1_observer": "scaled", "z1_kappa": 1000.0, "friction_injection": 0.5}

FORMS = {
    "corrected (SPEC, default)": {},
    "paper z1 (C3'')": {"z1_observer": "paper"},
    "iota = 0 (C3')": {"friction_injection": 0.0},
    "corrected, low-pass 20 Hz": {"injection_cutoff_hz": 20.0},
    "corrected, bound 0.05 rad/s": {"injection_bound": 0.05},
    "corrected, desired Psi": {"psi_source": "desired"},
    "desired Psi + velocity, iota=0.5": {"psi_source": "desired", "observer_velocity": "desired",
                                         "z1_observer": "scaled", "z1_kappa": 1000.0, "friction_injection": 0.5},
    "scaled k=300": {"z1_observer": "scaled", "z1_kappa": 300.0},
    "scaled k=1000": {"z1_observer": "scaled", "z1_kappa": 1000.0},
    "scaled k=1000, iota=0.5 (recommended)": RECOMMENDED,
    "scaled k=1000, iota=0.25": {"z1_observer": "scaled", "z1_kappa": 1000.0, "friction_injection": 0.25},
}


def part_analysis():
    model = load_robot("miro3")
    sc = get_scenario("paper")
    pm = sc.plant_model(model)
    speeds = {"rest": (0.0, 0.0, 0.0), "fig8 peak": (0.11, 0.27, 0.27), "1 rad/s": (0.3, 1.0, 1.0)}
    print("\n== 1. spectral radius rho of the sampled-data linearisation (paper sensors; >1 unstable) ==")
    print("motor velocity per joint [rad/s]: " + "; ".join(f"{k} = {v}" for k, v in speeds.items()))
    head = "".join(f"{k + ' d=' + str(d):>16s}" for k in speeds for d in range(4))
    print(f"{'form':40s}{head}")
    for name, o in FORMS.items():
        c = make_controller("adaptive", model, adaptation=False, **o)
        row = ""
        for v in speeds.values():
            for d in range(4):
                r = sampled_loop(c, pm, dtheta0=np.array(v), sensors=sc.sensors, delay_samples=d).rho
                row += f"{r:>15.5f}" + ("*" if r >= 1 else " ")
        print(f"{name:40s}{row}")
    c = make_controller("adaptive", model, adaptation=False, friction_compensation=False, friction_injection=0.0)
    row = ""
    for v in speeds.values():
        for d in range(4):
            r = sampled_loop(c, pm, dtheta0=np.array(v), sensors=sc.sensors, delay_samples=d).rho
            row += f"{r:>15.5f}" + ("*" if r >= 1 else " ")
    print(f"{'no friction compensation (gains alone)':40s}{row}")
    c = make_controller("adaptive", model, adaptation=False)
    vb = find_boundary(lambda v: sampled_loop(c, pm, dtheta0=v, sensors=sc.sensors).rho, 0.02, 0.27)
    print(f"corrected form: unstable above motor velocity {vb:.3f} rad/s (all joints at that speed)")
    for v in (0.27, 1.0):
        ib = find_boundary(lambda i: sampled_loop(make_controller("adaptive", model, adaptation=False,
                                                                  friction_injection=i), pm, dtheta0=v,
                                                  sensors=sc.sensors).rho, 1e-4, 1.0)
        print(f"corrected form at {v} rad/s: stable for injection scale iota < {ib:.3g}")
    for cut in (1000.0, 2000.0, 5000.0):
        s = dataclasses.replace(sc.sensors, dtheta_cutoff_hz=cut, dtau_cutoff_hz=cut / 2)
        try:
            vb = find_boundary(lambda v: sampled_loop(c, pm, dtheta0=v, sensors=s).rho, 0.02, 2.0)
            print(f"  with velocity filter {cut:g} Hz (torque-rate {cut / 2:g} Hz): boundary {vb:.3f} rad/s")
        except ValueError as e:
            print(f"  with velocity filter {cut:g} Hz: {e}")
    for v in (0.27, 1.0, 2.0):
        for d in (0, 2):
            try:
                kb = find_boundary(lambda k: sampled_loop(make_controller(
                    "adaptive", model, adaptation=False, z1_observer="scaled", z1_kappa=k), pm, dtheta0=v,
                    sensors=sc.sensors, delay_samples=d).rho, 1.0, 1e5)
                print(f"scaled form (iota = 1): stable for kappa > {kb:.3g} 1/s at {v} rad/s, delay {d}")
            except ValueError:
                print(f"scaled form (iota = 1): unstable for every kappa in [1, 1e5] at {v} rad/s, delay {d} "
                      "(the z0 / Phi2 injection alone is too much: lower iota)")
    for v in (0.27, 1.0):
        for d in (2, 3):
            try:
                ib = find_boundary(lambda i: sampled_loop(make_controller(
                    "adaptive", model, adaptation=False, z1_observer="scaled", z1_kappa=1000.0,
                    friction_injection=i), pm, dtheta0=v, sensors=sc.sensors, delay_samples=d).rho, 0.01, 1.0)
                print(f"scaled form (kappa = 1000): stable for iota < {ib:.3g} at {v} rad/s, delay {d}")
            except ValueError as e:
                print(f"scaled form (kappa = 1000) at {v} rad/s, delay {d}: {e}")
    L = sampled_loop(make_controller("adaptive", model, adaptation=False, **RECOMMENDED), pm,
                     dtheta0=np.array(speeds["fig8 peak"]), sensors=sc.sensors)
    print(f"recommended form at the fig8 peak speed: rho = {L.rho:.6f}, slowest decay {L.margin:.3g} 1/s, "
          f"injected velocity gain iota*Phi1*Psi/kappa = {np.round(L.info['injected_velocity_gain'], 1)} Nm s/rad")


def _run(model, sc, opts, traj, duration, name="adaptive"):
    r = simulate(Plant(sc.plant_model(model)), make_controller(name, model, **opts), traj, duration,
                 rate_hz=sc.rate_hz, sensors=sc.sensors, u_max=sc.u_max(model))
    return r


def part_fig8(quick):
    model = load_robot("miro3")
    sc = get_scenario("paper")
    T = 10.0 if quick else 40.0
    traj = get_trajectory("periodic", model.q_home)
    print(f"\n== 2. fig8: periodic, paper scenario, RMSE over 5-{T:g} s [deg], adaptation on ==")
    print(f"{'controller':40s}{'e_theta j1..3':>30s}{'e_q j1..3':>30s}  status")
    rows = [("C1 pid", "pid", {}), ("C2 cascaded", "cascaded", {})] + [(k, "adaptive", v) for k, v in FORMS.items()]
    for label, name, o in rows:
        r = _run(model, sc, o, traj, T, name)
        et = np.degrees(r.rmse("e_theta", 5, T))
        eq = np.degrees(r.rmse("e_q", 5, T))
        print(f"{label:40s}{np.array2string(et, precision=4):>30s}{np.array2string(eq, precision=4):>30s}  {r.status}")


def part_robust(quick):
    nom = load_robot("miro3")
    base = get_scenario("paper")
    T = 10.0 if quick else 20.0
    per = get_trajectory("periodic", nom.q_home)
    cases = [
        ("paper as is", base, per, nom),
        ("payload 0 kg", dataclasses.replace(base, payload_kg=0.0), per, nom),
        ("payload 1 kg", dataclasses.replace(base, payload_kg=1.0), per, nom),
        ("payload 2 kg", dataclasses.replace(base, payload_kg=2.0), per, nom),
        ("torque noise x0.3", dataclasses.replace(base, sensors=dataclasses.replace(base.sensors, torque_noise_std=0.003)), per, nom),
        ("torque noise x5", dataclasses.replace(base, sensors=dataclasses.replace(base.sensors, torque_noise_std=0.05)), per, nom),
        ("friction -30 %", dataclasses.replace(base, friction=FrictionScale(0.7, 0.7, 0.7, 0.7, 0.7)), per, nom),
        ("friction +30 %", dataclasses.replace(base, friction=FrictionScale(1.3, 1.3, 1.3, 1.3, 1.3)), per, nom),
        ("delay 1 sample", dataclasses.replace(base, sensors=dataclasses.replace(base.sensors, delay_samples=1)), per, nom),
        ("delay 2 samples", dataclasses.replace(base, sensors=dataclasses.replace(base.sensors, delay_samples=2)), per, nom),
        ("delay 3 samples", dataclasses.replace(base, sensors=dataclasses.replace(base.sensors, delay_samples=3)), per, nom),
        ("periodic 2x faster (5 s period)", base, get_trajectory("periodic", nom.q_home, period=5.0), nom),
        ("periodic, amplitude 40 deg", base, get_trajectory("periodic", nom.q_home, a=np.radians([20.0, 40.0, 40.0])), nom),
        ("point-to-point", base, get_trajectory("point_to_point", nom.q_home), nom),
    ]
    panda = load_robot("panda")
    cases.append(("panda, paper-like scenario, point-to-point", base, get_trajectory("point_to_point", panda.q_home, delta=np.radians([20.0, 20.0, 0.0, 20.0, 0.0, 20.0, 0.0])), panda))
    ctrls = [("C2", "cascaded", {}), ("C3'' paper z1", "adaptive", {"z1_observer": "paper"}),
             ("C3 recommended", "adaptive", RECOMMENDED), ("C3 SPEC default", "adaptive", {})]
    print(f"\n== 3. robustness ({T:g} s runs; status, max e_theta RMSE over joints from 5 s [deg]) ==")
    print(f"{'variation':44s}" + "".join(f"{c[0]:>26s}" for c in ctrls))
    for label, sc, traj, model in cases:
        row = ""
        dur = min(T, traj.duration) if np.isfinite(traj.duration) else T
        for _, name, o in ctrls:
            try:
                r = _run(model, sc, o, traj, dur, name)
                e = np.degrees(r.rmse("e_theta", min(5.0, dur / 2), dur)).max()
                row += f"{r.status + ' ' + format(e, '.3g'):>26s}"
            except Exception as ex:  # noqa: BLE001 - report, do not stop the table
                row += f"{'error ' + type(ex).__name__:>26s}"
        print(f"{label:44s}{row}", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", default="all", choices=["analysis", "fig8", "robust", "all"])
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    t0 = time.perf_counter()
    if a.part in ("analysis", "all"):
        part_analysis()
    if a.part in ("fig8", "all"):
        part_fig8(a.quick)
    if a.part in ("robust", "all"):
        part_robust(a.quick)
    print(f"\n({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
