r"""Physically consistent inertial-parameter estimates for the adaptive controller (C3).

Pseudo-inertia (Wensing, Kim & Slotine 2017)
--------------------------------------------
A body's 10 dynamic parameters π = [m, h_x, h_y, h_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]
(Pinocchio order, h = m c, I_o the rotational inertia about the joint origin) are *physically
consistent* — some mass density produces them — iff the 4×4 pseudo-inertia

    J(π) = [[Σ, h], [hᵀ, m]],   Σ = ½ tr(I_o) 1 − I_o   (Σ = ∫ r rᵀ dm)

is positive semidefinite; J ≻ 0 (strictly) gives m > 0, a well-defined centre of mass and
M(q) ≻ 0 for every q. This module uses the *normalised* pseudo-inertia

    P̄(π) = D J(π) D / m_ref,   D = diag(1/L, 1/L, 1/L, 1)   (dimensionless)

with a reference mass m_ref [kg] and length L [m] per body taken from the *nominal* model
(m_ref = nominal body mass, L = √(tr Σ₀/m₀), the RMS distance of the nominal mass from the joint
origin; for a massless nominal body m_ref = 1 kg, L = 0.1 m). P̄ is linear and injective in π:
vec(P̄) = A π with A (16, 10).

Adaptation metric and projection
--------------------------------
The adaptive law uses, per body, the gain block Γ_b = Γ_q (AᵀA)⁻¹ (10 × 10): the adaptation
term of the Lyapunov function is then ½ γ̃ᵀΓ⁻¹γ̃ = (1/(2Γ_q)) Σ_b ‖P̄(γ̃_b)‖²_F — the squared
Frobenius distance of the normalised pseudo-inertias, a dimensionless, unit-consistent metric in
which "Γ_q = 2" (Table III) has one meaning for every parameter of every body and robot.

After each (explicit Euler) update the estimate of every adapted body is projected onto the
convex set C_b = {π : P̄(π) ⪰ δ_b 1}. The Frobenius projection onto C_b is eigenvalue clipping
of P̄ (clip the eigenvalues below δ_b to δ_b). Because the gain metric is that same Frobenius
metric, the projection is the Γ⁻¹-metric projection onto a convex set; whenever the true
parameters lie in C_b it never increases ‖γ̃‖_{Γ⁻¹} (non-expansiveness of convex projections),
so the Lyapunov argument of Theorem 2 (V̇ ≤ 0, in discrete time V⁺ ≤ V before projection) is
kept. δ_b = 10⁻³ λ_min(P̄(π₀,b)) (floored at 10⁻⁹): a payload only *adds* a PSD pseudo-inertia,
so the true body with a payload satisfies it.

Kernels are numba ``@njit(cache=True)``; the Python helpers build the per-body constants.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..compiler import aot as _aot
from ..compiler.kernels import kernel

__all__ = ["pseudo_inertia", "params_from_pseudo_inertia", "body_scales", "pi_to_pbar_matrix",
           "frobenius_gain_blocks", "consistency_margins", "min_pseudo_inertia_eig", "is_consistent",
           "project_body", "project_body_second_moments", "write_body_inertial"]


@kernel
def pseudo_inertia(p, mref, L, out):
    """Normalised pseudo-inertia P̄ (4, 4) of one body's parameters ``p`` (10,) into ``out``.

    Parameters
    ----------
    p : (10,) float64
        The body's inertial parameters (Pinocchio order).
    mref : float
        Reference mass of the body [kg] (:func:`body_scales`).
    L : float
        Reference length of the body [m].
    out : (4, 4) float64
        Receives P̄.
    """
    ixx, ixy, iyy, ixz, iyz, izz = p[4], p[5], p[6], p[7], p[8], p[9]
    ht = 0.5 * (ixx + iyy + izz)
    s2 = 1.0 / (mref * L * L)
    s1 = 1.0 / (mref * L)
    out[0, 0] = (ht - ixx) * s2
    out[1, 1] = (ht - iyy) * s2
    out[2, 2] = (ht - izz) * s2
    out[0, 1] = out[1, 0] = -ixy * s2
    out[0, 2] = out[2, 0] = -ixz * s2
    out[1, 2] = out[2, 1] = -iyz * s2
    out[0, 3] = out[3, 0] = p[1] * s1
    out[1, 3] = out[3, 1] = p[2] * s1
    out[2, 3] = out[3, 2] = p[3] * s1
    out[3, 3] = p[0] / mref


@kernel
def params_from_pseudo_inertia(P, mref, L, p):
    """Inverse of :func:`pseudo_inertia`: parameters (10,) into ``p`` from P̄ (4, 4).

    Parameters
    ----------
    P : (4, 4) float64
        A normalised pseudo-inertia.
    mref : float
        Reference mass of the body [kg] (:func:`body_scales`).
    L : float
        Reference length of the body [m].
    p : (10,) float64
        Receives the parameters.
    """
    a2 = mref * L * L
    a1 = mref * L
    sxx = P[0, 0] * a2
    syy = P[1, 1] * a2
    szz = P[2, 2] * a2
    tr = sxx + syy + szz  # I_o = tr(Σ) 1 − Σ
    p[0] = P[3, 3] * mref
    p[1] = P[0, 3] * a1
    p[2] = P[1, 3] * a1
    p[3] = P[2, 3] * a1
    p[4] = tr - sxx
    p[5] = -P[0, 1] * a2
    p[6] = tr - syy
    p[7] = -P[0, 2] * a2
    p[8] = -P[1, 2] * a2
    p[9] = tr - szz


@kernel
def is_consistent(P, delta, W):
    """True iff P̄ − δ·1 is positive definite (Cholesky of the 4×4 into work ``W`` (4, 4)).

    Parameters
    ----------
    P : (4, 4) float64
        A normalised pseudo-inertia.
    delta : float
        Margin δ.
    W : (4, 4) float64
        Work array.
    """
    for i in range(4):
        for j in range(i + 1):
            s = P[i, j] - (delta if i == j else 0.0)
            for k in range(j):
                s -= W[i, k] * W[j, k]
            if i == j:
                if s <= 0.0:
                    return False
                W[i, i] = np.sqrt(s)
            else:
                W[i, j] = s / W[j, j]
    return True


#: sweeps of the cyclic Jacobi eigen-solver of :func:`project_body` (a 4 × 4 matrix converges in ~5)
JACOBI_SWEEPS = 30


@kernel
def symmetric_eigen4(A, V):
    """Eigen-decomposition of the symmetric 4 × 4 ``A`` in place (cyclic Jacobi rotations).

    On return ``A`` is diagonal to rounding (its diagonal: the eigenvalues) and ``V`` holds the
    eigenvectors as columns (A_in = V diag(A) Vᵀ). Allocation-free and LAPACK-free, so the
    projection runs in a kernel and in the deployed C library alike (Golub & Van Loan, Alg. 8.5.3).
    """
    for i in range(4):
        for j in range(4):
            V[i, j] = 1.0 if i == j else 0.0
    for _ in range(JACOBI_SWEEPS):
        off = 0.0
        dia = 0.0
        for i in range(4):
            dia += A[i, i] * A[i, i]
            for j in range(i + 1, 4):
                off += A[i, j] * A[i, j]
        if off <= 1e-36 * dia or off == 0.0:
            break
        for p in range(3):
            for q in range(p + 1, 4):
                apq = A[p, q]
                if apq == 0.0:
                    continue
                tau = (A[q, q] - A[p, p]) / (2.0 * apq)
                if tau >= 0.0:
                    t = 1.0 / (tau + np.sqrt(1.0 + tau * tau))
                else:
                    t = -1.0 / (-tau + np.sqrt(1.0 + tau * tau))
                c = 1.0 / np.sqrt(1.0 + t * t)
                s = t * c
                for k in range(4):
                    akp = A[k, p]
                    akq = A[k, q]
                    A[k, p] = c * akp - s * akq
                    A[k, q] = s * akp + c * akq
                for k in range(4):
                    apk = A[p, k]
                    aqk = A[q, k]
                    A[p, k] = c * apk - s * aqk
                    A[q, k] = s * apk + c * aqk
                for k in range(4):
                    vkp = V[k, p]
                    vkq = V[k, q]
                    V[k, p] = c * vkp - s * vkq
                    V[k, q] = s * vkp + c * vkq


@kernel
def project_body(p, mref, L, delta, P, W):
    """Project one body's parameters ``p`` (10,) in place onto {P̄(p) ⪰ δ 1}.

    Frobenius projection of the normalised pseudo-inertia (eigenvalue clipping, eigenvectors
    by :func:`symmetric_eigen4`); ``P``, ``W`` are (4, 4) work arrays. Returns True if ``p`` was
    changed.

    Parameters
    ----------
    p : (10,) float64
        The body's parameters, changed in place.
    mref : float
        Reference mass of the body [kg] (:func:`body_scales`).
    L : float
        Reference length of the body [m].
    delta : float
        Margin δ (:func:`consistency_margins`).
    P, W : (4, 4) float64
        Work arrays.
    """
    pseudo_inertia(p, mref, L, P)
    if is_consistent(P, delta, W):
        return False
    symmetric_eigen4(P, W)
    lam = (P[0, 0], P[1, 1], P[2, 2], P[3, 3])
    for i in range(4):
        for j in range(4):
            s = 0.0
            for k in range(4):
                lk = lam[k] if lam[k] > delta else delta
                s += W[i, k] * lk * W[j, k]
            P[i, j] = s
    for i in range(4):  # exact symmetry
        for j in range(i):
            P[i, j] = P[j, i] = 0.5 * (P[i, j] + P[j, i])
    params_from_pseudo_inertia(P, mref, L, p)
    return True


@kernel
def project_body_second_moments(p, mref, L, delta, P, W):
    """Make one body's parameters ``p`` (10,) consistent, {P̄(p) ⪰ δ 1}, by changing only its
    second moments Σ: mass and first moments are kept (the composite law's projection).

    P̄ − δ1 ⪰ 0 iff m̄ > δ and C = S̄ − δ1 − h̄h̄ᵀ/(m̄ − δ) ⪰ 0 (Schur complement; S̄, h̄, m̄ the blocks
    of P̄). C is replaced by its eigenvalue clipping at 0 (the Frobenius-nearest PSD matrix;
    eigenvectors by :func:`symmetric_eigen4` on C ⊕ 1), i.e. Σ is raised by the least amount that
    makes the body physically consistent. Why not the Frobenius projection of the whole P̄
    (:func:`project_body`): the torque data identify m and h quickly and Σ hardly (it enters only
    with q̈), so a growing payload estimate makes P̄ indefinite at every sample, and clipping all
    of P̄ moves the identified m, h against the data each time (measured: the payload mass at 5 s
    2.0 kg instead of 1.1 kg). Falls back to :func:`project_body` when m̄ ≤ 2δ. ``P``, ``W`` are
    (4, 4) work arrays. Returns True if ``p`` was changed.

    Parameters
    ----------
    p : (10,) float64
        The body's parameters, changed in place.
    mref : float
        Reference mass of the body [kg].
    L : float
        Reference length of the body [m].
    delta : float
        Margin δ.
    P, W : (4, 4) float64
        Work arrays.
    """
    pseudo_inertia(p, mref, L, P)
    if is_consistent(P, delta, W):
        return False
    md = P[3, 3] - delta
    if md <= delta:
        return project_body(p, mref, L, delta, P, W)
    h0 = P[0, 3]
    h1 = P[1, 3]
    h2 = P[2, 3]
    m = P[3, 3]
    for i in range(3):  # P ← C ⊕ 1
        hi = h0 if i == 0 else (h1 if i == 1 else h2)
        for j in range(3):
            hj = h0 if j == 0 else (h1 if j == 1 else h2)
            P[i, j] = P[i, j] - hi * hj / md - (delta if i == j else 0.0)
        P[i, 3] = 0.0
        P[3, i] = 0.0
    P[3, 3] = 1.0
    symmetric_eigen4(P, W)
    lam = (P[0, 0], P[1, 1], P[2, 2], P[3, 3])
    for i in range(3):
        hi = h0 if i == 0 else (h1 if i == 1 else h2)
        for j in range(3):
            hj = h0 if j == 0 else (h1 if j == 1 else h2)
            s = 0.0
            for k in range(4):
                lk = lam[k] if lam[k] > 0.0 else 0.0
                s += W[i, k] * lk * W[j, k]
            P[i, j] = s + hi * hj / md + (delta if i == j else 0.0)
    for i in range(3):  # exact symmetry
        for j in range(i):
            P[i, j] = P[j, i] = 0.5 * (P[i, j] + P[j, i])
    P[0, 3] = P[3, 0] = h0
    P[1, 3] = P[3, 1] = h1
    P[2, 3] = P[3, 2] = h2
    P[3, 3] = m
    params_from_pseudo_inertia(P, mref, L, p)
    return True


@kernel
def write_body_inertial(p, b, mass, com, Ic):
    """Set body ``b`` of a tree's (mass, com, Ic) arrays from its parameters ``p`` (10,).

    Inverse of ``rbd.tree_params`` for one body: c = h/m, I_c = I_o − m(|c|²1 − c cᵀ). A body
    with m ≤ 0 (never after :func:`project_body`) gets c = 0 and I_c = I_o.

    Parameters
    ----------
    p : (10,) float64
        The body's parameters.
    b : int
        Body index (0-based).
    mass : (n,) float64
        The tree's masses [kg], written at ``b``.
    com : (n, 3) float64
        The tree's centres of mass [m], written at ``b``.
    Ic : (n, 3, 3) float64
        The tree's inertias about the centres of mass [kg m²], written at ``b``.
    """
    m = p[0]
    mass[b] = m
    cx = cy = cz = 0.0
    if m > 0.0:
        cx = p[1] / m
        cy = p[2] / m
        cz = p[3] / m
    com[b, 0] = cx
    com[b, 1] = cy
    com[b, 2] = cz
    Ic[b, 0, 0] = p[4] - m * (cy * cy + cz * cz)
    Ic[b, 1, 1] = p[6] - m * (cx * cx + cz * cz)
    Ic[b, 2, 2] = p[9] - m * (cx * cx + cy * cy)
    Ic[b, 0, 1] = Ic[b, 1, 0] = p[5] + m * cx * cy
    Ic[b, 0, 2] = Ic[b, 2, 0] = p[7] + m * cx * cz
    Ic[b, 1, 2] = Ic[b, 2, 1] = p[8] + m * cy * cz


# ---------------------------------------------------------------------------------------------
# Python helpers (construction time)
# ---------------------------------------------------------------------------------------------
def body_scales(pi0) -> tuple[np.ndarray, np.ndarray]:
    """Reference mass m_ref [kg] and length L [m] per body from the nominal parameters (10n,).

    m_ref = nominal mass, L = √(tr Σ₀/m₀) (RMS distance of the mass from the joint origin);
    a massless body gets (1 kg, 0.1 m), a body with tr Σ₀ ≤ 0 gets L = 0.1 m.

    Parameters
    ----------
    pi0 : (10n,) float64
        The nominal inertial parameters.
    """
    pi0 = np.asarray(pi0, float).reshape(-1, 10)
    mref = np.empty(len(pi0))
    L = np.empty(len(pi0))
    for b, p in enumerate(pi0):
        m = p[0]
        trS = 0.5 * (p[4] + p[6] + p[9])
        mref[b] = m if m > 0 else 1.0
        L[b] = np.sqrt(trS / m) if (m > 0 and trS > 0) else 0.1
    return mref, L


def pi_to_pbar_matrix(mref: float, L: float) -> np.ndarray:
    """The (16, 10) matrix A with vec(P̄(π)) = A π (row-major vec).

    Parameters
    ----------
    mref : float
        Reference mass of the body [kg] (:func:`body_scales`).
    L : float
        Reference length of the body [m].
    """
    A = np.empty((16, 10))
    P = np.empty((4, 4))
    for c in range(10):
        e = np.zeros(10)
        e[c] = 1.0
        _aot.call(pseudo_inertia, e, float(mref), float(L), P)
        A[:, c] = P.ravel()
    return A


def frobenius_gain_blocks(gamma_q: float, mref, L) -> np.ndarray:
    """Per-body gain blocks Γ_b = Γ_q (AᵀA)⁻¹, shape (n, 10, 10) (module docstring).

    Parameters
    ----------
    gamma_q : float
        Table III's Γ_q.
    mref, L : (n,) float64
        Reference mass [kg] and length [m] per body (:func:`body_scales`).
    """
    out = np.empty((len(mref), 10, 10))
    for b in range(len(mref)):
        A = pi_to_pbar_matrix(mref[b], L[b])
        out[b] = gamma_q * np.linalg.inv(A.T @ A)
    return out


def consistency_margins(pi0, mref, L) -> np.ndarray:
    """δ_b = max(10⁻³ λ_min(P̄(π₀,b)), 10⁻⁹) per body.

    Parameters
    ----------
    pi0 : (10n,) float64
        The nominal inertial parameters.
    mref, L : (n,) float64
        Reference mass [kg] and length [m] per body.
    """
    return np.maximum(1e-3 * min_pseudo_inertia_eig(pi0, mref, L), 1e-9)


def min_pseudo_inertia_eig(pi, mref, L) -> np.ndarray:
    """λ_min of every body's normalised pseudo-inertia for parameters ``pi`` (10n,) (tests, reports).

    Parameters
    ----------
    pi : (10n,) float64
        Inertial parameters of every body.
    mref, L : (n,) float64
        Reference mass [kg] and length [m] per body.
    """
    pi = np.asarray(pi, float).reshape(-1, 10)
    P = np.empty((4, 4))
    out = np.empty(len(pi))
    for b, p in enumerate(pi):
        _aot.call(pseudo_inertia, np.ascontiguousarray(p), float(mref[b]), float(L[b]), P)
        out[b] = float(np.linalg.eigvalsh(P)[0])
    return out
