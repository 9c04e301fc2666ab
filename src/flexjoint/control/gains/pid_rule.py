r"""Gains of the PID baseline (Controller 1) by a like-for-like pole-placement rule (SPEC §5).

:func:`pid_gains` gives the PID the integrator pole and the bandwidth of Controller 2 on the same
joint (rigid inertia J + m), then checks it on the elastic single-joint model
(:func:`pid_elastic_matrix`) and lowers the bandwidth until that model is stable.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .containers import CascadedGains, GainDesignError, _fmt_poles, _positive_scalar, _positive_vector, _sort_poles
from .design import joint_poles

@dataclass(frozen=True, eq=False)
class PIDGains:
    """Gains of the motor-side PID baseline (Controller 1), u = k_P e_θ + k_I ∫e_θ + k_D ė_θ + ….

    Attributes
    ----------
    k_P : ndarray (n,)
        [Nm/rad].
    k_I : ndarray (n,)
        [Nm/(rad s)].
    k_D : ndarray (n,)
        [Nm s/rad].
    rule : str
        Exact description of how the gains were obtained (for the report).
    bandwidth : ndarray (n,)
        ω_b finally used for the PID's dominant double pole [rad/s].
    integrator_pole : ndarray (n,)
        ω_I, magnitude of the PID's integrator pole [rad/s].
    elastic_poles : tuple of ndarray
        Per joint, the 5 poles [rad/s] of the PID on the elastic single-joint model.
    """

    k_P: np.ndarray
    k_I: np.ndarray
    k_D: np.ndarray
    rule: str = ""
    bandwidth: np.ndarray | None = None
    integrator_pole: np.ndarray | None = None
    elastic_poles: tuple = ()

    def __post_init__(self) -> None:
        n = np.asarray(self.k_P).shape[0] if np.asarray(self.k_P).ndim == 1 else None
        for f in ("k_P", "k_I", "k_D"):
            v = _positive_vector(f, getattr(self, f), n).copy()
            v.setflags(write=False)
            object.__setattr__(self, f, v)

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.k_P.shape[0])

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict of gains, rule and design data."""
        d: dict[str, Any] = {f: [float(v) for v in getattr(self, f)] for f in ("k_P", "k_I", "k_D")}
        d["rule"] = self.rule
        if self.bandwidth is not None:
            d["bandwidth"] = [float(v) for v in self.bandwidth]
        if self.integrator_pole is not None:
            d["integrator_pole"] = [float(v) for v in self.integrator_pole]
        d["elastic_poles"] = [[[float(z.real), float(z.imag)] for z in p] for p in self.elastic_poles]
        return d


def pid_elastic_matrix(J: float, K: float, m: float, k_P: float, k_I: float, k_D: float) -> np.ndarray:
    """State matrix of the PID on the motor angle of one elastic joint (linear, at rest).

    States ``[∫e_θ, e_θ, ė_θ, e_q, ė_q]`` (constant set-point, gravity and friction
    compensated): ``J ë_θ = −k_P e_θ − k_I ∫e_θ − k_D ė_θ − K(e_θ − e_q)``,
    ``m ë_q = K(e_θ − e_q)``.

    Parameters
    ----------
    J, K, m : float
        Motor inertia [kg m²], stiffness [Nm/rad], link inertia [kg m²].
    k_P, k_I, k_D : float
        PID gains [Nm/rad], [Nm/(rad s)], [Nm s/rad].

    Returns
    -------
    ndarray, shape (5, 5)
    """
    return np.array([
        [0, 1, 0, 0, 0],
        [0, 0, 1, 0, 0],
        [-k_I / J, -(k_P + K) / J, -k_D / J, K / J, 0],
        [0, 0, 0, 0, 1],
        [0, K / m, 0, -K / m, 0],
    ], dtype=float)


def pid_gains(
    J: Any,
    m: Any,
    K: Any,
    ref_gains: CascadedGains,
    *,
    zeta: float = 1.0,
    reduction: float = 0.8,
    max_reductions: int = 20,
) -> PIDGains:
    """PID baseline gains by a documented, like-for-like pole-placement rule (SPEC §5).

    Rule, per joint i:

    1. Compute the 5 poles of Controller 2 on the single elastic joint (``joint_poles`` with
       ``m_i`` and ``ref_gains``). Its slowest pole is the (real) integrator pole, magnitude
       ω_I; the next slowest pole (or pair) is the dominant one, modulus ω_b (the bandwidth).
    2. Place the three poles of the PID on the *rigid* inertia J + m,
       ``(J+m) s³ + k_D s² + k_P s + k_I = (J+m)(s + ω_I)(s² + 2ζω_b s + ω_b²)``, i.e. the same
       integrator time constant and the same bandwidth as Controller 2, pair damping ζ
       (default 1: critically damped double pole):
       ``k_D = (J+m)(ω_I + 2ζω_b)``, ``k_P = (J+m)(ω_b² + 2ζω_bω_I)``, ``k_I = (J+m)ω_Iω_b²``.
    3. Verify on the elastic single-joint model (motor J, spring K, link m, PID on θ only,
       :func:`pid_elastic_matrix`): if a pole has real part ≥ 0, multiply ω_b by ``reduction``
       and repeat (at most ``max_reductions`` times); every reduction is written into ``rule``.
       (Collocated motor PD with a slow integrator is robust; on miro3 no reduction occurs.)

    Parameters
    ----------
    J, m, K : array_like, shape (n,)
        Motor inertia [kg m²], link inertia at the working point ``M_ii`` [kg m²],
        stiffness [Nm/rad].
    ref_gains : CascadedGains
        Gains of Controller 2 whose bandwidth the PID is given (e.g. Table II).
    zeta : float, optional
        Damping ratio of the PID's dominant pair.
    reduction : float, optional
        Factor applied to ω_b after a failed elastic stability check (0 < reduction < 1).
    max_reductions : int, optional
        Give up (``GainDesignError``) after this many reductions.

    Returns
    -------
    PIDGains
        Gains plus ``rule`` text, bandwidth, integrator pole and elastic poles.
    """
    J = _positive_vector("J", J)
    n = J.shape[0]
    m = _positive_vector("m", m, n)
    K = _positive_vector("K", K, n)
    zeta = _positive_scalar("zeta", zeta)
    if not 0 < reduction < 1:
        raise ValueError(f"reduction must be in (0, 1), got {reduction}")
    if ref_gains.n != n:
        raise ValueError(f"ref_gains has n={ref_gains.n}, expected {n}")
    kP = np.zeros(n); kI = np.zeros(n); kD = np.zeros(n)
    wb_all = np.zeros(n); wI_all = np.zeros(n)
    el_poles = []
    lines = [
        "PID baseline gains (Controller 1), rule: per joint, take Controller 2's single-joint "
        "closed-loop poles (m = M_ii at the working posture, reference gains as given); "
        "w_I = |slowest pole| (its integrator pole), w_b = |next slowest pole| (its dominant "
        "bandwidth). Place the PID's rigid-body poles (inertia J+m, polynomial "
        "(J+m)s^3 + k_D s^2 + k_P s + k_I) at -w_I and at the pair "
        f"s^2 + 2*{zeta:g}*w_b*s + w_b^2, i.e. k_D = (J+m)(w_I+2 zeta w_b), "
        "k_P = (J+m)(w_b^2+2 zeta w_b w_I), k_I = (J+m) w_I w_b^2. Then check the PID on the "
        "elastic single-joint model (motor J, spring K, link m, feedback on theta only); "
        f"if unstable (a pole with real part >= 0), reduce w_b by "
        f"x{reduction:g} and repeat."
    ]
    for i in range(n):
        cp = joint_poles(J[i], K[i], m[i], ref_gains.joint(i))
        wI = float(abs(cp[0]))
        rest = cp[1:]
        wb = float(abs(rest[0]))
        wb0 = wb
        Jt = J[i] + m[i]
        for attempt in range(max_reductions + 1):
            kd = Jt * (wI + 2 * zeta * wb)
            kp = Jt * (wb**2 + 2 * zeta * wb * wI)
            ki = Jt * wI * wb**2
            ep = _sort_poles(np.linalg.eigvals(pid_elastic_matrix(J[i], K[i], m[i], kp, ki, kd)))
            if ep[0].real < 0:
                break
            if attempt == max_reductions:
                raise GainDesignError(
                    f"joint {i + 1}: PID on the elastic joint unstable even at w_b = {wb:.4g} rad/s"
                )
            wb *= reduction
        note = (
            f"joint {i + 1}: Controller 2 poles {_fmt_poles(cp)}; w_I = {wI:.4g}, w_b = {wb0:.4g} "
            f"rad/s"
        )
        if wb != wb0:
            note += f"; elastic check failed, reduced to w_b = {wb:.4g} rad/s"
        else:
            note += "; elastic check passed without reduction"
        note += (
            f"; k_P = {kp:.6g}, k_I = {ki:.6g}, k_D = {kd:.6g}; elastic poles {_fmt_poles(ep)}, "
            f"resonance sqrt(K(1/J+1/m)) = {np.sqrt(K[i] * (1 / J[i] + 1 / m[i])):.4g} rad/s."
        )
        lines.append(note)
        kP[i], kI[i], kD[i], wb_all[i], wI_all[i] = kp, ki, kd, wb, wI
        el_poles.append(ep)
    return PIDGains(
        k_P=kP, k_I=kI, k_D=kD, rule="\n".join(lines), bandwidth=wb_all,
        integrator_pole=wI_all, elastic_poles=tuple(el_poles),
    )
