"""C3's convergence on the ``paper`` scenario: payload sweep, settling, and a hold at the end.

Run:  python studies/c3_convergence.py [--payloads 0 0.5 1.1 1.5] [--duration 60] [--hold 20]
      [--controller C3|C3-gradient|C3-paper] [--json out.json] [--options "{...}"]
      [--controller-robot FILE] [--plant "{...}"]

The fig8 (periodic) trajectory of the ``paper`` scenario with the payload at the tool point
swept (nothing else changed), for ``--duration`` s; then (``--hold`` > 0) the motion fades out
to q_home over 3 s (C⁴ smoothstep) and the robot holds still for ``--hold`` s. Printed per payload:
the e_θ / e_q RMSE over 5–25 s and 45–60 s (and their ratio), the learned payload mass at 2/5/10 s
and its error, every friction/J estimate's relative change after 5 s and the settling time into
a ±2 % band of its final motion value (``flexjoint.experiments.metrics.settling_time``; the
"final band" of the convergence criterion), how far it leaves its envelope over the last 20 s of
the motion (the last two fig8 periods: the band it finally stays in) after 5 s, its span over
45–60 s (60 s runs), and the
largest change of every estimate over the hold (in % of its value; the payload's centre of mass
relative to |c|). ``--controller-robot FILE`` gives the controller another robot file (e.g. the
``identified.toml`` of ``flexjoint identify friction``) while the plant stays the ``paper``
scenario's miro3. ``--plant`` changes the plant: fields of the scenario (a Python dict literal;
``friction`` takes a dict of factors), e.g. ``"{'stribeck_ratio': None, 'friction': {'sigma0': 1.0}}"``
for a plant without the Stribeck bump and with the model's σ₀.
"""

from __future__ import annotations

import argparse
import ast
import json
from dataclasses import dataclass, replace

import numpy as np

import flexjoint
from flexjoint.control import make_controller
from flexjoint.experiments.metrics import settling_time
from flexjoint.experiments.paper import PAPER_LAW_OPTIONS
from flexjoint.sim import Plant, get_scenario, simulate
from flexjoint.trajectory import periodic
from flexjoint.trajectory.base import Trajectory, fade_in

CONTROLLERS = {"C3": {}, "C3-gradient": {"adaptation_law": "gradient"}, "C3-paper": dict(PAPER_LAW_OPTIONS)}
ESTIMATES = ("J_hat", "Phi0_hat", "Phi1_hat", "Phi2_hat")


@dataclass(frozen=True, eq=False)
class ThenHold(Trajectory):
    """``base`` (a trajectory relative to q_home) faded out to q_home from ``t_stop`` over ``ramp``."""

    base: object
    t_stop: float
    ramp: float
    duration: float

    @property
    def n(self):
        return self.base.n

    def _evaluate_many(self, ts):
        out = self.base.evaluate_many(ts)
        out[:, 0] -= self.base.q_home
        late = out.copy()
        fade_in(late, ts - self.t_stop, self.ramp)  # b((t − t_stop)/ramp)·s
        out -= late
        out[:, 0] += self.base.q_home
        return out

    def describe(self):
        return {"kind": "periodic_then_hold", "base": self.base.describe(), "t_stop": self.t_stop,
                "ramp": self.ramp, "duration": self.duration}


def plant_scenario(payload, plant=None):
    """The ``paper`` scenario with ``payload`` kg and the field overrides ``plant`` (a dict)."""
    sc = replace(get_scenario("paper"), payload_kg=payload)
    plant = dict(plant or {})
    if "friction" in plant:
        sc = replace(sc, friction=replace(sc.friction, **plant.pop("friction")))
    return replace(sc, **plant)


def run(payload, duration, hold, opts, controller_robot=None, plant=None):
    m = flexjoint.load_robot("miro3")
    mc = flexjoint.load_robot(controller_robot) if controller_robot else m
    sc = plant_scenario(payload, plant)
    base = periodic(m.q_home, duration=duration)
    traj = ThenHold(base, duration, 3.0, duration + 3.0 + hold) if hold > 0 else base
    c = make_controller("adaptive", mc, **opts)
    res = simulate(Plant(sc.plant_model(m)), c, traj, traj.duration, rate_hz=sc.rate_hz, sensors=sc.sensors,
                   u_max=sc.u_max(m))
    t = res.t
    out = {"payload_kg": payload, "status": res.status}
    for w in ((5.0, 25.0), (45.0, 60.0), (5.0, duration)):
        if w[1] <= duration:
            key = f"{w[0]:g}-{w[1]:g}s"
            out[f"rmse_e_theta_deg_{key}"] = np.rad2deg(res.rmse("e_theta", *w)).tolist()
            out[f"rmse_e_q_deg_{key}"] = np.rad2deg(res.rmse("e_q", *w)).tolist()
    if "payload_mass" in res.signals:
        pm = res["payload_mass"]
        for tt in (2.0, 5.0, 10.0, duration):
            out[f"payload_mass_at_{tt:g}s"] = float(pm[np.searchsorted(t, tt) - 1])
    km = np.searchsorted(t, duration) - 1  # end of the motion
    k5 = np.searchsorted(t, 5.0)
    sig = {k: res[k] for k in ESTIMATES if k in res.signals}
    if "payload_mass" in res.signals:
        sig["payload_mass"] = res["payload_mass"][:, None]
    settle = {}
    after5 = {}
    for k, x in sig.items():
        fin = x[km]
        settle[k] = [settling_time(t[:km + 1], x[:km + 1, j], 0.02) for j in range(x.shape[1])]
        after5[k] = (np.max(np.abs(x[k5:km + 1] - fin), axis=0) / np.abs(fin)).tolist()
    out["settling_time_2pct_s"] = settle
    out["max_rel_dev_from_final_after_5s"] = after5
    if duration >= 25.0:
        # the band each estimate finally stays in: its envelope over the last two periods of the
        # motion (10 s each), and how far it leaves that envelope from 5 s on (relative to |x_final|)
        ke = np.searchsorted(t, duration - 20.0)
        env = {}
        for k, x in sig.items():
            lo, hi = x[ke:km + 1].min(axis=0), x[ke:km + 1].max(axis=0)
            seg = x[k5:km + 1]
            env[k] = (np.max(np.maximum(np.maximum(lo - seg, seg - hi), 0.0), axis=0) / np.abs(x[km])).tolist()
        out["max_rel_outside_final_envelope_after_5s"] = env
    if duration >= 60.0:
        k45 = np.searchsorted(t, 45.0)
        out["span_45_60s_rel"] = {k: (np.ptp(x[k45:km + 1], axis=0) / np.abs(x[km])).tolist() for k, x in sig.items()}
    if hold > 0:
        kh = np.searchsorted(t, duration + 3.0)
        drift = {k: (np.ptp(x[kh:], axis=0) / np.abs(x[kh])).tolist() for k, x in sig.items()}
        if "payload_com_x" in res.signals:
            c3 = np.stack([res[f"payload_com_{a}"] for a in "xyz"], axis=1)[kh:]
            drift["payload_com"] = float(np.max(np.linalg.norm(c3 - c3[0], axis=1)) / max(np.linalg.norm(c3[0]), 1e-9))
            pg = res["payload_mass"][kh:]
        out["hold_rel_change"] = drift
        out["hold_rmse_e_q_deg"] = np.rad2deg(res.rmse("e_q", duration + 3.0, traj.duration)).tolist()
    return out


def _f(v):
    return "/".join(f"{x:.4f}" for x in v)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--payloads", type=float, nargs="+", default=[0.0, 0.5, 1.1, 1.5])
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--hold", type=float, default=20.0)
    ap.add_argument("--controller", default="C3", choices=sorted(CONTROLLERS))
    ap.add_argument("--options", default="{}", help="extra controller options (a Python dict literal)")
    ap.add_argument("--controller-robot", default=None, help="robot file the controller uses (the plant stays miro3)")
    ap.add_argument("--plant", default="{}", help="scenario fields of the plant (a Python dict literal)")
    ap.add_argument("--json")
    a = ap.parse_args()
    opts = {**CONTROLLERS[a.controller], **ast.literal_eval(a.options)}
    rows = []
    for p in a.payloads:
        r = run(p, a.duration, a.hold, opts, a.controller_robot, ast.literal_eval(a.plant))
        rows.append(r)
        e1 = r.get("rmse_e_theta_deg_5-25s")
        e2 = r.get("rmse_e_theta_deg_45-60s")
        line = f"{a.controller} payload {p:.2f} kg {r['status']}: e_th 5-25 s {_f(e1)}"
        if e2:
            line += f", 45-60 s {_f(e2)}, ratio {_f(np.array(e1) / np.array(e2))}"
        if "payload_mass_at_5s" in r:
            line += f"; m^ 2/5/10 s {r['payload_mass_at_2s']:.3f}/{r['payload_mass_at_5s']:.3f}/{r['payload_mass_at_10s']:.3f}"
        print(line, flush=True)
        print("   max |x - x_final|/|x_final| after 5 s:", {k: _f(v) for k, v in r["max_rel_dev_from_final_after_5s"].items()})
        if "max_rel_outside_final_envelope_after_5s" in r:
            print("   max distance outside the last 20 s envelope after 5 s / |x_final|:",
                  {k: _f(v) for k, v in r["max_rel_outside_final_envelope_after_5s"].items()})
        if "span_45_60s_rel" in r:
            print("   span over 45-60 s / |x_final|:", {k: _f(v) for k, v in r["span_45_60s_rel"].items()})
        print("   settling (2 %) [s]:", {k: "/".join(f"{x:.1f}" for x in v) for k, v in r["settling_time_2pct_s"].items()})
        if "hold_rel_change" in r:
            print("   hold: rel. change", {k: (_f(v) if isinstance(v, list) else f"{v:.4f}") for k, v in r["hold_rel_change"].items()},
                  "e_q RMSE", _f(r["hold_rmse_e_q_deg"]), flush=True)
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"controller": a.controller, "options": opts, "controller_robot": a.controller_robot,
                       "plant": ast.literal_eval(a.plant), "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()
