r"""Plain (order-0) recursive Newton–Euler kernels.

RNEA τ = M(q) a + C(q, v) v + g(q) (:func:`rnea`), its parts :func:`bias` = C v + g and
:func:`gravity_torque`, and the Slotine–Li torque F = M a + C(q, w) v + g by the polarisation
identity of SPEC §3.5 (:func:`slotine_li`: three RNEA passes sharing the rotations). Spatial
vectors are (linear, angular) at the joint-frame origin in joint-frame axes (Pinocchio's local
frame); the base acceleration is −g. Work array layout (one row per joint, :data:`_NW` columns) in
the banner below; the rotations and the force transform are shared with :mod:`.crba` and :mod:`.aba`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ...compiler.kernels import kernel
from .tree import _body_inertia, _nl, in_child_axes, joint_rotation, parent_velocity


# ----------------------------------------------------------------------------------------------
# Plain kernels. Work array layout, one row per joint:
#   [0:9] R (row-major: joint frame -> parent frame rotation), [9:12] omega, [12:15] v_lin,
#   [15:18] alpha, [18:21] a_lin (spatial), [21:24] f_lin, [24:27] f_ang
# ----------------------------------------------------------------------------------------------
_NW = 27


@kernel
def _rotations(tree, q, W):
    """W[i, 0:9] <- R0_i Rot(axis_i, q_i) for every joint."""
    axis = tree.axis
    n = q.shape[0]
    R0 = tree.R0
    for i in range(n):
        R = joint_rotation(R0, axis, i, q[i])
        for k in range(9):
            W[i, k] = R[k]


@kernel
def _rnea_core(tree, q, v, a, grav, W, out):
    """RNEA assuming W[:, 0:9] already holds the rotations. Writes tau to out."""
    axis, p0, mass, com, Ic = tree.axis, tree.p0, tree.mass, tree.com, tree.Ic
    n = q.shape[0]
    par = tree.parent
    g = tree.gravity
    for i in range(n):
        p = par[i]
        ax = axis[i, 0]
        ay = axis[i, 1]
        az = axis[i, 2]
        qd = v[i]
        qdd = a[i]
        if p < 0:
            wpx = 0.0
            wpy = 0.0
            wpz = 0.0
            ux = 0.0
            uy = 0.0
            uz = 0.0
            bpx = 0.0
            bpy = 0.0
            bpz = 0.0
            if grav:
                ex = -g[0]
                ey = -g[1]
                ez = -g[2]
            else:
                ex = 0.0
                ey = 0.0
                ez = 0.0
        else:
            # the parent's velocity and acceleration moved to the child origin (parent axes)
            wpx, wpy, wpz, ux, uy, uz = parent_velocity(W, p, p0, i)
            px = p0[i, 0]
            py = p0[i, 1]
            pz = p0[i, 2]
            bpx = W[p, 15]
            bpy = W[p, 16]
            bpz = W[p, 17]
            ex = W[p, 18] + bpy * pz - bpz * py
            ey = W[p, 19] + bpz * px - bpx * pz
            ez = W[p, 20] + bpx * py - bpy * px
        R00 = W[i, 0]
        R01 = W[i, 1]
        R02 = W[i, 2]
        R10 = W[i, 3]
        R11 = W[i, 4]
        R12 = W[i, 5]
        R20 = W[i, 6]
        R21 = W[i, 7]
        R22 = W[i, 8]
        # R^T x: the parent's velocity and acceleration in the child's axes
        ox, oy, oz, vx, vy, vz = in_child_axes(R00, R01, R02, R10, R11, R12, R20, R21, R22, wpx, wpy, wpz, ux, uy, uz)
        alx, aly, alz, lx, ly, lz = in_child_axes(R00, R01, R02, R10, R11, R12, R20, R21, R22,
                                                  bpx, bpy, bpz, ex, ey, ez)
        # S qd with S = (0, axis)
        sx = ax * qd
        sy = ay * qd
        sz = az * qd
        # alpha = R^T alpha_p + axis qdd + (R^T omega_p) x (axis qd)
        alx += ax * qdd + oy * sz - oz * sy
        aly += ay * qdd + oz * sx - ox * sz
        alz += az * qdd + ox * sy - oy * sx
        ox += sx
        oy += sy
        oz += sz
        # a_lin = R^T(...) + v_lin x (axis qd)
        lx += vy * sz - vz * sy
        ly += vz * sx - vx * sz
        lz += vx * sy - vy * sx
        W[i, 9] = ox
        W[i, 10] = oy
        W[i, 11] = oz
        W[i, 12] = vx
        W[i, 13] = vy
        W[i, 14] = vz
        W[i, 15] = alx
        W[i, 16] = aly
        W[i, 17] = alz
        W[i, 18] = lx
        W[i, 19] = ly
        W[i, 20] = lz
        # body force f = I a + v x* I v, (m, h, I_o) about the joint origin
        m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = _body_inertia(mass, com, Ic, i)
        # b = a_lin + omega x v_lin (classical acceleration of the origin)
        bx = lx + oy * vz - oz * vy
        by = ly + oz * vx - ox * vz
        bz = lz + ox * vy - oy * vx
        # omega x h
        chx = oy * hz - oz * hy
        chy = oz * hx - ox * hz
        chz = ox * hy - oy * hx
        flx = m * bx + (aly * hz - alz * hy) + (oy * chz - oz * chy)
        fly = m * by + (alz * hx - alx * hz) + (oz * chx - ox * chz)
        flz = m * bz + (alx * hy - aly * hx) + (ox * chy - oy * chx)
        Iwx = ixx * ox + ixy * oy + ixz * oz
        Iwy = ixy * ox + iyy * oy + iyz * oz
        Iwz = ixz * ox + iyz * oy + izz * oz
        fax = (hy * bz - hz * by) + (ixx * alx + ixy * aly + ixz * alz) + (oy * Iwz - oz * Iwy)
        fay = (hz * bx - hx * bz) + (ixy * alx + iyy * aly + iyz * alz) + (oz * Iwx - ox * Iwz)
        faz = (hx * by - hy * bx) + (ixz * alx + iyz * aly + izz * alz) + (ox * Iwy - oy * Iwx)
        W[i, 21] = flx
        W[i, 22] = fly
        W[i, 23] = flz
        W[i, 24] = fax
        W[i, 25] = fay
        W[i, 26] = faz
    for i in range(n - 1, -1, -1):
        out[i] = axis[i, 0] * W[i, 24] + axis[i, 1] * W[i, 25] + \
            axis[i, 2] * W[i, 26]
        p = par[i]
        if p >= 0:
            _force_to_parent(p0, i, W, W[i, 21], W[i, 22], W[i, 23], W[i, 24], W[i, 25],
                             W[i, 26], W, p, _nl(21))


@njit(cache=True, inline='always')
def _force_to_parent(p0, i, WR, flx, fly, flz, fax, fay, faz, D, p, off):
    """D[p, off:off+6] += X*_{parent<-i} (f_lin, f_ang); rotation R_i taken from WR[i, 0:9]."""
    R00 = WR[i, 0]
    R01 = WR[i, 1]
    R02 = WR[i, 2]
    R10 = WR[i, 3]
    R11 = WR[i, 4]
    R12 = WR[i, 5]
    R20 = WR[i, 6]
    R21 = WR[i, 7]
    R22 = WR[i, 8]
    gx = R00 * flx + R01 * fly + R02 * flz
    gy = R10 * flx + R11 * fly + R12 * flz
    gz = R20 * flx + R21 * fly + R22 * flz
    px = p0[i, 0]
    py = p0[i, 1]
    pz = p0[i, 2]
    D[p, off] += gx
    D[p, off + 1] += gy
    D[p, off + 2] += gz
    D[p, off + 3] += R00 * fax + R01 * fay + R02 * faz + py * gz - pz * gy
    D[p, off + 4] += R10 * fax + R11 * fay + R12 * faz + pz * gx - px * gz
    D[p, off + 5] += R20 * fax + R21 * fay + R22 * faz + px * gy - py * gx


@njit(cache=True)
def rnea_into(tree, q, v, a, out):
    """Inverse dynamics τ = M(q) a + C(q, v) v + g(q) into ``out`` (see :func:`rnea`).

    Parameters
    ----------
    tree : Tree
        The robot's kinematic tree (``RobotModel.tree``).
    q : (n,) float64
        Joint positions [rad].
    v : (n,) float64
        Joint velocities [rad/s].
    a : (n,) float64
        Joint accelerations [rad/s²].
    out : (n,) float64
        Receives τ [N m].
    """
    W = np.empty((q.shape[0], _NW))
    _rotations(tree, q, W)
    _rnea_core(tree, q, v, a, _nl(1), W, out)
    return out


@njit(cache=True)
def rnea(tree, q, v, a):
    """Recursive Newton–Euler inverse dynamics.

    Parameters
    ----------
    tree : Tree
    q : (n,) float64
        Joint positions [rad].
    v : (n,) float64
        Joint velocities [rad/s].
    a : (n,) float64
        Joint accelerations [rad/s²].

    Returns
    -------
    (n,) float64
        τ = M(q) a + C(q, v) v + g(q) [N m] (equals ``pinocchio.rnea``).
    """
    out = np.empty(q.shape[0])
    return rnea_into(tree, q, v, a, out)


@njit(cache=True)
def bias_into(tree, q, v, out):
    """Bias torque C(q, v) v + g(q) into ``out`` (see :func:`bias`).

    Parameters
    ----------
    tree : Tree
        The robot's kinematic tree (``RobotModel.tree``).
    q : (n,) float64
        Joint positions [rad].
    v : (n,) float64
        Joint velocities [rad/s].
    out : (n,) float64
        Receives C(q, v) v + g(q) [N m].
    """
    n = q.shape[0]
    W = np.empty((n, _NW))
    _rotations(tree, q, W)
    _rnea_core(tree, q, v, np.zeros(n), _nl(1), W, out)
    return out


@njit(cache=True)
def bias(tree, q, v):
    """Bias torque C(q, v) v + g(q) [N m] (``pinocchio.nonLinearEffects``).

    Parameters
    ----------
    tree : Tree
    q, v : (n,) float64
        Positions [rad], velocities [rad/s].

    Returns
    -------
    (n,) float64
    """
    return bias_into(tree, q, v, np.empty(q.shape[0]))


@njit(cache=True)
def gravity_torque_into(tree, q, out):
    """Gravity torque g(q) into ``out`` (see :func:`gravity_torque`).

    Parameters
    ----------
    tree : Tree
        The robot's kinematic tree (``RobotModel.tree``).
    q : (n,) float64
        Joint positions [rad].
    out : (n,) float64
        Receives g(q) [N m].
    """
    n = q.shape[0]
    W = np.empty((n, _NW))
    _rotations(tree, q, W)
    z = np.zeros(n)
    _rnea_core(tree, q, z, z, _nl(1), W, out)
    return out


@njit(cache=True)
def gravity_torque(tree, q):
    """Gravity torque g(q) = ∂V/∂q [N m] (``pinocchio.computeGeneralizedGravity``).

    Parameters
    ----------
    tree : Tree
    q : (n,) float64
        Positions [rad].

    Returns
    -------
    (n,) float64
    """
    return gravity_torque_into(tree, q, np.empty(q.shape[0]))


@njit(cache=True)
def slotine_li_into(tree, q, w, v, a, out):
    """Slotine–Li torque F = M a + C(q,w) v + g into ``out`` (see :func:`slotine_li`).

    Three plain Newton–Euler passes sharing the rotations (polarisation identity, SPEC §3.5):
    RNEA(q, 0, a) with gravity + ¼[RNEA(q, w+v, 0) − RNEA(q, w−v, 0)] without gravity.

    Parameters
    ----------
    tree : Tree
        The robot's kinematic tree (``RobotModel.tree``).
    q : (n,) float64
        Joint positions [rad].
    w : (n,) float64
        Velocity argument of C [rad/s].
    v : (n,) float64
        Velocity multiplied by C [rad/s].
    a : (n,) float64
        Acceleration [rad/s²].
    out : (n,) float64
        Receives F [N m].
    """
    n = q.shape[0]
    W = np.empty((n, _NW))
    x = np.empty(n)
    z = np.zeros(n)
    t1 = np.empty(n)
    t2 = np.empty(n)
    _rotations(tree, q, W)
    _rnea_core(tree, q, z, a, _nl(1), W, out)
    for i in range(n):
        x[i] = w[i] + v[i]
    _rnea_core(tree, q, x, z, _nl(0), W, t1)
    for i in range(n):
        x[i] = w[i] - v[i]
    _rnea_core(tree, q, x, z, _nl(0), W, t2)
    for i in range(n):
        out[i] += 0.25 * (t1[i] - t2[i])
    return out


@njit(cache=True)
def slotine_li(tree, q, w, v, a):
    """Slotine–Li inverse dynamics F(q, w, v, a) = M(q) a + C(q, w) v + g(q).

    Parameters
    ----------
    tree : Tree
    q : (n,) float64
        Positions [rad].
    w : (n,) float64
        Velocity argument of C [rad/s].
    v : (n,) float64
        Velocity multiplied by C [rad/s].
    a : (n,) float64
        Acceleration [rad/s²].

    Returns
    -------
    (n,) float64
        F [N m], with C Pinocchio's Christoffel-consistent ``computeCoriolisMatrix(q, w)``.
    """
    return slotine_li_into(tree, q, w, v, a, np.empty(q.shape[0]))
