"""What C3's motor-side data say about the friction parameters, and when: the information matrix over time.

Run:  python studies/c3_friction_information.py [--payload 1.1] [--duration 60]
      [--times 1 2 3 4 5 6 7 8 10 15 20 30 60] [--controller-robot FILE] [--reversal-forgetting C]
      [--options "{...}"] [--json out.json]

The fig8 (periodic) trajectory of the ``paper`` scenario with the payload at the tool point, C3
with its defaults (the composite law). The run is cut into chunks of 0.05 s; after each chunk the
study reads the law's own motor-side information matrix Λ of every joint (the ``PFL`` segment of
C3's packed buffer, control/composite.py) and the estimates. In the relative metric of the law
(ρ = x/x_nom, x = Φ₀, Φ₁, Φ₂; Λ_ρ = D Λ D with D = diag(x_nom); the prior is Λ₀,ρ = 1/Γ, 1/3 with the defaults)
it prints, per joint and at each of ``--times``:

- ``P_v/Γ``: the law's gain along the σ₁ direction v (Φ₀ and f_v = Φ₂ − Φ₁ fixed, v ∝ (0, σ₂, σ₁)
  in ρ), vᵀP_ρv, as a fraction of the prior's Γ: 1 is "no information beyond the prior", 0.5 "the
  data weigh as much as the prior", ≪ 1 "the data determine it";
- the eigenvalues of the data part Δ_ρ = Λ_ρ − Λ₀,ρ of the friction block (3 × 3);
- Φ̂₁ and Φ̂₂ relative to their identified values, and their distance to the value at the end of
  the motion (in % of it).

Then per joint: the velocity reversals of the reference, the time the σ₁ direction is first
excited (P_v/Γ ≤ 0.5), and the settling time of Φ̂₁, Φ̂₂ into ±2 % of their final value, from the
start and from that excitation.

``--controller-robot FILE`` gives C3 another robot file (e.g. the ``identified.toml`` of
``flexjoint identify friction``, whose LuGre model has the identified σ₀, σ₁, f_c, f_l, f_v and
Stribeck f_s, v_s) while the plant stays the ``paper`` scenario's miro3.

``--reversal-forgetting C`` (0 < C ≤ 1) is a prototype of another forgetting, emulated between
the chunks (not a law C3 ships): when a joint's measured |θ̇| falls below the excitation gate's
v_g, the fraction C of its data information along the σ₁ direction is forgotten, so each velocity
reversal replaces what the earlier ones said instead of adding to it.
"""

from __future__ import annotations

import argparse
import ast
import json
from dataclasses import replace

import numpy as np

import flexjoint
from flexjoint.control import make_controller
from flexjoint.experiments.metrics import settling_time
from flexjoint.sim import Plant, get_scenario, simulate
from flexjoint.trajectory import periodic

CHUNK = 150  # samples per chunk at 3 kHz: 0.05 s


def _forget_sigma1(V, nom, grel, i, c):
    """Remove the fraction c of joint i's data information along the σ₁ direction (the prototype of
    ``--reversal-forgetting``): Δ_ρ ← Δ_ρ − c (Δ_ρv)(Δ_ρv)ᵀ/(vᵀΔ_ρv), which keeps Δ_ρ ⪰ 0 for c ≤ 1."""
    x = nom[1:, i]
    D = np.diag(x)
    Di = np.diag(1.0 / x)
    L0 = np.diag(1.0 / grel[:, i])
    v = np.array([0.0, x[2], x[1]])
    v /= np.linalg.norm(v)
    Lm = V["PFL"][i]
    dl = D @ Lm[1:, 1:] @ D - L0
    a = dl @ v
    s = v @ a
    if s <= 0.0:
        return
    dl -= c * np.outer(a, a) / s
    Lm[1:, 1:] = Di @ (L0 + 0.5 * (dl + dl.T)) @ Di
    V["PF"][i] = np.linalg.inv(Lm)


def run(payload, duration, controller_robot=None, opts=None, reversal_forgetting=0.0):
    """Run fig8 and return the time, Λ and estimate snapshots and the reference velocity.

    ``reversal_forgetting`` c > 0 emulates, between the 0.05 s chunks, a law that forgets the
    fraction c of the σ₁ information each time a joint's measured |θ̇| falls below the excitation
    gate's v_g (a reversal begins), so that each reversal replaces what the earlier ones said
    instead of adding to it (a prototype: the shipped law has no such term).
    """
    m = flexjoint.load_robot("miro3")
    mc = flexjoint.load_robot(controller_robot) if controller_robot else m
    sc = replace(get_scenario("paper"), payload_kg=payload)
    traj = periodic(m.q_home, duration=duration)
    c = make_controller("adaptive", mc, **(opts or {}))
    V = c._pk.views
    snaps = {"t": [], "L": [], "Phi": []}
    nom = np.stack([c.nominal["J"], c.nominal["Phi0"], c.nominal["Phi1"], c.nominal["Phi2"]])  # (4, n)
    # the prior gains in the relative metric, Γ_eff / x_nom² (3 with the defaults)
    grel = np.stack([c.Gamma_effective[k] for k in ("gamma_0", "gamma_1", "gamma_2")]) / nom[1:] ** 2
    vg = c.composite["composite_gate"]
    sliding = np.zeros(nom.shape[1], bool)
    ref = {"t": [], "dq_d": [], "Phi1_hat": [], "Phi2_hat": [], "Phi0_hat": []}

    def sink(k0, t, sig):
        snaps["t"].append(float(t[-1]))
        snaps["L"].append(V["PFL"].copy())
        snaps["Phi"].append(np.stack([sig[k][-1] for k in ("Phi0_hat", "Phi1_hat", "Phi2_hat")]))
        for k in ("dq_d", "Phi0_hat", "Phi1_hat", "Phi2_hat"):
            ref[k].append(sig[k][::10])
        ref["t"].append(t[::10])
        if reversal_forgetting > 0.0:
            for i in range(nom.shape[1]):
                v = np.abs(sig["dtheta_m"][:, i])
                if sliding[i] and v.min() < vg:
                    _forget_sigma1(V, nom, grel, i, reversal_forgetting)
                sliding[i] = v[-1] >= vg

    res = simulate(Plant(sc.plant_model(m)), c, traj, duration, rate_hz=sc.rate_hz, sensors=sc.sensors,
                   u_max=sc.u_max(m), chunk_samples=CHUNK, sink=sink)
    return (res.status, np.array(snaps["t"]), np.array(snaps["L"]), np.array(snaps["Phi"]),
            {k: np.concatenate(v) for k, v in ref.items()}, nom, grel)


def analyse(t, L, Phi, ref, nom, grel, times):
    """Per-joint tables (see the module docstring)."""
    n = nom.shape[1]
    out = []
    for i in range(n):
        x = nom[1:, i]  # Φ₀, Φ₁, Φ₂ identified
        D = np.diag(x)
        L0 = np.diag(1.0 / grel[:, i])  # the prior Λ₀ in the relative metric
        v = np.array([0.0, x[2], x[1]])
        v /= np.linalg.norm(v)
        gv = 1.0 / (v @ L0 @ v)  # the prior's gain along v
        rows = []
        pv = np.empty(t.size)
        for k in range(t.size):
            Lr = D @ L[k, i, 1:, 1:] @ D
            pv[k] = v @ np.linalg.solve(Lr, v) / gv
        fin = Phi[-1, :, i]
        for tt in times:
            k = min(np.searchsorted(t, tt - 1e-9), t.size - 1)
            Lr = D @ L[k, i, 1:, 1:] @ D
            ev = np.linalg.eigvalsh(Lr - L0)
            rows.append({"t": float(t[k]), "P_v_over_Gamma": float(pv[k]), "eig_data": ev.tolist(),
                         "Phi1_rel": float(Phi[k, 1, i] / x[1]), "Phi2_rel": float(Phi[k, 2, i] / x[2]),
                         "Phi1_dev_pct": float(100 * (Phi[k, 1, i] - fin[1]) / fin[1]),
                         "Phi2_dev_pct": float(100 * (Phi[k, 2, i] - fin[2]) / fin[2])})
        dq = ref["dq_d"][:, i]
        tr = ref["t"]
        rev = tr[1:][(np.sign(dq[1:]) != np.sign(dq[:-1])) & (tr[1:] > 0.05)]
        exc = np.flatnonzero(pv <= 0.5)
        t_exc = float(t[exc[0]]) if exc.size else float("nan")
        st = {}
        for key in ("Phi1_hat", "Phi2_hat"):
            s = settling_time(tr, ref[key][:, i], 0.02)
            st[key] = {"from_start_s": s, "from_excitation_s": s - t_exc}
        out.append({"joint": i + 1, "rows": rows, "reversals_s": rev.round(2).tolist(),
                    "first_excited_s": t_exc, "settling": st, "final_rel": (fin / x).tolist()})
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--payload", type=float, default=1.1)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--times", type=float, nargs="+", default=[1, 2, 3, 4, 5, 6, 7, 8, 10, 15, 20, 30, 60])
    ap.add_argument("--controller-robot", default=None, help="robot file C3 uses (the plant stays miro3)")
    ap.add_argument("--options", default="{}", help="controller options (a Python dict literal)")
    ap.add_argument("--reversal-forgetting", type=float, default=0.0,
                    help="prototype: forget this fraction of the σ₁ information at each reversal")
    ap.add_argument("--json")
    a = ap.parse_args()
    status, t, L, Phi, ref, nom, grel = run(a.payload, a.duration, a.controller_robot, ast.literal_eval(a.options),
                                                reversal_forgetting=a.reversal_forgetting)
    res = analyse(t, L, Phi, ref, nom, grel, a.times)
    print(f"C3 fig8 payload {a.payload} kg, {a.duration:g} s, controller robot {a.controller_robot or 'miro3'}: "
          f"{status}")
    for j in res:
        print(f"joint {j['joint']}: reversals of q_d at {j['reversals_s'][:6]} s; σ₁ direction first excited "
              f"(P_v/Γ ≤ 0.5) at {j['first_excited_s']:.2f} s; final Φ̂/identified "
              + "/".join(f"{v:.3f}" for v in j["final_rel"]))
        print("    t [s]  P_v/Γ   eig(Δ_ρ)                      Φ̂₁/id  Φ̂₂/id  Φ̂₁−fin  Φ̂₂−fin [%]")
        for r in j["rows"]:
            print(f"   {r['t']:5.2f}  {r['P_v_over_Gamma']:.4f}  " + " ".join(f"{e:9.3g}" for e in r["eig_data"])
                  + f"   {r['Phi1_rel']:.3f}  {r['Phi2_rel']:.3f}  {r['Phi1_dev_pct']:+6.1f}  {r['Phi2_dev_pct']:+6.1f}")
        s = j["settling"]
        print("    settling (±2 % of final): " + "; ".join(
            f"{k} {v['from_start_s']:.1f} s from the start, {v['from_excitation_s']:.1f} s from the excitation"
            for k, v in s.items()), flush=True)
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"payload_kg": a.payload, "duration": a.duration, "controller_robot": a.controller_robot,
                       "status": status, "joints": res}, f, indent=1)


if __name__ == "__main__":
    main()
