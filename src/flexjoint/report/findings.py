"""The paper's four findings, checked against ``summary.json`` numbers (no simulation here).

Each check returns ``{"id", "claim", "holds": True/False/None, "evidence"}``; ``None`` when
the needed runs are missing or failed. Thresholds are stated in the evidence text.
"""

from __future__ import annotations

import numpy as np

from ..sim.result import COMPLETED

__all__ = ["evaluate_findings", "CONVERGED_DEG"]

#: p2p "converged to zero": mean |e_θ| over the last second below this [deg] (≈ 30 encoder counts)
CONVERGED_DEG = 1e-3


def _ctrl(summary, exp, key):
    e = summary.get("experiments", {}).get(exp)
    if not e:
        return None
    c = e["controllers"].get(key)
    # completed runs count (a saturated/oscillating run has complete metrics; its status is shown)
    if not c or c.get("status") not in COMPLETED or c.get("rmse_e_theta_deg") is None:
        return None
    return c


def _fmt(v):
    return "[" + ", ".join(f"{x:.4g}" for x in v) + "]"


def _f_periodic(summary):
    claim = "C3 (adaptive) has the lowest e_θ RMSE on the periodic trajectory (paper: < 0.006°)"
    cs = {k: _ctrl(summary, "fig8", k) for k in ("pid", "cascaded", "adaptive")}
    if any(v is None for v in cs.values()):
        missing = [k for k, v in cs.items() if v is None]
        return {"id": "periodic_accuracy", "claim": claim, "holds": None,
                "evidence": f"fig8 runs missing or not ok: {', '.join(missing)}"}
    r = {k: np.array(v["rmse_e_theta_deg"]) for k, v in cs.items()}
    rq = {k: np.array(v.get("rmse_e_q_deg") or [np.nan]) for k, v in cs.items()}
    lowest = bool(np.all(r["adaptive"] <= np.minimum(r["pid"], r["cascaded"])))
    below = bool(np.all(r["adaptive"] < 0.006))
    lowest_q = bool(np.all(rq["adaptive"] <= np.minimum(rq["pid"], rq["cascaded"])))
    ev = (f"RMSE e_θ [deg] per joint over {summary['experiments']['fig8']['window_s']} s: "
          + "; ".join(f"{k} {_fmt(v)}" for k, v in r.items())
          + f". Lowest on every joint: {'yes' if lowest else 'no'}; below 0.006° on every joint: "
          + f"{'yes' if below else 'no'}. Link side, RMSE e_q [deg]: "
          + "; ".join(f"{k} {_fmt(v)}" for k, v in rq.items())
          + f"; C3 lowest on every joint: {'yes' if lowest_q else 'no'}."
          + "".join(f" Run status of {k}: {v['status']}." for k, v in cs.items() if v.get("status") != "ok"))
    for key, text in (("adaptive_paper_law", "C3 with the paper's law as written"),
                      ("adaptive_i0", "C3 with ι = 0 (no ŝ_θ injection)"),
                      ("adaptive_paper_z1", "C3 with the paper's ẑ₁ observer")):
        v = _ctrl(summary, "fig8", key)
        if v is not None:
            r0 = np.array(v["rmse_e_theta_deg"])
            ev += (f" Beside it, {text}: {_fmt(r0)}; lowest on every joint: "
                   f"{'yes' if np.all(r0 <= np.minimum(r['pid'], r['cascaded'])) else 'no'}; below 0.006°: "
                   f"{'yes' if np.all(r0 < 0.006) else 'no'}.")
    return {"id": "periodic_accuracy", "claim": claim, "holds": lowest and below, "evidence": ev,
            "parts": {"lowest": lowest, "below_0.006": below, "lowest_e_q": lowest_q}}


def _f_step(summary):
    claim = "C2 (cascaded) damps the τ₁ oscillation after the step better than C1 (PID)"
    p, c = _ctrl(summary, "fig3", "pid"), _ctrl(summary, "fig3", "cascaded")
    if p is None or c is None or "tau1_osc_rms_Nm" not in p or "tau1_osc_rms_Nm" not in c:
        return {"id": "step_damping", "claim": claim, "holds": None, "evidence": "fig3 runs missing, not ok or too short"}
    holds = c["tau1_osc_rms_Nm"] < p["tau1_osc_rms_Nm"]
    if "tau1_settling_time_s" in c and "tau1_settling_time_s" in p:
        holds = holds and c["tau1_settling_time_s"] < p["tau1_settling_time_s"]
    ev = (f"τ₁ − τ₁,ss over 4.0–4.4 s: PID RMS {p['tau1_osc_rms_Nm']:.3g} Nm, peak {p['tau1_osc_peak_Nm']:.3g} Nm, "
          f"{p['tau1_zero_crossings']} sign changes, settles (within 1 Nm) after {p.get('tau1_settling_time_s', float('nan')) * 1e3:.0f} ms; "
          f"cascaded RMS {c['tau1_osc_rms_Nm']:.3g} Nm, peak {c['tau1_osc_peak_Nm']:.3g} Nm, "
          f"{c['tau1_zero_crossings']} sign changes, settles after {c.get('tau1_settling_time_s', float('nan')) * 1e3:.0f} ms. "
          "Holds = smaller RMS and shorter settling.")
    return {"id": "step_damping", "claim": claim, "holds": bool(holds), "evidence": ev}


#: statuses of a run that has no result yet (missing, being saved, stopped by Ctrl-C): a finding
#: that needs it is "not evaluated", never "does not hold"
NOT_RUN = ("missing", "incomplete", "interrupted")


def _f_robust(summary):
    claim = "C2 (cascaded) stays stable for every fig5/fig6 variant (τ̂_d 40–100 %, τ̂_f 0–100 %)"
    rows, ok_all, missing = [], True, []
    for exp in ("fig5", "fig6"):
        e = summary.get("experiments", {}).get(exp)
        if not e:
            missing.append(exp)
            continue
        for k, c in e["controllers"].items():
            st = c.get("status")
            mx = c.get("max_abs_e_theta_deg")
            if st in NOT_RUN:  # no result: neither stable nor unstable
                missing.append(f"{exp} {k}")
                rows.append(f"{k}: {st}")
                continue
            stable = st in ("ok", "saturated", "noisy") and mx is not None and max(mx) < 1.0
            ok_all &= stable
            rows.append(f"{k}: {st}" + (f", max|e_θ| {max(mx):.3g}°" if mx else "")
                        + (f" ({c.get('message')})" if c.get("message") else ""))
    if missing and not rows:
        return {"id": "robustness", "claim": claim, "holds": None, "evidence": "fig5/fig6 not run"}
    ev = "; ".join(rows) + ". Stable = run completed and max |e_θ| < 1° in the window."
    if not ok_all:  # a variant that ran and is unstable settles it, whatever is missing
        return {"id": "robustness", "claim": claim, "holds": False, "evidence": ev
                + (f" Not run: {', '.join(missing)}." if missing else "")}
    if missing:
        return {"id": "robustness", "claim": claim, "holds": None,
                "evidence": f"runs missing: {', '.join(missing)}. " + ev}
    return {"id": "robustness", "claim": claim, "holds": True, "evidence": ev}


def _f_p2p(summary):
    claim = "C3's point-to-point error converges to zero while C1 and C2 keep a steady-state error"
    cs = {k: _ctrl(summary, "fig10", k) for k in ("pid", "cascaded", "adaptive")}
    if cs["adaptive"] is None or "mean_abs_e_theta_last1s_deg" not in cs["adaptive"]:
        return {"id": "p2p_convergence", "claim": claim, "holds": None,
                "evidence": "fig10 adaptive run missing, not ok or too short"}

    def last(c, sig):  # per joint; a metric that is not there never exceeds the threshold
        return np.array(c.get(f"mean_abs_{sig}_last1s_deg") or [0.0])

    # "position error" = motor side e_θ (what the paper plots) AND link side e_q (what the robot
    # does): C3 must converge in both; C1/C2 keep an error if either stays above the threshold
    # (C1 is a motor-side PID: its integrator zeroes e_θ, the link keeps the elastic deflection
    # error of its unknown load in e_q).
    a, aq = last(cs["adaptive"], "e_theta"), last(cs["adaptive"], "e_q")
    sl = slice(1, None) if a.size > 1 else slice(None)
    conv = bool(np.all(a[sl] < CONVERGED_DEG) and np.all(aq[sl if aq.size > 1 else slice(None)] < CONVERGED_DEG))
    parts = [f"adaptive e_θ {_fmt(a)}, e_q {_fmt(aq)}"]
    others_keep = True  # C1 and C2 keep a steady-state error (not below the threshold)
    for k in ("pid", "cascaded"):
        if cs[k] is not None and "mean_abs_e_theta_last1s_deg" in cs[k]:
            o, oq = last(cs[k], "e_theta"), last(cs[k], "e_q")
            parts.append(f"{k} e_θ {_fmt(o)}, e_q {_fmt(oq)}")
            others_keep &= bool(np.any(o[sl] >= CONVERGED_DEG)
                                or np.any(oq[sl if oq.size > 1 else slice(None)] >= CONVERGED_DEG))
    for key, text in (("adaptive_paper_law", "C3 with the paper's law as written"), ("adaptive_i0", "C3 with ι = 0"),
                      ("adaptive_paper_z1", "C3 with the paper's ẑ₁ observer")):
        v = _ctrl(summary, "fig10", key)
        if v is not None and "mean_abs_e_theta_last1s_deg" in v:
            parts.append(f"{text} e_θ {_fmt(last(v, 'e_theta'))}, e_q {_fmt(last(v, 'e_q'))}")
    ev = ("mean |e_θ| and |e_q| over the last 1 s of 0–15 s [deg]: " + "; ".join(parts)
          + f". C3 converged (e_θ and e_q of joints 2–3 below {CONVERGED_DEG:g}°): {'yes' if conv else 'no'}; "
          + f"C1 and C2 keep a steady-state error (e_θ or e_q ≥ {CONVERGED_DEG:g}° on joint 2 or 3): "
          + f"{'yes' if others_keep else 'no'}. Holds = both.")
    return {"id": "p2p_convergence", "claim": claim, "holds": conv and others_keep, "evidence": ev,
            "parts": {"converged": conv, "others_keep_error": others_keep}}


def evaluate_findings(summary: dict) -> list[dict]:
    """The four findings of the paper checked against a summary (see the module docstring).

    Parameters
    ----------
    summary : dict
        The content of ``summary.json``.
    """
    return [_f_periodic(summary), _f_step(summary), _f_robust(summary), _f_p2p(summary)]


#: What flexjoint's C3 ("C3 adaptive") changes relative to the paper's Controller 3 ("C3 (paper's
#: law)" in the reproduction), and why: (topic, paper, flexjoint, why). Rendered by the report.
C3_CHANGES = (
    ("model terms q̈, q⃛", "from the nominal rigid-body model (Remark 4)",
     "from the model of the current estimate γ̂_q (CRBA/ABA/jet on a tree rebuilt from γ̂_q)",
     "under an unknown payload the nominal q̈ is biased at rest (−1.05/−3.81 rad/s² on joints 2/3), which "
     "biases θ̂̇_d and leaves a steady-state e_θ of ≈ 0.03° on point-to-point"),
    ("update law of γ̂_q", "Γ_q Y_q A⁻¹K s_q (no transpose, weighted by A⁻¹K)",
     "Γ Y_qᵀ s_q (SPEC §4, corrected)", "the Lyapunov derivative of ½s_qᵀMs_q carries no A⁻¹K: the paper's "
     "weighting leaves a sign-indefinite residual"),
    ("adapted parameters", "all 10n rigid-body parameters",
     "the 10 parameters of a payload body on the tool body (option: all)",
     "the motion cannot tell most of the 10n parameters apart; the payload is what is unknown"),
    ("gain Γ_q = 2 (Table III)", "× identity on raw parameters (kg, kg m, kg m²)",
     "on the normalised pseudo-inertia of each body (Γ_b = Γ_q (AᵀA)⁻¹)",
     "one dimensionless meaning for every parameter; the consistency projection is then the Γ⁻¹-metric "
     "projection, which keeps Theorem 2's Lyapunov argument"),
    ("physical consistency", "none (γ̂_q may leave the set of real bodies)",
     "projection onto positive definite pseudo-inertias after every update (composite law: of the second moments)",
     "M̂(q) ≻ 0 for every q; in the paper scenario the unprojected estimate becomes physically impossible within 0.2 s"),
    ("friction observers (38)", "ẑ̇₀ = θ̇ − Ψẑ₀ + ŝ_θ, ẑ̇₁ = θ̇ − Ψẑ₁ − ŝ_θ (SPEC's correction: − Ψŝ_θ)",
     "scaled: ẑ̇₀ = θ̇ − Ψẑ₀ + ιŝ_θ, ẑ̇₁ = θ̇ − Ψẑ₁ − ι(Ψ/κ)ŝ_θ with κ = 1000 1/s, ι = 0.5 "
     "(the others stay options)",
     "SPEC's Lyapunov argument holds exactly for every κ > 0, ι ∈ (0, 1] (V_a weights 1/ι, κ/ι); SPEC's κ = 1 "
     "adds a velocity gain Φ₁Ψ that a 3 kHz loop with a 200 Hz velocity filter cannot carry (limit cycle at "
     "the torque limit); the sampled-data analysis (control/stability.py) chose κ, ι: stable with up to 2 "
     "samples of delay, where the paper's form oscillates"),
    ("gains Γ_θ, Γ₀, Γ₁, Γ₂ (Table III: 2, 1000, 1000, 1000)", "on raw parameters (kg m², Nm/rad, Nm s/rad)",
     "relative to the identified values (Γ_eff = Γ·x_nom²), Γ₀..₂ = 3; estimates kept within 0.5–2 × identified",
     "on raw parameters Φ̂₀ moves by ~1e-5 relative in 80 s (the friction mismatch stays the largest error); "
     "Table III's 1000 in the relative metric oscillates (onset 100–300); a constant diagonal gain keeps the "
     "Lyapunov argument"),
    ("what the laws learn from", "the tracking errors only (46), constant gains",
     "also the measured joint torque: the filtered link and motor prediction errors with a least-squares gain "
     "P = Λ⁻¹, Λ ⪰ Γ⁻¹ (composite adaptation, control/composite.py; the consistency projection then changes "
     "only the second moments)",
     "the tracking errors shrink as the estimates improve, so the gradient laws converge in tens of seconds "
     "(fig8 with 1.1 kg: e_θ 0.0049/0.0105° on joints 2/3 over 5–25 s); with the prediction errors the payload "
     "and the Coulomb friction are learned within ~2 s (0.0016°) and nothing drifts over a hold; V gains "
     "−½γ̃ᵀWᵀRWγ̃ ≤ 0"),
    ("κ of the scaled observer", "—", "per joint, κ = 1000 1/s capped so that the injected gain at 1 rad/s is ≤ ½ k_D "
     "(z1_kappa=\"auto\"; miro3: 1000 on every joint)",
     "on light joints (panda's wrist) κ = 1000 injects 5.6 k_D: a 231 Hz mode, measured and predicted"),
    ("transport delay of the measurements", "— (none assumed)",
     "a 3-sample motor-side predictor before the law (delay_samples=3; control/delay.py): the delayed θ, τ, θ̇, τ̇ "
     "propagated over the commands sent since, with a 20 Hz estimate of the unexplained motor force",
     "without it the law oscillates with an undeclared delay of 3 samples (ρ = 1.027, a ~120 Hz torque-loop mode of "
     "joint 3); with it ρ < 1 for a true delay of 0–3 samples (also with J 20 % off), and fig8 e_θ changes by "
     "< 4 % at zero delay"),
)


def learned_payload(summary: dict) -> dict | None:
    """C3's learned payload from the fig7 metrics of a summary (None if not there)."""
    c = summary.get("experiments", {}).get("fig7", {}).get("controllers", {}).get("adaptive")
    if not c or "payload_mass_final_kg" not in c:
        return None
    return {k: v for k, v in c.items() if k.startswith("payload_")}


def true_estimates(scenario: str, robot: str = "miro3") -> dict:
    """The plant's values of everything C3 estimates, in the terms of its signals.

    ``J_hat`` (the plant's J), ``Phi1_hat`` (σ₁), ``Phi2_hat`` (σ₁ + f_v) per joint, and
    :func:`true_payload`'s entries. ``Phi0_hat`` is the plant's Coulomb level in the model's terms,
    σ₀,nom · f_c,plant / f_c,nom: in sliding the model's friction is Φ̂₀ẑ₀ = Φ̂₀/σ₀,nom · h_z,nom,
    so this is the Φ̂₀ with which it equals the plant's Coulomb friction (C3's internal
    ``Phi0_hat`` is ĉσ₀,nom, the learned Coulomb scale × σ₀). The plant's σ₀ itself shapes only
    the presliding transition, and sliding does not identify it. Where the plant's LuGre has a
    Stribeck bump the model has not (``paper``), Φ̂₁ and Φ̂₂ settle at a least-squares fit of what
    the model cannot represent; their lines are the plant's parameters, for comparison.
    """
    from .. import load_robot
    from ..sim import get_scenario

    nom = load_robot(robot)
    pl = get_scenario(scenario).plant_model(nom)
    fr = pl.friction
    phi0 = nom.friction.sigma0 * fr.f_c / nom.friction.f_c
    return {"J_hat": [float(x) for x in pl.J], "Phi0_hat": phi0.tolist(), "Phi1_hat": fr.sigma1.tolist(),
            "Phi2_hat": fr.sigma2.tolist(), **true_payload(scenario, robot)}


def true_payload(scenario: str, robot: str = "miro3") -> dict:
    """The payload the scenario puts on the tool body, in the terms of C3's learned payload.

    From the plant model minus the nominal one (both ``rbd.tree_params``, tool body): ``{"payload_mass":
    Δm [kg], "payload_com_x/y/z": Δh/Δm [m] (tool joint frame)}`` — the values the learned
    ``payload_*`` signals of C3 converge to when the payload is learned exactly (COM 0 when Δm = 0).
    """
    from .. import load_robot
    from ..robot import rbd
    from ..sim import get_scenario

    nom = load_robot(robot)
    pl = get_scenario(scenario).plant_model(nom)
    o = 10 * int(nom.tool_joint)
    d = rbd.tree_params(pl.tree)[o:o + 10] - rbd.tree_params(nom.tree)[o:o + 10]
    dm = float(d[0])
    com = [float(d[1 + k] / dm) if dm != 0.0 else 0.0 for k in range(3)]
    return {"payload_mass": dm, "payload_com_x": com[0], "payload_com_y": com[1], "payload_com_z": com[2]}
