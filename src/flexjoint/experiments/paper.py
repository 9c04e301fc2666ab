"""The experiments of the paper's Sec. V (SPEC §10), one definition each.

==========  ==================================================================  ==============
id          what                                                                controllers
==========  ==================================================================  ==============
fig3        τ₁ after a +2° step of joint 1 at t = 4 s, shown over 4.0–4.4 s       C1, C2
fig5        C2 with the model part of τ_d scaled to 100/80/60/40 % (periodic)    C2
fig6        C2 with τ̂_f scaled to 100/70/30/0 % (periodic)                       C2
fig7        friction estimates Φ̂₀, Φ̂₁, Φ̂₂ of joints 2–3 and the learned payload   C3
            over 80 s (periodic)
fig8        e_θ and its RMSE on the periodic trajectory, window 5–40 s          C1, C2, C3
fig9        link torques on the periodic trajectory                             C1, C2, C3
fig10       e_θ and its RMSE on the point-to-point trajectory, 0–15 s           C1, C2, C3
==========  ==================================================================  ==============

Shared runs are simulated once (:func:`flexjoint.experiments.spec.expand_runs`): the nominal
C2 on the periodic trajectory serves fig5, fig6, fig8 and fig9; C1 and C3 on it serve fig8 and
fig9 (C3's 80 s run of fig7 also gives fig8's, whose window ends at 40 s).
"""

from __future__ import annotations

from .spec import Experiment, FigureSpec, Panel, RunSpec, TrajectorySpec

__all__ = ["EXPERIMENTS", "experiment_ids", "get_experiments", "CONTROLLER_LABELS"]

#: legend names of the three controllers of the paper
CONTROLLER_LABELS = {"pid": "C1 PID", "cascaded": "C2 cascaded", "adaptive": "C3 adaptive"}

PID = RunSpec.of("pid", CONTROLLER_LABELS["pid"], "pid")
CASCADED = RunSpec.of("cascaded", CONTROLLER_LABELS["cascaded"], "cascaded")
#: C3 as flexjoint ships it: the adapted model γ̂_q in every model term (q̈, q⃛, τ̂_d),
#: the payload learned on the tool body in the pseudo-inertia metric with the consistency
#: projection (control/inertial.py), and the scaled friction observer (ẑ̇₁ = θ̇ − Ψẑ₁ − ι(Ψ/κ)ŝ_θ,
#: κ = 1000 1/s, ι = 0.5: SPEC's Lyapunov argument holds exactly and the sampled, filtered loop is
#: stable, see control/stability.py), and the J/friction gains relative to the identified values
#: (``friction_gain_metric="relative"``, Γ₀..₂ = 3) as the prior gain of the composite law, which
#: adds the torque prediction errors of the link and motor equations with a least-squares gain
#: (``adaptation_law="composite"``, control/composite.py) — all of them the controller's defaults.
ADAPTIVE = RunSpec.of("adaptive", CONTROLLER_LABELS["adaptive"], "adaptive")
#: The paper's Controller 3 as written (Sec. IV): its observers (38) with ẑ̇₁ = θ̇ − Ψẑ₁ − ŝ_θ and
#: the full ŝ_θ injection, its update law γ̂̇_q = Γ_q Y_qᵀ A⁻¹K s_q (the transpose added so that
#: it type-checks) with Γ_q = 2 on the raw parameters of every body, no projection of γ̂_q, and
#: q̈, q⃛ from the nominal model (Remark 4), and Table III's Γ_θ, Γ₀..₂ on the raw parameters
#: (``friction_gain_metric="raw"``), and the gradient laws (46) with constant gains (no prediction
#: errors: ``adaptation_law="gradient"``). Shown beside C3, never instead.
PAPER_LAW_OPTIONS = {"z1_observer": "paper", "friction_injection": 1.0, "gamma_q_law": "paper",
                     "gamma_q_metric": "identity", "adapt_params": "all", "model_terms": "nominal",
                     "consistency": False, "friction_gain_metric": "raw", "delay_samples": 0,
                     "adaptation_law": "gradient"}
ADAPTIVE_PAPER = RunSpec.of("adaptive_paper_law", "C3-paper (the paper's law as written)", "adaptive",
                            **PAPER_LAW_OPTIONS)
ALL3 = (PID, CASCADED, ADAPTIVE)
ALL = ALL3 + (ADAPTIVE_PAPER,)

PERIODIC = TrajectorySpec.of("periodic")
POINT_TO_POINT = TrajectorySpec.of("point_to_point")
STEP = TrajectorySpec.of("step")  # +2° on joint 1 at t = 4 s (factory defaults = the paper's)

_PERIODIC_WINDOW = (5.0, 40.0)  # SPEC §10: RMSE window of the periodic trajectory


def _cascaded_variant(option: str, pct: int, tag: str, text: str) -> RunSpec:
    # 100 % is the nominal controller: same key as CASCADED, so the run is shared.
    if pct == 100:
        return RunSpec.of(f"{tag}_100", f"C2, {text} = 100 %", "cascaded")
    return RunSpec.of(f"{tag}_{pct}", f"C2, {text} = {pct} %", "cascaded", **{option: pct / 100})


def _variants_figure() -> tuple[FigureSpec, ...]:
    return (
        FigureSpec("e_theta_tau", (Panel("e_theta", (1, 2), (13.0, 17.0)), Panel("tau", (1, 2), (13.0, 17.0)))),
        FigureSpec("e_q", (Panel("e_q", (1, 2), (13.0, 17.0)),)),
    )


EXPERIMENTS: tuple[Experiment, ...] = (
    Experiment(
        id="fig3",
        title="Link torque τ₁ after a +2° step of joint 1 (C1 vs C2)",
        trajectory=STEP,
        duration=5.0,
        runs=(PID, CASCADED),
        window=(4.0, 5.0),
        figures=(
            FigureSpec("tau1", (Panel("tau", (0,), (4.0, 4.4)),)),
            FigureSpec("e_theta", (Panel("e_theta", (0,), (3.9, 5.0)), Panel("e_q", (0,), (3.9, 5.0)))),
        ),
        extra_metrics=("step_oscillation",),
        description="Paper: controller 2 'can superiorly damp oscillations of the link torques'.",
    ),
    Experiment(
        id="fig5",
        title="C2 robustness: model part of τ_d scaled to 100/80/60/40 % (periodic)",
        trajectory=PERIODIC,
        duration=40.0,
        runs=tuple(_cascaded_variant("model_scale", p, "tau_d", "τ̂_d/τ_d") for p in (100, 80, 60, 40)),
        window=_PERIODIC_WINDOW,
        figures=_variants_figure(),
        description="Paper: 'the controlled system with the controller 2 is very robust and keeps stability'.",
    ),
    Experiment(
        id="fig6",
        title="C2 robustness: friction compensation τ̂_f scaled to 100/70/30/0 % (periodic)",
        trajectory=PERIODIC,
        duration=40.0,
        runs=tuple(_cascaded_variant("friction_scale", p, "tau_f", "τ̂_f/τ_f") for p in (100, 70, 30, 0)),
        window=_PERIODIC_WINDOW,
        figures=_variants_figure(),
        description="Paper: same robustness claim as fig5, for the friction compensation.",
    ),
    Experiment(
        id="fig7",
        title="C3 friction estimates Φ̂₀, Φ̂₁, Φ̂₂ of joints 2–3 and learned payload (periodic, 80 s)",
        trajectory=PERIODIC,
        duration=80.0,
        runs=(ADAPTIVE, ADAPTIVE_PAPER),
        window=(5.0, 80.0),
        figures=(FigureSpec("estimates", (Panel("Phi0_hat", (1, 2)), Panel("Phi1_hat", (1, 2)),
                                          Panel("Phi2_hat", (1, 2)))),
                 FigureSpec("payload", (Panel("payload_mass", (0,)), Panel("payload_com_x", (0,)),
                                        Panel("payload_com_z", (0,))), settling=True),
                 FigureSpec("convergence", (Panel("J_hat", (0, 1, 2)), Panel("Phi0_hat", (0, 1, 2)),
                                            Panel("Phi1_hat", (0, 1, 2)), Panel("Phi2_hat", (0, 1, 2))),
                            settling=True)),
        extra_metrics=("estimates",),
        description=("Paper: estimates start at 100 % of the identified values and adapt slowly. Also shown: the "
                     "payload C3 has learned on the tool body (mass and centre of mass in the tool joint frame; "
                     "true 0.5 kg at (0, 0, 0.6) m), from γ̂_q − π₀ of that body, and every estimate against the "
                     "plant's value with its settling time (into ±2 % of its final value)."),
    ),
    Experiment(
        id="fig8",
        title="Motor-side tracking error e_θ and its RMSE on the periodic trajectory",
        trajectory=PERIODIC,
        duration=40.0,
        runs=ALL,
        window=_PERIODIC_WINDOW,
        figures=(
            FigureSpec("e_theta", (Panel("e_theta", (0, 1, 2)),), rmse_bars="e_theta"),
            FigureSpec("e_q", (Panel("e_q", (0, 1, 2)),), rmse_bars="e_q"),
        ),
        description="Paper: C3 'with a RMSE value < 0.006 deg clearly achieves the best position accuracy'.",
    ),
    Experiment(
        id="fig9",
        title="Link torques τ on the periodic trajectory",
        trajectory=PERIODIC,
        duration=40.0,
        runs=ALL,
        window=_PERIODIC_WINDOW,
        figures=(FigureSpec("tau", (Panel("tau", (0, 1, 2)),)),
                 FigureSpec("tau_zoom", (Panel("tau", (0, 1, 2), (13.0, 14.0)),))),
        extra_metrics=("torque_ripple",),
        description="Paper: C1 (PID) 'causes stronger oscillations' of the link torques than C2 and C3.",
    ),
    Experiment(
        id="fig10",
        title="Motor-side tracking error e_θ and its RMSE on the point-to-point trajectory",
        trajectory=POINT_TO_POINT,
        duration=15.0,
        runs=ALL,
        window=(0.0, 15.0),
        # joint 1 does not move on this trajectory (its error is sensor noise): joints 2 and 3 shown
        figures=(
            FigureSpec("e_theta", (Panel("e_theta", (1, 2)),), rmse_bars="e_theta"),
            FigureSpec("e_q", (Panel("e_q", (1, 2)),), rmse_bars="e_q"),
        ),
        extra_metrics=("convergence",),
        description="Paper: C1 and C2 keep a steady-state error; C3's error 'quickly converges to zero'.",
    ),
)


def experiment_ids() -> list[str]:
    """Ids of the paper experiments, in order."""
    return [e.id for e in EXPERIMENTS]


def get_experiments(only=None) -> tuple[Experiment, ...]:
    """The experiments with the given ids (all when ``only`` is None or empty).

    Parameters
    ----------
    only : sequence of str, optional
        Experiment ids (``fig3`` … ``fig10``).

    Raises
    ------
    ValueError
        An unknown id (the message lists the known ones).
    """
    if not only:
        return EXPERIMENTS
    ids = [s.strip() for s in only if s.strip()]
    known = experiment_ids()
    bad = [i for i in ids if i not in known]
    if bad:
        raise ValueError(f"unknown experiment(s) {', '.join(bad)}; known: {', '.join(known)}")
    return tuple(e for e in EXPERIMENTS if e.id in ids)
