r"""Taylor-mode (jet) Newton–Euler torques: the one RNEA / Slotine–Li jet kernel.

A jet ``x`` of shape ``(K+1, n)`` holds the normalised Taylor coefficients
``x[k] = x^(k)(t) / k!`` of a curve ``x(t + h) = Σ_k x[k] h^k``. :func:`fused_jet` propagates
jets through every operation of the recursive Newton–Euler algorithm (Cauchy products, the
sin/cos recurrence), so the time derivatives are exact to rounding (no finite differences):

* ``sym = 0``: RNEA(q(t), w(t), a(t)) (``vj`` ignored);
* ``sym = 1``: Slotine–Li F(q, w, v, a) = M a + C(q, w) v + g in one pass with the symmetrised
  bilinear velocity terms ½[B(w, v) + B(v, w)], algebraically equal to the polarisation
  identity ``RNEA(q,0,a) + ¼[RNEA(q,w+v,0) − RNEA(q,w−v,0)]`` of SPEC §3.5.

It is written as flat loops over a caller-owned work buffer (no allocation) and is the
controllers' hot path (two calls per C2 step).
:func:`rnea_jet`, :func:`slotine_li_jet` and :func:`link_jerk` (SPEC §3.3) allocate their work
buffer; compiled callers (the controllers) call :func:`fused_jet` with their own.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numba.extending import register_jitable

from .cholesky import cholesky_solve_into
from .crba import _crba_core
from .rnea import _NW, _rotations
from ...compiler.kernels import kernel


@njit(cache=True, inline="always")
def _rotation_jets(tree, qj, Rj, cs):
    """Rj[i, k] = Taylor coefficients of R0_i Rot(axis_i, q_i(t)); cs (2, K1) scratch.

    Rot(a, q) = cos q (I − a aᵀ) + sin q [a]× + a aᵀ, so each coefficient is a combination of
    three constant matrices with the cos/sin jets (recurrence k c_k = −Σ j q_j s_{k−j},
    k s_k = Σ j q_j c_{k−j}).
    """
    axis, R0 = tree.axis, tree.R0
    K1 = qj.shape[0]
    n = qj.shape[1]
    for i in range(n):
        cs[0, 0] = np.cos(qj[0, i])
        cs[1, 0] = np.sin(qj[0, i])
        for k in range(1, K1):
            sc = 0.0
            ss = 0.0
            for j in range(1, k + 1):
                jq = j * qj[j, i]
                ss += jq * cs[0, k - j]
                sc -= jq * cs[1, k - j]
            cs[0, k] = sc / k
            cs[1, k] = ss / k
        ax = axis[i, 0]
        ay = axis[i, 1]
        az = axis[i, 2]
        for r in range(3):
            a0 = R0[i, r, 0]
            a1 = R0[i, r, 1]
            a2 = R0[i, r, 2]
            u = a0 * ax + a1 * ay + a2 * az
            A0 = a0 - u * ax
            A1 = a1 - u * ay
            A2 = a2 - u * az
            B0 = a1 * az - a2 * ay
            B1 = a2 * ax - a0 * az
            B2 = a0 * ay - a1 * ax
            for k in range(K1):
                c = cs[0, k]
                s = cs[1, k]
                Rj[i, k, r, 0] = c * A0 + s * B0
                Rj[i, k, r, 1] = c * A1 + s * B1
                Rj[i, k, r, 2] = c * A2 + s * B2
            Rj[i, 0, r, 0] += u * ax
            Rj[i, 0, r, 1] += u * ay
            Rj[i, 0, r, 2] += u * az


#: jet order + 1 the controllers size their work buffers for (:func:`fused_jet_work_size`)
JET_K1 = 3


@register_jitable  # a plain function from Python, the same formula inside compiled code
def jet_work_size(n: int, K1: int = JET_K1) -> int:
    """Length of the float64 work buffer of :func:`fused_jet` for n joints and jets of K1 rows
    (a buffer sized for K1 serves every smaller K1).

    Parameters
    ----------
    n : int
        Number of joints.
    K1 : int
        Rows of the jets (order + 1).
    """
    return n * K1 * 9 + 9 * n * K1 * 3 + 4 * K1 * 3 + 2 * K1


def fused_jet_work_size(n: int) -> int:
    """Length of the work buffer of :func:`fused_jet` for n joints, jets up to order 2.

    Parameters
    ----------
    n : int
        Number of joints.
    """
    return jet_work_size(n, JET_K1)


@njit(cache=True)
def _jet_work(n, K1):
    """A work buffer of :func:`fused_jet` (same length as :func:`jet_work_size`)."""
    return np.empty(jet_work_size(n, K1))


@kernel
def fused_jet(tree, qj, wj, vj, aj, sym, out, wk):
    """Taylor-mode RNEA / Slotine–Li torque jets in one fused Newton–Euler pass into ``out``.

    Parameters
    ----------
    tree : Tree
    qj, wj, vj, aj : (K+1, n) float64
        Jets of q [rad], w [rad/s], v [rad/s], a [rad/s²] (independent curves).
    sym : bool
        False: ``out`` = jet of RNEA(q, w, a) (``vj`` ignored); True: jet of the Slotine–Li
        torque M(q) a + C(q, w) v + g(q) (module docstring). Always pass the literal
        ``False`` / ``True``: numba then compiles exactly two specialisations with the dead
        branches removed. A runtime flag would compile once (~3 s less on a cold start) but
        makes each jet ~9 % slower (measured, miro3); wrapping the call in an inlined helper
        costs ~5 %, so callers call this kernel directly.
    out : (K+1, n) float64
        Written [N m]. Not returned: this is a kernel (:mod:`flexjoint.compiler.kernels`), which returns
        no array; :func:`rnea_jet_into` / :func:`slotine_li_jet_into` return theirs.
    wk : float64 work buffer of at least :func:`jet_work_size` (n, K+1) entries.
    """
    axis, p0, mass, com, Ic = tree.axis, tree.p0, tree.mass, tree.com, tree.Ic
    K1 = qj.shape[0]
    n = qj.shape[1]
    o = 0
    R = wk[o:o + n * K1 * 9].reshape((n, K1, 3, 3))
    o += n * K1 * 9
    V = wk[o:o + 9 * n * K1 * 3].reshape((9, n, K1, 3))  # om1 vl1 om2 vl2 al ac b f nn
    o += 9 * n * K1 * 3
    Tm = wk[o:o + 4 * K1 * 3].reshape((4, K1, 3))
    o += 4 * K1 * 3
    cs = wk[o:o + 2 * K1].reshape((2, K1))
    par = tree.parent
    g = tree.gravity
    _rotation_jets(tree, qj, R, cs)  # (inlined in numba's IR: the same code as written out here)
    nsets = 2 if sym else 1
    for i in range(n):
        p = par[i]
        ax = axis[i, 0]
        ay = axis[i, 1]
        az = axis[i, 2]
        px = p0[i, 0]
        py = p0[i, 1]
        pz = p0[i, 2]
        if p < 0:
            for v in range(6):
                for k in range(K1):
                    V[v, i, k, 0] = 0.0
                    V[v, i, k, 1] = 0.0
                    V[v, i, k, 2] = 0.0
            for k in range(K1):
                for c in range(3):
                    V[5, i, k, c] = -(R[i, k, 0, c] * g[0] + R[i, k, 1, c] * g[1] + R[i, k, 2, c] * g[2])
        else:
            # velocities: om_i = Rᵀ om_p, vl_i = Rᵀ (vl_p + om_p × p0); accelerations likewise
            for sset in range(nsets + 1):
                if sset < nsets:
                    io = 2 * sset      # om index
                    il = 2 * sset + 1  # vl index
                    for k in range(K1):
                        Tm[0, k, 0] = V[il, p, k, 0] + V[io, p, k, 1] * pz - V[io, p, k, 2] * py
                        Tm[0, k, 1] = V[il, p, k, 1] + V[io, p, k, 2] * px - V[io, p, k, 0] * pz
                        Tm[0, k, 2] = V[il, p, k, 2] + V[io, p, k, 0] * py - V[io, p, k, 1] * px
                        for c in range(3):
                            Tm[1, k, c] = V[io, p, k, c]
                else:
                    io = 4  # al
                    il = 5  # ac
                    for k in range(K1):
                        Tm[0, k, 0] = V[5, p, k, 0] + V[4, p, k, 1] * pz - V[4, p, k, 2] * py
                        Tm[0, k, 1] = V[5, p, k, 1] + V[4, p, k, 2] * px - V[4, p, k, 0] * pz
                        Tm[0, k, 2] = V[5, p, k, 2] + V[4, p, k, 0] * py - V[4, p, k, 1] * px
                        for c in range(3):
                            Tm[1, k, c] = V[4, p, k, c]
                for k in range(K1):
                    for c in range(3):
                        sl = 0.0
                        so = 0.0
                        for l in range(k + 1):
                            m_ = k - l
                            sl += (R[i, l, 0, c] * Tm[0, m_, 0] + R[i, l, 1, c] * Tm[0, m_, 1]
                                   + R[i, l, 2, c] * Tm[0, m_, 2])
                            so += (R[i, l, 0, c] * Tm[1, m_, 0] + R[i, l, 1, c] * Tm[1, m_, 1]
                                   + R[i, l, 2, c] * Tm[1, m_, 2])
                        V[il, i, k, c] = sl
                        V[io, i, k, c] = so
            if not sym:
                for v in (2, 3):
                    for k in range(K1):
                        for c in range(3):
                            V[v, i, k, c] = 0.0
        # bilinear acceleration terms: al += (om_p' × a) ⊛ rate, ac += (vl' × a) ⊛ rate
        for k in range(K1):
            s0 = 0.0
            s1 = 0.0
            s2 = 0.0
            t0 = 0.0
            t1 = 0.0
            t2 = 0.0
            for l in range(k + 1):
                m_ = k - l
                if sym:
                    c1 = 0.5 * vj[m_, i]
                    c2 = 0.5 * wj[m_, i]
                    s0 += (V[0, i, l, 1] * az - V[0, i, l, 2] * ay) * c1 + (V[2, i, l, 1] * az - V[2, i, l, 2] * ay) * c2
                    s1 += (V[0, i, l, 2] * ax - V[0, i, l, 0] * az) * c1 + (V[2, i, l, 2] * ax - V[2, i, l, 0] * az) * c2
                    s2 += (V[0, i, l, 0] * ay - V[0, i, l, 1] * ax) * c1 + (V[2, i, l, 0] * ay - V[2, i, l, 1] * ax) * c2
                    t0 += (V[1, i, l, 1] * az - V[1, i, l, 2] * ay) * c1 + (V[3, i, l, 1] * az - V[3, i, l, 2] * ay) * c2
                    t1 += (V[1, i, l, 2] * ax - V[1, i, l, 0] * az) * c1 + (V[3, i, l, 2] * ax - V[3, i, l, 0] * az) * c2
                    t2 += (V[1, i, l, 0] * ay - V[1, i, l, 1] * ax) * c1 + (V[3, i, l, 0] * ay - V[3, i, l, 1] * ax) * c2
                else:
                    c1 = wj[m_, i]
                    s0 += (V[0, i, l, 1] * az - V[0, i, l, 2] * ay) * c1
                    s1 += (V[0, i, l, 2] * ax - V[0, i, l, 0] * az) * c1
                    s2 += (V[0, i, l, 0] * ay - V[0, i, l, 1] * ax) * c1
                    t0 += (V[1, i, l, 1] * az - V[1, i, l, 2] * ay) * c1
                    t1 += (V[1, i, l, 2] * ax - V[1, i, l, 0] * az) * c1
                    t2 += (V[1, i, l, 0] * ay - V[1, i, l, 1] * ax) * c1
            V[4, i, k, 0] += s0 + ax * aj[k, i]
            V[4, i, k, 1] += s1 + ay * aj[k, i]
            V[4, i, k, 2] += s2 + az * aj[k, i]
            V[5, i, k, 0] += t0
            V[5, i, k, 1] += t1
            V[5, i, k, 2] += t2
        for k in range(K1):
            V[0, i, k, 0] += ax * wj[k, i]
            V[0, i, k, 1] += ay * wj[k, i]
            V[0, i, k, 2] += az * wj[k, i]
            if sym:
                V[2, i, k, 0] += ax * vj[k, i]
                V[2, i, k, 1] += ay * vj[k, i]
                V[2, i, k, 2] += az * vj[k, i]
        # body inertia about the joint origin
        m = mass[i]
        cx = com[i, 0]
        cy = com[i, 1]
        cz = com[i, 2]
        hx = m * cx
        hy = m * cy
        hz = m * cz
        c2 = cx * cx + cy * cy + cz * cz
        ixx = Ic[i, 0, 0] + m * (c2 - cx * cx)
        iyy = Ic[i, 1, 1] + m * (c2 - cy * cy)
        izz = Ic[i, 2, 2] + m * (c2 - cz * cz)
        ixy = Ic[i, 0, 1] - m * cx * cy
        ixz = Ic[i, 0, 2] - m * cx * cz
        iyz = Ic[i, 1, 2] - m * cy * cz
        ob = 2 if sym else 0
        vb = 3 if sym else 1
        sc = 0.5 if sym else 1.0
        for k in range(K1):
            # b = ac + sym(om × vl)
            b0 = V[5, i, k, 0]
            b1 = V[5, i, k, 1]
            b2 = V[5, i, k, 2]
            for l in range(k + 1):
                m_ = k - l
                b0 += sc * (V[0, i, l, 1] * V[vb, i, m_, 2] - V[0, i, l, 2] * V[vb, i, m_, 1])
                b1 += sc * (V[0, i, l, 2] * V[vb, i, m_, 0] - V[0, i, l, 0] * V[vb, i, m_, 2])
                b2 += sc * (V[0, i, l, 0] * V[vb, i, m_, 1] - V[0, i, l, 1] * V[vb, i, m_, 0])
                if sym:
                    b0 += 0.5 * (V[2, i, l, 1] * V[1, i, m_, 2] - V[2, i, l, 2] * V[1, i, m_, 1])
                    b1 += 0.5 * (V[2, i, l, 2] * V[1, i, m_, 0] - V[2, i, l, 0] * V[1, i, m_, 2])
                    b2 += 0.5 * (V[2, i, l, 0] * V[1, i, m_, 1] - V[2, i, l, 1] * V[1, i, m_, 0])
            a0 = V[4, i, k, 0]
            a1 = V[4, i, k, 1]
            a2 = V[4, i, k, 2]
            V[7, i, k, 0] = m * b0 + a1 * hz - a2 * hy
            V[7, i, k, 1] = m * b1 + a2 * hx - a0 * hz
            V[7, i, k, 2] = m * b2 + a0 * hy - a1 * hx
            V[8, i, k, 0] = (hy * b2 - hz * b1) + ixx * a0 + ixy * a1 + ixz * a2
            V[8, i, k, 1] = (hz * b0 - hx * b2) + ixy * a0 + iyy * a1 + iyz * a2
            V[8, i, k, 2] = (hx * b1 - hy * b0) + ixz * a0 + iyz * a1 + izz * a2
        # ω × (ω × h) and ω × I ω, symmetrised: Tm[2] = ob × h, Tm[3] = I ob
        for sset in range(nsets):
            oa = 0 if sset == 0 else 2
            obb = ob if sset == 0 else 0
            for k in range(K1):
                w0 = V[obb, i, k, 0]
                w1 = V[obb, i, k, 1]
                w2 = V[obb, i, k, 2]
                Tm[2, k, 0] = w1 * hz - w2 * hy
                Tm[2, k, 1] = w2 * hx - w0 * hz
                Tm[2, k, 2] = w0 * hy - w1 * hx
                Tm[3, k, 0] = ixx * w0 + ixy * w1 + ixz * w2
                Tm[3, k, 1] = ixy * w0 + iyy * w1 + iyz * w2
                Tm[3, k, 2] = ixz * w0 + iyz * w1 + izz * w2
            for k in range(K1):
                f0 = 0.0
                f1 = 0.0
                f2 = 0.0
                n0 = 0.0
                n1 = 0.0
                n2 = 0.0
                for l in range(k + 1):
                    m_ = k - l
                    x0 = V[oa, i, l, 0]
                    x1 = V[oa, i, l, 1]
                    x2 = V[oa, i, l, 2]
                    f0 += x1 * Tm[2, m_, 2] - x2 * Tm[2, m_, 1]
                    f1 += x2 * Tm[2, m_, 0] - x0 * Tm[2, m_, 2]
                    f2 += x0 * Tm[2, m_, 1] - x1 * Tm[2, m_, 0]
                    n0 += x1 * Tm[3, m_, 2] - x2 * Tm[3, m_, 1]
                    n1 += x2 * Tm[3, m_, 0] - x0 * Tm[3, m_, 2]
                    n2 += x0 * Tm[3, m_, 1] - x1 * Tm[3, m_, 0]
                V[7, i, k, 0] += sc * f0
                V[7, i, k, 1] += sc * f1
                V[7, i, k, 2] += sc * f2
                V[8, i, k, 0] += sc * n0
                V[8, i, k, 1] += sc * n1
                V[8, i, k, 2] += sc * n2
    # backward pass
    for i in range(n - 1, -1, -1):
        ax = axis[i, 0]
        ay = axis[i, 1]
        az = axis[i, 2]
        for k in range(K1):
            out[k, i] = ax * V[8, i, k, 0] + ay * V[8, i, k, 1] + az * V[8, i, k, 2]
        p = par[i]
        if p >= 0:
            px = p0[i, 0]
            py = p0[i, 1]
            pz = p0[i, 2]
            for k in range(K1):
                F0 = 0.0
                F1 = 0.0
                F2 = 0.0
                N0 = 0.0
                N1 = 0.0
                N2 = 0.0
                for l in range(k + 1):
                    m_ = k - l
                    for c in range(3):
                        F0 += R[i, l, 0, c] * V[7, i, m_, c]
                        F1 += R[i, l, 1, c] * V[7, i, m_, c]
                        F2 += R[i, l, 2, c] * V[7, i, m_, c]
                        N0 += R[i, l, 0, c] * V[8, i, m_, c]
                        N1 += R[i, l, 1, c] * V[8, i, m_, c]
                        N2 += R[i, l, 2, c] * V[8, i, m_, c]
                V[7, p, k, 0] += F0
                V[7, p, k, 1] += F1
                V[7, p, k, 2] += F2
                V[8, p, k, 0] += N0 + py * F2 - pz * F1
                V[8, p, k, 1] += N1 + pz * F0 - px * F2
                V[8, p, k, 2] += N2 + px * F1 - py * F0


@njit(cache=True)
def rnea_jet_into(tree, qj, vj, aj, out):
    """Taylor-mode RNEA into ``out`` (K+1, n) (see :func:`rnea_jet`).

    Parameters
    ----------
    tree : Tree
        The robot's kinematic tree (``RobotModel.tree``).
    qj, vj, aj : (K+1, n) float64
        Normalised Taylor coefficients of position [rad], velocity [rad/s] and acceleration
        [rad/s²] curves, as in :func:`rnea_jet`.
    out : (K+1, n) float64
        Receives the Taylor coefficients of τ(t) [N m].
    """
    fused_jet(tree, qj, vj, vj, aj, False, out, _jet_work(qj.shape[1], qj.shape[0]))
    return out


@njit(cache=True)
def rnea_jet(tree, qj, vj, aj):
    """Taylor coefficients of t ↦ RNEA(q(t), v(t), a(t)).

    Parameters
    ----------
    tree : Tree
    qj, vj, aj : (K+1, n) float64
        Normalised Taylor coefficients (``x[k] = x^(k)/k!``) of independent position [rad],
        velocity [rad/s] and acceleration [rad/s²] curves. Any K ≥ 0.

    Returns
    -------
    (K+1, n) float64
        Normalised Taylor coefficients of τ(t) [N m]; row 0 equals :func:`rnea`.
    """
    return rnea_jet_into(tree, qj, vj, aj, np.empty(qj.shape))


@njit(cache=True)
def slotine_li_jet_into(tree, qj, wj, vj, aj, out):
    """Taylor-mode Slotine–Li torque into ``out`` (K+1, n) (see :func:`slotine_li_jet`).

    Parameters
    ----------
    tree : Tree
        The robot's kinematic tree (``RobotModel.tree``).
    qj, wj, vj, aj : (K+1, n) float64
        Normalised Taylor coefficients of q, w, v, a, as in :func:`slotine_li_jet`.
    out : (K+1, n) float64
        Receives the Taylor coefficients of F(t) [N m].
    """
    fused_jet(tree, qj, wj, vj, aj, True, out, _jet_work(qj.shape[1], qj.shape[0]))
    return out


@njit(cache=True)
def slotine_li_jet(tree, qj, wj, vj, aj):
    """Taylor coefficients of t ↦ F(q(t), w(t), v(t), a(t)) = M a + C(q, w) v + g.

    Single fused Newton–Euler pass equal to the polarisation identity
    ``RNEA(q,0,a) + ¼[RNEA(q,w+v,0) − RNEA(q,w−v,0)]`` (SPEC §3.5); gravity enters once.

    Parameters
    ----------
    tree : Tree
    qj : (K+1, n) float64
        Position jet [rad].
    wj : (K+1, n) float64
        Jet of the velocity in C(q, w) [rad/s] (q̇ in the controllers).
    vj : (K+1, n) float64
        Jet of the velocity multiplied by C [rad/s] (v_q in the controllers).
    aj : (K+1, n) float64
        Jet of the acceleration multiplied by M [rad/s²] (v̇_q).

    Returns
    -------
    (K+1, n) float64
        Normalised Taylor coefficients of F [N m].
    """
    return slotine_li_jet_into(tree, qj, wj, vj, aj, np.empty(qj.shape))


@njit(cache=True, inline="always")
def jerk_rhs_into(tree, q, dq, ddq, dtau, J2, work, rhs):
    """Right-hand side of M q⃛ = τ̇ − d/dt(C q̇ + g) (SPEC §3.3) into ``rhs`` (n,): the order-1 jets
    (q, q̇), (q̇, q̈), (q̈, 0) into J2[0..2] (J2 (4, 2, n)), the RNEA jet into J2[3] by
    :func:`fused_jet` (work ``work``), rhs = τ̇ − its first coefficient.

    Parameters
    ----------
    tree : Tree
        The robot's kinematic tree (``RobotModel.tree``).
    q : (n,) float64
        Joint positions [rad].
    dq, ddq : (n,) float64
        Link velocity [rad/s] and acceleration [rad/s²].
    dtau : (n,) float64
        Rate of the joint torque τ̇ [N m/s].
    J2 : (4, 2, n) float64
        Work for the order-1 jets.
    work : float64 array
        Work of :func:`fused_jet` (at least :func:`jet_work_size` (n, 2) entries).
    rhs : (n,) float64
        Receives the right-hand side [N m/s].
    """
    n = q.shape[0]
    qj = J2[0]
    vj = J2[1]
    aj = J2[2]
    tj = J2[3]
    for i in range(n):
        qj[0, i] = q[i]
        qj[1, i] = dq[i]
        vj[0, i] = dq[i]
        vj[1, i] = ddq[i]
        aj[0, i] = ddq[i]
        aj[1, i] = 0.0
    fused_jet(tree, qj, vj, vj, aj, False, tj, work)
    for i in range(n):
        rhs[i] = dtau[i] - tj[1, i]
    return rhs


@njit(cache=True)
def link_jerk_into(tree, q, dq, ddq, dtau, out):
    """Link jerk q⃛ into ``out`` (see :func:`link_jerk`).

    Parameters
    ----------
    tree : Tree
        The robot's kinematic tree (``RobotModel.tree``).
    q : (n,) float64
        Joint positions [rad].
    dq, ddq : (n,) float64
        Link velocity [rad/s] and acceleration [rad/s²].
    dtau : (n,) float64
        Rate of the joint torque τ̇ [N m/s].
    out : (n,) float64
        Receives q⃛ [rad/s³].
    """
    n = q.shape[0]
    rhs = jerk_rhs_into(tree, q, dq, ddq, dtau, np.empty((4, 2, n)), _jet_work(n, 2), np.empty(n))
    W = np.empty((n, _NW))
    C = np.empty((n, 10))
    M = np.zeros((n, n))
    _rotations(tree, q, W)
    _crba_core(tree, W, M, C, np.empty((n, 6)))
    return cholesky_solve_into(M, rhs, out)


@njit(cache=True)
def link_jerk(tree, q, dq, ddq, dtau):
    """Link jerk from the derivative of the link dynamics (SPEC §3.3).

    Solves ``M(q) q⃛ = τ̇ − (∂RNEA/∂q) q̇ − (∂RNEA/∂v) q̈`` at (q, q̇, q̈); the bracket is the
    order-1 coefficient of :func:`rnea_jet` with jets (q, q̇), (q̇, q̈), (q̈, 0).

    Parameters
    ----------
    tree : Tree
    q, dq, ddq : (n,) float64
        Positions [rad], velocities [rad/s], accelerations [rad/s²].
    dtau : (n,) float64
        Time derivative of the joint torque [N m/s].

    Returns
    -------
    (n,) float64
        q⃛ [rad/s³].
    """
    return link_jerk_into(tree, q, dq, ddq, dtau, np.empty(q.shape[0]))
