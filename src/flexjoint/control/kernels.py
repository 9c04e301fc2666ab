r"""Numba kernels shared by the controllers: friction compensation (5), S(φ) of (17), flags.

Symbols (SPEC §1–§5): ``z_hat`` LuGre observer state [rad], ``Psi = σ₀|θ̇|/h_z`` [1/s] (8),
``tau_f_hat`` friction compensation [Nm] (5)/(37), ``phi = ∫ s_θ dt`` [rad s] (17).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..compiler.kernels import kernel
from ..robot.friction import lugre_psi, lugre_z_step_exact

__all__ = ["saturate_phi", "lugre_compensation", "runtime_flag", "zstep"]


@njit(cache=True, inline="always")
def saturate_phi(phi, eps, mode):
    """S(φ) of (17): mode 0 → φ; 1 (paper) → φ if |φ| ≤ ε else 0; 2 (smooth) → ε tanh(φ/ε).

    Parameters
    ----------
    phi : float
        φ [rad s].
    eps : float
        ε [rad s].
    mode : int
        0, 1 or 2 (above).
    """
    if mode == 0:
        return phi
    if mode == 1:
        return phi if abs(phi) <= eps else 0.0
    return eps * np.tanh(phi / eps)


@kernel
def lugre_compensation(fp, z, dtheta, tau, T, c, out_tau_f, out_psi):
    """Friction compensation (5) with the observer ż = θ̇ − Ψẑ, exact exponential update.

    For each joint: Ψ from the identified parameters ``fp`` (7, n) at the measured θ̇ and τ;
    ``τ̂_f = σ₀ ẑ + σ₁(θ̇ − Ψẑ) + f_v θ̇`` with ẑ evaluated at ``t_k + c T`` by the exact step
    with θ̇, Ψ held (``c = 0``: the observer state of the sample; ``c = ½``: the mean over the
    hold interval [t_k, t_k+1); ``c = 1``: the updated state, the controllers' default); then
    ẑ ← ẑ(t_k + T). Writes τ̂_f and Ψ per joint.

    Parameters
    ----------
    fp : (7, n) float64
        Packed friction parameters (:meth:`flexjoint.robot.LuGreParams.packed`).
    z : (n,) float64
        Observer state ẑ [rad], advanced in place.
    dtheta : (n,) float64
        Measured motor velocity [rad/s].
    tau : (n,) float64
        Measured joint torque [N m].
    T : float
        Sample period [s].
    c : float
        Where in the hold interval ẑ is evaluated, in [0, 1].
    out_tau_f : (n,) float64
        Receives τ̂_f [N m].
    out_psi : (n,) float64
        Receives Ψ [1/s].
    """
    n = z.shape[0]
    for i in range(n):
        psi = lugre_psi(fp, i, dtheta[i], tau[i])
        zh = _zstep(z[i], dtheta[i], psi, c * T) if c > 0.0 else z[i]
        out_tau_f[i] = fp[3, i] * zh + fp[4, i] * (dtheta[i] - psi * zh) + fp[2, i] * dtheta[i]
        out_psi[i] = psi
        z[i] = _zstep(z[i], dtheta[i], psi, T)


@kernel
def runtime_flag(x):
    """``x != 0`` as a plain (non-literal) bool for a constant flag passed to a shared kernel.

    numba compiles a kernel once per *literal* constant argument (``f(..., True)`` and
    ``f(..., False)`` are two compiles of f, each seconds on a cold start); a flag routed
    through this call is a runtime value, so the kernel compiles once for all callers.

    Parameters
    ----------
    x : int or bool
        The flag.
    """
    return x != 0


#: exact step of ż = u − Ψz over T with u, Ψ held (one implementation: the friction module's)
zstep = _zstep = lugre_z_step_exact
