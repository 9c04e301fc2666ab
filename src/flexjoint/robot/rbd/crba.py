r"""The joint-space inertia M(q) by the composite-rigid-body algorithm (:func:`crba`), and M(q)
with the bias C(q, v) v + g(q) from one pass of rotations (:func:`mass_bias_ws`).

Same conventions and work-array layout as :mod:`.rnea` (the CRBA reads the rotations of
``W[:, 0:9]`` only).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ...compiler.kernels import kernel
from .rnea import _NW, _force_to_parent, _rnea_core, _rotations
from .tree import _body_inertia, _nl


@kernel
def _crba_core(tree, W, M, C, F):
    """Composite-rigid-body algorithm; W[:, 0:9] holds rotations (only read), C (n, 10) and
    F (n, 6) are scratch."""
    axis, p0, mass, com, Ic = tree.axis, tree.p0, tree.mass, tree.com, tree.Ic
    n = M.shape[0]
    par = tree.parent
    for i in range(n):
        m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = _body_inertia(mass, com, Ic, i)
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
        px = p0[i, 0]
        py = p0[i, 1]
        pz = p0[i, 2]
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
    for i in range(n):
        ax = axis[i, 0]
        ay = axis[i, 1]
        az = axis[i, 2]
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
            _force_to_parent(p0, j, W, flx, fly, flz, fax, fay, faz, F, p, _nl(0))
            flx = F[p, 0]
            fly = F[p, 1]
            flz = F[p, 2]
            fax = F[p, 3]
            fay = F[p, 4]
            faz = F[p, 5]
            Mpi = axis[p, 0] * fax + axis[p, 1] * fay + axis[p, 2] * faz
            M[p, i] = Mpi
            M[i, p] = Mpi
            j = p


@kernel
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


def mass_bias_work_size(n: int) -> int:
    """Length of the float64 work buffer of :func:`mass_bias_ws` for n joints.

    Parameters
    ----------
    n : int
        Number of joints.
    """
    return n * (_NW + 10 + 6 + 1)


@kernel
def mass_bias_ws(tree, q, v, M, b, wk):
    """M(q) (CRBA, full symmetric) into ``M`` and the bias C(q, v) v + g(q) into ``b``, from one
    pass of rotations; ``wk`` float64 work of at least :func:`mass_bias_work_size` entries. The
    same numbers as :func:`crba_into` and :func:`bias_into` (the CRBA only reads the rotations),
    with nothing allocated.

    Parameters
    ----------
    tree : Tree
        The robot's kinematic tree (``RobotModel.tree``).
    q : (n,) float64
        Joint positions [rad].
    v : (n,) float64
        Joint velocities [rad/s].
    M : (n, n) float64
        Receives M(q) [kg m²].
    b : (n,) float64
        Receives C(q, v) v + g(q) [N m].
    wk : (>= mass_bias_work_size(n),) float64
        Work buffer.
    """
    n = q.shape[0]
    o = n * _NW
    W = wk[0:o].reshape((n, _NW))
    C = wk[o:o + 10 * n].reshape((n, 10))
    o += 10 * n
    F = wk[o:o + 6 * n].reshape((n, 6))
    o += 6 * n
    z = wk[o:o + n]
    for i in range(n):
        z[i] = 0.0
    _rotations(tree, q, W)
    _zero_nonancestors(tree, M)
    _crba_core(tree, W, M, C, F)
    _rnea_core(tree, q, v, z, _nl(1), W, b)


@njit(cache=True)
def crba_into(tree, q, out):
    """Joint-space inertia matrix M(q) into ``out`` (n, n) (see :func:`crba`).

    Parameters
    ----------
    tree : Tree
        The robot's kinematic tree (``RobotModel.tree``).
    q : (n,) float64
        Joint positions [rad].
    out : (n, n) float64
        Receives M(q) [kg m²].
    """
    n = q.shape[0]
    W = np.empty((n, _NW))
    C = np.empty((n, 10))
    _rotations(tree, q, W)
    _zero_nonancestors(tree, out)
    _crba_core(tree, W, out, C, np.empty((n, 6)))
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
