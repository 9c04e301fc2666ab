r"""Numba rigid-body dynamics kernels for revolute kinematic trees.

Fast, allocation-light ``@njit(cache=True)`` kernels for the hot path of the simulator and of
the controllers (3 kHz). Pinocchio is the *reference* (tests only); no kernel calls it.

Symbols (SPEC §1, §3)
---------------------
========  =========  ==================================================================
symbol    shape      meaning [unit]
========  =========  ==================================================================
n         --         number of (revolute, 1-dof) joints
q         (n,)       link positions [rad]
v, w      (n,)       link velocities [rad/s] (``w`` = first velocity slot of Slotine–Li)
a         (n,)       link accelerations [rad/s²]
tau       (n,)       joint torques [N m]
M         (n, n)     joint-space inertia matrix M(q) [kg m²]            (2)
C(q,w)v   (n,)       Christoffel-consistent Coriolis/centrifugal torque [N m]  (2)
g         (n,)       gravity torque g(q) = dV/dq [N m]                  (2)
F         (n,)       Slotine–Li F(q,w,v,a) = M a + C(q,w) v + g [N m]     (22), SPEC §3.5
Y         (n, 10n)   joint-torque regressor, Y π = RNEA(q, v, a) [N m / param unit]
Y_q       (n, 10n)   Slotine–Li regressor, Y_q π = F(q, w, v, a)          (40), (44)
π         (10n,)     dynamic parameters per body, Pinocchio order
                     [m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]
                     (inertia about the joint origin, joint-frame axes) [kg, kg m, kg m²]
========  =========  ==================================================================

Conventions
-----------
* Joint frames follow Pinocchio: ``oMi = oMparent · jointPlacement_i · exp(axis_i q_i)``,
  so joint ``i``'s frame relative to its parent's is the rotation ``R0_i Rot(axis_i, q_i)`` and
  the translation ``p0_i``. Joints are numbered so that ``parent[i] < i`` (-1 = base).
* Spatial vectors are (linear, angular) at the joint-frame origin in joint-frame axes, as in
  Pinocchio's local-frame RNEA; the base acceleration is ``-gravity``.

Taylor jets (DESIGN.md)
-----------------------
A jet ``x`` of shape ``(K+1, n)`` holds the *normalised* Taylor coefficients
``x[k] = x^(k)(t) / k!`` of the curve ``x(t + h) = Σ_k x[k] h^k``; the k-th time derivative is
``k! * x[k]``. ``*_jet`` kernels propagate jets through every operation of the recursive
Newton–Euler algorithm (Cauchy products for products, the usual recurrence for sin/cos), so the
result is exact to rounding for any K (no finite differences). The argument curves are
independent: a velocity jet need not be the derivative of the position jet.

Slotine–Li kernels use the polarisation identity (SPEC §3.5)
``F = RNEA(q,0,a) + ¼[RNEA(q,w+v,0) − RNEA(q,w−v,0)]``. :func:`slotine_li` runs the three
plain passes sharing one set of rotations (fastest at K = 0); the jet and regressor kernels
evaluate it *fused* in a single Newton–Euler pass with the symmetrised bilinear velocity terms
½[B(w,v) + B(v,w)], which is algebraically identical (gravity enters once, through the base
acceleration; tests check both forms agree to 1e-10).

Compilation: the kernels are cached (``cache=True``); the first import-and-call on a machine
compiles everything (about 1 min); afterwards loading from the cache takes well under 1 s.

Hot-path use
------------
Every public kernel is an ``njit`` function taking a :class:`Tree`, so numba-compiled callers
call them directly (no Python dispatch). ``*_into`` variants write into a caller-owned ``out``.
Calling from Python adds the numba dispatch cost (about 1–3 µs, mostly unboxing the Tree).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

__all__ = [
    "Tree",
    "tree_from_pinocchio",
    "tree_with_point_mass",
    "tree_params",
    "tree_from_params",
    "rnea",
    "rnea_into",
    "crba",
    "crba_into",
    "bias",
    "bias_into",
    "gravity_torque",
    "gravity_torque_into",
    "forward_dynamics",
    "forward_dynamics_into",
    "forward_dynamics_ws",
    "fd_workspace",
    "forward_dynamics_crba_ws",
    "fd_crba_workspace",
    "aba",
    "aba_into",
    "kinetic_energy",
    "potential_energy",
    "rnea_jet",
    "rnea_jet_into",
    "slotine_li",
    "slotine_li_into",
    "slotine_li_jet",
    "slotine_li_jet_into",
    "link_jerk",
    "link_jerk_into",
    "regressor",
    "slotine_li_regressor",
    "slotine_li_regressor_jet",
    "slotine_li_regressor_jet_into",
    "cholesky_solve_into",
]


# ----------------------------------------------------------------------------------------------
# Tree description
# ----------------------------------------------------------------------------------------------
class Tree(NamedTuple):
    """Kinematic tree of revolute joints (numba-friendly NamedTuple of arrays).

    Attributes
    ----------
    parent : (n,) int64
        Parent joint index, -1 for a joint attached to the base. ``parent[i] < i``.
    R0 : (n, 3, 3) float64
        Rotation of the joint placement (joint frame at q = 0 in the parent joint frame).
    p0 : (n, 3) float64
        Translation of the joint placement in the parent joint frame [m].
    axis : (n, 3) float64
        Unit rotation axis in the joint frame.
    mass : (n,) float64
        Body mass [kg].
    com : (n, 3) float64
        Centre of mass in the joint frame [m].
    Ic : (n, 3, 3) float64
        Rotational inertia about the COM, joint-frame axes [kg m²].
    gravity : (3,) float64
        Gravity acceleration in the base frame [m/s²], e.g. ``(0, 0, -9.81)``.
    """

    parent: np.ndarray
    R0: np.ndarray
    p0: np.ndarray
    axis: np.ndarray
    mass: np.ndarray
    com: np.ndarray
    Ic: np.ndarray
    gravity: np.ndarray


def _make_tree(parent, R0, p0, axis, mass, com, Ic, gravity) -> Tree:
    c = np.ascontiguousarray
    return Tree(
        c(np.asarray(parent, dtype=np.int64)),
        c(np.asarray(R0, dtype=np.float64)),
        c(np.asarray(p0, dtype=np.float64)),
        c(np.asarray(axis, dtype=np.float64)),
        c(np.asarray(mass, dtype=np.float64)),
        c(np.asarray(com, dtype=np.float64)),
        c(np.asarray(Ic, dtype=np.float64)),
        c(np.asarray(gravity, dtype=np.float64)),
    )


_AXES = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0),
         "JointModelRZ": (0.0, 0.0, 1.0)}


def tree_from_pinocchio(model) -> Tree:
    """Build a :class:`Tree` from a Pinocchio model.

    Parameters
    ----------
    model : pinocchio.Model
        Model whose joints are all ``JointModelRX/RY/RZ`` or ``JointModelRevoluteUnaligned``
        (so ``nq == nv == njoints - 1``).

    Returns
    -------
    Tree
        Joint placements, axes, inertias (``model.inertias``) and ``model.gravity.linear``.

    Raises
    ------
    ValueError
        If a joint has another type (the message names the joint and its type).
    """
    n = model.njoints - 1
    parent = np.empty(n, dtype=np.int64)
    R0 = np.empty((n, 3, 3))
    p0 = np.empty((n, 3))
    axis = np.empty((n, 3))
    mass = np.empty(n)
    com = np.empty((n, 3))
    Ic = np.empty((n, 3, 3))
    for i in range(1, model.njoints):
        j = model.joints[i]
        kind = j.shortname()
        if kind in _AXES:
            ax = np.array(_AXES[kind])
        elif kind == "JointModelRevoluteUnaligned":
            ax = np.asarray(j.extract().axis, dtype=float)
            ax = ax / np.linalg.norm(ax)
        else:
            raise ValueError(
                f"tree_from_pinocchio: joint {i} '{model.names[i]}' has type {kind}; only "
                "JointModelRX/RY/RZ and JointModelRevoluteUnaligned are supported")
        if j.idx_v != i - 1 or j.idx_q != i - 1:
            raise ValueError(f"tree_from_pinocchio: joint {i} '{model.names[i]}' has "
                             f"idx_q={j.idx_q}, idx_v={j.idx_v}; expected {i - 1}")
        k = i - 1
        parent[k] = model.parents[i] - 1
        M = model.jointPlacements[i]
        R0[k] = M.rotation
        p0[k] = M.translation
        axis[k] = ax
        Y = model.inertias[i]
        mass[k] = Y.mass
        com[k] = Y.lever
        Ic[k] = Y.inertia
    return _make_tree(parent, R0, p0, axis, mass, com, Ic, np.array(model.gravity.linear))


def tree_with_point_mass(tree: Tree, body: int, mass: float, point) -> Tree:
    """Return a new tree with a point mass rigidly attached to a body.

    Parameters
    ----------
    tree : Tree
        Original tree (not modified).
    body : int
        Index of the body (0-based joint index) carrying the mass.
    mass : float
        Point mass [kg], ``>= 0``.
    point : (3,) array_like
        Position of the point mass in the joint frame of ``body`` [m].

    Returns
    -------
    Tree
        Tree whose ``body`` has mass ``m + mass``, the combined COM and the rotational inertia
        about the new COM (parallel-axis theorem).
    """
    if not 0 <= body < tree.mass.shape[0]:
        raise ValueError(f"tree_with_point_mass: body must be in [0, {tree.mass.shape[0]}), "
                         f"got {body}")
    if mass < 0:
        raise ValueError(f"tree_with_point_mass: mass must be >= 0, got {mass}")
    point = np.asarray(point, dtype=float).reshape(3)
    m0 = tree.mass[body]
    c0 = tree.com[body]
    mt = m0 + mass
    mass_arr = tree.mass.copy()
    com = tree.com.copy()
    Ic = tree.Ic.copy()
    if mt > 0:
        cn = (m0 * c0 + mass * point) / mt
        d1 = c0 - cn
        d2 = point - cn
        E = np.eye(3)
        Ic[body] = (tree.Ic[body] + m0 * (d1 @ d1 * E - np.outer(d1, d1))
                    + mass * (d2 @ d2 * E - np.outer(d2, d2)))
        com[body] = cn
    mass_arr[body] = mt
    return tree._replace(mass=mass_arr, com=com, Ic=Ic)


def tree_params(tree: Tree) -> np.ndarray:
    """Dynamic parameters π of every body, Pinocchio order.

    Parameters
    ----------
    tree : Tree

    Returns
    -------
    (10n,) ndarray
        Per body ``[m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]`` with the
        inertia about the joint origin [kg, kg m, kg m²]; equal to
        ``model.inertias[i].toDynamicParameters()``.
    """
    n = tree.mass.shape[0]
    pi = np.empty(10 * n)
    for i in range(n):
        m = tree.mass[i]
        c = tree.com[i]
        Io = tree.Ic[i] + m * (c @ c * np.eye(3) - np.outer(c, c))
        pi[10 * i:10 * i + 10] = (m, m * c[0], m * c[1], m * c[2], Io[0, 0], Io[0, 1], Io[1, 1],
                                  Io[0, 2], Io[1, 2], Io[2, 2])
    return pi


def tree_from_params(tree: Tree, pi) -> Tree:
    """Inverse of :func:`tree_params`: a tree with the kinematics of ``tree`` and inertias π.

    Parameters
    ----------
    tree : Tree
        Supplies the kinematics (parent, placements, axes, gravity).
    pi : (10n,) array_like
        Dynamic parameters in :func:`tree_params` order. A body with ``m == 0`` gets
        ``com = 0`` and ``Ic`` = the given inertia about the origin.

    Returns
    -------
    Tree
    """
    n = tree.mass.shape[0]
    pi = np.asarray(pi, dtype=float).reshape(n, 10)
    mass = pi[:, 0].copy()
    com = np.zeros((n, 3))
    Ic = np.empty((n, 3, 3))
    for i in range(n):
        p = pi[i]
        Io = np.array([[p[4], p[5], p[7]], [p[5], p[6], p[8]], [p[7], p[8], p[9]]])
        if mass[i] != 0.0:
            c = p[1:4] / mass[i]
            com[i] = c
            Io = Io - mass[i] * (c @ c * np.eye(3) - np.outer(c, c))
        Ic[i] = Io
    return tree._replace(mass=np.ascontiguousarray(mass), com=com, Ic=Ic)


# ----------------------------------------------------------------------------------------------
# Plain kernels. Work array layout, one row per joint:
#   [0:9] R (row-major: joint frame -> parent frame rotation), [9:12] omega, [12:15] v_lin,
#   [15:18] alpha, [18:21] a_lin (spatial), [21:24] f_lin, [24:27] f_ang
# ----------------------------------------------------------------------------------------------
_NW = 27


@njit(cache=True)
def _nl(x):
    """Integer identity that drops numba's literal type.

    Numba compiles one specialisation per literal constant argument; routing constant flags
    through ``x + 0`` makes them plain int64 so each kernel compiles once.
    """
    return x + 0


@njit(cache=True)
def _rotations(tree, q, W):
    """W[i, 0:9] <- R0_i Rot(axis_i, q_i) for every joint."""
    n = q.shape[0]
    R0 = tree.R0
    for i in range(n):
        ax = tree.axis[i, 0]
        ay = tree.axis[i, 1]
        az = tree.axis[i, 2]
        c = np.cos(q[i])
        s = np.sin(q[i])
        t = 1.0 - c
        r00 = c + t * ax * ax
        r01 = t * ax * ay - s * az
        r02 = t * ax * az + s * ay
        r10 = t * ax * ay + s * az
        r11 = c + t * ay * ay
        r12 = t * ay * az - s * ax
        r20 = t * ax * az - s * ay
        r21 = t * ay * az + s * ax
        r22 = c + t * az * az
        for r in range(3):
            a0 = R0[i, r, 0]
            a1 = R0[i, r, 1]
            a2 = R0[i, r, 2]
            W[i, 3 * r + 0] = a0 * r00 + a1 * r10 + a2 * r20
            W[i, 3 * r + 1] = a0 * r01 + a1 * r11 + a2 * r21
            W[i, 3 * r + 2] = a0 * r02 + a1 * r12 + a2 * r22


@njit(cache=True, inline='always')
def _body_inertia(tree, i):
    """(m, h, I_o) of body i: h = m c, I_o = Ic + m(|c|² I − c cᵀ) (6 unique entries)."""
    m = tree.mass[i]
    cx = tree.com[i, 0]
    cy = tree.com[i, 1]
    cz = tree.com[i, 2]
    Ic = tree.Ic
    ixx = Ic[i, 0, 0] + m * (cy * cy + cz * cz)
    iyy = Ic[i, 1, 1] + m * (cx * cx + cz * cz)
    izz = Ic[i, 2, 2] + m * (cx * cx + cy * cy)
    ixy = Ic[i, 0, 1] - m * cx * cy
    ixz = Ic[i, 0, 2] - m * cx * cz
    iyz = Ic[i, 1, 2] - m * cy * cz
    return m, m * cx, m * cy, m * cz, ixx, ixy, iyy, ixz, iyz, izz


@njit(cache=True)
def _rnea_core(tree, q, v, a, grav, W, out):
    """RNEA assuming W[:, 0:9] already holds the rotations. Writes tau to out."""
    n = q.shape[0]
    par = tree.parent
    g = tree.gravity
    for i in range(n):
        p = par[i]
        ax = tree.axis[i, 0]
        ay = tree.axis[i, 1]
        az = tree.axis[i, 2]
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
            px = tree.p0[i, 0]
            py = tree.p0[i, 1]
            pz = tree.p0[i, 2]
            wpx = W[p, 9]
            wpy = W[p, 10]
            wpz = W[p, 11]
            bpx = W[p, 15]
            bpy = W[p, 16]
            bpz = W[p, 17]
            # parent linear velocity / acceleration moved to the child origin (parent axes)
            ux = W[p, 12] + wpy * pz - wpz * py
            uy = W[p, 13] + wpz * px - wpx * pz
            uz = W[p, 14] + wpx * py - wpy * px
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
        # R^T x
        ox = R00 * wpx + R10 * wpy + R20 * wpz
        oy = R01 * wpx + R11 * wpy + R21 * wpz
        oz = R02 * wpx + R12 * wpy + R22 * wpz
        vx = R00 * ux + R10 * uy + R20 * uz
        vy = R01 * ux + R11 * uy + R21 * uz
        vz = R02 * ux + R12 * uy + R22 * uz
        alx = R00 * bpx + R10 * bpy + R20 * bpz
        aly = R01 * bpx + R11 * bpy + R21 * bpz
        alz = R02 * bpx + R12 * bpy + R22 * bpz
        lx = R00 * ex + R10 * ey + R20 * ez
        ly = R01 * ex + R11 * ey + R21 * ez
        lz = R02 * ex + R12 * ey + R22 * ez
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
        m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = _body_inertia(tree, i)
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
        out[i] = tree.axis[i, 0] * W[i, 24] + tree.axis[i, 1] * W[i, 25] + \
            tree.axis[i, 2] * W[i, 26]
        p = par[i]
        if p >= 0:
            _force_to_parent(tree, i, W, W[i, 21], W[i, 22], W[i, 23], W[i, 24], W[i, 25],
                             W[i, 26], W, p, _nl(21))


@njit(cache=True, inline='always')
def _force_to_parent(tree, i, WR, flx, fly, flz, fax, fay, faz, D, p, off):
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
    px = tree.p0[i, 0]
    py = tree.p0[i, 1]
    pz = tree.p0[i, 2]
    D[p, off] += gx
    D[p, off + 1] += gy
    D[p, off + 2] += gz
    D[p, off + 3] += R00 * fax + R01 * fay + R02 * faz + py * gz - pz * gy
    D[p, off + 4] += R10 * fax + R11 * fay + R12 * faz + pz * gx - px * gz
    D[p, off + 5] += R20 * fax + R21 * fay + R22 * faz + px * gy - py * gx


@njit(cache=True)
def rnea_into(tree, q, v, a, out):
    """Inverse dynamics τ = M(q) a + C(q, v) v + g(q) into ``out`` (see :func:`rnea`)."""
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
    """Bias torque C(q, v) v + g(q) into ``out`` (see :func:`bias`)."""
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
    """Gravity torque g(q) into ``out`` (see :func:`gravity_torque`)."""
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
def _crba_core(tree, W, M, C):
    """Composite-rigid-body algorithm; W[:, 0:9] holds rotations, C is (n, 10) scratch."""
    n = M.shape[0]
    par = tree.parent
    for i in range(n):
        m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = _body_inertia(tree, i)
        C[i, 0] = m
        C[i, 1] = hx
        C[i, 2] = hy
        C[i, 3] = hz
        C[i, 4] = ixx
        C[i, 5] = ixy
        C[i, 6] = iyy
        C[i, 7] = ixz
        C[i, 8] = iyz
        C[i, 9] = izz
    # composite inertias, leaves to root
    for i in range(n - 1, -1, -1):
        p = par[i]
        if p < 0:
            continue
        m = C[i, 0]
        R00 = W[i, 0]
        R01 = W[i, 1]
        R02 = W[i, 2]
        R10 = W[i, 3]
        R11 = W[i, 4]
        R12 = W[i, 5]
        R20 = W[i, 6]
        R21 = W[i, 7]
        R22 = W[i, 8]
        hx = C[i, 1]
        hy = C[i, 2]
        hz = C[i, 3]
        gx = R00 * hx + R01 * hy + R02 * hz
        gy = R10 * hx + R11 * hy + R12 * hz
        gz = R20 * hx + R21 * hy + R22 * hz
        # R I R^T
        I00 = C[i, 4]
        I01 = C[i, 5]
        I11 = C[i, 6]
        I02 = C[i, 7]
        I12 = C[i, 8]
        I22 = C[i, 9]
        # T = R I
        T00 = R00 * I00 + R01 * I01 + R02 * I02
        T01 = R00 * I01 + R01 * I11 + R02 * I12
        T02 = R00 * I02 + R01 * I12 + R02 * I22
        T10 = R10 * I00 + R11 * I01 + R12 * I02
        T11 = R10 * I01 + R11 * I11 + R12 * I12
        T12 = R10 * I02 + R11 * I12 + R12 * I22
        T20 = R20 * I00 + R21 * I01 + R22 * I02
        T21 = R20 * I01 + R21 * I11 + R22 * I12
        T22 = R20 * I02 + R21 * I12 + R22 * I22
        J00 = T00 * R00 + T01 * R01 + T02 * R02
        J01 = T00 * R10 + T01 * R11 + T02 * R12
        J02 = T00 * R20 + T01 * R21 + T02 * R22
        J11 = T10 * R10 + T11 * R11 + T12 * R12
        J12 = T10 * R20 + T11 * R21 + T12 * R22
        J22 = T20 * R20 + T21 * R21 + T22 * R22
        px = tree.p0[i, 0]
        py = tree.p0[i, 1]
        pz = tree.p0[i, 2]
        # parallel axis with first moment: + m(|p|² I - p pᵀ) + 2(p·g) I - p gᵀ - g pᵀ
        pp = px * px + py * py + pz * pz
        pg2 = 2.0 * (px * gx + py * gy + pz * gz)
        C[p, 0] += m
        C[p, 1] += gx + m * px
        C[p, 2] += gy + m * py
        C[p, 3] += gz + m * pz
        C[p, 4] += J00 + m * (pp - px * px) + pg2 - 2.0 * px * gx
        C[p, 5] += J01 - m * px * py - px * gy - gx * py
        C[p, 6] += J11 + m * (pp - py * py) + pg2 - 2.0 * py * gy
        C[p, 7] += J02 - m * px * pz - px * gz - gx * pz
        C[p, 8] += J12 - m * py * pz - py * gz - gy * pz
        C[p, 9] += J22 + m * (pp - pz * pz) + pg2 - 2.0 * pz * gz
    F = np.empty((n, 6))
    for i in range(n):
        ax = tree.axis[i, 0]
        ay = tree.axis[i, 1]
        az = tree.axis[i, 2]
        hx = C[i, 1]
        hy = C[i, 2]
        hz = C[i, 3]
        # F = I^c S: f_lin = axis x h, f_ang = I_o axis
        flx = ay * hz - az * hy
        fly = az * hx - ax * hz
        flz = ax * hy - ay * hx
        fax = C[i, 4] * ax + C[i, 5] * ay + C[i, 7] * az
        fay = C[i, 5] * ax + C[i, 6] * ay + C[i, 8] * az
        faz = C[i, 7] * ax + C[i, 8] * ay + C[i, 9] * az
        M[i, i] = ax * fax + ay * fay + az * faz
        j = i
        while par[j] >= 0:
            p = par[j]
            F[p, 0] = 0.0
            F[p, 1] = 0.0
            F[p, 2] = 0.0
            F[p, 3] = 0.0
            F[p, 4] = 0.0
            F[p, 5] = 0.0
            _force_to_parent(tree, j, W, flx, fly, flz, fax, fay, faz, F, p, _nl(0))
            flx = F[p, 0]
            fly = F[p, 1]
            flz = F[p, 2]
            fax = F[p, 3]
            fay = F[p, 4]
            faz = F[p, 5]
            Mpi = tree.axis[p, 0] * fax + tree.axis[p, 1] * fay + tree.axis[p, 2] * faz
            M[p, i] = Mpi
            M[i, p] = Mpi
            j = p


@njit(cache=True)
def _zero_nonancestors(tree, M):
    """Zero M[i, j] for pairs with no ancestor relation (branched trees)."""
    n = M.shape[0]
    par = tree.parent
    for i in range(n):
        for j in range(i):
            # is j an ancestor of i?
            k = par[i]
            while k > j:
                k = par[k]
            if k != j:
                M[i, j] = 0.0
                M[j, i] = 0.0


@njit(cache=True)
def crba_into(tree, q, out):
    """Joint-space inertia matrix M(q) into ``out`` (n, n) (see :func:`crba`)."""
    n = q.shape[0]
    W = np.empty((n, _NW))
    C = np.empty((n, 10))
    _rotations(tree, q, W)
    _zero_nonancestors(tree, out)
    _crba_core(tree, W, out, C)
    return out


@njit(cache=True)
def crba(tree, q):
    """Joint-space inertia matrix by the composite-rigid-body algorithm.

    Parameters
    ----------
    tree : Tree
    q : (n,) float64
        Positions [rad].

    Returns
    -------
    (n, n) float64
        Full symmetric M(q) [kg m²] (``pinocchio.crba`` with the lower triangle filled).
    """
    n = q.shape[0]
    return crba_into(tree, q, np.zeros((n, n)))


@njit(cache=True)
def cholesky_factor_into(M):
    """In-place Cholesky factor (lower triangle) of a symmetric positive definite matrix."""
    n = M.shape[0]
    for j in range(n):
        d = M[j, j]
        for k in range(j):
            d -= M[j, k] * M[j, k]
        d = np.sqrt(d)
        M[j, j] = d
        inv = 1.0 / d
        for i in range(j + 1, n):
            s = M[i, j]
            for k in range(j):
                s -= M[i, k] * M[j, k]
            M[i, j] = s * inv


@njit(cache=True)
def cholesky_factored_solve_into(L, b, out):
    """Solve L Lᵀ x = b with the factor of :func:`cholesky_factor_into` (``out`` may alias ``b``)."""
    n = b.shape[0]
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * out[k]
        out[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = out[i]
        for k in range(i + 1, n):
            s -= L[k, i] * out[k]
        out[i] = s / L[i, i]
    return out


@njit(cache=True)
def cholesky_solve_into(M, b, out):
    """Solve M x = b for symmetric positive definite M by Cholesky (M is overwritten).

    Parameters
    ----------
    M : (n, n) float64
        SPD matrix; overwritten by its Cholesky factor (lower triangle).
    b : (n,) float64
        Right-hand side.
    out : (n,) float64
        Solution x (may alias ``b``).

    Returns
    -------
    (n,) float64
        ``out``.
    """
    cholesky_factor_into(M)
    return cholesky_factored_solve_into(M, b, out)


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


@njit(cache=True, fastmath=_FM, error_model="numpy")
def _aba_core(tree, q, v, tau, out, A):
    """ABA; A is (n, _NA) scratch. Writes q̈ to out (may not alias q, v, tau)."""
    n = q.shape[0]
    par = tree.parent
    R0 = tree.R0
    g = tree.gravity
    # ---- pass 1: rotations, velocities, velocity-product accelerations, body inertias/biases
    for i in range(n):
        p = par[i]
        ax = tree.axis[i, 0]
        ay = tree.axis[i, 1]
        az = tree.axis[i, 2]
        cq = np.cos(q[i])
        sq = np.sin(q[i])
        tq = 1.0 - cq
        r00 = cq + tq * ax * ax
        r01 = tq * ax * ay - sq * az
        r02 = tq * ax * az + sq * ay
        r10 = tq * ax * ay + sq * az
        r11 = cq + tq * ay * ay
        r12 = tq * ay * az - sq * ax
        r20 = tq * ax * az - sq * ay
        r21 = tq * ay * az + sq * ax
        r22 = cq + tq * az * az
        b0 = R0[i, 0, 0]
        b1 = R0[i, 0, 1]
        b2 = R0[i, 0, 2]
        R00 = b0 * r00 + b1 * r10 + b2 * r20
        R01 = b0 * r01 + b1 * r11 + b2 * r21
        R02 = b0 * r02 + b1 * r12 + b2 * r22
        b0 = R0[i, 1, 0]
        b1 = R0[i, 1, 1]
        b2 = R0[i, 1, 2]
        R10 = b0 * r00 + b1 * r10 + b2 * r20
        R11 = b0 * r01 + b1 * r11 + b2 * r21
        R12 = b0 * r02 + b1 * r12 + b2 * r22
        b0 = R0[i, 2, 0]
        b1 = R0[i, 2, 1]
        b2 = R0[i, 2, 2]
        R20 = b0 * r00 + b1 * r10 + b2 * r20
        R21 = b0 * r01 + b1 * r11 + b2 * r21
        R22 = b0 * r02 + b1 * r12 + b2 * r22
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
            px = tree.p0[i, 0]
            py = tree.p0[i, 1]
            pz = tree.p0[i, 2]
            wpx = A[p, 9]
            wpy = A[p, 10]
            wpz = A[p, 11]
            ux = A[p, 12] + wpy * pz - wpz * py
            uy = A[p, 13] + wpz * px - wpx * pz
            uz = A[p, 14] + wpx * py - wpy * px
            ox = R00 * wpx + R10 * wpy + R20 * wpz
            oy = R01 * wpx + R11 * wpy + R21 * wpz
            oz = R02 * wpx + R12 * wpy + R22 * wpz
            vx = R00 * ux + R10 * uy + R20 * uz
            vy = R01 * ux + R11 * uy + R21 * uz
            vz = R02 * ux + R12 * uy + R22 * uz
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
        m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = _body_inertia(tree, i)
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
        ax = tree.axis[i, 0]
        ay = tree.axis[i, 1]
        az = tree.axis[i, 2]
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
        _force_to_parent(tree, i, A, flx, fly, flz, fax, fay, faz, A, p, _nl(21))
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
        px = tree.p0[i, 0]
        py = tree.p0[i, 1]
        pz = tree.p0[i, 2]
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
            px = tree.p0[i, 0]
            py = tree.p0[i, 1]
            pz = tree.p0[i, 2]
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
        A[i, 59] = alx + tree.axis[i, 0] * qdd
        A[i, 60] = aly + tree.axis[i, 1] * qdd
        A[i, 61] = alz + tree.axis[i, 2] * qdd
    return out


@njit(cache=True)
def aba_into(tree, q, v, tau, out):
    """Forward dynamics by the articulated-body algorithm into ``out`` (see :func:`aba`)."""
    return _aba_core(tree, q, v, tau, out, np.empty((q.shape[0], _NA)))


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
    """Forward dynamics q̈ = M⁻¹(τ − C v − g) into ``out`` (ABA; see :func:`forward_dynamics`)."""
    return _aba_core(tree, q, v, tau, out, np.empty((q.shape[0], _NA)))


@njit(cache=True)
def forward_dynamics_ws(tree, q, v, tau, out, ws):
    """Allocation-free forward dynamics (ABA) for hot loops; ``ws`` from :func:`fd_workspace`.

    ``out`` must not alias ``q``, ``v`` or ``tau``.
    """
    return _aba_core(tree, q, v, tau, out, ws[0])


@njit(cache=True)
def fd_workspace(n):
    """Scratch arrays of :func:`forward_dynamics_ws` for ``n`` joints (a 1-tuple)."""
    return (np.empty((n, _NA)),)


@njit(cache=True)
def forward_dynamics_crba_ws(tree, q, v, tau, out, ws):
    """Forward dynamics by RNEA bias + CRBA + Cholesky; ``ws`` from :func:`fd_crba_workspace`.

    The previous implementation of :func:`forward_dynamics_ws`, kept as an independent check
    and as the benchmark baseline (ABA is about 2x faster for n = 3..7).
    """
    n = q.shape[0]
    W, C, M, b, z = ws
    _rotations(tree, q, W)
    _rnea_core(tree, q, v, z, _nl(1), W, b)
    for i in range(n):
        for j in range(n):
            M[i, j] = 0.0
    _crba_core(tree, W, M, C)
    for i in range(n):
        b[i] = tau[i] - b[i]
    return cholesky_solve_into(M, b, out)


@njit(cache=True)
def fd_crba_workspace(n):
    """Scratch arrays of :func:`forward_dynamics_crba_ws` for ``n`` joints."""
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


@njit(cache=True)
def kinetic_energy(tree, q, v):
    """Kinetic energy T = ½ vᵀ M(q) v [J] (``pinocchio.computeKineticEnergy``).

    Parameters
    ----------
    tree : Tree
    q, v : (n,) float64
        Positions [rad], velocities [rad/s].

    Returns
    -------
    float
    """
    n = q.shape[0]
    W = np.empty((n, _NW))
    _rotations(tree, q, W)
    z = np.zeros(n)
    _rnea_core(tree, q, v, z, _nl(0), W, z.copy())
    T = 0.0
    for i in range(n):
        m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = _body_inertia(tree, i)
        ox = W[i, 9]
        oy = W[i, 10]
        oz = W[i, 11]
        vx = W[i, 12]
        vy = W[i, 13]
        vz = W[i, 14]
        T += m * (vx * vx + vy * vy + vz * vz)
        T += 2.0 * (vx * (oy * hz - oz * hy) + vy * (oz * hx - ox * hz) + vz * (ox * hy - oy * hx))
        T += (ixx * ox * ox + iyy * oy * oy + izz * oz * oz
              + 2.0 * (ixy * ox * oy + ixz * ox * oz + iyz * oy * oz))
    return 0.5 * T


@njit(cache=True)
def potential_energy(tree, q):
    """Gravitational potential energy V(q) = −Σ m_i gᵀ c_i(q) [J], with ∂V/∂q = g(q).

    Parameters
    ----------
    tree : Tree
    q : (n,) float64
        Positions [rad].

    Returns
    -------
    float
        Equals ``pinocchio.computePotentialEnergy``.
    """
    n = q.shape[0]
    W = np.empty((n, _NW))
    _rotations(tree, q, W)
    oR = np.empty((n, 3, 3))
    op = np.empty((n, 3))
    g = tree.gravity
    V = 0.0
    for i in range(n):
        p = tree.parent[i]
        for r in range(3):
            for c in range(3):
                if p < 0:
                    oR[i, r, c] = W[i, 3 * r + c]
                else:
                    oR[i, r, c] = (oR[p, r, 0] * W[i, c] + oR[p, r, 1] * W[i, 3 + c]
                                   + oR[p, r, 2] * W[i, 6 + c])
            if p < 0:
                op[i, r] = tree.p0[i, r]
            else:
                op[i, r] = op[p, r] + (oR[p, r, 0] * tree.p0[i, 0] + oR[p, r, 1] * tree.p0[i, 1]
                                       + oR[p, r, 2] * tree.p0[i, 2])
        m = tree.mass[i]
        for r in range(3):
            cw = op[i, r] + (oR[i, r, 0] * tree.com[i, 0] + oR[i, r, 1] * tree.com[i, 1]
                             + oR[i, r, 2] * tree.com[i, 2])
            V -= m * g[r] * cw
    return V


# ----------------------------------------------------------------------------------------------
# Taylor-mode (jet) Newton–Euler.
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
_FL = 7    # body (then subtree) force
_FA = 8    # body (then subtree) moment about the joint origin
_T0 = 9    # temporaries (joint index 0): _T0, _T0 + 1
_NSLOT = 11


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
def _mv(Rj, r, V, a, i, c, o, K1):
    """V[c, o, k] = Σ_l Rj[r, l] V[a, i, k − l]."""
    for k in range(K1):
        sx = 0.0
        sy = 0.0
        sz = 0.0
        for l in range(k + 1):
            m = k - l
            x0 = V[a, i, m, 0]
            x1 = V[a, i, m, 1]
            x2 = V[a, i, m, 2]
            sx += Rj[r, l, 0, 0] * x0 + Rj[r, l, 0, 1] * x1 + Rj[r, l, 0, 2] * x2
            sy += Rj[r, l, 1, 0] * x0 + Rj[r, l, 1, 1] * x1 + Rj[r, l, 1, 2] * x2
            sz += Rj[r, l, 2, 0] * x0 + Rj[r, l, 2, 1] * x1 + Rj[r, l, 2, 2] * x2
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


@njit(cache=True)
def _rotation_jets(tree, qj, Rj, cs):
    """Rj[i, k] = Taylor coefficients of R0_i Rot(axis_i, q_i(t)); cs (2, K1) scratch.

    Rot(a, q) = cos q (I − a aᵀ) + sin q [a]× + a aᵀ, so each coefficient is a combination of
    three constant matrices with the cos/sin jets (recurrence k c_k = −Σ j q_j s_{k−j},
    k s_k = Σ j q_j c_{k−j}).
    """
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
        ax = tree.axis[i, 0]
        ay = tree.axis[i, 1]
        az = tree.axis[i, 2]
        for r in range(3):
            a0 = tree.R0[i, r, 0]
            a1 = tree.R0[i, r, 1]
            a2 = tree.R0[i, r, 2]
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


@njit(cache=True)
def _jet_forward(tree, qj, wj, vj, aj, sym, grav, Rj, V, cs):
    """Forward pass of the jet Newton–Euler, with the body forces.

    sym = 0: RNEA(q, w, a) with velocity w (vj ignored).
    sym = 1: fused Slotine–Li: velocity sets 1 (w) and 2 (v), symmetrised bilinear terms
    ½[B(w, v) + B(v, w)], which equals the polarisation identity of SPEC §3.5.
    grav = 0 drops gravity.
    """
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
        px = tree.p0[i, 0]
        py = tree.p0[i, 1]
        pz = tree.p0[i, 2]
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
        # ---- body force f = I a + v ×* I v (symmetrised), (m, h, I_o) about the origin
        m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = _body_inertia(tree, i)
        if sym:
            _cx(V, _OM1, i, _VL2, i, _BB, i, 0.5, K1)
            _cx(V, _OM2, i, _VL1, i, _BB, i, 0.5, K1)
        else:
            _cx(V, _OM1, i, _VL1, i, _BB, i, 1.0, K1)
        for k in range(K1):
            bx = V[_BB, i, k, 0]
            by = V[_BB, i, k, 1]
            bz = V[_BB, i, k, 2]
            a0 = V[_ALP, i, k, 0]
            a1 = V[_ALP, i, k, 1]
            a2 = V[_ALP, i, k, 2]
            V[_FL, i, k, 0] = m * bx + a1 * hz - a2 * hy
            V[_FL, i, k, 1] = m * by + a2 * hx - a0 * hz
            V[_FL, i, k, 2] = m * bz + a0 * hy - a1 * hx
            V[_FA, i, k, 0] = (hy * bz - hz * by) + ixx * a0 + ixy * a1 + ixz * a2
            V[_FA, i, k, 1] = (hz * bx - hx * bz) + ixy * a0 + iyy * a1 + iyz * a2
            V[_FA, i, k, 2] = (hx * by - hy * bx) + ixz * a0 + iyz * a1 + izz * a2
        # ω_a × (ω_b × h) and ω_a × (I ω_b): (a, b) = (1, 1), or ½[(1, 2) + (2, 1)]
        nsets = 2 if sym else 1
        scale = 0.5 if sym else 1.0
        for sset in range(nsets):
            if sym:
                sa = _OM1 if sset == 0 else _OM2
                sb = _OM2 if sset == 0 else _OM1
            else:
                sa = _OM1
                sb = _OM1
            for k in range(K1):
                o0 = V[sb, i, k, 0]
                o1 = V[sb, i, k, 1]
                o2 = V[sb, i, k, 2]
                V[T, 0, k, 0] = o1 * hz - o2 * hy
                V[T, 0, k, 1] = o2 * hx - o0 * hz
                V[T, 0, k, 2] = o0 * hy - o1 * hx
                V[T + 1, 0, k, 0] = ixx * o0 + ixy * o1 + ixz * o2
                V[T + 1, 0, k, 1] = ixy * o0 + iyy * o1 + iyz * o2
                V[T + 1, 0, k, 2] = ixz * o0 + iyz * o1 + izz * o2
            _cx(V, sa, i, T, 0, _FL, i, scale, K1)
            _cx(V, sa, i, T + 1, 0, _FA, i, scale, K1)


@njit(cache=True)
def _jet_backward(tree, Rj, V, out):
    """Backward pass: out[k, i] = axis_i · f_ang_i[k]; forces accumulated into parents."""
    n = V.shape[1]
    K1 = V.shape[2]
    par = tree.parent
    T = _T0
    for i in range(n - 1, -1, -1):
        ax = tree.axis[i, 0]
        ay = tree.axis[i, 1]
        az = tree.axis[i, 2]
        for k in range(K1):
            out[k, i] = ax * V[_FA, i, k, 0] + ay * V[_FA, i, k, 1] + az * V[_FA, i, k, 2]
        p = par[i]
        if p >= 0:
            _mv(Rj, i, V, _FL, i, T, 0, K1)
            _mv(Rj, i, V, _FA, i, T + 1, 0, K1)
            px = tree.p0[i, 0]
            py = tree.p0[i, 1]
            pz = tree.p0[i, 2]
            for k in range(K1):
                gx = V[T, 0, k, 0]
                gy = V[T, 0, k, 1]
                gz = V[T, 0, k, 2]
                V[_FL, p, k, 0] += gx
                V[_FL, p, k, 1] += gy
                V[_FL, p, k, 2] += gz
                V[_FA, p, k, 0] += V[T + 1, 0, k, 0] + py * gz - pz * gy
                V[_FA, p, k, 1] += V[T + 1, 0, k, 1] + pz * gx - px * gz
                V[_FA, p, k, 2] += V[T + 1, 0, k, 2] + px * gy - py * gx


@njit(cache=True)
def _jet_work(n, K1):
    """Allocate the jet work arrays: rotation jets, vector-jet slots, cos/sin scratch."""
    return np.empty((n, K1, 3, 3)), np.empty((_NSLOT, n, K1, 3)), np.empty((2, K1))


@njit(cache=True)
def rnea_jet_into(tree, qj, vj, aj, out):
    """Taylor-mode RNEA into ``out`` (K+1, n) (see :func:`rnea_jet`)."""
    K1 = qj.shape[0]
    n = qj.shape[1]
    Rj, V, cs = _jet_work(n, K1)
    _jet_forward(tree, qj, vj, vj, aj, _nl(0), _nl(1), Rj, V, cs)
    _jet_backward(tree, Rj, V, out)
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
    """Taylor-mode Slotine–Li torque into ``out`` (K+1, n) (see :func:`slotine_li_jet`)."""
    K1 = qj.shape[0]
    n = qj.shape[1]
    Rj, V, cs = _jet_work(n, K1)
    _jet_forward(tree, qj, wj, vj, aj, _nl(1), _nl(1), Rj, V, cs)
    _jet_backward(tree, Rj, V, out)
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


@njit(cache=True)
def slotine_li_into(tree, q, w, v, a, out):
    """Slotine–Li torque F = M a + C(q,w) v + g into ``out`` (see :func:`slotine_li`).

    Three plain Newton–Euler passes sharing the rotations (polarisation identity, SPEC §3.5):
    RNEA(q, 0, a) with gravity + ¼[RNEA(q, w+v, 0) − RNEA(q, w−v, 0)] without gravity.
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


@njit(cache=True)
def link_jerk_into(tree, q, dq, ddq, dtau, out):
    """Link jerk q⃛ into ``out`` (see :func:`link_jerk`)."""
    n = q.shape[0]
    qj = np.empty((2, n))
    vj = np.empty((2, n))
    aj = np.empty((2, n))
    for i in range(n):
        qj[0, i] = q[i]
        qj[1, i] = dq[i]
        vj[0, i] = dq[i]
        vj[1, i] = ddq[i]
        aj[0, i] = ddq[i]
        aj[1, i] = 0.0
    tj = np.empty((2, n))
    Rj, V, cs = _jet_work(n, _nl(2))
    _jet_forward(tree, qj, vj, vj, aj, _nl(0), _nl(1), Rj, V, cs)
    _jet_backward(tree, Rj, V, tj)
    W = np.empty((n, _NW))
    C = np.empty((n, 10))
    M = np.zeros((n, n))
    # the rotations at order 0 are Rj[:, 0]
    for i in range(n):
        for r in range(3):
            for c in range(3):
                W[i, 3 * r + c] = Rj[i, 0, r, c]
    _crba_core(tree, W, M, C)
    rhs = np.empty(n)
    for i in range(n):
        rhs[i] = dtau[i] - tj[1, i]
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


# ----------------------------------------------------------------------------------------------
# Regressors
# ----------------------------------------------------------------------------------------------
@njit(cache=True)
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


@njit(cache=True)
def _regressor_assemble(tree, Rj, Phi, S, out):
    """out[k, j, 10 i + c] = Σ_l s_j^(i)[l] · Phi_i[k − l][:, c] for j ∈ ancestors(i) ∪ {i}.

    S is (n, n, K1, 6) scratch: S[i, j] = joint j's motion subspace in frame i (lin, ang).
    """
    n = Phi.shape[0]
    K1 = Phi.shape[1]
    par = tree.parent
    for k in range(out.shape[0]):
        for r in range(out.shape[1]):
            for c in range(out.shape[2]):
                out[k, r, c] = 0.0
    for i in range(n):
        p = par[i]
        px = tree.p0[i, 0]
        py = tree.p0[i, 1]
        pz = tree.p0[i, 2]
        # own axis
        for k in range(K1):
            for c in range(6):
                S[i, i, k, c] = 0.0
        S[i, i, 0, 3] = tree.axis[i, 0]
        S[i, i, 0, 4] = tree.axis[i, 1]
        S[i, i, 0, 5] = tree.axis[i, 2]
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


@njit(cache=True)
def _regressor_jet_into(tree, qj, wj, vj, aj, sym, out):
    K1 = qj.shape[0]
    n = qj.shape[1]
    Rj, V, cs = _jet_work(n, K1)
    _jet_forward(tree, qj, wj, vj, aj, sym, _nl(1), Rj, V, cs)
    Phi = np.zeros((n, K1, 6, 10))
    _body_regressors(V, sym, Phi)
    S = np.empty((n, n, K1, 6))
    _regressor_assemble(tree, Rj, Phi, S, out)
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
    """Taylor coefficients of Y_q along jets into ``out`` (K+1, n, 10n)."""
    return _regressor_jet_into(tree, qj, wj, vj, aj, _nl(1), out)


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
