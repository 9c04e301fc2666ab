r"""Kinetic energy ½ vᵀ M(q) v and gravitational potential energy of the tree."""

from __future__ import annotations

import numpy as np
from numba import njit

from .rnea import _NW, _rnea_core, _rotations
from .tree import _body_inertia, _nl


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
    mass, com, Ic = tree.mass, tree.com, tree.Ic
    n = q.shape[0]
    W = np.empty((n, _NW))
    _rotations(tree, q, W)
    z = np.zeros(n)
    _rnea_core(tree, q, v, z, _nl(0), W, z.copy())
    T = 0.0
    for i in range(n):
        m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = _body_inertia(mass, com, Ic, i)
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
    parent, p0, mass, com = tree.parent, tree.p0, tree.mass, tree.com
    n = q.shape[0]
    W = np.empty((n, _NW))
    _rotations(tree, q, W)
    oR = np.empty((n, 3, 3))
    op = np.empty((n, 3))
    g = tree.gravity
    V = 0.0
    for i in range(n):
        p = parent[i]
        for r in range(3):
            for c in range(3):
                if p < 0:
                    oR[i, r, c] = W[i, 3 * r + c]
                else:
                    oR[i, r, c] = (oR[p, r, 0] * W[i, c] + oR[p, r, 1] * W[i, 3 + c]
                                   + oR[p, r, 2] * W[i, 6 + c])
            if p < 0:
                op[i, r] = p0[i, r]
            else:
                op[i, r] = op[p, r] + (oR[p, r, 0] * p0[i, 0] + oR[p, r, 1] * p0[i, 1]
                                       + oR[p, r, 2] * p0[i, 2])
        m = mass[i]
        for r in range(3):
            cw = op[i, r] + (oR[i, r, 0] * com[i, 0] + oR[i, r, 1] * com[i, 1]
                             + oR[i, r, 2] * com[i, 2])
            V -= m * g[r] * cw
    return V
