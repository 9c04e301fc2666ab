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
"""

from __future__ import annotations

import numpy as np

from . import gains as G

__all__ = ["rigid_link_joint_gains", "rigid_link_bandwidth", "with_rigid_fallback"]

#: ω_b = 2π f_c / BANDWIDTH_DIVISOR (f_c the slowest derivative filter)
BANDWIDTH_DIVISOR = 20.0
#: k_T and k_S·ω_b as a fraction of K (positive: the gains must be > 0)
TORQUE_FEEDBACK = 1e-3
LAM = 10.0
KQ_MAX = 5.0
#: share of the joint's viscous friction σ₁ + f_v added to k_D: the friction model error covered
FRICTION_MARGIN = 0.2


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


def rigid_link_joint_gains(J: float, K: float, m: float, wb: float, damping: float = 0.0) -> G.JointGains:
    """The rigid-link gains of one joint (module docstring).

    Parameters
    ----------
    J, K, m : float
        Motor inertia [kg m²], stiffness [Nm/rad], link inertia M_ii(q_home) [kg m²].
    wb : float
        Bandwidth ω_b [rad/s].
    damping : float
        Added to k_D [Nm s/rad] (:func:`with_rigid_fallback`: 20 % of the joint's σ₁ + f_v).

    Returns
    -------
    JointGains
    """
    inertia = J + m
    kp = inertia * wb * wb
    return G.JointGains(k_I=0.2 * wb * kp, k_P=kp, k_D=1.6 * inertia * wb + damping, k_T=TORQUE_FEEDBACK * K,
                        k_S=TORQUE_FEEDBACK * K / wb, k_q=min(KQ_MAX, LAM * m), lam=LAM)


def with_rigid_fallback(model, result, sensors, rate_hz: float = 3000.0) -> tuple[G.CascadedGains, str, tuple]:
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
    (CascadedGains, str, tuple of int)
        The gains, a description, and the 0-based joints on the rigid-link design.
    """
    failing = sorted(set().union(*(c["failing_joints"] for c in result.checks)))
    md = np.diag(np.asarray(model.M(model.q_home), float))
    wb = rigid_link_bandwidth(sensors, rate_hz)
    joints = []
    g = result.gains
    for i in range(model.n):
        if i in failing:
            damping = FRICTION_MARGIN * float(model.friction.sigma1[i] + model.friction.f_v[i])
            joints.append(rigid_link_joint_gains(float(model.J[i]), float(model.K[i]), float(md[i]), wb, damping))
        else:
            joints.append(G.JointGains(k_I=g.k_I[i], k_P=g.k_P[i], k_D=g.k_D[i], k_T=g.k_T[i], k_S=g.k_S[i],
                                       k_q=g.k_q[i], lam=g.lam[i]))
    text = (f"the robust (sampled-data) design is infeasible on joint(s) {', '.join(str(j + 1) for j in failing)} "
            f"(their resonance, sqrt(K(1/J+1/m)) = "
            + ", ".join(f"{np.sqrt(model.K[j] * (1 / model.J[j] + 1 / md[j])) / (2 * np.pi):.0f} Hz" for j in failing)
            + f", is beyond the filtered loop): rigid-link design there (I = J + m, w_b = {wb:.3g} rad/s, "
            f"k_D + {FRICTION_MARGIN:g}(sigma1 + f_v), k_T = {TORQUE_FEEDBACK:g} K: the elastic mode keeps the plant's own damping); the other joints keep "
            f"the robust design's derating levels; stability is checked on each run's sampled loop")
    return G.CascadedGains.from_joints(joints), text, tuple(failing)
