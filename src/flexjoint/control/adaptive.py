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
    LAYOUT, M_TOOL, N_I, N_OPT, N_P, N_X, PAYLOAD_INTERNALS, SEGMENTS, X_CS, X_HI, X_JH, X_LO, X_LP, X_P0, X_P1,
    X_P2,
    X_PHI, X_Z0, X_Z1, _R_PAY, _adaptive_compiled, _adaptive_entry, _adaptive_signals, _adaptive_step,
    _payload_internals,
)
from ..compiler.packed import Packed, layout_shapes
from ..robot.rbd import unpack_tree
from .base import Controller, as_measurement_buffer
from .adaptive_options import (AdaptiveOptions, COMPOSITE_DEFAULTS, DEFAULT_DELAY_SAMPLES, FRICTION_GAIN_RELATIVE,
                               GAIN_NOMINAL, INIT_KEYS, KAPPA_KD_RATIO, KAPPA_REF, TABLE3)
from .gains.defaults import default_cascaded_gains, gains_source_of, resolve_cascaded_gains
from .cascaded import D_U, link_work_size

__all__ = ["AdaptiveController"]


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
    _entry = staticmethod(_adaptive_entry)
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
            self.init_scale = {k: o.init_scale.get(k, 1.0) for k in INIT_KEYS}
        else:
            self.init_scale = {k: o.init_scale for k in INIT_KEYS}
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
        self.coulomb_level = o.coulomb_level

        fr = model.friction
        self.nominal = {"J": np.asarray(model.J, float).copy(), "Phi0": fr.sigma0.copy(),
                        "Phi1": fr.sigma1.copy(), "Phi2": fr.sigma2.copy(),
                        "gamma_q": rbd.tree_params(model.tree)}
        # effective gains of the J/friction laws (friction_gain_metric, docs/controllers.md):
        # "relative": Γ_eff = Γ·x_nom² (Table III's Γ acts on x̂/x_nom), "raw": Γ_eff = Γ
        self.Gamma_effective = {k: (self.Gamma[k] * self.nominal[x] ** 2
                                    if self.friction_gain_metric == "relative" else self.Gamma[k].copy())
                                for k, x in GAIN_NOMINAL.items()}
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
            g.lam, np.full(n, self.eps), *(self.Gamma_effective[k] for k in GAIN_NOMINAL), self.z1_kappa])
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
                          1.0 if self.observer_velocity == "desired" else 0.0,
                          1.0 if (self.coulomb_level == "adapted" and self.adaptation_law == "composite"
                                  and self.adaptation and self.friction_compensation) else 0.0]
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
                             "coulomb_scale": X[X_CS],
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
        rq, rm = CM.composite_rates(o["composite_rate"], tau_ref, model.friction.f_c, o["composite_motor_rate"])
        self.composite_weights = {"R_link": rq, "R_motor": rm, "tau_ref_link": tau_ref}
        V["CO"][...] = [1.0 if on else 0.0, Ad[0, 0], Ad[0, 1], Ad[1, 0], Ad[1, 1], Bd[0], Bd[1], a * a, 2 * a,
                        o["composite_forgetting"], rq, o["composite_gate"], m, 1.0, 1.0,
                        1.0 if o["composite_forgetting_mode"] == "directional" else 0.0, o["composite_gate_exponent"],
                        o["composite_coulomb_forgetting"], round(o["composite_start_s"] / self.T)]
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
        self._P0_motor = np.stack([np.diag([self.Gamma_effective[k][i] for k in GAIN_NOMINAL]) for i in range(n)])
        d = np.einsum("ijj->ij", self._P0_motor)
        self._L0_motor = np.stack([np.diag(np.where(di > 0, 1.0 / np.where(di > 0, di, 1.0), 1.0)) for di in d])

    def _reset_composite(self):
        V = self._pk.views
        for k in ("CF", "WY", "CJ", "CV", "PT"):
            V[k][...] = 0.0
        m = self._P0_link.shape[0]
        V["PL"][...] = V["PL0"]
        if m:  # the factor of Λ₀ (P₀ = Λ₀⁻¹ is applied through it)
            V["PT"][:m, :m] = np.linalg.cholesky(V["PL0"][:m, :m])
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
        self._X[X_CS] = 1.0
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
                          np.zeros((2, 10)), V["CO"], V["PT"].copy(), V["CV"].copy())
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
                         "(control/composite.py)"
                         + ("; Psi from the learned Coulomb level" if self.coulomb_level == "adapted" else "")
                         if self.adaptation_law == "composite" else
                         "; gradient laws with constant gains")),
        }
