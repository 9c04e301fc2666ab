r"""Controller 3: robust adaptive control (Sec. IV) with the corrections of SPEC §4.

Estimates carry ``_hat``. Per sample T, after Controller 2's steps 1–4 (q…q⃛ from the measurements
and the rigid-body model of the current γ̂_q, ``model_terms="adapted"``, or the nominal one):

* regressor jet Y_q, Ẏ_q, Ÿ_q (``rbd.slotine_li_regressor_jet``, Y_q π = M a + C(q, w) v + g);
* (44) τ̂_d = Y_q γ̂_q + K_q s_q and its derivatives (γ̂̇_q = Γ Y_qᵀ s_q **[corrected]**),
  θ̂_d⁽ⁱ⁾ = q_d⁽ⁱ⁾ + K⁻¹τ̂_d⁽ⁱ⁾;
* errors ê_θ, v̂_θ, ŝ_θ, ê_τ; φ̂ ← φ̂ + T ŝ_θ; the friction observers (38, the second
  **[corrected]**) by exact exponential steps; (37) τ̂_f;
* (34) u = Ĵ v̂̇_θ + K_I S(φ̂) + K_P ê_θ + K_D ê̇_θ + K_T K⁻¹ê_τ + K_S K⁻¹ê̇_τ + τ̂_d + τ̂_f;
* (46) update laws by explicit Euler *after* u, then the projections (boxes; physical
  consistency of γ̂_q, :mod:`flexjoint.control.inertial`). With ``adaptation_law="composite"``
  (default) the laws also use the torque prediction errors of the link and motor equations, with a
  least-squares gain in place of the constant Γ (:mod:`flexjoint.control.composite`: the law and
  its Lyapunov argument).

The full law, the projections, the gain metrics (``friction_gain_metric``, ``gamma_q_metric``),
the observer forms (``friction_injection``, ``z1_observer``, ``z1_kappa``), the rigid-body
adaptation options, the limits and the choice of the default gains are in
``docs/controllers.md`` ("C3's law in full"); the options, their defaults and units are
:class:`AdaptiveOptions`.

Internals: ``theta_d, dtheta_d, tau_d, e_theta, e_q, s_theta, s_q, tau_f_hat, phi, J_hat,
Phi0_hat, Phi1_hat, Phi2_hat`` (n,) and the scalars ``payload_mass`` [kg], ``payload_com_x/y/z``
[m] (tool joint frame; 0 until the learned mass reaches 5 % of the tool body's nominal mass).
State: ``phi, z0_hat, z1_hat, J_hat, Phi0_hat, Phi1_hat, Phi2_hat`` (n,), ``gamma_q_hat`` (10n,).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from ..robot import rbd
from ..robot.friction import lugre_psi
from . import composite as CM
from . import delay as DL
from . import gains as G
from . import inertial as IN
from ..compiler import aot as _aot
from .adaptive_law import (  # noqa: F401 - the kernels and the packed layout (re-exported)
    A_DEL, A_L, A_MREF, A_ON, A_W, G_DOT, G_DDOT, G_GAM, G_HI, G_LO, INTERNALS, M_CONS, M_MODEL, M_NPROJ,
    LAYOUT, M_TOOL, N_I, N_OPT, N_P, N_X, PAYLOAD_INTERNALS, SEGMENTS, X_HI, X_JH, X_LO, X_LP, X_P0, X_P1, X_P2,
    X_PHI, X_Z0, X_Z1, _R_PAY, _adaptive_compiled, _adaptive_entry, _adaptive_signals, _adaptive_step,
    _payload_internals,
)
from ..compiler.packed import Packed, layout_shapes
from ..robot.rbd import unpack_tree
from .base import Controller, as_measurement_buffer
from .options import ControllerOptions, OptionError, check_scalar, delay_option, option, rate_option
from .gains.defaults import default_cascaded_gains, gains_source_of, resolve_cascaded_gains
from .cascaded import D_U, link_work_size

__all__ = ["AdaptiveController", "AdaptiveOptions", "TABLE3", "FRICTION_GAIN_RELATIVE"]

#: Table III adaptation gains of the paper.
TABLE3 = {"gamma_theta": 2.0, "gamma_q": 2.0, "gamma_0": 1000.0, "gamma_1": 1000.0, "gamma_2": 1000.0}
#: the J/friction gain options and the nominal value each one is normalised by
#: (``friction_gain_metric="relative"``: Γ_eff = Γ · nominal², docs/controllers.md)
_GAIN_NOMINAL = {"gamma_theta": "J", "gamma_0": "Phi0", "gamma_1": "Phi1", "gamma_2": "Phi2"}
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
    "composite_rate": 500.0,       # R = rate/τ_ref² (τ_ref: m_ref g L link side, f_c motor side) [1/s]
    "composite_forgetting": 1.0,   # λ₀ of the forgetting toward the prior Λ₀ [1/s]
    "composite_gate": 0.15,        # v_g of the excitation gate [rad/s]
}


def _kappa(value, iota, model, gains):
    """Per-joint κ of the scaled ẑ₁ observer from the ``z1_kappa`` option (see :class:`AdaptiveOptions`)."""
    n = model.n
    if isinstance(value, str):  # "auto" (the only string AdaptiveOptions lets through)
        fp = model.friction.packed()
        psi1 = np.array([_aot.call(lugre_psi, fp, i, 1.0, 0.0) for i in range(n)])
        return np.maximum(KAPPA_REF, iota * fp[4] * psi1 / (KAPPA_KD_RATIO * np.asarray(gains.k_D, float)))
    a = np.asarray(value, float)
    if a.ndim == 0:
        return np.full(n, float(a))
    if a.shape != (n,):
        raise ValueError(f"option z1_kappa must be a number > 0, {n} numbers > 0 or 'auto', got {list(value)!r}")
    return a.copy()


def _vec(name, v, n):
    """An option of one number or one per joint (validated by :class:`AdaptiveOptions`) as (n,)."""
    a = np.asarray(v, float)
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,):
        raise ValueError(f"option {name} must be a number or {n} numbers, finite and >= 0, got {list(v)!r}")
    return a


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


_INIT_KEYS = ("J", "friction", "gamma_q")


def _init_scale(name, v):
    """A number > 0, or a mapping of some of J, friction, gamma_q to numbers > 0."""
    if isinstance(v, Mapping):
        bad = [k for k in v if k not in _INIT_KEYS]
        if bad:
            raise OptionError(f"option init_scale: unknown keys {bad}; valid: J, friction, gamma_q")
        return {k: check_scalar(f"init_scale[{k!r}]", v[k], 0.0, lo_open=True) for k in _INIT_KEYS if k in v}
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
                                              "composite law", "1/s")
    composite_forgetting: float = _composite_option("composite_forgetting", "forgetting lambda_0 of the composite "
                                                    "law toward the prior", "1/s", lo_open=False)
    composite_gate: float = _composite_option("composite_gate", "excitation-gate velocity v_g of the composite law",
                                              "rad/s")
    composite_forgetting_mode: str = option("directional", "forgetting of the motor-side information: only along "
                                                           "the current regressor (directional) or in every "
                                                           "direction (uniform)",
                                            choices=("directional", "uniform"))


class AdaptiveController(Controller):
    """Controller 3 of the paper (robust adaptive, SPEC §4 with corrections).

    Parameters
    ----------
    model : RobotModel
        Nominal robot: J, K, identified friction, rigid-body parameters π₀ (initial γ̂_q).
    gains : CascadedGains or mapping, optional
        Cascaded gains (default as :class:`CascadedController`).
    options : AdaptiveOptions, optional
        The options (default: :class:`AdaptiveOptions`' defaults; each field documents itself).
    **kwargs
        Options by name (the :class:`AdaptiveOptions` fields), replacing those of ``options``.
    """

    name = "adaptive"
    _compiled_kernel = staticmethod(_adaptive_compiled)
    options_class = AdaptiveOptions
    OPTIONS = AdaptiveOptions.names()

    def __init__(self, model, gains=None, options: AdaptiveOptions | None = None, **kwargs):
        o = self.options = AdaptiveOptions.from_kwargs(options, **kwargs)
        super().__init__(model, o.rate_hz)
        self.delay_samples = o.delay_samples
        n = self.n
        if gains is None:
            self.gains, self.gains_source = default_cascaded_gains(model)
        else:
            self.gains, self.gains_source = resolve_cascaded_gains(model, gains), gains_source_of(model, gains)
        g = self.gains
        self.friction_gain_metric = o.friction_gain_metric
        fdef = TABLE3["gamma_0"] if self.friction_gain_metric == "raw" else FRICTION_GAIN_RELATIVE
        self.Gamma = {k: _vec(k, (TABLE3[k] if k == "gamma_theta" else fdef) if v is None else v, n)
                      for k, v in (("gamma_theta", o.gamma_theta), ("gamma_0", o.gamma_0),
                                   ("gamma_1", o.gamma_1), ("gamma_2", o.gamma_2))}
        self.gamma_q = o.gamma_q
        # initial scales
        if isinstance(o.init_scale, Mapping):
            self.init_scale = {k: o.init_scale.get(k, 1.0) for k in _INIT_KEYS}
        else:
            self.init_scale = {k: o.init_scale for k in _INIT_KEYS}
        self.estimate_bounds = o.estimate_bounds
        self.gamma_q_bound = o.gamma_q_bound
        self.adaptation = o.adaptation
        self.friction_injection = o.friction_injection
        self.z1_observer = o.z1_observer
        self.z1_kappa_option = o.z1_kappa
        self.z1_kappa = _kappa(o.z1_kappa, self.friction_injection, model, g)
        self.injection_cutoff_hz = o.injection_cutoff_hz
        self.injection_bound = o.injection_bound
        self.psi_source = o.psi_source
        self.observer_velocity = o.observer_velocity
        self.integrator = o.integrator
        self.adapt_params = o.adapt_params
        self.gamma_q_metric = o.gamma_q_metric
        self.gamma_q_law = o.gamma_q_law
        self.model_terms = o.model_terms
        self.consistency = o.consistency
        self.gamma_q_init = None
        if o.gamma_q_init is not None:
            gi = np.asarray(o.gamma_q_init, float)
            if gi.shape != (10 * n,):
                raise ValueError(f"option gamma_q_init must be {10 * n} finite numbers (10 per body, "
                                 f"rbd.tree_params order), got shape {gi.shape}")
            self.gamma_q_init = gi
        self.friction_compensation = o.friction_compensation
        self.eps = o.eps
        self.saturation = o.saturation
        self.condition25 = G.condition25(g, model.K)
        self.adaptation_law = o.adaptation_law
        self.composite = {k: getattr(o, k) for k in (*COMPOSITE_DEFAULTS, "composite_forgetting_mode")}

        fr = model.friction
        self.nominal = {"J": np.asarray(model.J, float).copy(), "Phi0": fr.sigma0.copy(),
                        "Phi1": fr.sigma1.copy(), "Phi2": fr.sigma2.copy(),
                        "gamma_q": rbd.tree_params(model.tree)}
        # effective gains of the J/friction laws (friction_gain_metric, docs/controllers.md):
        # "relative": Γ_eff = Γ·x_nom² (Table III's Γ acts on x̂/x_nom), "raw": Γ_eff = Γ
        self.Gamma_effective = {k: (self.Gamma[k] * self.nominal[x] ** 2
                                    if self.friction_gain_metric == "relative" else self.Gamma[k].copy())
                                for k, x in _GAIN_NOMINAL.items()}
        self._pk = Packed(model.tree, layout_shapes(
            LAYOUT, n, JW=(max(link_work_size(n), rbd.regressor_jet_work_size(n, 3)),),
            DP=(DL.segment_size(n, self.delay_samples),)))
        V = self._pk.views
        self._dp = V["DP"]
        DL.init_segment(self._dp, n, self.delay_samples, self.T, model.J, model.K)
        self._P, self._opt, self._X, self._G3 = V["P"], V["opt"], V["X"], V["G3"]
        self._D, self._W5, self._Yj, self._LW = V["D"], V["W5"], V["Yj"], V["LW"]
        self._J2, self._JW = V["J2"], V["JW"]
        self._P[...] = np.stack([
            self.nominal["J"], np.asarray(model.K, float), g.k_I, g.k_P, g.k_D, g.k_T, g.k_S, g.k_q,
            g.lam, np.full(n, self.eps), *(self.Gamma_effective[k] for k in _GAIN_NOMINAL), self.z1_kappa])
        V["fp"][...] = self.fp
        self.fp = V["fp"]
        sat_mode = 0 if np.isinf(self.eps) else (1 if self.saturation == "paper" else 2)
        self._opt[...] = [self.T, self.gamma_q, sat_mode, 1.0 if self.friction_compensation else 0.0,
                          0.0 if self.estimate_bounds is None else 1.0,
                          0.0 if self.gamma_q_bound is None else 1.0,
                          1.0 if self.adaptation else 0.0, self.friction_injection,
                          {"corrected": 0.0, "paper": 1.0, "scaled": 2.0}[self.z1_observer],
                          1.0 if self.integrator == "e_theta" else 0.0,
                          float(np.max(self.z1_kappa)),
                          0.0 if self.injection_cutoff_hz is None else
                          1.0 - np.exp(-2.0 * np.pi * self.injection_cutoff_hz * self.T),
                          0.0 if self.injection_bound is None else self.injection_bound,
                          1.0 if self.psi_source == "desired" else 0.0,
                          1.0 if self.observer_velocity == "desired" else 0.0]
        if self.estimate_bounds is not None:
            lo, hi = self.estimate_bounds
            for k, key in enumerate(("J", "Phi0", "Phi1", "Phi2")):
                self._X[X_LO + k] = lo * self.nominal[key]
                self._X[X_HI + k] = hi * self.nominal[key]
        pi0 = self.nominal["gamma_q"]
        if self.gamma_q_bound is not None:
            mass = np.repeat(np.asarray(model.tree.mass, float), 10)
            kpow = np.tile(np.array([0, 1, 1, 1, 2, 2, 2, 2, 2, 2]), n)
            floor = 0.01 * mass * 0.1 ** kpow
            half = self.gamma_q_bound * np.maximum(np.abs(pi0), floor)
            self._G3[G_LO] = pi0 - half
            self._G3[G_HI] = pi0 + half
        self._setup_gamma_q(model, V, pi0)
        self._setup_composite(model, V)
        self._u = self._D[D_U]
        self._make_internals(INTERNALS, V["I"])
        for k, nm in enumerate(PAYLOAD_INTERNALS):
            self.internals[nm] = V["I"][_R_PAY + k, 0:1].reshape(())
        X = self._X
        self._state_views = {"phi": X[X_PHI], "z0_hat": X[X_Z0], "z1_hat": X[X_Z1], "J_hat": X[X_JH],
                             "Phi0_hat": X[X_P0], "Phi1_hat": X[X_P1], "Phi2_hat": X[X_P2],
                             "gamma_q_hat": self._G3[G_GAM]}
        self.reset()

    def _setup_gamma_q(self, model, V, pi0):
        """Gain blocks, per-body adaptation flags, scales and margins of the γ̂_q law (inertial.py)."""
        n = self.n
        self.tool_body = int(model.tool_joint)
        mref, L = IN.body_scales(pi0)
        self.body_scale = {"m_ref": mref, "L": L}
        self.consistency_delta = IN.consistency_margins(pi0, mref, L)
        if self.gamma_q_metric == "pseudo_inertia":
            V["GB"][...] = IN.frobenius_gain_blocks(self.gamma_q, mref, L)
        else:
            V["GB"][...] = self.gamma_q * np.eye(10)[None]
        AB = V["AB"]
        AB[A_ON] = 1.0 if self.adapt_params == "all" else 0.0
        AB[A_ON, self.tool_body] = 1.0
        AB[A_MREF], AB[A_L], AB[A_DEL] = mref, L, self.consistency_delta
        K = np.asarray(model.K, float)
        AB[A_W] = K / (self.gains.k_T + K) if self.gamma_q_law == "paper" else 1.0
        V["PI0"][...] = pi0
        self._MO = V["MO"]
        self._MO[M_MODEL] = 1.0 if self.model_terms == "adapted" else 0.0
        self._MO[M_CONS] = (0.0 if not self.consistency else 2.0 if self.adaptation_law == "composite" else 1.0)
        self._MO[M_TOOL] = self.tool_body
        self._ktree = {f: V[f] for f in ("mass", "com", "Ic")}
        self._ktree0 = {f: V[f].copy() for f in ("mass", "com", "Ic")}

    def _setup_composite(self, model, V):
        """Constants of the composite law (control/composite.py): filter, weights, P₀ blocks."""
        n = self.n
        o = self.composite
        on = self.adaptation_law == "composite"
        a = 2.0 * np.pi * o["composite_filter_hz"]
        Ad, Bd = CM.svf_matrices(a, self.T)
        adapted = [b for b in range(n) if V["AB"][A_ON, b] != 0.0]
        m = 10 * len(adapted) if self.gamma_q > 0 else 0  # Γ_q = 0: γ̂_q frozen
        mref, L = self.body_scale["m_ref"], self.body_scale["L"]
        gnorm = float(np.linalg.norm(np.asarray(model.tree.gravity, float))) or 9.81
        tau_ref = max(mref[b] * gnorm * L[b] for b in adapted)
        rq, rm = CM.composite_rates(o["composite_rate"], tau_ref, model.friction.f_c)
        self.composite_weights = {"R_link": rq, "R_motor": rm, "tau_ref_link": tau_ref}
        V["CO"][...] = [1.0 if on else 0.0, Ad[0, 0], Ad[0, 1], Ad[1, 0], Ad[1, 1], Bd[0], Bd[1], a * a, 2 * a,
                        o["composite_forgetting"], rq, o["composite_gate"], m, 1.0, 1.0,
                        1.0 if o["composite_forgetting_mode"] == "directional" else 0.0]
        V["CR"][0] = rm
        aix = V["AIX"]
        aix[...] = 0.0
        aix[:m] = np.concatenate([10 * b + np.arange(10) for b in adapted]).astype(float)
        P0 = np.zeros((m, m))
        for k, b in enumerate(adapted):
            P0[10 * k:10 * k + 10, 10 * k:10 * k + 10] = V["GB"][b]
        self._P0_link = P0
        V["PL0"][...] = 0.0
        V["PL0"][:m, :m] = np.linalg.inv(P0) if m else P0
        self._P0_motor = np.stack([np.diag([self.Gamma_effective[k][i] for k in _GAIN_NOMINAL]) for i in range(n)])
        d = np.einsum("ijj->ij", self._P0_motor)
        self._L0_motor = np.stack([np.diag(np.where(di > 0, 1.0 / np.where(di > 0, di, 1.0), 1.0)) for di in d])

    def _reset_composite(self):
        V = self._pk.views
        for k in ("CF", "WY", "CJ", "CV", "PT"):
            V[k][...] = 0.0
        m = self._P0_link.shape[0]
        V["PQ"][...] = 0.0
        V["PQ"][:m, :m] = self._P0_link
        V["PL"][...] = V["PL0"]
        V["PF"][...] = self._P0_motor
        V["PFL"][...] = self._L0_motor

    def model_tree(self):
        """The rbd.Tree C3 currently uses for q̈, q⃛ (views: built from γ̂_q, or the nominal model)."""
        return unpack_tree(self._pk.buf, self._pk.ints)

    def payload_estimate(self) -> dict:
        """Learned payload on the tool body now: mass [kg], centre of mass [m] (tool joint frame)."""
        I = self._I
        return {"mass": float(I[_R_PAY, 0]), "com": [float(I[_R_PAY + k, 0]) for k in (1, 2, 3)]}

    def initial_estimates(self) -> dict[str, np.ndarray]:
        """The estimates after ``reset``: init_scale × nominal (clipped to the active bounds)."""
        s = self.init_scale
        est = {"J_hat": s["J"] * self.nominal["J"], "Phi0_hat": s["friction"] * self.nominal["Phi0"],
               "Phi1_hat": s["friction"] * self.nominal["Phi1"],
               "Phi2_hat": s["friction"] * self.nominal["Phi2"],
               "gamma_q_hat": (s["gamma_q"] * self.nominal["gamma_q"] if self.gamma_q_init is None
                               else self.gamma_q_init.copy())}
        if self.estimate_bounds is not None:
            for k, key in enumerate(("J_hat", "Phi0_hat", "Phi1_hat", "Phi2_hat")):
                est[key] = np.clip(est[key], self._X[X_LO + k], self._X[X_HI + k])
        if self.gamma_q_bound is not None:
            est["gamma_q_hat"] = np.clip(est["gamma_q_hat"], self._G3[G_LO], self._G3[G_HI])
        return est

    def _reset_state(self):
        self._X[0:7] = 0.0
        self._X[X_LP] = 0.0
        self._G3[G_DOT:] = 0.0
        for key, v in self.initial_estimates().items():
            self._state_views[key][:] = v
        self._D[...] = 0.0
        self._W5[...] = 0.0
        self._Yj[...] = 0.0
        for f, v in self._ktree0.items():
            self._ktree[f][...] = v
        self._MO[M_NPROJ] = 0.0
        self._reset_composite()
        if self.model_terms == "adapted":
            g = self._G3[G_GAM]
            for b in range(self.n):
                _aot.call(IN.write_body_inertial, g[10 * b:10 * b + 10], b, self._ktree["mass"],
                          self._ktree["com"], self._ktree["Ic"])

    def reset(self, t0: float = 0.0, measurement=None) -> None:
        """Restore the initial state and estimates (:meth:`Controller.reset`).

        Parameters
        ----------
        t0 : float
            Start time [s].
        measurement : Measurement, optional
            The first measurement (checked for its shape).
        """
        super().reset(t0, measurement)
        X = self._X
        self._I[9], self._I[10], self._I[11], self._I[12] = X[X_JH], X[X_P0], X[X_P1], X[X_P2]
        _aot.call(_payload_internals, self._G3[G_GAM], self._pk.views["PI0"], self._MO, self._pk.views["AB"],
                  self._I)

    def _kernel_step(self, meas, ref):
        _adaptive_entry(self._pk.buf, self._pk.ints, meas, ref)

    def derivatives_at(self, measurement, reference) -> dict[str, np.ndarray]:
        """Signals at one sample with the current estimates, without changing the state (tests).

        Parameters
        ----------
        measurement : Measurement or (4, n) array_like
            θ [rad], τ [N m], θ̇ [rad/s], τ̇ [N m/s] of the sample.
        reference : (5, n) array_like
            Reference jets q_d, q̇_d, …, q_d⁽⁴⁾ [rad, rad/s, ...].

        Returns
        -------
        dict
            As :meth:`CascadedController.derivatives_at` (``tau_d``, ``theta_d`` are the hatted
            τ̂_d, θ̂_d and derivatives), plus ``Y`` (3, n, 10n) = Y_q, Ẏ_q, Ÿ_q and
            ``gamma_q_dot``, ``gamma_q_ddot`` (10n,).
        """
        from .cascaded import _signals_dict

        D = np.zeros_like(self._D)
        W5 = np.zeros_like(self._W5)
        Yj = np.zeros_like(self._Yj)
        G3 = self._G3.copy()
        V = self._pk.views
        tree = self.model_tree()
        if self.model_terms == "adapted":  # the model of the *current* γ̂_q (state may be set by hand)
            tree = rbd.tree_from_params(tree, self._G3[G_GAM])
        _adaptive_signals(tree, self._P, self._opt, as_measurement_buffer(measurement, self.n),
                          np.ascontiguousarray(reference, float), G3, D, W5, np.zeros_like(self._LW),
                          np.zeros_like(self._J2), np.zeros_like(self._JW), Yj, V["GB"], V["AB"],
                          np.zeros((2, 10)), V["CO"], V["PQ"], V["CV"].copy())
        out = _signals_dict(D)
        Yj[2] *= 2.0
        out.update(Y=Yj, gamma_q_dot=G3[G_DOT].copy(), gamma_q_ddot=G3[G_DDOT].copy())
        return out

    def describe(self) -> dict:
        """JSON-able description (gains, adaptation gains, init scales, active projections)."""
        c = self.condition25
        proj = []
        if self.estimate_bounds is not None:
            proj.append(f"J_hat, Phi0_hat, Phi1_hat, Phi2_hat clipped to [{self.estimate_bounds[0]:g}, "
                        f"{self.estimate_bounds[1]:g}] x identified values")
        if self.gamma_q_bound is not None:
            proj.append(f"gamma_q_hat clipped to pi0 +/- {self.gamma_q_bound:g} * max(|pi0|, floor)")
        if self.consistency:
            proj.append("gamma_q_hat of each adapted body: normalised pseudo-inertia >= delta * 1 "
                        "(Frobenius projection, eigenvalue clipping)")
        return {
            "name": self.name,
            "class": type(self).__name__,
            "robot": self.model.name,
            "gains": self.gains.to_dict(),
            "gains_source": self.gains_source,
            "condition25": {"rhs": c.rhs.tolist(), "k_q": c.k_q.tolist(), "margin": c.margin.tolist(),
                            "holds": bool(c.all_hold)},
            "adaptation_gains": {**{k: v.tolist() for k, v in self.Gamma.items()}, "gamma_q": self.gamma_q},
            "adaptation_gains_effective": {k: v.tolist() for k, v in self.Gamma_effective.items()},
            "init_scale": dict(self.init_scale),
            "projection": proj or ["none"],
            # the options as given (AdaptiveOptions) with the values the controller derived from them
            "options": {**self.options.to_dict(),
                        "eps": None if np.isinf(self.eps) else self.eps,
                        "saturation": "none (S = phi)" if np.isinf(self.eps) else self.saturation,
                        "estimate_bounds": None if self.estimate_bounds is None else list(self.estimate_bounds),
                        "z1_kappa": (float(self.z1_kappa[0]) if np.all(self.z1_kappa == self.z1_kappa[0])
                                     else self.z1_kappa.tolist()),
                        "z1_kappa_option": self.z1_kappa_option if isinstance(self.z1_kappa_option, str) else None,
                        "tool_body": self.tool_body},
            "notes": ("SPEC section 4 with corrections: dgamma_q = Gamma_q Y_q^T s_q; "
                      "dz1 = dtheta - Psi z1 - Psi s_theta. Update laws by explicit Euler at T "
                      "(after u), observers by exact exponential steps; q'', q''' from the "
                      + ("current gamma_q estimate" if self.model_terms == "adapted" else "nominal model")
                      + "; gamma_q of " + ("the tool body (payload)" if self.adapt_params == "payload" else "every body")
                      + (" in the normalised pseudo-inertia metric" if self.gamma_q_metric == "pseudo_inertia"
                         else " with Gamma_q * identity")
                      + ("; projected onto physically consistent inertias" if self.consistency else "")
                      + ("; composite adaptation: the link and motor torque prediction errors (filtered, "
                         "5 Hz) through a least-squares gain P = Lambda^-1 with Lambda >= Gamma^-1 "
                         "(control/composite.py)" if self.adaptation_law == "composite" else
                         "; gradient laws with constant gains")),
        }
