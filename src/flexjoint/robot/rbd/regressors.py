r"""Joint-torque and Slotine–Li regressors: Y(q, v, a) π = RNEA and Y_q π = F, and their jets.

Y (n, 10n) equals Pinocchio's ``computeJointTorqueRegressor``; Y_q (SPEC §4, (40), (44)) is the
Slotine–Li regressor, evaluated fused with the symmetrised velocity terms; ``*_jet`` variants
give the normalised Taylor coefficients along jets. The body regressors are built from the
velocity and acceleration jets of a Newton–Euler forward pass (:func:`_jet_kinematics`; the
vector jets live in one array ``V[slot, joint, k, xyz]`` addressed by index, since numba
reference-counts every view) and assembled up the tree with the rotation jets.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numba.extending import register_jitable

from ...compiler.kernels import kernel
from .jets import _rotation_jets
from .tree import _nl


# ----------------------------------------------------------------------------------------------
# Kinematic jets of the Newton–Euler forward pass (input of the body regressors).
# All 3-vector jets live in one array V[slot, joint, k, xyz] and are addressed by index (no
# array views inside loops: numba reference-counts every view, which dominated the run time).
# ----------------------------------------------------------------------------------------------
_OM1 = 0   # angular velocity, set 1 (w)
_VL1 = 1   # linear velocity (origin), set 1
_OM2 = 2   # angular velocity, set 2 (v), Slotine–Li only
_VL2 = 3   # linear velocity, set 2
_ALP = 4   # angular acceleration
_ACC = 5   # spatial linear acceleration (includes −gravity)
_BB = 6    # classical linear acceleration of the origin a_lin + ω × v_lin (symmetrised)
_T0 = 7    # temporary (joint index 0)
_NSLOT = 8


@njit(cache=True, inline='always')
def _cx(V, a, i, b, j, c, o, scale, K1):
    """V[c, o, k] += scale * Σ_l V[a, i, l] × V[b, j, k − l]."""
    for k in range(K1):
        sx = 0.0
        sy = 0.0
        sz = 0.0
        for l in range(k + 1):
            m = k - l
            sx += V[a, i, l, 1] * V[b, j, m, 2] - V[a, i, l, 2] * V[b, j, m, 1]
            sy += V[a, i, l, 2] * V[b, j, m, 0] - V[a, i, l, 0] * V[b, j, m, 2]
            sz += V[a, i, l, 0] * V[b, j, m, 1] - V[a, i, l, 1] * V[b, j, m, 0]
        V[c, o, k, 0] += scale * sx
        V[c, o, k, 1] += scale * sy
        V[c, o, k, 2] += scale * sz


@njit(cache=True, inline='always')
def _mtv(Rj, r, V, a, i, c, o, K1):
    """V[c, o, k] = Σ_l Rj[r, l]ᵀ V[a, i, k − l] (rotation jet, transposed)."""
    for k in range(K1):
        sx = 0.0
        sy = 0.0
        sz = 0.0
        for l in range(k + 1):
            m = k - l
            x0 = V[a, i, m, 0]
            x1 = V[a, i, m, 1]
            x2 = V[a, i, m, 2]
            sx += Rj[r, l, 0, 0] * x0 + Rj[r, l, 1, 0] * x1 + Rj[r, l, 2, 0] * x2
            sy += Rj[r, l, 0, 1] * x0 + Rj[r, l, 1, 1] * x1 + Rj[r, l, 2, 1] * x2
            sz += Rj[r, l, 0, 2] * x0 + Rj[r, l, 1, 2] * x1 + Rj[r, l, 2, 2] * x2
        V[c, o, k, 0] = sx
        V[c, o, k, 1] = sy
        V[c, o, k, 2] = sz


@njit(cache=True, inline='always')
def _axc(V, a, i, axis, s, c, scale, K1):
    """V[c, i, k] += scale * Σ_l (V[a, i, l] × axis_i) s[k − l, i] (s: scalar jets (K1, n))."""
    ax = axis[i, 0]
    ay = axis[i, 1]
    az = axis[i, 2]
    for k in range(K1):
        sx = 0.0
        sy = 0.0
        sz = 0.0
        for l in range(k + 1):
            w = s[k - l, i]
            sx += (V[a, i, l, 1] * az - V[a, i, l, 2] * ay) * w
            sy += (V[a, i, l, 2] * ax - V[a, i, l, 0] * az) * w
            sz += (V[a, i, l, 0] * ay - V[a, i, l, 1] * ax) * w
        V[c, i, k, 0] += scale * sx
        V[c, i, k, 1] += scale * sy
        V[c, i, k, 2] += scale * sz


@kernel
def _jet_kinematics(tree, qj, wj, vj, aj, sym, grav, Rj, V, cs):
    """Forward pass of the jet Newton–Euler: velocity and acceleration jets (no forces).

    sym = 0: RNEA(q, w, a) with velocity w (vj ignored).
    sym = 1: fused Slotine–Li: velocity sets 1 (w) and 2 (v), symmetrised bilinear terms
    ½[B(w, v) + B(v, w)], which equals the polarisation identity of SPEC §3.5.
    grav = 0 drops gravity. Fills slots _OM1.._BB of V (what the body regressors read).
    """
    p0 = tree.p0
    K1 = qj.shape[0]
    n = qj.shape[1]
    par = tree.parent
    g = tree.gravity
    axis = tree.axis
    _rotation_jets(tree, qj, Rj, cs)
    T = _T0
    for i in range(n):
        p = par[i]
        ax = axis[i, 0]
        ay = axis[i, 1]
        az = axis[i, 2]
        px = p0[i, 0]
        py = p0[i, 1]
        pz = p0[i, 2]
        if p < 0:
            for k in range(K1):
                for c in range(3):
                    V[_OM1, i, k, c] = 0.0
                    V[_VL1, i, k, c] = 0.0
                    V[_OM2, i, k, c] = 0.0
                    V[_VL2, i, k, c] = 0.0
                    V[_ALP, i, k, c] = 0.0
                    if grav:
                        # base acceleration −g seen in frame i: R(t)ᵀ(−g)
                        V[_ACC, i, k, c] = -(Rj[i, k, 0, c] * g[0] + Rj[i, k, 1, c] * g[1]
                                             + Rj[i, k, 2, c] * g[2])
                    else:
                        V[_ACC, i, k, c] = 0.0
        else:
            # parent velocity moved to the child origin, then rotated into the child frame
            for k in range(K1):
                V[T, 0, k, 0] = V[_VL1, p, k, 0] + V[_OM1, p, k, 1] * pz - V[_OM1, p, k, 2] * py
                V[T, 0, k, 1] = V[_VL1, p, k, 1] + V[_OM1, p, k, 2] * px - V[_OM1, p, k, 0] * pz
                V[T, 0, k, 2] = V[_VL1, p, k, 2] + V[_OM1, p, k, 0] * py - V[_OM1, p, k, 1] * px
            _mtv(Rj, i, V, T, 0, _VL1, i, K1)
            _mtv(Rj, i, V, _OM1, p, _OM1, i, K1)
            if sym:
                for k in range(K1):
                    V[T, 0, k, 0] = (V[_VL2, p, k, 0] + V[_OM2, p, k, 1] * pz
                                     - V[_OM2, p, k, 2] * py)
                    V[T, 0, k, 1] = (V[_VL2, p, k, 1] + V[_OM2, p, k, 2] * px
                                     - V[_OM2, p, k, 0] * pz)
                    V[T, 0, k, 2] = (V[_VL2, p, k, 2] + V[_OM2, p, k, 0] * py
                                     - V[_OM2, p, k, 1] * px)
                _mtv(Rj, i, V, T, 0, _VL2, i, K1)
                _mtv(Rj, i, V, _OM2, p, _OM2, i, K1)
            for k in range(K1):
                V[T, 0, k, 0] = V[_ACC, p, k, 0] + V[_ALP, p, k, 1] * pz - V[_ALP, p, k, 2] * py
                V[T, 0, k, 1] = V[_ACC, p, k, 1] + V[_ALP, p, k, 2] * px - V[_ALP, p, k, 0] * pz
                V[T, 0, k, 2] = V[_ACC, p, k, 2] + V[_ALP, p, k, 0] * py - V[_ALP, p, k, 1] * px
            _mtv(Rj, i, V, T, 0, _ACC, i, K1)
            _mtv(Rj, i, V, _ALP, p, _ALP, i, K1)
        # velocity-product accelerations V_i × S_i x_i (ω here still lacks the own joint rate,
        # which does not matter since axis × axis = 0)
        if sym:
            _axc(V, _OM1, i, axis, vj, _ALP, 0.5, K1)
            _axc(V, _OM2, i, axis, wj, _ALP, 0.5, K1)
            _axc(V, _VL1, i, axis, vj, _ACC, 0.5, K1)
            _axc(V, _VL2, i, axis, wj, _ACC, 0.5, K1)
        else:
            _axc(V, _OM1, i, axis, wj, _ALP, 1.0, K1)
            _axc(V, _VL1, i, axis, wj, _ACC, 1.0, K1)
        for k in range(K1):
            V[_ALP, i, k, 0] += ax * aj[k, i]
            V[_ALP, i, k, 1] += ay * aj[k, i]
            V[_ALP, i, k, 2] += az * aj[k, i]
            V[_OM1, i, k, 0] += ax * wj[k, i]
            V[_OM1, i, k, 1] += ay * wj[k, i]
            V[_OM1, i, k, 2] += az * wj[k, i]
            if sym:
                V[_OM2, i, k, 0] += ax * vj[k, i]
                V[_OM2, i, k, 1] += ay * vj[k, i]
                V[_OM2, i, k, 2] += az * vj[k, i]
            V[_BB, i, k, 0] = V[_ACC, i, k, 0]
            V[_BB, i, k, 1] = V[_ACC, i, k, 1]
            V[_BB, i, k, 2] = V[_ACC, i, k, 2]
        # classical acceleration of the origin b = a + ω × v (symmetrised)
        if sym:
            _cx(V, _OM1, i, _VL2, i, _BB, i, 0.5, K1)
            _cx(V, _OM2, i, _VL1, i, _BB, i, 0.5, K1)
        else:
            _cx(V, _OM1, i, _VL1, i, _BB, i, 1.0, K1)


@kernel
def _body_regressors(V, sym, Phi):
    """Phi[i, k] (6, 10): Taylor coefficients of the body regressor f_i = Phi_i π_i.

    Rows 0–2 linear force, 3–5 moment; columns m, h (3), I (6). Entries that are zero by
    structure (linear force vs I, moment vs m) are not written (Phi pre-zeroed).
    """
    n = V.shape[1]
    K1 = V.shape[2]
    s2 = _OM2 if sym else _OM1
    for i in range(n):
        for k in range(K1):
            bx = V[_BB, i, k, 0]
            by = V[_BB, i, k, 1]
            bz = V[_BB, i, k, 2]
            a0 = V[_ALP, i, k, 0]
            a1 = V[_ALP, i, k, 1]
            a2 = V[_ALP, i, k, 2]
            # column m
            Phi[i, k, 0, 0] = bx
            Phi[i, k, 1, 0] = by
            Phi[i, k, 2, 0] = bz
            # N = ½(o1 o2ᵀ + o2 o1ᵀ) − (o1·o2) I  (Cauchy), then lin-h block = N + [alpha]x
            n00 = 0.0
            n01 = 0.0
            n02 = 0.0
            n11 = 0.0
            n12 = 0.0
            n22 = 0.0
            d = 0.0
            # I-block: L(alpha) + ½([o1]x L(o2) + [o2]x L(o1))
            # store accumulators for 6 columns × 3 rows
            c00 = a0
            c10 = 0.0
            c20 = 0.0
            c01 = a1
            c11 = a0
            c21 = 0.0
            c02 = 0.0
            c12 = a1
            c22 = 0.0
            c03 = a2
            c13 = 0.0
            c23 = a0
            c04 = 0.0
            c14 = a2
            c24 = a1
            c05 = 0.0
            c15 = 0.0
            c25 = a2
            for l in range(k + 1):
                m = k - l
                x0 = V[_OM1, i, l, 0]
                x1 = V[_OM1, i, l, 1]
                x2 = V[_OM1, i, l, 2]
                y0 = V[s2, i, m, 0]
                y1 = V[s2, i, m, 1]
                y2 = V[s2, i, m, 2]
                n00 += x0 * y0
                n11 += x1 * y1
                n22 += x2 * y2
                n01 += 0.5 * (x0 * y1 + x1 * y0)
                n02 += 0.5 * (x0 * y2 + x2 * y0)
                n12 += 0.5 * (x1 * y2 + x2 * y1)
                # [x]x L(y) : columns of L(y): (y0,0,0),(y1,y0,0),(0,y1,0),(y2,0,y0),(0,y2,y1),
                # (0,0,y2); x × col
                # symmetrised with (x<->o2[l], y<->o1[m]) when sym; both halves via loop below
                for half in range(2 if sym else 1):
                    if half == 1:
                        x0 = V[s2, i, l, 0]
                        x1 = V[s2, i, l, 1]
                        x2 = V[s2, i, l, 2]
                        y0 = V[_OM1, i, m, 0]
                        y1 = V[_OM1, i, m, 1]
                        y2 = V[_OM1, i, m, 2]
                    s = 0.5 if sym else 1.0
                    # col0 = (y0,0,0): x × = (0, x2 y0, -x1 y0)
                    c10 += s * x2 * y0
                    c20 -= s * x1 * y0
                    # col1 = (y1,y0,0): x × = (-x2 y0, x2 y1, x0 y0 - x1 y1)
                    c01 -= s * x2 * y0
                    c11 += s * x2 * y1
                    c21 += s * (x0 * y0 - x1 * y1)
                    # col2 = (0,y1,0): x × = (-x2 y1, 0, x0 y1)
                    c02 -= s * x2 * y1
                    c22 += s * x0 * y1
                    # col3 = (y2,0,y0): x × = (x1 y0, x2 y2 - x0 y0, -x1 y2)
                    c03 += s * x1 * y0
                    c13 += s * (x2 * y2 - x0 * y0)
                    c23 -= s * x1 * y2
                    # col4 = (0,y2,y1): x × = (x1 y1 - x2 y2, -x0 y1, x0 y2)
                    c04 += s * (x1 * y1 - x2 * y2)
                    c14 -= s * x0 * y1
                    c24 += s * x0 * y2
                    # col5 = (0,0,y2): x × = (x1 y2, -x0 y2, 0)
                    c05 += s * x1 * y2
                    c15 -= s * x0 * y2
            d = n00 + n11 + n22
            # lin rows, h columns: N + [alpha]x (f_lin ∋ alpha × h); [alpha]x = [[0,-a2,a1],[a2,0,-a0],[-a1,a0,0]]
            Phi[i, k, 0, 1] = n00 - d
            Phi[i, k, 0, 2] = n01 - a2
            Phi[i, k, 0, 3] = n02 + a1
            Phi[i, k, 1, 1] = n01 + a2
            Phi[i, k, 1, 2] = n11 - d
            Phi[i, k, 1, 3] = n12 - a0
            Phi[i, k, 2, 1] = n02 - a1
            Phi[i, k, 2, 2] = n12 + a0
            Phi[i, k, 2, 3] = n22 - d
            # ang rows, h columns: h × b = −[b]x h
            Phi[i, k, 3, 1] = 0.0
            Phi[i, k, 3, 2] = bz
            Phi[i, k, 3, 3] = -by
            Phi[i, k, 4, 1] = -bz
            Phi[i, k, 4, 2] = 0.0
            Phi[i, k, 4, 3] = bx
            Phi[i, k, 5, 1] = by
            Phi[i, k, 5, 2] = -bx
            Phi[i, k, 5, 3] = 0.0
            Phi[i, k, 3, 4] = c00
            Phi[i, k, 4, 4] = c10
            Phi[i, k, 5, 4] = c20
            Phi[i, k, 3, 5] = c01
            Phi[i, k, 4, 5] = c11
            Phi[i, k, 5, 5] = c21
            Phi[i, k, 3, 6] = c02
            Phi[i, k, 4, 6] = c12
            Phi[i, k, 5, 6] = c22
            Phi[i, k, 3, 7] = c03
            Phi[i, k, 4, 7] = c13
            Phi[i, k, 5, 7] = c23
            Phi[i, k, 3, 8] = c04
            Phi[i, k, 4, 8] = c14
            Phi[i, k, 5, 8] = c24
            Phi[i, k, 3, 9] = c05
            Phi[i, k, 4, 9] = c15
            Phi[i, k, 5, 9] = c25


@kernel
def _regressor_assemble(tree, Rj, Phi, S, out):
    """out[k, j, 10 i + c] = Σ_l s_j^(i)[l] · Phi_i[k − l][:, c] for j ∈ ancestors(i) ∪ {i}.

    S is (n, n, K1, 6) scratch: S[i, j] = joint j's motion subspace in frame i (lin, ang).
    """
    axis, p0 = tree.axis, tree.p0
    n = Phi.shape[0]
    K1 = Phi.shape[1]
    par = tree.parent
    for k in range(out.shape[0]):
        for r in range(out.shape[1]):
            for c in range(out.shape[2]):
                out[k, r, c] = 0.0
    for i in range(n):
        p = par[i]
        px = p0[i, 0]
        py = p0[i, 1]
        pz = p0[i, 2]
        # own axis
        for k in range(K1):
            for c in range(6):
                S[i, i, k, c] = 0.0
        S[i, i, 0, 3] = axis[i, 0]
        S[i, i, 0, 4] = axis[i, 1]
        S[i, i, 0, 5] = axis[i, 2]
        # ancestors: transform from the parent frame
        j = p
        while j >= 0:
            for k in range(K1):
                # s_lin + s_ang × p0, then Rᵀ (Cauchy)
                slx = 0.0
                sly = 0.0
                slz = 0.0
                sax = 0.0
                say = 0.0
                saz = 0.0
                for l in range(k + 1):
                    m = k - l
                    wx = S[p, j, m, 3]
                    wy = S[p, j, m, 4]
                    wz = S[p, j, m, 5]
                    ux = S[p, j, m, 0] + wy * pz - wz * py
                    uy = S[p, j, m, 1] + wz * px - wx * pz
                    uz = S[p, j, m, 2] + wx * py - wy * px
                    slx += Rj[i, l, 0, 0] * ux + Rj[i, l, 1, 0] * uy + Rj[i, l, 2, 0] * uz
                    sly += Rj[i, l, 0, 1] * ux + Rj[i, l, 1, 1] * uy + Rj[i, l, 2, 1] * uz
                    slz += Rj[i, l, 0, 2] * ux + Rj[i, l, 1, 2] * uy + Rj[i, l, 2, 2] * uz
                    sax += Rj[i, l, 0, 0] * wx + Rj[i, l, 1, 0] * wy + Rj[i, l, 2, 0] * wz
                    say += Rj[i, l, 0, 1] * wx + Rj[i, l, 1, 1] * wy + Rj[i, l, 2, 1] * wz
                    saz += Rj[i, l, 0, 2] * wx + Rj[i, l, 1, 2] * wy + Rj[i, l, 2, 2] * wz
                S[i, j, k, 0] = slx
                S[i, j, k, 1] = sly
                S[i, j, k, 2] = slz
                S[i, j, k, 3] = sax
                S[i, j, k, 4] = say
                S[i, j, k, 5] = saz
            j = par[j]
        # rows
        j = i
        while j >= 0:
            for k in range(K1):
                for l in range(k + 1):
                    m = k - l
                    s0 = S[i, j, l, 0]
                    s1 = S[i, j, l, 1]
                    s2 = S[i, j, l, 2]
                    s3 = S[i, j, l, 3]
                    s4 = S[i, j, l, 4]
                    s5 = S[i, j, l, 5]
                    base = 10 * i
                    out[k, j, base] += (s0 * Phi[i, m, 0, 0] + s1 * Phi[i, m, 1, 0]
                                        + s2 * Phi[i, m, 2, 0])
                    for c in range(1, 4):
                        out[k, j, base + c] += (
                            s0 * Phi[i, m, 0, c] + s1 * Phi[i, m, 1, c] + s2 * Phi[i, m, 2, c]
                            + s3 * Phi[i, m, 3, c] + s4 * Phi[i, m, 4, c] + s5 * Phi[i, m, 5, c])
                    for c in range(4, 10):
                        out[k, j, base + c] += (s3 * Phi[i, m, 3, c] + s4 * Phi[i, m, 4, c]
                                                + s5 * Phi[i, m, 5, c])
            j = par[j]


@register_jitable  # a plain function from Python, the same formula inside compiled code
def regressor_jet_work_size(n: int, K1: int) -> int:
    """Length of the float64 work buffer of :func:`slotine_li_regressor_jet_ws` (n joints, K1 rows).

    Parameters
    ----------
    n : int
        Number of joints.
    K1 : int
        Rows of the jets (order + 1).
    """
    return n * K1 * 9 + _NSLOT * n * K1 * 3 + 2 * K1 + n * K1 * 60 + n * n * K1 * 6


@kernel
def _regressor_jet_ws(tree, qj, wj, vj, aj, sym, out, wk):
    """The regressor jet into ``out`` with its work arrays carved from ``wk`` (nothing allocated)."""
    K1 = qj.shape[0]
    n = qj.shape[1]
    o = 0
    Rj = wk[o:o + n * K1 * 9].reshape((n, K1, 3, 3))
    o += n * K1 * 9
    V = wk[o:o + _NSLOT * n * K1 * 3].reshape((_NSLOT, n, K1, 3))
    o += _NSLOT * n * K1 * 3
    cs = wk[o:o + 2 * K1].reshape((2, K1))
    o += 2 * K1
    Phi = wk[o:o + n * K1 * 60].reshape((n, K1, 6, 10))
    for j in range(o, o + n * K1 * 60):
        wk[j] = 0.0  # _body_regressors writes only the structurally non-zero entries
    o += n * K1 * 60
    S = wk[o:o + n * n * K1 * 6].reshape((n, n, K1, 6))
    _jet_kinematics(tree, qj, wj, vj, aj, sym, _nl(1), Rj, V, cs)
    _body_regressors(V, sym, Phi)
    _regressor_assemble(tree, Rj, Phi, S, out)


@njit(cache=True)
def _regressor_jet_into(tree, qj, wj, vj, aj, sym, out):
    _regressor_jet_ws(tree, qj, wj, vj, aj, sym, out, np.empty(regressor_jet_work_size(qj.shape[1], qj.shape[0])))
    return out


@njit(cache=True)
def regressor(tree, q, v, a):
    """Joint-torque regressor Y(q, v, a) with Y π = RNEA(q, v, a).

    Parameters
    ----------
    tree : Tree
    q, v, a : (n,) float64
        Positions [rad], velocities [rad/s], accelerations [rad/s²].

    Returns
    -------
    (n, 10n) float64
        Equals ``pinocchio.computeJointTorqueRegressor``; columns ordered as
        :func:`tree_params`.
    """
    n = q.shape[0]
    out = np.empty((1, n, 10 * n))
    _regressor_jet_into(tree, q.reshape((1, n)), v.reshape((1, n)), v.reshape((1, n)),
                        a.reshape((1, n)), _nl(0), out)
    return out[0]


@njit(cache=True)
def slotine_li_regressor(tree, q, w, v, a):
    """Slotine–Li regressor Y_q(q, w, v, a) with Y_q π = M a + C(q, w) v + g.

    Parameters
    ----------
    tree : Tree
    q, w, v, a : (n,) float64
        As in :func:`slotine_li`.

    Returns
    -------
    (n, 10n) float64
        Equal to ``Y(q,0,a) + ¼[Y(q,w+v,0) − Y(q,w−v,0)]`` (SPEC §4), computed fused.
    """
    n = q.shape[0]
    out = np.empty((1, n, 10 * n))
    _regressor_jet_into(tree, q.reshape((1, n)), w.reshape((1, n)), v.reshape((1, n)),
                        a.reshape((1, n)), _nl(1), out)
    return out[0]


@njit(cache=True)
def slotine_li_regressor_jet_into(tree, qj, wj, vj, aj, out):
    """Taylor coefficients of Y_q along jets into ``out`` (K+1, n, 10n).

    Parameters
    ----------
    tree : Tree
        The robot's kinematic tree (``RobotModel.tree``).
    qj, wj, vj, aj : (K+1, n) float64
        Jets as in :func:`slotine_li_jet`.
    out : (K+1, n, 10n) float64
        Receives ``Y_q^(k) / k!``.
    """
    return _regressor_jet_into(tree, qj, wj, vj, aj, _nl(1), out)


@kernel
def slotine_li_regressor_jet_ws(tree, qj, wj, vj, aj, out, wk):
    """:func:`slotine_li_regressor_jet_into` with the work ``wk`` (float64, at least
    :func:`regressor_jet_work_size` (n, K+1) entries): nothing allocated, nothing returned.

    Parameters
    ----------
    tree : Tree
        The robot's kinematic tree (``RobotModel.tree``).
    qj, wj, vj, aj : (K+1, n) float64
        Jets as in :func:`slotine_li_jet`.
    out : (K+1, n, 10n) float64
        Receives ``Y_q^(k) / k!``.
    wk : float64 array
        Work buffer of at least :func:`regressor_jet_work_size` (n, K+1) entries.
    """
    _regressor_jet_ws(tree, qj, wj, vj, aj, _nl(1), out, wk)


@kernel
def regressor_ws(tree, qj, vj, aj, out, wk):
    """Joint-torque regressor Y(q, v, a) (RNEA with gravity) of the jets ``qj, vj, aj`` (K+1, n)
    into ``out`` (K+1, n, 10n), work ``wk`` (at least :func:`regressor_jet_work_size` (n, K+1)
    entries): nothing allocated, nothing returned (K = 0: ``out[0]`` equals :func:`regressor`).

    Parameters
    ----------
    tree : Tree
        The robot's kinematic tree.
    qj, vj, aj : (K+1, n) float64
        Jets of position [rad], velocity [rad/s] and acceleration [rad/s²].
    out : (K+1, n, 10n) float64
        Receives the regressor jets.
    wk : float64 array
        Work buffer (at least :func:`regressor_jet_work_size` (n, K+1) entries).
    """
    _regressor_jet_ws(tree, qj, vj, vj, aj, _nl(0), out, wk)


@njit(cache=True)
def slotine_li_regressor_jet(tree, qj, wj, vj, aj):
    """Taylor coefficients of t ↦ Y_q(q(t), w(t), v(t), a(t)).

    Parameters
    ----------
    tree : Tree
    qj, wj, vj, aj : (K+1, n) float64
        Jets as in :func:`slotine_li_jet`.

    Returns
    -------
    (K+1, n, 10n) float64
        ``out[k] = Y_q^(k) / k!``; ``out[k] @ tree_params(tree) == slotine_li_jet(...)[k]``.
    """
    K1 = qj.shape[0]
    n = qj.shape[1]
    return _regressor_jet_into(tree, qj, wj, vj, aj, _nl(1), np.empty((K1, n, 10 * n)))
