r"""Gains for joints whose link resonance the sampled loop cannot reach: the rigid-link design.

The resonance-scaled pole placement (:func:`flexjoint.control.gains.defaults.default_cascaded_gains`) and
its sampled-data derating (:mod:`flexjoint.control.robust_gains`) place the fast pole pair near
the joint resonance ω_r = √(K(1/J + 1/m)): the loop damps the elastic mode actively. With a
light link (a wrist roll: m = M_ii ≪ J) ω_r is close to the link's own resonance √(K/m), often
hundreds of Hz, and the filtered derivatives (θ̇ and τ̇ through 200/100 Hz low-passes in
``paper``) lag too much there: every level of the derating ladder is unstable (ρ > 1).

Such a joint gets the *rigid-link* design instead: it is controlled as one rigid inertia
I = J + m at a bandwidth ω_b a decade and a half below the slowest derivative filter
(ω_b = 2π f_c / 20, f_c = min(dtheta_cutoff_hz, dtau_cutoff_hz); exact derivatives:
rate / 100), with almost no torque feedback, so that the loop leaves the elastic mode to the
plant. k_D is the ζ = 0.8 damping of I plus 20 % of the joint's viscous friction σ₁ + f_v: a friction
compensation that cancels more than the plant's damping (a plant with up to 20 % less σ₁ + f_v
than the model) still leaves the motor damped:

    k_P = I ω_b²,  k_D = 1.6 I ω_b + 0.2 (σ₁ + f_v),  k_I = 0.2 ω_b k_P,
    k_T = 10⁻³ K,  k_S = 10⁻³ K / ω_b,  K_q = min(5, Λ m),  Λ = 10 1/s.

The elastic mode then keeps the damping the plant gives it (friction on the motor side: small),
so the design margin of :mod:`~flexjoint.control.robust_gains` (damping ≥ 0.05) is not met; what
a run needs — a stable sampled loop, ρ < 1 — is checked before every run
(:mod:`flexjoint.control.feasibility`), and the design text says which joints use this rule.

**A mode above the derivative filters** (ω_r > 2π f_c; a very light link, e.g. a wrist roll
with m ≈ 10⁻³ kg m² on K = 3000 Nm/rad: ω_r/2π ≈ 315 Hz). The plant's own damping of such a
mode is tiny (ζ ≈ 0.005: the motor, J ≫ m, hardly moves in it), and the load-dependent LuGre
friction (h_z = f_c + f_l|τ|, modulated by the mode's torque through the bristle damping σ₁)
feeds it about as much again, with a sign set by sgn(θ̇ τ): the sampled loop is unstable at
some postures and velocities whatever the rigid-link gains (ρ up to 1.0044 on the Kinova
example; no positive k_D, k_T, k_S tried, 0.1–10× each, makes it stable). Such a joint gets
*active damping of the mode without moving it*: with the link nearly still against the motor,
τ̈ + (k_S/J)τ̇ + ω_r²τ ≈ 0, so

    k_S = 2 ζ_m ω_r J,  ζ_m = :data:`MODE_DAMPING` = 0.1,

and a motor damping of k_D = 1.6 I ω_b + 0.5(σ₁ + f_v) (:data:`MODE_FRICTION_MARGIN`; with
0.2 a ~17 Hz motor mode at a velocity near the Stribeck velocity is unstable). The filtered
τ̇ (100 Hz in ``paper``) has almost no phase lead left at the mode (its lag cancels the
difference's lead there), so k_S damps only with the controller's 3-sample motor-side predictor
(:mod:`flexjoint.control.delay`, :data:`MODE_PREDICTOR_SAMPLES`; C3's default), which supplies
the lead: the design asks the controller for it (:func:`flexjoint.control.gains.defaults.default_predictor_samples`), and the
cascaded controller then runs it too when its gains are the default design's. The lead is
spent by a transport delay the predictor is not told about (Kinova, 1 true sample: ρ 1.006–1.016).
"""

from __future__ import annotations

import numpy as np

from . import gains as G

__all__ = ["rigid_link_joint_gains", "rigid_link_bandwidth", "with_rigid_fallback", "mode_above_filters",
           "MODE_DAMPING", "MODE_FRICTION_MARGIN", "MODE_PREDICTOR_SAMPLES"]

#: ω_b = 2π f_c / BANDWIDTH_DIVISOR (f_c the slowest derivative filter)
BANDWIDTH_DIVISOR = 20.0
#: k_T and k_S·ω_b as a fraction of K (positive: the gains must be > 0)
TORQUE_FEEDBACK = 1e-3
LAM = 10.0
KQ_MAX = 5.0
#: share of the joint's viscous friction σ₁ + f_v added to k_D: the friction model error covered
FRICTION_MARGIN = 0.2
#: damping ratio the design adds to an elastic mode above the derivative filters (k_S = 2 ζ_m ω_r J)
MODE_DAMPING = 0.1
#: share of σ₁ + f_v added to k_D of such a joint
MODE_FRICTION_MARGIN = 0.5
#: horizon [samples] of the controller's motor-side predictor that gives k_S its phase lead there
MODE_PREDICTOR_SAMPLES = 3


def rigid_link_bandwidth(sensors, rate_hz: float) -> float:
    """ω_b [rad/s] of the rigid-link design for these sensors and rate (module docstring).

    Parameters
    ----------
    sensors : SensorConfig
        Derivative filters of the loop.
    rate_hz : float
        Control rate [Hz].

    Returns
    -------
    float
    """
    if sensors.derivatives == "exact":
        return 2.0 * np.pi * rate_hz / 100.0
    fc = min(sensors.dtheta_cutoff_hz, sensors.dtau_cutoff_hz)
    return 2.0 * np.pi * fc / BANDWIDTH_DIVISOR


def rigid_link_joint_gains(J: float, K: float, m: float, wb: float, damping: float = 0.0,
                           mode_damping: float = 0.0) -> G.JointGains:
    """The rigid-link gains of one joint (module docstring).

    Parameters
    ----------
    J, K, m : float
        Motor inertia [kg m²], stiffness [Nm/rad], link inertia M_ii(q_home) [kg m²].
    wb : float
        Bandwidth ω_b [rad/s].
    damping : float
        Added to k_D [Nm s/rad] (:func:`with_rigid_fallback`: 20 % of the joint's σ₁ + f_v, 50 %
        for a mode above the filters).
    mode_damping : float
        ζ_m: damping ratio added to the elastic mode, k_S = max(10⁻³ K/ω_b, 2 ζ_m ω_r J),
        ω_r = √(K(1/J + 1/m)) (0: none, k_S = 10⁻³ K/ω_b).

    Returns
    -------
    JointGains
    """
    inertia = J + m
    kp = inertia * wb * wb
    ks = TORQUE_FEEDBACK * K / wb
    if mode_damping > 0.0:
        ks = max(ks, 2.0 * mode_damping * float(np.sqrt(K * (1.0 / J + 1.0 / m))) * J)
    return G.JointGains(k_I=0.2 * wb * kp, k_P=kp, k_D=1.6 * inertia * wb + damping, k_T=TORQUE_FEEDBACK * K,
                        k_S=ks, k_q=min(KQ_MAX, LAM * m), lam=LAM)


def mode_above_filters(J: float, K: float, m: float, sensors) -> bool:
    """Whether the joint's elastic mode ω_r = √(K(1/J + 1/m)) lies above the slowest derivative
    filter (ω_r > 2π min(dtheta_cutoff_hz, dtau_cutoff_hz); never with exact derivatives).

    Parameters
    ----------
    J, K, m : float
        Motor inertia [kg m²], stiffness [Nm/rad], link inertia M_ii(q_home) [kg m²].
    sensors : SensorConfig
        Derivative filters of the loop.
    """
    if sensors.derivatives == "exact":
        return False
    fc = min(sensors.dtheta_cutoff_hz, sensors.dtau_cutoff_hz)
    return bool(np.sqrt(K * (1.0 / J + 1.0 / m)) > 2.0 * np.pi * fc)


def with_rigid_fallback(model, result, sensors, rate_hz: float = 3000.0) -> tuple[G.CascadedGains, str, tuple, int]:
    """An infeasible robust design with its failing joints on the rigid-link design.

    Parameters
    ----------
    model : RobotModel
        Nominal robot.
    result : RobustGainsResult
        The infeasible design (its checks name the failing joints).
    sensors : SensorConfig
        The sensors the design was checked with.
    rate_hz : float
        Control rate [Hz].

    Returns
    -------
    (CascadedGains, str, tuple of int, int)
        The gains, a description, the 0-based joints on the rigid-link design, and the horizon
        [samples] of the motor-side predictor the gains assume (:data:`MODE_PREDICTOR_SAMPLES`
        if a joint's mode lies above the filters, else 0).
    """
    failing = sorted(set().union(*(c["failing_joints"] for c in result.checks)))
    md = np.diag(np.asarray(model.M(model.q_home), float))
    wb = rigid_link_bandwidth(sensors, rate_hz)
    joints, above = [], []
    g = result.gains
    for i in range(model.n):
        if i in failing:
            Ji, Ki, mi = float(model.J[i]), float(model.K[i]), float(md[i])
            hi = mode_above_filters(Ji, Ki, mi, sensors)
            share = MODE_FRICTION_MARGIN if hi else FRICTION_MARGIN
            damping = share * float(model.friction.sigma1[i] + model.friction.f_v[i])
            joints.append(rigid_link_joint_gains(Ji, Ki, mi, wb, damping, MODE_DAMPING if hi else 0.0))
            if hi:
                above.append(i)
        else:
            joints.append(G.JointGains(k_I=g.k_I[i], k_P=g.k_P[i], k_D=g.k_D[i], k_T=g.k_T[i], k_S=g.k_S[i],
                                       k_q=g.k_q[i], lam=g.lam[i]))
    text = (f"the robust (sampled-data) design is infeasible on joint(s) {', '.join(str(j + 1) for j in failing)} "
            f"(their resonance, sqrt(K(1/J+1/m)) = "
            + ", ".join(f"{np.sqrt(model.K[j] * (1 / model.J[j] + 1 / md[j])) / (2 * np.pi):.0f} Hz" for j in failing)
            + f", is beyond the filtered loop): rigid-link design there (I = J + m, w_b = {wb:.3g} rad/s, "
            f"k_D + {FRICTION_MARGIN:g}(sigma1 + f_v), k_T = {TORQUE_FEEDBACK:g} K: the elastic mode keeps the plant's own damping)"
            + (f"; joint(s) {', '.join(str(j + 1) for j in above)}: mode above the "
               f"{min(sensors.dtheta_cutoff_hz, sensors.dtau_cutoff_hz):g} Hz derivative filter, damped actively "
               f"(k_S = 2*{MODE_DAMPING:g}*w_r*J, k_D + {MODE_FRICTION_MARGIN:g}(sigma1 + f_v), with the controller's "
               f"{MODE_PREDICTOR_SAMPLES}-sample motor-side predictor)" if above else "")
            + "; the other joints keep the robust design's derating levels; stability is checked on each run's "
            "sampled loop")
    return G.CascadedGains.from_joints(joints), text, tuple(failing), MODE_PREDICTOR_SAMPLES if above else 0
