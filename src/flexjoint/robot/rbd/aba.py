r"""Forward dynamics q̈ = M(q)⁻¹(τ − C(q, v) v − g(q)) by the articulated-body algorithm.

Featherstone's ABA scalarised for 1-dof revolute joints (:func:`aba`, :func:`forward_dynamics`,
allocation-free :func:`forward_dynamics_ws` for the plant's RK4), and the RNEA + CRBA +
Cholesky variant :func:`forward_dynamics_crba_ws` kept as an independent check and benchmark
baseline.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .cholesky import cholesky_solve_into
from .crba import _crba_core
from .rnea import _NW, _force_to_parent, _rnea_core, _rotations
from .tree import _body_inertia, _nl, in_child_axes, joint_rotation, parent_velocity
from ...compiler.kernels import kernel


# ----------------------------------------------------------------------------------------------
# Articulated-body algorithm (Featherstone), scalarised for 1-dof revolute joints.
# Work array layout, one row per joint (_NA columns):
#   [0:9] R (joint -> parent rotation, row-major), [9:12] omega, [12:15] v_lin,
#   [15:21] c = v x S qd (lin, ang), [21:27] p^A (lin, ang),
#   [27:48] I^A = [[A, B], [Bᵀ, C]] as A (00 01 02 11 12 22), B (row-major 9), C (as A),
#   [48:54] U = I^A S (lin, ang), [54] 1/D, [55] u, [56:62] a (lin, ang)
# Spatial inertia convention: f_lin = A v_lin + B ω, f_ang = Bᵀ v_lin + C ω.
# ----------------------------------------------------------------------------------------------
_NA = 62
# FMA contraction only (no reassociation / finite-math assumptions): ~15 % faster ABA.
_FM = {"contract"}


@njit(cache=True, inline='always', fastmath=_FM)
def _rot_sym(R00, R01, R02, R10, R11, R12, R20, R21, R22, a00, a01, a02, a11, a12, a22):
    """Upper triangle of R S Rᵀ for symmetric S."""
    t00 = R00 * a00 + R01 * a01 + R02 * a02
    t01 = R00 * a01 + R01 * a11 + R02 * a12
    t02 = R00 * a02 + R01 * a12 + R02 * a22
    t10 = R10 * a00 + R11 * a01 + R12 * a02
    t11 = R10 * a01 + R11 * a11 + R12 * a12
    t12 = R10 * a02 + R11 * a12 + R12 * a22
    t20 = R20 * a00 + R21 * a01 + R22 * a02
    t21 = R20 * a01 + R21 * a11 + R22 * a12
    t22 = R20 * a02 + R21 * a12 + R22 * a22
    return (t00 * R00 + t01 * R01 + t02 * R02,
            t00 * R10 + t01 * R11 + t02 * R12,
            t00 * R20 + t01 * R21 + t02 * R22,
            t10 * R10 + t11 * R11 + t12 * R12,
            t10 * R20 + t11 * R21 + t12 * R22,
            t20 * R20 + t21 * R21 + t22 * R22)


@kernel(fastmath=_FM, error_model="numpy")
def aba_core(tree, q, v, tau, out, A):
    """The ABA kernel (the plant's forward dynamics): writes q̈ into ``out``.

    Parameters
    ----------
    tree : Tree
        The kinematic tree.
    q, v, tau : (n,) float64
        Joint positions [rad], velocities [rad/s] and torques [N m] (not aliased by ``out``).
    out : (n,) float64
        Receives q̈ [rad/s²].
    A : (n, 62) float64
        Scratch.
    """
    axis, p0, mass, com, Ic = tree.axis, tree.p0, tree.mass, tree.com, tree.Ic
    n = q.shape[0]
    par = tree.parent
    R0 = tree.R0
    g = tree.gravity
    # ---- pass 1: rotations, velocities, velocity-product accelerations, body inertias/biases
    for i in range(n):
        p = par[i]
        ax = axis[i, 0]
        ay = axis[i, 1]
        az = axis[i, 2]
        R00, R01, R02, R10, R11, R12, R20, R21, R22 = joint_rotation(R0, axis, i, q[i])
        A[i, 0] = R00
        A[i, 1] = R01
        A[i, 2] = R02
        A[i, 3] = R10
        A[i, 4] = R11
        A[i, 5] = R12
        A[i, 6] = R20
        A[i, 7] = R21
        A[i, 8] = R22
        qd = v[i]
        sx = ax * qd
        sy = ay * qd
        sz = az * qd
        if p < 0:
            ox = sx
            oy = sy
            oz = sz
            vx = 0.0
            vy = 0.0
            vz = 0.0
            clx = 0.0
            cly = 0.0
            clz = 0.0
            cax = 0.0
            cay = 0.0
            caz = 0.0
        else:
            wpx, wpy, wpz, ux, uy, uz = parent_velocity(A, p, p0, i)
            ox, oy, oz, vx, vy, vz = in_child_axes(R00, R01, R02, R10, R11, R12, R20, R21, R22,
                                                   wpx, wpy, wpz, ux, uy, uz)
            clx = vy * sz - vz * sy
            cly = vz * sx - vx * sz
            clz = vx * sy - vy * sx
            cax = oy * sz - oz * sy
            cay = oz * sx - ox * sz
            caz = ox * sy - oy * sx
            ox += sx
            oy += sy
            oz += sz
        A[i, 9] = ox
        A[i, 10] = oy
        A[i, 11] = oz
        A[i, 12] = vx
        A[i, 13] = vy
        A[i, 14] = vz
        A[i, 15] = clx
        A[i, 16] = cly
        A[i, 17] = clz
        A[i, 18] = cax
        A[i, 19] = cay
        A[i, 20] = caz
        m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = _body_inertia(mass, com, Ic, i)
        # f1 = I v: lin = m v + ω × h, ang = h × v + I_o ω ; p^A = v ×* f1
        f1x = m * vx + oy * hz - oz * hy
        f1y = m * vy + oz * hx - ox * hz
        f1z = m * vz + ox * hy - oy * hx
        g1x = hy * vz - hz * vy + ixx * ox + ixy * oy + ixz * oz
        g1y = hz * vx - hx * vz + ixy * ox + iyy * oy + iyz * oz
        g1z = hx * vy - hy * vx + ixz * ox + iyz * oy + izz * oz
        A[i, 21] = oy * f1z - oz * f1y
        A[i, 22] = oz * f1x - ox * f1z
        A[i, 23] = ox * f1y - oy * f1x
        A[i, 24] = oy * g1z - oz * g1y + vy * f1z - vz * f1y
        A[i, 25] = oz * g1x - ox * g1z + vz * f1x - vx * f1z
        A[i, 26] = ox * g1y - oy * g1x + vx * f1y - vy * f1x
        # I^A <- body inertia: A = m 1, B = -[h]x, C = I_o
        A[i, 27] = m
        A[i, 28] = 0.0
        A[i, 29] = 0.0
        A[i, 30] = m
        A[i, 31] = 0.0
        A[i, 32] = m
        A[i, 33] = 0.0
        A[i, 34] = hz
        A[i, 35] = -hy
        A[i, 36] = -hz
        A[i, 37] = 0.0
        A[i, 38] = hx
        A[i, 39] = hy
        A[i, 40] = -hx
        A[i, 41] = 0.0
        A[i, 42] = ixx
        A[i, 43] = ixy
        A[i, 44] = ixz
        A[i, 45] = iyy
        A[i, 46] = iyz
        A[i, 47] = izz
    # ---- pass 2: articulated inertias and bias forces, leaves to root
    for i in range(n - 1, -1, -1):
        ax = axis[i, 0]
        ay = axis[i, 1]
        az = axis[i, 2]
        a00 = A[i, 27]
        a01 = A[i, 28]
        a02 = A[i, 29]
        a11 = A[i, 30]
        a12 = A[i, 31]
        a22 = A[i, 32]
        B00 = A[i, 33]
        B01 = A[i, 34]
        B02 = A[i, 35]
        B10 = A[i, 36]
        B11 = A[i, 37]
        B12 = A[i, 38]
        B20 = A[i, 39]
        B21 = A[i, 40]
        B22 = A[i, 41]
        c00 = A[i, 42]
        c01 = A[i, 43]
        c02 = A[i, 44]
        c11 = A[i, 45]
        c12 = A[i, 46]
        c22 = A[i, 47]
        # U = I^A S, S = (0, axis)
        Ulx = B00 * ax + B01 * ay + B02 * az
        Uly = B10 * ax + B11 * ay + B12 * az
        Ulz = B20 * ax + B21 * ay + B22 * az
        Uax = c00 * ax + c01 * ay + c02 * az
        Uay = c01 * ax + c11 * ay + c12 * az
        Uaz = c02 * ax + c12 * ay + c22 * az
        Dinv = 1.0 / (ax * Uax + ay * Uay + az * Uaz)
        u = tau[i] - (ax * A[i, 24] + ay * A[i, 25] + az * A[i, 26])
        A[i, 48] = Ulx
        A[i, 49] = Uly
        A[i, 50] = Ulz
        A[i, 51] = Uax
        A[i, 52] = Uay
        A[i, 53] = Uaz
        A[i, 54] = Dinv
        A[i, 55] = u
        p = par[i]
        if p < 0:
            continue
        # I^a = I^A - U Uᵀ / D
        wlx = Ulx * Dinv
        wly = Uly * Dinv
        wlz = Ulz * Dinv
        wax = Uax * Dinv
        way = Uay * Dinv
        waz = Uaz * Dinv
        a00 -= wlx * Ulx
        a01 -= wlx * Uly
        a02 -= wlx * Ulz
        a11 -= wly * Uly
        a12 -= wly * Ulz
        a22 -= wlz * Ulz
        B00 -= wlx * Uax
        B01 -= wlx * Uay
        B02 -= wlx * Uaz
        B10 -= wly * Uax
        B11 -= wly * Uay
        B12 -= wly * Uaz
        B20 -= wlz * Uax
        B21 -= wlz * Uay
        B22 -= wlz * Uaz
        c00 -= wax * Uax
        c01 -= wax * Uay
        c02 -= wax * Uaz
        c11 -= way * Uay
        c12 -= way * Uaz
        c22 -= waz * Uaz
        # p^a = p^A + I^a c + U u / D
        clx = A[i, 15]
        cly = A[i, 16]
        clz = A[i, 17]
        cax = A[i, 18]
        cay = A[i, 19]
        caz = A[i, 20]
        flx = (A[i, 21] + a00 * clx + a01 * cly + a02 * clz + B00 * cax + B01 * cay + B02 * caz
               + wlx * u)
        fly = (A[i, 22] + a01 * clx + a11 * cly + a12 * clz + B10 * cax + B11 * cay + B12 * caz
               + wly * u)
        flz = (A[i, 23] + a02 * clx + a12 * cly + a22 * clz + B20 * cax + B21 * cay + B22 * caz
               + wlz * u)
        fax = (A[i, 24] + B00 * clx + B10 * cly + B20 * clz + c00 * cax + c01 * cay + c02 * caz
               + wax * u)
        fay = (A[i, 25] + B01 * clx + B11 * cly + B21 * clz + c01 * cax + c11 * cay + c12 * caz
               + way * u)
        faz = (A[i, 26] + B02 * clx + B12 * cly + B22 * clz + c02 * cax + c12 * cay + c22 * caz
               + waz * u)
        _force_to_parent(p0, i, A, flx, fly, flz, fax, fay, faz, A, p, _nl(21))
        # I^A_p += Xᵀ I^a X: rotate (R · Rᵀ), then shift by p (P = [p]x):
        # A' = R A Rᵀ, B' = R B Rᵀ, C' = R C Rᵀ; B_p = B' - A'P, C_p = C' + Q + Qᵀ - P A' P,
        # Q = P B'.
        R00 = A[i, 0]
        R01 = A[i, 1]
        R02 = A[i, 2]
        R10 = A[i, 3]
        R11 = A[i, 4]
        R12 = A[i, 5]
        R20 = A[i, 6]
        R21 = A[i, 7]
        R22 = A[i, 8]
        a00, a01, a02, a11, a12, a22 = _rot_sym(R00, R01, R02, R10, R11, R12, R20, R21, R22,
                                                a00, a01, a02, a11, a12, a22)
        c00, c01, c02, c11, c12, c22 = _rot_sym(R00, R01, R02, R10, R11, R12, R20, R21, R22,
                                                c00, c01, c02, c11, c12, c22)
        # T = R B, B' = T Rᵀ
        t00 = R00 * B00 + R01 * B10 + R02 * B20
        t01 = R00 * B01 + R01 * B11 + R02 * B21
        t02 = R00 * B02 + R01 * B12 + R02 * B22
        t10 = R10 * B00 + R11 * B10 + R12 * B20
        t11 = R10 * B01 + R11 * B11 + R12 * B21
        t12 = R10 * B02 + R11 * B12 + R12 * B22
        t20 = R20 * B00 + R21 * B10 + R22 * B20
        t21 = R20 * B01 + R21 * B11 + R22 * B21
        t22 = R20 * B02 + R21 * B12 + R22 * B22
        B00 = t00 * R00 + t01 * R01 + t02 * R02
        B01 = t00 * R10 + t01 * R11 + t02 * R12
        B02 = t00 * R20 + t01 * R21 + t02 * R22
        B10 = t10 * R00 + t11 * R01 + t12 * R02
        B11 = t10 * R10 + t11 * R11 + t12 * R12
        B12 = t10 * R20 + t11 * R21 + t12 * R22
        B20 = t20 * R00 + t21 * R01 + t22 * R02
        B21 = t20 * R10 + t21 * R11 + t22 * R12
        B22 = t20 * R20 + t21 * R21 + t22 * R22
        px = p0[i, 0]
        py = p0[i, 1]
        pz = p0[i, 2]
        # E = A' P: row j = (row j of A') × p
        e00 = a01 * pz - a02 * py
        e01 = a02 * px - a00 * pz
        e02 = a00 * py - a01 * px
        e10 = a11 * pz - a12 * py
        e11 = a12 * px - a01 * pz
        e12 = a01 * py - a11 * px
        e20 = a12 * pz - a22 * py
        e21 = a22 * px - a02 * pz
        e22 = a02 * py - a12 * px
        # Q = P B': column k = p × (column k of B')
        q00 = py * B20 - pz * B10
        q10 = pz * B00 - px * B20
        q20 = px * B10 - py * B00
        q01 = py * B21 - pz * B11
        q11 = pz * B01 - px * B21
        q21 = px * B11 - py * B01
        q02 = py * B22 - pz * B12
        q12 = pz * B02 - px * B22
        q22 = px * B12 - py * B02
        # G = P E (symmetric): column k = p × (column k of E)
        g00 = py * e20 - pz * e10
        g01 = py * e21 - pz * e11
        g02 = py * e22 - pz * e12
        g11 = pz * e01 - px * e21
        g12 = pz * e02 - px * e22
        g22 = px * e12 - py * e02
        A[p, 27] += a00
        A[p, 28] += a01
        A[p, 29] += a02
        A[p, 30] += a11
        A[p, 31] += a12
        A[p, 32] += a22
        A[p, 33] += B00 - e00
        A[p, 34] += B01 - e01
        A[p, 35] += B02 - e02
        A[p, 36] += B10 - e10
        A[p, 37] += B11 - e11
        A[p, 38] += B12 - e12
        A[p, 39] += B20 - e20
        A[p, 40] += B21 - e21
        A[p, 41] += B22 - e22
        A[p, 42] += c00 + 2.0 * q00 - g00
        A[p, 43] += c01 + q01 + q10 - g01
        A[p, 44] += c02 + q02 + q20 - g02
        A[p, 45] += c11 + 2.0 * q11 - g11
        A[p, 46] += c12 + q12 + q21 - g12
        A[p, 47] += c22 + 2.0 * q22 - g22
    # ---- pass 3: accelerations, root to leaves (base acceleration = -gravity)
    for i in range(n):
        p = par[i]
        R00 = A[i, 0]
        R01 = A[i, 1]
        R02 = A[i, 2]
        R10 = A[i, 3]
        R11 = A[i, 4]
        R12 = A[i, 5]
        R20 = A[i, 6]
        R21 = A[i, 7]
        R22 = A[i, 8]
        if p < 0:
            ex = -g[0]
            ey = -g[1]
            ez = -g[2]
            bpx = 0.0
            bpy = 0.0
            bpz = 0.0
        else:
            px = p0[i, 0]
            py = p0[i, 1]
            pz = p0[i, 2]
            bpx = A[p, 59]
            bpy = A[p, 60]
            bpz = A[p, 61]
            ex = A[p, 56] + bpy * pz - bpz * py
            ey = A[p, 57] + bpz * px - bpx * pz
            ez = A[p, 58] + bpx * py - bpy * px
        lx = R00 * ex + R10 * ey + R20 * ez + A[i, 15]
        ly = R01 * ex + R11 * ey + R21 * ez + A[i, 16]
        lz = R02 * ex + R12 * ey + R22 * ez + A[i, 17]
        alx = R00 * bpx + R10 * bpy + R20 * bpz + A[i, 18]
        aly = R01 * bpx + R11 * bpy + R21 * bpz + A[i, 19]
        alz = R02 * bpx + R12 * bpy + R22 * bpz + A[i, 20]
        qdd = (A[i, 55] - (A[i, 48] * lx + A[i, 49] * ly + A[i, 50] * lz
                           + A[i, 51] * alx + A[i, 52] * aly + A[i, 53] * alz)) * A[i, 54]
        out[i] = qdd
        A[i, 56] = lx
        A[i, 57] = ly
        A[i, 58] = lz
        A[i, 59] = alx + axis[i, 0] * qdd
        A[i, 60] = aly + axis[i, 1] * qdd
        A[i, 61] = alz + axis[i, 2] * qdd


@njit(cache=True)
def aba_into(tree, q, v, tau, out):
    """Forward dynamics by the articulated-body algorithm into ``out`` (see :func:`aba`).

    Parameters
    ----------
    tree : Tree
        The robot's kinematic tree (``RobotModel.tree``).
    q : (n,) float64
        Joint positions [rad].
    v : (n,) float64
        Joint velocities [rad/s].
    tau : (n,) float64
        Joint torques [N m].
    out : (n,) float64
        Receives q̈ [rad/s²].
    """
    aba_core(tree, q, v, tau, out, np.empty((q.shape[0], _NA)))
    return out


@njit(cache=True)
def aba(tree, q, v, tau):
    """Forward dynamics by the articulated-body algorithm (Featherstone), O(n).

    Scalarised for 1-dof revolute joints (motion subspace S = (0, axis) in the joint frame),
    rotations computed once, no allocation besides the (n, 62) work array.

    Parameters
    ----------
    tree : Tree
    q, v : (n,) float64
        Positions [rad], velocities [rad/s].
    tau : (n,) float64
        Joint torques [N m].

    Returns
    -------
    (n,) float64
        q̈ = M(q)⁻¹ (τ − C(q,v) v − g(q)) [rad/s²] (equals ``pinocchio.aba``).
    """
    return aba_into(tree, q, v, tau, np.empty(q.shape[0]))


@njit(cache=True)
def forward_dynamics_into(tree, q, v, tau, out):
    """Forward dynamics q̈ = M⁻¹(τ − C v − g) into ``out`` (ABA; see :func:`forward_dynamics`).

    Parameters
    ----------
    tree : Tree
        The robot's kinematic tree (``RobotModel.tree``).
    q : (n,) float64
        Joint positions [rad].
    v : (n,) float64
        Joint velocities [rad/s].
    tau : (n,) float64
        Joint torques [N m].
    out : (n,) float64
        Receives q̈ [rad/s²].
    """
    aba_core(tree, q, v, tau, out, np.empty((q.shape[0], _NA)))
    return out


@njit(cache=True)
def forward_dynamics_ws(tree, q, v, tau, out, ws):
    """Allocation-free forward dynamics (ABA) for hot loops; ``ws`` from :func:`fd_workspace`.

    ``out`` must not alias ``q``, ``v`` or ``tau``.

    Parameters
    ----------
    tree : Tree
        The robot's kinematic tree (``RobotModel.tree``).
    q : (n,) float64
        Joint positions [rad].
    v : (n,) float64
        Joint velocities [rad/s].
    tau : (n,) float64
        Joint torques [N m].
    out : (n,) float64
        Receives q̈ [rad/s²].
    ws : tuple
        Scratch arrays from :func:`fd_workspace`.
    """
    aba_core(tree, q, v, tau, out, ws[0])
    return out


@njit(cache=True)
def fd_workspace(n):
    """Scratch arrays of :func:`forward_dynamics_ws` for ``n`` joints (a 1-tuple).

    Parameters
    ----------
    n : int
        Number of joints.
    """
    return (np.empty((n, _NA)),)


@njit(cache=True)
def forward_dynamics_crba_ws(tree, q, v, tau, out, ws):
    """Forward dynamics by RNEA bias + CRBA + Cholesky; ``ws`` from :func:`fd_crba_workspace`.

    The previous implementation of :func:`forward_dynamics_ws`, kept as an independent check
    and as the benchmark baseline (ABA is about 2x faster for n = 3..7).

    Parameters
    ----------
    tree : Tree
        The robot's kinematic tree (``RobotModel.tree``).
    q : (n,) float64
        Joint positions [rad].
    v : (n,) float64
        Joint velocities [rad/s].
    tau : (n,) float64
        Joint torques [N m].
    out : (n,) float64
        Receives q̈ [rad/s²].
    ws : tuple
        Scratch arrays from :func:`fd_crba_workspace`.
    """
    n = q.shape[0]
    W, C, M, b, z = ws
    _rotations(tree, q, W)
    _rnea_core(tree, q, v, z, _nl(1), W, b)
    for i in range(n):
        for j in range(n):
            M[i, j] = 0.0
    _crba_core(tree, W, M, C, np.empty((n, 6)))
    for i in range(n):
        b[i] = tau[i] - b[i]
    return cholesky_solve_into(M, b, out)


@njit(cache=True)
def fd_crba_workspace(n):
    """Scratch arrays of :func:`forward_dynamics_crba_ws` for ``n`` joints.

    Parameters
    ----------
    n : int
        Number of joints.
    """
    return (np.empty((n, _NW)), np.empty((n, 10)), np.zeros((n, n)), np.empty(n), np.zeros(n))


@njit(cache=True)
def forward_dynamics(tree, q, v, tau):
    """Forward dynamics by the articulated-body algorithm (:func:`aba`).

    Parameters
    ----------
    tree : Tree
    q : (n,) float64
        Positions [rad].
    v : (n,) float64
        Velocities [rad/s].
    tau : (n,) float64
        Joint torques [N m].

    Returns
    -------
    (n,) float64
        q̈ = M(q)⁻¹ (τ − C(q,v) v − g(q)) [rad/s²] (``pinocchio.aba``).
    """
    return forward_dynamics_into(tree, q, v, tau, np.empty(q.shape[0]))
