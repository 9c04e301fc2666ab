r"""Dense Cholesky factor and solves for the small SPD systems of the kernels (M q̈ = b).

Allocation-free, in place; n is the number of joints (≤ ~10), so plain loops beat LAPACK calls
from numba.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ...compiler.kernels import kernel


@kernel
def cholesky_factor_into(M):
    """In-place Cholesky factor (lower triangle) of a symmetric positive definite matrix.

    Parameters
    ----------
    M : (n, n) float64
        Symmetric positive definite; its lower triangle is overwritten with the factor L.
    """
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


@njit(cache=True, inline="always")  # returns out: inlined into kernels
def cholesky_factored_solve_into(L, b, out):
    """Solve L Lᵀ x = b with the factor of :func:`cholesky_factor_into` (``out`` may alias ``b``).

    Parameters
    ----------
    L : (n, n) float64
        The factor from :func:`cholesky_factor_into` (lower triangle).
    b : (n,) float64
        Right-hand side.
    out : (n,) float64
        Receives x (may be ``b``).
    """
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
