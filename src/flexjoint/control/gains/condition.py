r"""Stability condition (25) of the cascaded controller and its Lyapunov function (SPEC §2).

Condition (25), per joint: K_q > ¼ K A⁻¹ K_S² (Λ K_P⁻¹ + (K_D+K_S)⁻¹), A = K_T + K. It is
sufficient (not necessary) for Ẇ ≤ 0 along the nominal closed loop, and equivalent to H > 0
in Ẇ = −ξᵀHξ − (e_θ−e_q)ᵀKΛ(e_θ−e_q), ξ = [e_θ, ė_θ, e_q, ė_q] (:func:`lyapunov_H`).
Symbols: :mod:`flexjoint.control.gains.containers`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .containers import CascadedGains, _positive_vector

@dataclass(frozen=True, eq=False)
class Condition25Result:
    """Per-joint evaluation of condition (25), K_q > ¼ K A⁻¹ K_S² (Λ K_P⁻¹ + (K_D+K_S)⁻¹).

    Attributes
    ----------
    rhs : ndarray (n,)
        Right-hand side [Nm s/rad].
    k_q : ndarray (n,)
        Left-hand side K_q [Nm s/rad].
    margin : ndarray (n,)
        ``k_q − rhs`` [Nm s/rad]; > 0 where the condition holds.
    ratio : ndarray (n,)
        Safety factor ``k_q / rhs`` (> 1 where it holds; ``inf`` if rhs = 0).
    holds : ndarray of bool (n,)
        ``k_q > rhs``.
    """

    rhs: np.ndarray
    k_q: np.ndarray
    margin: np.ndarray
    ratio: np.ndarray
    holds: np.ndarray

    @property
    def all_hold(self) -> bool:
        """True if (25) holds on every joint (sufficient, not necessary, for stability)."""
        return bool(np.all(self.holds))


def condition25(gains: CascadedGains, K: Any) -> Condition25Result:
    """Evaluate the (dimensionally consistent) stability condition (25) of SPEC §2.

    Parameters
    ----------
    gains : CascadedGains
    K : array_like, shape (n,)
        Joint stiffness [Nm/rad].

    Returns
    -------
    Condition25Result
    """
    K = _positive_vector("K", K, gains.n)
    A = gains.k_T + K
    rhs = 0.25 * K / A * gains.k_S**2 * (gains.lam / gains.k_P + 1.0 / (gains.k_D + gains.k_S))
    with np.errstate(divide="ignore"):
        ratio = np.where(rhs > 0, gains.k_q / np.where(rhs > 0, rhs, 1.0), np.inf)
    return Condition25Result(
        rhs=rhs, k_q=gains.k_q.copy(), margin=gains.k_q - rhs, ratio=ratio,
        holds=gains.k_q > rhs,
    )


def lyapunov_H(gains: CascadedGains, K: Any) -> np.ndarray:
    """The matrix H of Ẇ = −ξᵀHξ − (e_θ−e_q)ᵀKΛ(e_θ−e_q), ξ = [e_θ, ė_θ, e_q, ė_q] (SPEC §2).

    Parameters
    ----------
    gains : CascadedGains
    K : array_like, shape (n,)
        Joint stiffness [Nm/rad].

    Returns
    -------
    ndarray, shape (4n, 4n)
        Symmetric; blocks of n in the order of ξ. H > 0 ⇔ (25) holds on every joint.
    """
    K = _positive_vector("K", K, gains.n)
    n = gains.n
    a = K / (gains.k_T + K)  # K A⁻¹
    lam, kS, kq = gains.lam, gains.k_S, gains.k_q
    D = np.diag
    Z = np.zeros((n, n))
    H14 = D(-0.5 * lam * a * kS)
    H24 = D(-0.5 * a * kS)
    return np.block([
        [D(lam * a * gains.k_P), Z, Z, H14],
        [Z, D(a * (gains.k_D + kS)), Z, H24],
        [Z, Z, D(lam * kq * lam), Z],
        [H14, H24, Z, D(kq)],
    ])


def lyapunov_W(
    gains: CascadedGains,
    J: Any,
    K: Any,
    *,
    e_theta: Any,
    de_theta: Any,
    e_q: Any,
    de_q: Any,
    S: Any,
    M: Any,
    s_theta: Any = None,
    s_q: Any = None,
) -> np.ndarray:
    """Lyapunov function W of SPEC §2 ((26) without its integral term), vectorised over time.

    ``W = ½ s_θᵀKA⁻¹J s_θ + ½(e_θ−e_q)ᵀK(e_θ−e_q) + ½ s_qᵀM s_q
    + ½ e_θᵀKA⁻¹(K_P+ΛK_D+ΛK_S)e_θ + e_qᵀK_qΛe_q + ½ SᵀKA⁻¹K_I S``

    Parameters
    ----------
    gains : CascadedGains
    J, K : array_like, shape (n,)
        Motor inertia [kg m²] and stiffness [Nm/rad].
    e_theta, de_theta, e_q, de_q : array_like, shape (N, n) or (n,)
        Errors [rad] and their rates [rad/s].
    S : array_like, shape (N, n) or (n,)
        Integral state S(φ) [rad s].
    M : array_like, shape (N, n, n) or (n, n)
        Link inertia matrix M(q) per sample [kg m²].
    s_theta, s_q : array_like, optional
        Sliding variables [rad/s]; computed as ``ė + Λ e`` when omitted.

    Returns
    -------
    ndarray, shape (N,) or ()
        W [J].
    """
    K = _positive_vector("K", K, gains.n)
    J = _positive_vector("J", J, gains.n)
    eth = np.asarray(e_theta, float)
    single = eth.ndim == 1
    f = lambda x: np.atleast_2d(np.asarray(x, float))  # noqa: E731
    eth, deth, eq, deq, S = f(eth), f(de_theta), f(e_q), f(de_q), f(S)
    lam = gains.lam
    sth = eth * lam + deth if s_theta is None else f(s_theta)
    sq = eq * lam + deq if s_q is None else f(s_q)
    M = np.asarray(M, float)
    if M.ndim == 2:
        M = np.broadcast_to(M, (eth.shape[0],) + M.shape)
    a = K / (gains.k_T + K)
    d = eth - eq
    W = (
        0.5 * np.sum(a * J * sth**2, axis=-1)
        + 0.5 * np.sum(K * d**2, axis=-1)
        + 0.5 * np.einsum("ti,tij,tj->t", sq, M, sq)
        + 0.5 * np.sum(a * (gains.k_P + lam * gains.k_D + lam * gains.k_S) * eth**2, axis=-1)
        + np.sum(gains.k_q * lam * eq**2, axis=-1)
        + 0.5 * np.sum(a * gains.k_I * S**2, axis=-1)
    )
    return W[0] if single else W


def lyapunov_dissipation(
    gains: CascadedGains, K: Any, *, e_theta: Any, de_theta: Any, e_q: Any, de_q: Any
) -> np.ndarray:
    """−Ẇ predicted by the theory: ξᵀHξ + (e_θ−e_q)ᵀKΛ(e_θ−e_q) (SPEC §2), vectorised.

    Parameters
    ----------
    gains : CascadedGains
    K : array_like, shape (n,)
        Stiffness [Nm/rad].
    e_theta, de_theta, e_q, de_q : array_like, shape (N, n) or (n,)
        Errors [rad] and rates [rad/s].

    Returns
    -------
    ndarray, shape (N,) or ()
        Dissipation rate [W]; ≥ 0 for all states iff (25) holds (and exact identity along the
        nominal closed loop with S(φ) = φ).
    """
    K = _positive_vector("K", K, gains.n)
    eth = np.asarray(e_theta, float)
    single = eth.ndim == 1
    f = lambda x: np.atleast_2d(np.asarray(x, float))  # noqa: E731
    xi = np.concatenate([f(e_theta), f(de_theta), f(e_q), f(de_q)], axis=-1)
    H = lyapunov_H(gains, K)
    d = f(e_theta) - f(e_q)
    out = np.einsum("ti,ij,tj->t", xi, H, xi) + np.sum(K * gains.lam * d**2, axis=-1)
    return out[0] if single else out
