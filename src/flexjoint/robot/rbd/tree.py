r"""The kinematic tree (:class:`Tree`) and its dynamic parameters π.

A :class:`Tree` is a NamedTuple of arrays (numba-friendly): parent indices, joint placements
(Pinocchio convention ``oMi = oMparent · jointPlacement_i · exp(axis_i q_i)``), rotation axes
and the inertial data of each body. Built from a Pinocchio model
(:func:`tree_from_pinocchio`), changed by a point mass (:func:`tree_with_point_mass`), and
converted to and from the 10-per-body parameter vector π in Pinocchio's order
``[m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]`` (inertia about the joint
origin, joint-frame axes) by :func:`tree_params` / :func:`tree_from_params`. Also two kernel
helpers shared by every algorithm: :func:`_body_inertia` (m, h = m c, I_o of one body) and
:func:`_nl` (drops numba's literal typing of constant flags).

Kernels read the tree's fields into locals once, at the top (``axis, p0 = tree.axis, tree.p0``),
and pass arrays, not the tree, to the inlined helpers: numba takes and drops a reference for
every ``tree.<field>`` read, so a read inside a joint loop costs two reference-count calls per
joint (measured: ~10 % of the ABA's time on miro3).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from ...compiler.kernels import kernel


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
            from ..description import joint_kind

            raise ValueError(
                f"joint {i} '{model.names[i]}' is {joint_kind(kind)}; only revolute joints (one angle "
                "each) are supported: load the file with load_robot (continuous joints become unbounded "
                "revolute ones) or lock the joint (robot.locked_joints)")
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


@kernel
def _nl(x):
    """Integer identity that drops numba's literal type.

    Numba compiles one specialisation per literal constant argument; routing constant flags
    through ``x + 0`` makes them plain int64 so each kernel compiles once.
    """
    return x + 0


@njit(cache=True, inline="always")
def parent_velocity(W, p, p0, i):
    """The parent's angular velocity ω_p and its linear velocity moved to joint i's origin,
    u = v_p + ω_p × p0_i, both in the parent's axes: the start of every velocity pass.

    ``W[p, 9:12]`` holds ω_p and ``W[p, 12:15]`` v_p (the parent origin's linear velocity) in the
    work layouts of :mod:`.rnea` and :mod:`.aba`. The loads and products are in the order the
    kernels were written with: an inlined reordering changes how LLVM vectorises and contracts
    them (last-bit differences under ``fastmath={"contract"}``).

    Parameters
    ----------
    W : (n, >= 15) float64
        The work array (one row per joint).
    p : int
        Parent joint.
    p0 : (n, 3) float64
        Joint origins in their parents' frames (``Tree.p0``) [m].
    i : int
        Joint.

    Returns
    -------
    wpx, wpy, wpz, ux, uy, uz : float
        ω_p [rad/s] and u [m/s].
    """
    px = p0[i, 0]
    py = p0[i, 1]
    pz = p0[i, 2]
    wpx = W[p, 9]
    wpy = W[p, 10]
    wpz = W[p, 11]
    ux = W[p, 12] + wpy * pz - wpz * py
    uy = W[p, 13] + wpz * px - wpx * pz
    uz = W[p, 14] + wpx * py - wpy * px
    return wpx, wpy, wpz, ux, uy, uz


@njit(cache=True, inline="always")
def in_child_axes(R00, R01, R02, R10, R11, R12, R20, R21, R22, wx, wy, wz, ux, uy, uz):
    """Rᵀw, Rᵀu: a motion vector (angular w, linear u at the child's origin, parent axes) in the
    child's axes, R the child -> parent rotation (row-major, :func:`joint_rotation`).

    Parameters
    ----------
    R00, R01, R02, R10, R11, R12, R20, R21, R22 : float
        The rotation, row by row.
    wx, wy, wz : float
        Angular part, parent axes.
    ux, uy, uz : float
        Linear part at the child's origin, parent axes (:func:`parent_velocity`).
    """
    return (R00 * wx + R10 * wy + R20 * wz, R01 * wx + R11 * wy + R21 * wz, R02 * wx + R12 * wy + R22 * wz,
            R00 * ux + R10 * uy + R20 * uz, R01 * ux + R11 * uy + R21 * uz, R02 * ux + R12 * uy + R22 * uz)


@njit(cache=True, inline="always")
def joint_rotation(R0, axis, i, qi):
    """R0_i Rot(axis_i, q_i) (Rodrigues' formula): joint frame -> parent frame, row-major 9-tuple.

    Parameters
    ----------
    R0 : (n, 3, 3) float64
        Joint placements' rotations (``Tree.R0``).
    axis : (n, 3) float64
        Unit joint axes (``Tree.axis``).
    i : int
        Joint.
    qi : float
        Its angle [rad].
    """
    ax = axis[i, 0]
    ay = axis[i, 1]
    az = axis[i, 2]
    c = np.cos(qi)
    s = np.sin(qi)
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
    return R00, R01, R02, R10, R11, R12, R20, R21, R22


@njit(cache=True, inline='always')
def _body_inertia(mass, com, Ic, i):
    """(m, h, I_o) of body i from the tree's ``mass, com, Ic``: h = m c, I_o = Ic + m(|c|² I − c cᵀ)
    (6 unique entries)."""
    m = mass[i]
    cx = com[i, 0]
    cy = com[i, 1]
    cz = com[i, 2]
    ixx = Ic[i, 0, 0] + m * (cy * cy + cz * cz)
    iyy = Ic[i, 1, 1] + m * (cx * cx + cz * cz)
    izz = Ic[i, 2, 2] + m * (cx * cx + cy * cy)
    ixy = Ic[i, 0, 1] - m * cx * cy
    ixz = Ic[i, 0, 2] - m * cx * cz
    iyz = Ic[i, 1, 2] - m * cy * cz
    return m, m * cx, m * cy, m * cz, ixx, ixy, iyy, ixz, iyz, izz


@njit(cache=True, inline="always")
def unpack_tree(buf, ints):
    """The :class:`Tree` stored in segments 0–6 of a packed buffer (:class:`flexjoint.compiler.packed.Packed`;
    views, no copy).

    Parameters
    ----------
    buf : (N,) float64
        The packed buffer.
    ints : (M,) int64
        Its index array.
    """
    n = ints[0]
    b = 1 + n
    o0 = ints[b]
    o1 = ints[b + 1]
    o2 = ints[b + 2]
    o3 = ints[b + 3]
    o4 = ints[b + 4]
    o5 = ints[b + 5]
    o6 = ints[b + 6]
    return Tree(ints[1:1 + n], buf[o0:o0 + 9 * n].reshape((n, 3, 3)), buf[o1:o1 + 3 * n].reshape((n, 3)),
                buf[o2:o2 + 3 * n].reshape((n, 3)), buf[o3:o3 + n], buf[o4:o4 + 3 * n].reshape((n, 3)),
                buf[o5:o5 + 9 * n].reshape((n, 3, 3)), buf[o6:o6 + 3])
