"""The options of Controller 3 (:class:`AdaptiveOptions`) and the constants behind their defaults.

Each field of :class:`AdaptiveOptions` carries its default, unit, bounds and a one-line description;
:class:`flexjoint.control.adaptive.AdaptiveController` takes an instance (or the same names as
keywords), and ``describe()``, ``flexjoint controllers`` and the run-file schema read them from here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from .options import ControllerOptions, OptionError, check_scalar, delay_option, option, rate_option

__all__ = ["AdaptiveOptions", "TABLE3", "FRICTION_GAIN_RELATIVE", "DEFAULT_DELAY_SAMPLES", "COMPOSITE_DEFAULTS",
           "KAPPA_REF", "KAPPA_KD_RATIO", "GAIN_NOMINAL", "INIT_KEYS"]

#: Table III adaptation gains of the paper.
TABLE3 = {"gamma_theta": 2.0, "gamma_q": 2.0, "gamma_0": 1000.0, "gamma_1": 1000.0, "gamma_2": 1000.0}
#: the J/friction gain options and the nominal value each one is normalised by
#: (``friction_gain_metric="relative"``: Γ_eff = Γ · nominal², docs/controllers.md)
GAIN_NOMINAL = {"gamma_theta": "J", "gamma_0": "Phi0", "gamma_1": "Phi1", "gamma_2": "Phi2"}
#: default Γ₀ = Γ₁ = Γ₂ of ``friction_gain_metric="relative"`` (dimensionless-relative; docs/controllers.md,
#: "C3's law in full", gives the measured onset of oscillation it keeps a margin to)
FRICTION_GAIN_RELATIVE = 3.0
#: default ``delay_samples`` of C3: a 3-sample motor-side predictor (``control/delay.py``). By the
#: sampled-data analysis (miro3, ``paper``, velocities 0-1 rad/s) it keeps C3 stable for an
#: *unknown* transport delay of 0-3 samples also with the plant's J 20 % below the model's
#: (rho <= 1.0001; 2 samples: 1.020, oscillating in simulation), where C3 without it (0 = the
#: paper's law) becomes unstable at 3 samples (rho 1.027). docs/controllers.md gives the cost.
DEFAULT_DELAY_SAMPLES = 3

#: z1_kappa="auto": κ_i = max(KAPPA_REF, ι Φ₁,i Ψ_i(1 rad/s) / (KAPPA_KD_RATIO k_D,i)) — the
#: injected velocity gain ιΦ₁Ψ/κ at 1 rad/s stays ≤ KAPPA_KD_RATIO × the joint's k_D
KAPPA_REF = 1000.0
KAPPA_KD_RATIO = 0.5

#: the composite law's options and their defaults (``adaptation_law="composite"``; the law, its
#: Lyapunov argument and the measurements behind each value: control/composite.py and
#: docs/controllers.md, "Composite adaptation")
COMPOSITE_DEFAULTS = {
    "composite_filter_hz": 5.0,    # a/2π of the prediction-error filter H = a²/(s + a)² [Hz]
    "composite_rate": 500.0,       # R = rate/τ_ref² of the link side (τ_ref = m_ref g L) [1/s]
    "composite_motor_rate": 5000.0,  # R = rate/f_c² of the motor side (f_c: identified Coulomb level) [1/s]
    "composite_forgetting": 1.0,   # λ₀ of the forgetting toward the prior Λ₀ [1/s]
    "composite_gate": 0.15,        # v_g of the excitation gate [rad/s]
    "composite_gate_exponent": 2.0,  # p of the motor side's gate min(1, |θ̇_f/v_g|^p)
    "composite_coulomb_forgetting": 0.0,  # κ: the motor data information × exp(−κ|Δ ln ĉ|) as ĉ moves
    "composite_start_s": 0.1,      # the link side's R rises from 0 over this time (smoothstep) [s]
}






# -- validators of the options that are not a plain number, flag or choice (AdaptiveOptions) ----------
def _per_joint_gain(name, v):
    """A number >= 0 or one per joint (finite): a float or a tuple of floats."""
    try:
        a = np.asarray(v, float)
    except (TypeError, ValueError):
        a = None
    if a is None or a.ndim > 1 or not np.all(np.isfinite(a)) or np.any(a < 0):
        raise OptionError(f"option {name} must be a number or one per joint, finite and >= 0, got {v!r}")
    return float(a) if a.ndim == 0 else tuple(a.tolist())


def _z1_kappa(name, v):
    """``"auto"``, a number > 0 or one per joint (> 0): the string, a float or a tuple of floats."""
    msg = f"option z1_kappa must be a number > 0, one per joint or 'auto', got {v!r}"
    if isinstance(v, str):
        if v != "auto":
            raise OptionError(msg)
        return v
    try:
        a = np.asarray(v, float)
    except (TypeError, ValueError):
        raise OptionError(msg) from None
    if a.ndim == 0:
        return check_scalar(name, v, 0.0, lo_open=True)
    if a.ndim != 1 or not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise OptionError(msg)
    return tuple(a.tolist())


INIT_KEYS = ("J", "friction", "gamma_q")


def _init_scale(name, v):
    """A number > 0, or a mapping of some of J, friction, gamma_q to numbers > 0."""
    if isinstance(v, Mapping):
        bad = [k for k in v if k not in INIT_KEYS]
        if bad:
            raise OptionError(f"option init_scale: unknown keys {bad}; valid: J, friction, gamma_q")
        return {k: check_scalar(f"init_scale[{k!r}]", v[k], 0.0, lo_open=True) for k in INIT_KEYS if k in v}
    return check_scalar(name, v, 0.0, lo_open=True)


def _estimate_bounds(name, v):
    """``(lo, hi)`` with 0 <= lo < hi < inf, as a tuple of floats."""
    try:
        lo, hi = (float(x) for x in v)
    except (TypeError, ValueError):
        raise OptionError(f"option estimate_bounds must be (lo, hi) or None, got {v!r}") from None
    if not (0 <= lo < hi) or not np.isfinite(hi):
        raise OptionError(f"option estimate_bounds must satisfy 0 <= lo < hi < inf, got {v!r}")
    return (lo, hi)


def _gamma_q_init(name, v):
    """Finite numbers, 10 per body: a tuple of floats (the count is checked against the robot)."""
    try:
        gi = np.asarray(v, float)
    except (TypeError, ValueError):
        raise OptionError(f"option gamma_q_init must be finite numbers, 10 per body (rbd.tree_params order), "
                          f"got {v!r}") from None
    if gi.ndim != 1 or not np.all(np.isfinite(gi)):
        raise OptionError(f"option gamma_q_init must be finite numbers, 10 per body (rbd.tree_params order), "
                          f"got shape {gi.shape}")
    return tuple(gi.tolist())


def _composite_option(name, doc, unit, lo_open=True):
    return option(COMPOSITE_DEFAULTS[name], doc, unit=unit, lo=0.0, lo_open=lo_open)


@dataclass(frozen=True)
class AdaptiveOptions(ControllerOptions):
    """Options of :class:`AdaptiveController` (Controller 3). Each field documents itself
    (``flexjoint controllers adaptive``); the reasons behind the defaults are in the notes.

    Notes
    -----
    ``gamma_theta``, ``gamma_0``, ``gamma_1``, ``gamma_2`` act in the metric
    ``friction_gain_metric``: ``"relative"`` (default) on the estimates relative to their
    identified values, Γ_eff = Γ · x_nom² (x = J, σ₀, σ₁, σ₁ + f_v per joint); ``"raw"``: the
    paper's literal Γ on Nm/rad, Nm s/rad, kg m² (docs/controllers.md). Γ₀, Γ₁, Γ₂ = None are
    Table III's 1000 with ``"raw"`` and :data:`FRICTION_GAIN_RELATIVE` (3) with ``"relative"``;
    ``adaptation_gains_effective`` of :meth:`AdaptiveController.describe` lists the gains the laws use.

    ``z1_observer``: ẑ̇₁ = θ̇ − Ψẑ₁ − Ψŝ_θ (``"corrected"``, SPEC §4), the paper's
    ẑ̇₁ = θ̇ − Ψẑ₁ − ŝ_θ (``"paper"``), or ``"scaled"`` (default): ẑ̇₁ = θ̇ − Ψẑ₁ − ι(Ψ/κ)ŝ_θ with
    κ = ``z1_kappa`` and ι = ``friction_injection``. The default (scaled, κ = 1000 1/s — raised per
    joint by ``z1_kappa="auto"`` on light joints —, ι = 0.5) comes from the sampled-data analysis of
    :mod:`flexjoint.control.stability`. In motion the corrected form makes −Φ̂₁Ψẑ₁ ≈ −Φ̂₁θ̇ + Φ̂₁Ψŝ_θ:
    a velocity-error gain Φ₁Ψ (≈ 317·500 ≈ 1.6e5 Nm s/rad on miro3 joint 2 at 1 rad/s, vs
    k_D = 301), far beyond what a 3 kHz loop with filtered velocity tolerates; the paper's form
    gives Φ₁ instead. The scaled form keeps the corrected form's exact Lyapunov argument for every
    constant κ > 0 (V_a term ½ z̃₁ᵀKA⁻¹Φ₁κ z̃₁; the corrected form is κ = 1 s⁻¹, a choice of time
    unit) and gives the gain Φ₁Ψ/κ; with ι = 1 and κ = 1 it is the corrected form bit for bit.

    ``z1_kappa="auto"``: per joint κ_i = max(1000, ιΦ₁,iΨ_i(1 rad/s)/(0.5 k_D,i)), so that the
    injected velocity gain at 1 rad/s is ≤ half the joint's k_D. miro3: 1000 on every joint;
    panda: 1000/1496/1000/2081/4905/3837/11217 — its light wrist (k_D,7 = 8.9) would get 5.6 k_D
    at 1 rad/s with κ = 1000, an unstable 231 Hz mode (ρ = 1.0093; auto: 0.99958).

    ``injection_cutoff_hz`` and ``injection_bound`` have no Lyapunov argument (the cancellation is
    lost; the bound's holds while unclipped). With ``psi_source = observer_velocity = "desired"``,
    τ̂_f is a feedforward of the desired motion plus the ŝ_θ injections (full "desired compensation").

    ``adaptation_law="composite"`` (default): the tracking-error laws (46) plus the torque
    prediction errors of the link and motor equations, with a least-squares gain P(t)
    (bounded-gain forgetting, excitation gate) in place of the constant Γ (control/composite.py:
    the law and its Lyapunov argument); ``"gradient"``: SPEC §4's laws with the constant gains
    (the paper's structure; C3-paper uses it).

    ``coulomb_level="adapted"`` (default; composite law only): the Coulomb scale Φ̂₀/σ₀ the data
    give moves into Ψ = σ₀|θ̇|/(ĉ h_z) after every update (Φ̂₀ stays σ₀; control/composite.py), so
    that the presliding transition of the model has the plant's time scale and the reversals give
    one σ₁; ``"identified"``: Ψ from the identified h_z (SPEC §4).

    ``delay_samples`` = 3 (:data:`DEFAULT_DELAY_SAMPLES`): C3 stays stable for an *unknown* delay of
    0–3 samples, also with a 20 % error of J (without the predictor, 0 = the paper's law, it
    oscillates from 3). Declare the true delay when it is known and larger (``"sensors"`` in a run
    config).
    """

    rate_hz: float = rate_option()
    gamma_theta: float = option(TABLE3["gamma_theta"], "adaptation gain Gamma_theta of J_hat (Table III: 2), "
                                "a number or one per joint, in the metric friction_gain_metric",
                                validate=_per_joint_gain, kind="float or (n,)")
    gamma_q: float = option(TABLE3["gamma_q"], "adaptation gain Gamma_q of gamma_q_hat (Table III: 2)", lo=0.0)
    gamma_0: float | None = option(None, "adaptation gain Gamma_0 of Phi0_hat, a number or one per joint "
                                   "(None: 1000 with friction_gain_metric 'raw', 3 with 'relative')",
                                   nullable=True, validate=_per_joint_gain, kind="float or (n,)")
    gamma_1: float | None = option(None, "adaptation gain Gamma_1 of Phi1_hat (None: as gamma_0)", nullable=True,
                                   validate=_per_joint_gain, kind="float or (n,)")
    gamma_2: float | None = option(None, "adaptation gain Gamma_2 of Phi2_hat (None: as gamma_0)", nullable=True,
                                   validate=_per_joint_gain, kind="float or (n,)")
    init_scale: float = option(1.0, "initial estimates = init_scale x identified values (a number, or a "
                               "table of J, friction, gamma_q)", validate=_init_scale, kind="float or mapping")
    estimate_bounds: tuple | None = option((0.5, 2.0), "box of J_hat, Phi0_hat, Phi1_hat, Phi2_hat relative to "
                                           "the identified values (lo, hi); None: off", nullable=True,
                                           validate=_estimate_bounds, kind="(lo, hi)")
    gamma_q_bound: float | None = option(None, "relative half-width rho of the box of gamma_q_hat; None: off",
                                         lo=0.0, lo_open=True, nullable=True)
    adaptation: bool = option(True, "run the update laws (false freezes every estimate at its initial value)")
    friction_compensation: bool = option(True, "use tau_f_hat (37) and adapt Phi_hat")
    eps: float = option(np.inf, "epsilon of the integrator saturation S(phi) (inf: no saturation, S(phi) = phi)",
                        unit="rad s", lo=0.0, lo_open=True, allow_inf=True)
    saturation: str = option("paper", "kind of S(phi) for a finite eps: the paper's cut-off or a smooth "
                                      "eps tanh(phi/eps)", choices=("paper", "smooth"))
    friction_injection: float = option(0.5, "scale iota of the s_theta injection in the friction observers and "
                                            "tau_f_hat (1: the paper's law, 0: none)", lo=0.0, hi=1.0)
    z1_observer: str = option("scaled", "form of the z1_hat observer: dz1 = dtheta - Psi z1 - Psi s_theta "
                                        "(corrected), - s_theta (paper) or - iota (Psi/kappa) s_theta (scaled)",
                              choices=("corrected", "paper", "scaled"))
    integrator: str = option("s_theta", "how phi_hat is formed, as CascadedOptions.integrator",
                             choices=("s_theta", "e_theta"))
    z1_kappa: float | str = option("auto", "kappa of z1_observer 'scaled' (> 0, a number or one per joint); "
                                           "auto: max(1000, iota Phi1 Psi(1 rad/s) / (0.5 k_D)) per joint",
                                   unit="1/s", validate=_z1_kappa, kind="float, (n,) or 'auto'")
    injection_cutoff_hz: float | None = option(None, "first-order low-pass (matched pole) of the z1_hat injection "
                                                     "term; None: off", unit="Hz", lo=0.0, lo_open=True,
                                               nullable=True)
    injection_bound: float | None = option(None, "clip the z1_hat injection term to +/- bound; None: off",
                                           unit="rad/s", lo=0.0, lo_open=True, nullable=True)
    psi_source: str = option("measured", "Psi of the observers, tau_f_hat and Phi1_hat's law from the measured "
                                         "dtheta, tau or the desired dtheta_hat_d, tau_hat_d",
                             choices=("measured", "desired"))
    observer_velocity: str = option("measured", "velocity driving the observers and the Phi2_hat term of "
                                                "tau_f_hat: the measured dtheta or dtheta_hat_d",
                                    choices=("measured", "desired"))
    adapt_params: str = option("payload", "adapt the tool body's rigid-body parameters only (a payload on it) or "
                                          "every body's", choices=("payload", "all"))
    gamma_q_metric: str = option("pseudo_inertia", "Gamma_q per body in the normalised pseudo-inertia metric, or "
                                                   "Gamma_q * identity on the raw parameters",
                                 choices=("pseudo_inertia", "identity"))
    gamma_q_law: str = option("corrected", "dgamma_q = Gamma Y_q^T s_q (SPEC) or the paper's "
                                           "Gamma Y_q^T A^-1 K s_q", choices=("corrected", "paper"))
    model_terms: str = option("adapted", "q'', q''' from the model of the current gamma_q_hat or the nominal one",
                              choices=("adapted", "nominal"))
    consistency: bool = option(True, "project gamma_q_hat of the adapted bodies onto physically consistent "
                                     "inertias")
    gamma_q_init: tuple | None = option(None, "initial gamma_q_hat, 10 per body (rbd.tree_params order); "
                                              "None: init_scale x the nominal parameters", nullable=True,
                                        validate=_gamma_q_init, kind="(10n,)")
    friction_gain_metric: str = option("relative", "metric of gamma_theta, gamma_0..2: relative to the identified "
                                                   "values (Gamma x_nom^2) or raw (the paper's units)",
                                       choices=("relative", "raw"))
    delay_samples: int = delay_option(DEFAULT_DELAY_SAMPLES)
    adaptation_law: str = option("composite", "the update laws: composite (tracking and prediction errors, "
                                              "least-squares gain) or gradient (SPEC section 4, constant gains)",
                                 choices=("composite", "gradient"))
    composite_filter_hz: float = _composite_option("composite_filter_hz", "bandwidth a/2pi of the composite law's "
                                                   "prediction-error filter a^2/(s + a)^2", "Hz")
    composite_rate: float = _composite_option("composite_rate", "information rate R = rate/tau_ref^2 of the "
                                              "composite law's link side", "1/s")
    composite_motor_rate: float = _composite_option("composite_motor_rate", "information rate R = rate/f_c^2 of "
                                                    "the composite law's motor side (friction)", "1/s")
    composite_forgetting: float = _composite_option("composite_forgetting", "forgetting lambda_0 of the composite "
                                                    "law toward the prior", "1/s", lo_open=False)
    composite_gate: float = _composite_option("composite_gate", "excitation-gate velocity v_g of the composite law",
                                              "rad/s")
    composite_gate_exponent: float = _composite_option("composite_gate_exponent", "exponent p of the motor side's "
                                                       "excitation gate min(1, |dtheta_f/v_g|^p)", "")
    composite_coulomb_forgetting: float = _composite_option(
        "composite_coulomb_forgetting", "kappa: while the learned Coulomb level c_hat of Psi moves, the motor side's "
        "data information is multiplied by exp(-kappa |d ln c_hat|) (0: off)", "", lo_open=False)
    composite_start_s: float = _composite_option(
        "composite_start_s", "the composite law's link-side rate R rises from 0 to its value over this time after "
        "the start (smoothstep; 0: at once)", "s", lo_open=False)
    composite_forgetting_mode: str = option("directional", "forgetting of the motor-side information: only along "
                                                           "the current regressor (directional) or in every "
                                                           "direction (uniform)",
                                            choices=("directional", "uniform"))
    coulomb_level: str = option("adapted", "Coulomb level h_z of Psi with the composite law: scaled by the learned "
                                           "Coulomb scale (adapted; Phi0_hat stays at sigma0) or the identified one "
                                           "(SPEC)", choices=("adapted", "identified"))
