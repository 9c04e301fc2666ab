"""C3 accuracy budget and robustness on variations of the ``paper`` scenario.

Run:  python studies/c3_variations.py [--table budget|robust|extra|gains|all] [--duration 40] [--json out.json]

``extra``: further variations (friction adaptation): friction mismatch that differs per
joint and per parameter, a friction with a weaker/stronger Stribeck bump, payload on body 1, a
slower and a faster/larger periodic trajectory combined with other differences, noise ×3 together
with 1 sample of delay, estimates started 30 % low.

``gains``: sensitivity of the default C3 to its friction adaptation gain Γ₀ = Γ₁ = Γ₂ (relative
metric) on the fig8 trajectory, ``paper`` scenario and with 2 samples of delay.

``--controllers``: only these columns (names of ``CONTROLLERS``).

``budget``: C3 (default options) on the periodic trajectory of fig8, with
ONE difference of the ``paper`` scenario removed at a time (and the ``ideal`` scenario), e_θ/e_q
RMSE over 5–40 s: where the remaining error comes from.

``robust``: variations C3 was NOT designed or tuned on — payloads 0–1.5 kg at the tool point
and elsewhere (also on body 2, which the payload-only adaptation cannot represent), J ±20 %,
friction ±30 %, torque noise ×0.5–3, 1–3 samples of delay, a faster and a larger periodic
trajectory, point-to-point, and the 7-joint panda — for C2, the default C3, C3 adapting every
body (``adapt_params="all"``) and the nominal-model C3 of wave 1 (``model_terms="nominal"``,
``gamma_q_metric="identity"``, ``adapt_params="all"``). Stable = run completed and
max |e_θ| < 1° over the window. Nothing here changes the ``paper`` scenario itself.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace

import numpy as np

import flexjoint
from flexjoint.control import make_controller
from flexjoint.experiments.paper import PAPER_LAW_OPTIONS
from flexjoint.sim import Plant, get_scenario, simulate
from flexjoint.sim.scenario import FrictionScale
from flexjoint.trajectory import periodic, point_to_point

C3 = {}  # the shipped defaults (scaled friction observer, adapted model, payload adaptation)
CONTROLLERS = {
    "C2": ("cascaded", {}),
    "C3": ("adaptive", C3),
    # the gradient laws (46) with constant gains
    "C3 gradient law": ("adaptive", {**C3, "adaptation_law": "gradient"}),
    # the paper's law as written (the reproduction's C3-paper)
    "C3-paper": ("adaptive", dict(PAPER_LAW_OPTIONS)),
    # Table III's Γ_θ, Γ₀..₂ on the raw parameters (the C3 default before the relative metric)
    "C3 raw friction gains": ("adaptive", {**C3, "friction_gain_metric": "raw"}),
    "C3 all bodies": ("adaptive", {**C3, "adapt_params": "all"}),
    "C3 paper's z1 observer": ("adaptive", {**C3, "z1_observer": "paper", "friction_injection": 1.0}),
    # the motor side's excitation gate min(1, |θ̇_f/v_g|^p) with another exponent p (default 2)
    "C3 gate exponent 2.5": ("adaptive", {**C3, "composite_gate_exponent": 2.5}),
    "C3 gate exponent 3": ("adaptive", {**C3, "composite_gate_exponent": 3.0}),
    "C3 nominal model (wave 1)": ("adaptive", {**C3, "model_terms": "nominal", "gamma_q_metric": "identity",
                                              "adapt_params": "all", "friction_gain_metric": "raw"}),
}


def _run(robot, sc, ctrl, opts, traj, duration, window, plant_model=None):
    nominal = flexjoint.load_robot(robot)
    pm = sc.plant_model(nominal) if plant_model is None else plant_model(nominal)
    c = make_controller(ctrl, nominal, **opts)
    t0 = time.perf_counter()
    res = simulate(Plant(pm), c, traj(nominal), duration, rate_hz=sc.rate_hz, sensors=sc.sensors,
                   u_max=sc.u_max(nominal))
    wall = time.perf_counter() - t0
    out = {"status": res.status, "wall_s": wall}
    if res.completed:  # saturated/oscillating runs keep their numbers; "stable" needs a healthy run
        out["rmse_e_theta_deg"] = np.rad2deg(res.rmse("e_theta", *window)).tolist()
        out["rmse_e_q_deg"] = np.rad2deg(res.rmse("e_q", *window)).tolist()
        out["max_abs_e_theta_deg"] = np.rad2deg(res.max_abs("e_theta", *window)).tolist()
        out["stable"] = bool(res.ok and max(out["max_abs_e_theta_deg"]) < 1.0)
        if "payload_mass" in res.signals:
            out["payload_mass_end"] = float(res["payload_mass"][-1])
    else:
        out["stable"] = False
    return out


def _mass_on_body(m, body, mass, point):
    """Nominal model with a point mass on ``body`` (0-based) at ``point`` in its joint frame."""
    import pinocchio as pin

    from flexjoint.robot import rbd

    pm = pin.Model(m.pin_model)
    pm.inertias[body + 1] = pm.inertias[body + 1] + pin.Inertia(float(mass), np.asarray(point, float), np.zeros((3, 3)))
    return replace(m, pin_model=pm, tree=rbd.tree_with_point_mass(m.tree, body, float(mass), point))


def _periodic(**kw):
    return lambda m: periodic(m.q_home, **kw)


def _p2p(**kw):
    return lambda m: point_to_point(m.q_home, **kw)


def budget(duration):
    P = get_scenario("paper")
    S = P.sensors
    rows = {
        "paper (as is)": P,
        "- payload": replace(P, payload_kg=0.0),
        "- J mismatch": replace(P, J_scale=1.0),
        "- friction mismatch": replace(P, friction=FrictionScale()),
        "- Stribeck bump": replace(P, stribeck_ratio=None),
        "- encoder quantisation": replace(P, sensors=replace(S, encoder_quantum=0.0)),
        "- torque noise + quantisation": replace(P, sensors=replace(S, torque_noise_std=0.0, torque_quantum=0.0)),
        "- derivative filters (exact derivatives)": replace(P, sensors=replace(S, derivatives="exact")),
        "- torque limit": replace(P, torque_limit=False),
        "ideal": get_scenario("ideal"),
    }
    out = {}
    for name, sc in rows.items():
        out[name] = _run("miro3", sc, "adaptive", C3, _periodic(), duration, (5.0, duration))
        r = out[name]
        print(f"{name:44s} {r['status']:8s} e_th " + " ".join(f"{x:.5f}" for x in r.get("rmse_e_theta_deg", []))
              + "  e_q " + " ".join(f"{x:.5f}" for x in r.get("rmse_e_q_deg", [])), flush=True)
    return out


def robust(duration, only=None):
    P = get_scenario("paper")
    S = P.sensors
    p2p = lambda m: point_to_point(m.q_home)  # noqa: E731
    cases = {
        "paper (reference)": (P, _periodic(), None),
        "payload 0 kg": (replace(P, payload_kg=0.0), _periodic(), None),
        "payload 1.0 kg": (replace(P, payload_kg=1.0), _periodic(), None),
        "payload 1.5 kg": (replace(P, payload_kg=1.5), _periodic(), None),
        "payload 1.0 kg at (0.1, 0.05, 0.45) m": (P, _periodic(), lambda m: replace(P, payload_kg=0.0).plant_model(
            m.with_payload(1.0, point=[0.1, 0.05, 0.45]))),
        "payload 1.0 kg on body 2 (not the tool body)": (P, _periodic(), lambda m: replace(P, payload_kg=0.0).plant_model(
            _mass_on_body(m, 1, 1.0, [0.0, 0.0, 0.3]))),
        "J x0.8": (replace(P, J_scale=0.8), _periodic(), None),
        "J x1.2": (replace(P, J_scale=1.2), _periodic(), None),
        "friction x0.7": (replace(P, friction=FrictionScale(0.7, 0.7, 0.7, 0.7, 0.7)), _periodic(), None),
        "friction x1.3": (replace(P, friction=FrictionScale(1.3, 1.3, 1.3, 1.3, 1.3)), _periodic(), None),
        "torque noise x0.5": (replace(P, sensors=replace(S, torque_noise_std=0.005)), _periodic(), None),
        "torque noise x3": (replace(P, sensors=replace(S, torque_noise_std=0.03)), _periodic(), None),
        "delay 1 sample": (replace(P, sensors=replace(S, delay_samples=1)), _periodic(), None),
        "delay 2 samples": (replace(P, sensors=replace(S, delay_samples=2)), _periodic(), None),
        "delay 3 samples": (replace(P, sensors=replace(S, delay_samples=3)), _periodic(), None),
        # the delay declared to the controllers: control/delay.py's predictor (option delay_samples)
        "delay 2 samples, declared (predictor)": (replace(P, sensors=replace(S, delay_samples=2)), _periodic(), None,
                                                  {"delay_samples": 2}),
        "delay 3 samples, declared (predictor)": (replace(P, sensors=replace(S, delay_samples=3)), _periodic(), None,
                                                  {"delay_samples": 3}),
        "faster periodic (5 s period)": (P, _periodic(period=5.0), None),
        "larger periodic (a = 20/40/40 deg)": (P, _periodic(a=np.deg2rad([20.0, 40.0, 40.0])), None),
        "point-to-point (15 s)": (P, p2p, None),
    }
    out = {}
    for name, (sc, traj, pm, *extra) in cases.items():
        if only and name not in only:
            continue
        d = 15.0 if "point" in name else duration
        w = (0.0, 15.0) if "point" in name else (5.0, d)
        out[name] = {}
        for cname, (ctrl, opts) in CONTROLLERS.items():
            r = _run("miro3", sc, ctrl, {**opts, **(extra[0] if extra else {})}, traj, d, w, pm)
            out[name][cname] = r
            print(f"{name:46s} {cname:28s} {'stable' if r['stable'] else r['status'].upper():12s} e_th "
                  + " ".join(f"{x:.5f}" for x in r.get("rmse_e_theta_deg", []))
                  + "  e_q " + " ".join(f"{x:.5f}" for x in r.get("rmse_e_q_deg", []))
                  + (f"  m^ {r['payload_mass_end']:.3f}" if "payload_mass_end" in r else ""), flush=True)
    # panda: paper scenario differences on the 7-joint robot, periodic around its home posture
    if not only or "panda" in only:
        pan = flexjoint.load_robot("panda")
        a = np.deg2rad(np.full(pan.n, 10.0))
        out["panda periodic"] = {}
        for cname, (ctrl, opts) in CONTROLLERS.items():
            r = _run("panda", P, ctrl, opts, lambda m: periodic(m.q_home, a=a, c=np.zeros(pan.n),
                                                                  phi=np.linspace(0, np.pi, pan.n)),
                     duration, (5.0, duration))
            out["panda periodic"][cname] = r
            print(f"{'panda periodic (paper scenario)':46s} {cname:28s} {'stable' if r['stable'] else r['status'].upper():12s} e_th "
                  + " ".join(f"{x:.4f}" for x in r.get("rmse_e_theta_deg", [])), flush=True)
    return out


def extra(duration, only=None):
    """Variations that are not in ``robust`` (not tuned on)."""
    P = get_scenario("paper")
    S = P.sensors
    F = P.friction
    cases = {
        "friction per joint x(1.3, 0.8, 1.15), sigma0 x(0.7, 1.3, 1.0)":
            (replace(P, friction=FrictionScale(f_c=(1.3, 0.8, 1.15), f_l=F.f_l, f_v=(0.8, 1.2, 1.0),
                                               sigma0=(0.7, 1.3, 1.0), sigma1=(1.2, 0.7, 1.0))), _periodic(), None),
        "Coulomb x1.5 only (others nominal), no Stribeck":
            (replace(P, friction=FrictionScale(f_c=1.5), stribeck_ratio=None), _periodic(), None),
        "Stribeck ratio 2.5 (v_s 0.05 rad/s)": (replace(P, stribeck_ratio=2.5, v_s=0.05), _periodic(), None),
        "payload 1.0 kg on body 1 at (0.1, 0, 0.1) m": (P, _periodic(), lambda m: replace(P, payload_kg=0.0).plant_model(
            _mass_on_body(m, 0, 1.0, [0.1, 0.0, 0.1]))),
        "slower periodic (20 s period)": (P, _periodic(period=20.0), None),
        "faster + larger periodic (4 s, a = 15/30/30 deg), payload 1 kg":
            (replace(P, payload_kg=1.0), _periodic(period=4.0, a=np.deg2rad([15.0, 30.0, 30.0])), None),
        "torque noise x3 + delay 1 sample": (replace(P, sensors=replace(S, torque_noise_std=0.03, delay_samples=1)),
                                             _periodic(), None),
        "friction x1.3 + delay 2 samples": (replace(P, friction=FrictionScale(1.3, 1.3, 1.3, 1.3, 1.3),
                                                    sensors=replace(S, delay_samples=2)), _periodic(), None),
        # C3's default predictor: combinations at the end of its analysed range
        "friction x0.7 + delay 3 samples": (replace(P, friction=FrictionScale(0.7, 0.7, 0.7, 0.7, 0.7),
                                                    sensors=replace(S, delay_samples=3)), _periodic(), None),
        "payload 1.0 kg + torque noise x3 + delay 3 samples":
            (replace(P, payload_kg=1.0, sensors=replace(S, torque_noise_std=0.03, delay_samples=3)), _periodic(), None),
        "J x0.8 (plant) + delay 3 samples, point-to-point": (replace(P, J_scale=0.8, sensors=replace(S, delay_samples=3)),
                                                              _p2p(), None),
        "delay 4 samples (beyond the analysed 0-3)": (replace(P, sensors=replace(S, delay_samples=4)), _periodic(), None),
    }
    out = {}
    for name, (sc, traj, pm) in cases.items():
        if only and name not in only:
            continue
        out[name] = {}
        for cname, (ctrl, opts) in CONTROLLERS.items():
            r = _run("miro3", sc, ctrl, opts, traj, duration, (5.0, duration), pm)
            out[name][cname] = r
            print(f"{name:46s} {cname:28s} {'stable' if r['stable'] else r['status'].upper():12s} e_th "
                  + " ".join(f"{x:.5f}" for x in r.get("rmse_e_theta_deg", []))
                  + "  e_q " + " ".join(f"{x:.5f}" for x in r.get("rmse_e_q_deg", [])), flush=True)
    return out


GAIN_SWEEP = (1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1000.0)


def gains(duration):
    """C3 with Γ₀ = Γ₁ = Γ₂ = g (``friction_gain_metric="relative"``), paper and 2 samples of delay."""
    P = get_scenario("paper")
    rows = {"paper": P, "delay 2 samples": replace(P, sensors=replace(P.sensors, delay_samples=2))}
    out = {}
    for name, sc in rows.items():
        out[name] = {}
        for g in GAIN_SWEEP:
            r = _run("miro3", sc, "adaptive", {**C3, "gamma_0": g, "gamma_1": g, "gamma_2": g}, _periodic(),
                     duration, (5.0, duration))
            out[name][f"{g:g}"] = r
            print(f"{name:18s} Gamma_0..2 = {g:6g} {'stable' if r['stable'] else r['status'].upper():12s} e_th "
                  + " ".join(f"{x:.5f}" for x in r.get("rmse_e_theta_deg", [])), flush=True)
    return out


def _f(v):
    return ", ".join(f"{x:.4f}" if abs(x) >= 1e-4 or x == 0 else f"{x:.1e}" for x in v)


def markdown(out) -> str:
    """The two tables of the README (C3 column = the shipped defaults)."""
    lines = []
    if "budget" in out:
        lines += ["| `paper` scenario minus | status | e_θ RMSE joints 1, 2, 3 [deg] | e_q RMSE joints 1, 2, 3 [deg] |",
                  "|---|---|---|---|"]
        for name, r in out["budget"].items():
            lines.append(f"| {name.lstrip('- ')} | {r['status']} | {_f(r.get('rmse_e_theta_deg', []))} | "
                         f"{_f(r.get('rmse_e_q_deg', []))} |")
        lines.append("")
    for table in ("robust", "extra"):
        if table not in out:
            continue
        names = list(CONTROLLERS)
        lines += ["| variation of `paper` | " + " | ".join(names) + " | m̂ [kg] (C3) |",
                  "|---" * (len(names) + 2) + "|"]
        for case, rs in out[table].items():
            cells = []
            for c in names:
                r = rs[c]
                v = _f(r.get("rmse_e_theta_deg", []))
                cells.append(v if r["stable"] else f"**{r['status']}** {v}".strip())
            m = rs.get("C3", {}).get("payload_mass_end")
            lines.append(f"| {case} | " + " | ".join(cells) + f" | {'' if m is None else f'{m:.2f}'} |")
        lines.append("")
    return "\n".join(lines) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--table", choices=("budget", "robust", "extra", "gains", "all"), default="all")
    ap.add_argument("--controllers", nargs="*", default=None, help="only these columns (names of CONTROLLERS)")
    ap.add_argument("--duration", type=float, default=40.0)
    ap.add_argument("--only", nargs="*", default=None, help="robust: only these case names")
    ap.add_argument("--json", default=None, help="write the numbers to this JSON file")
    ap.add_argument("--markdown", default=None, help="write the README tables to this file")
    a = ap.parse_args()
    if a.controllers:
        bad = [c for c in a.controllers if c not in CONTROLLERS]
        if bad:
            ap.error(f"unknown controllers {bad}; valid: {list(CONTROLLERS)}")
        for c in list(CONTROLLERS):
            if c not in a.controllers:
                del CONTROLLERS[c]
    out = {}
    if a.table in ("budget", "all"):
        out["budget"] = budget(a.duration)
    if a.table in ("robust", "all"):
        out["robust"] = robust(a.duration, a.only)
    if a.table in ("extra", "all"):
        out["extra"] = extra(a.duration, a.only)
    if a.table in ("gains", "all"):
        out["gains"] = gains(a.duration)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=1)
    if a.markdown:
        with open(a.markdown, "w") as f:
            f.write(markdown(out))


if __name__ == "__main__":
    main()
