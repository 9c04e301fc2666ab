r"""Pole-placement design of the cascaded controller (Controller 2), one joint at a time (SPEC §6).

Each joint is decoupled with its link inertia m = M_ii(q₀); the loop is that of
:mod:`flexjoint.control.gains.linear` for n = 1. Pure numpy/scipy, scalars in, absolute SI units
(symbols: :mod:`flexjoint.control.gains.containers`).

Single-joint characteristic polynomial (SPEC §6), verified symbolically
(``det(s I − F)·J m`` with F the 5×5 state matrix of the loop above; sympy, difference ≡ 0)::

    P(s) = [J s²(s+λ) + (k_D+k_S) s² + (k_P+k_T+k+k_I) s + k_I λ]·[m s² + (mλ+k_q) s + k_q λ + k]
           − k s (k_T + k + k_S s)

Derivation: Laplace-transform the two loop equations with zero initial state and
φ = (s+λ)/s · E_θ; multiplying the motor equation by s gives
``a(s) E_θ − s (A + k_S s) E_q = 0`` with ``a(s)`` the first bracket, and the link equation reads
``−k E_θ + b(s) E_q = 0`` with ``b(s)`` the second bracket. ``P = a b − k s (A + k_S s)`` is the
determinant; its leading term is ``J m s⁵`` (deg a = 3, deg b = 2, the coupling term has degree
3), so the SPEC form is exact. It is affine in (k_I, k_P, k_D, k_T, k_S): the columns are
``(s+λ) b``, ``s b``, ``s² b``, ``s (b − k)``, ``s² (b − k)``; the 5×5 system is nonsingular
for k > 0 (s⁰ fixes k_I, s⁴ fixes k_D + k_S, s³ fixes k_P + k_T, then s² fixes k_S and s¹ k_T).
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from .containers import (
    _DESIGN_FIELDS,
    GAIN_FIELDS,
    CascadedGains,
    GainDesignError,
    JointGains,
    JointPoleDesign,
    _fmt_poles,
    _positive_scalar,
    _positive_vector,
    _sort_poles,
)


def _gain_of(g: Any, name: str) -> float:
    if isinstance(g, Mapping):
        return float(g[name])
    return float(getattr(g, name))


def characteristic_polynomial(J: float, K: float, m: float, gains_j: Any) -> np.ndarray:
    """Coefficients of the single-joint characteristic polynomial P(s), highest power first.

    Parameters
    ----------
    J, K, m : float
        Motor inertia [kg m²], stiffness [Nm/rad], link inertia [kg m²].
    gains_j : JointGains or mapping
        Scalar gains ``k_I, k_P, k_D, k_T, k_S, k_q, lam`` (absolute SI).

    Returns
    -------
    ndarray, shape (6,)
        ``[J m, c4, c3, c2, c1, c0]``; roots = closed-loop poles [rad/s].
    """
    kI, kP, kD, kT, kS, kq, lam = (_gain_of(gains_j, f) for f in GAIN_FIELDS)
    k = float(K)
    a = np.array([J, J * lam + kD + kS, kP + kT + k + kI, kI * lam])
    b = np.array([m, m * lam + kq, kq * lam + k])
    return np.polysub(np.polymul(a, b), k * np.array([kS, kT + k, 0.0]))


def _check_poles(poles: Any) -> np.ndarray:
    p = np.atleast_1d(np.asarray(poles, dtype=complex))
    if p.ndim != 1 or p.shape[0] != 5:
        raise GainDesignError(
            f"exactly 5 closed-loop poles are needed for (k_I, k_P, k_D, k_T, k_S), "
            f"got {p.size}"
        )
    if not np.all(np.isfinite(p)):
        raise GainDesignError(f"poles must be finite, got {p}")
    scale = max(1.0, float(np.max(np.abs(p))))
    cost = np.abs(p[:, None] - np.conj(p)[None, :])
    from scipy.optimize import linear_sum_assignment  # (lazy: scipy.optimize costs ~1 s to import)

    r, c = linear_sum_assignment(cost)
    if cost[r, c].max() > 1e-9 * scale:
        raise GainDesignError(
            f"poles must be closed under complex conjugation (real gains), got {p.tolist()}"
        )
    if np.any(p.real >= 0):
        bad = p[p.real >= 0]
        raise GainDesignError(
            f"poles must lie in the open left half plane, got {bad.tolist()}"
        )
    return p


def place_joint_poles(
    J: float, K: float, m: float, poles: Any, lam: float = 10.0, kq: float = 5.0
) -> JointPoleDesign:
    """Pole placement for one joint: solve for (k_I, k_P, k_D, k_T, k_S) given λ, k_q.

    Matches the s⁰…s⁴ coefficients of P(s) (see the module docstring) with those of
    ``J m Π(s − p_i)``; P is affine in the five gains, so this is one 5×5 linear solve.

    Parameters
    ----------
    J : float
        Motor inertia (link-side units) [kg m²].
    K : float
        Joint stiffness [Nm/rad].
    m : float
        Link inertia at the working point, ``M_ii(q₀)`` [kg m²].
    poles : array_like of complex, shape (5,)
        Desired closed-loop poles [rad/s]: conjugate-closed, Re < 0.
    lam : float, optional
        Λ [1/s] (fixed, not designed). Default 10.
    kq : float, optional
        K_q [Nm s/rad] (fixed, not designed). Default 5.

    Returns
    -------
    JointPoleDesign
        Absolute gains ``k_I, k_P, k_D, k_T, k_S`` plus ``k_q``, ``lam`` and ``poles``.

    Raises
    ------
    GainDesignError
        Not 5 poles, not conjugate-closed, not in the open left half plane, or a solved gain is
        not > 0 (the message names the gain and its value).

    Notes
    -----
    λ and k_q enter the s⁵…s⁰ coefficients too, so not every pole set is reachable with
    positive gains: the sum of the poles is fixed to −(λ + (mλ + k_q)/m + (k_D+k_S)/J) with
    k_D + k_S > 0, and feasible pole sets are tied to the joint resonance √(K(1/J + 1/m)).
    """
    J = _positive_scalar("J", J)
    k = _positive_scalar("K", K)
    m = _positive_scalar("m", m)
    lam = _positive_scalar("lam", lam)
    kq = _positive_scalar("kq", kq)
    p = _check_poles(poles)

    target = J * m * np.real(np.poly(p))  # [Jm, c4, c3, c2, c1, c0]
    b = np.array([m, m * lam + kq, kq * lam + k])
    bk = b - np.array([0.0, 0.0, k])
    # columns (highest first, padded to degree 5): dP/dg for g in (k_I, k_P, k_D, k_T, k_S)
    cols = [
        np.polymul([1.0, lam], b),
        np.polymul([1.0, 0.0], b),
        np.polymul([1.0, 0.0, 0.0], b),
        np.polymul([1.0, 0.0], bk),
        np.polymul([1.0, 0.0, 0.0], bk),
    ]
    # P is affine in the five gains: evaluate it at all-ones and subtract the columns to get
    # P0 (all five designed gains = 0), which JointGains' positivity check would not accept.
    ones = JointGains(1.0, 1.0, 1.0, 1.0, 1.0, kq, lam)
    P1 = characteristic_polynomial(J, k, m, ones)
    Amat = np.zeros((6, 5))
    for j, c in enumerate(cols):
        Amat[6 - len(c):, j] = c
    P0 = P1 - Amat @ np.ones(5)  # P with all five designed gains = 0
    rhs = target - P0
    sol = np.linalg.solve(Amat[1:], rhs[1:])  # s⁴..s⁰ rows; s⁵ = J m holds identically

    resonance = np.sqrt(k * (1.0 / J + 1.0 / m))
    for name, v in zip(_DESIGN_FIELDS, sol):
        if not (np.isfinite(v) and v > 0):
            raise GainDesignError(
                f"pole placement gives {name} = {v:.6g} (must be > 0) for poles "
                f"{_fmt_poles(p)} with J={J:g}, K={k:g}, m={m:g}, lam={lam:g}, kq={kq:g}; "
                f"feasible poles are tied to the joint resonance sqrt(K(1/J+1/m)) = "
                f"{resonance:.4g} rad/s (try poles of comparable magnitude, and a pole sum "
                f"more negative than -(2 lam + kq/m) = {-(2 * lam + kq / m):.4g})"
            )
    return JointPoleDesign(
        *(float(v) for v in sol), kq, lam, poles=tuple(complex(z) for z in _sort_poles(p))
    )


def place_poles(
    J: Any, K: Any, m_diag: Any, poles_per_joint: Sequence[Any], lam: Any = 10.0, kq: Any = 5.0
) -> CascadedGains:
    """Pole placement for every joint (each joint decoupled with its link inertia m_i).

    Parameters
    ----------
    J, K, m_diag : array_like, shape (n,)
        Motor inertias [kg m²], stiffnesses [Nm/rad], link inertias ``diag M(q₀)`` [kg m²].
    poles_per_joint : sequence of n arrays of 5 complex
        Desired poles [rad/s] of each joint.
    lam, kq : float or array_like (n,)
        Λ [1/s] and K_q [Nm s/rad].

    Returns
    -------
    CascadedGains

    Raises
    ------
    GainDesignError
        As :func:`place_joint_poles`, the message prefixed with the joint index.
    """
    J = _positive_vector("J", J)
    n = J.shape[0]
    K = _positive_vector("K", K, n)
    m = _positive_vector("m_diag", m_diag, n)
    lam = _positive_vector("lam", lam, n)
    kq = _positive_vector("kq", kq, n)
    if len(poles_per_joint) != n:
        raise GainDesignError(f"need poles for {n} joints, got {len(poles_per_joint)}")
    designs = []
    for i in range(n):
        try:
            designs.append(place_joint_poles(J[i], K[i], m[i], poles_per_joint[i], lam[i], kq[i]))
        except GainDesignError as exc:
            raise GainDesignError(f"joint {i + 1}: {exc}") from None
    return CascadedGains.from_joints(designs)


def joint_poles(J: float, K: float, m: float, gains_j: Any) -> np.ndarray:
    """The 5 closed-loop poles of one joint (roots of P(s)), sorted slowest first.

    Parameters
    ----------
    J, K, m : float
        Motor inertia [kg m²], stiffness [Nm/rad], link inertia [kg m²].
    gains_j : JointGains, JointPoleDesign or mapping
        Scalar gains (use :meth:`CascadedGains.joint`).

    Returns
    -------
    ndarray of complex, shape (5,)
        Poles [rad/s].
    """
    return _sort_poles(np.roots(characteristic_polynomial(J, K, m, gains_j)))
