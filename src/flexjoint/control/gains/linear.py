r"""The linearised multi-joint closed loop of the cascaded controller at a posture at rest.

Exact model and friction compensation, C = 0 and M = M(q₀), (19) and (24)::

    J ṡ_θ + K_I φ + K_P e_θ + K_D ė_θ + A (e_θ − e_q) + K_S (ė_θ − ė_q) = 0,  φ̇ = s_θ
    K (e_θ − e_q) = M ṡ_q + K_q s_q,   s_θ = ė_θ + Λ e_θ,  s_q = ė_q + Λ e_q

State ordering of :func:`closed_loop_matrix` (used everywhere): ``x = [φ, e_θ, ė_θ, e_q, ė_q]``
stacked by *blocks* of n, i.e. ``x[b*n + i]`` is block ``b`` (:data:`STATE_BLOCKS`) of joint
``i``. :func:`gains_report` summarises a gain set (poles, joint participation, condition (25)).
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from .condition import condition25
from .containers import GAIN_FIELDS, CascadedGains, _positive_vector, _sort_poles, _square_matrix
from .design import joint_poles

def closed_loop_matrix(M: Any, J: Any, K: Any, gains: CascadedGains) -> np.ndarray:
    """State matrix F of the linearised full closed loop (16)+(22) at a posture at rest.

    Assumes the exact model and friction compensation, C = 0 (at rest) and M = M(q₀) (the
    variation of M multiplies ṡ_q and is second order). ``ẋ = F x`` with
    ``x = [φ, e_θ, ė_θ, e_q, ė_q]`` in blocks of n (see :data:`STATE_BLOCKS`).

    Parameters
    ----------
    M : array_like, shape (n, n)
        Link inertia matrix M(q₀) [kg m²] (full, symmetric positive definite).
    J, K : array_like, shape (n,)
        Motor inertia [kg m²] and stiffness [Nm/rad].
    gains : CascadedGains

    Returns
    -------
    ndarray, shape (5n, 5n)
        [1/s] (mixed units per block).
    """
    n = gains.n
    J = _positive_vector("J", J, n)
    K = _positive_vector("K", K, n)
    M = _square_matrix("M", M, n)
    Minv = np.linalg.inv(M)
    g = gains
    A = g.k_T + K
    I = np.eye(n)
    Z = np.zeros((n, n))
    D = np.diag
    Ji = D(1.0 / J)
    return np.block([
        # φ̇ = s_θ = ė_θ + Λ e_θ
        [Z, D(g.lam), I, Z, Z],
        [Z, Z, I, Z, Z],
        # ë_θ = −Λ ė_θ − J⁻¹[K_I φ + K_P e_θ + K_D ė_θ + A(e_θ−e_q) + K_S(ė_θ−ė_q)]
        [-Ji @ D(g.k_I), -Ji @ D(g.k_P + A), -D(g.lam) - Ji @ D(g.k_D + g.k_S),
         Ji @ D(A), Ji @ D(g.k_S)],
        [Z, Z, Z, Z, I],
        # ë_q = −Λ ė_q + M⁻¹[K(e_θ−e_q) − K_q(ė_q + Λ e_q)]
        [Z, Minv @ D(K), Z, -Minv @ D(K + g.k_q * g.lam), -D(g.lam) - Minv @ D(g.k_q)],
    ])


def closed_loop_poles(M: Any, J: Any, K: Any, gains: CascadedGains) -> np.ndarray:
    """The 5n poles of :func:`closed_loop_matrix`, sorted slowest first (real part descending).

    Parameters
    ----------
    M : array_like, shape (n, n)
        Link inertia matrix M(q₀) [kg m²].
    J, K : array_like, shape (n,)
        Motor inertia [kg m²], stiffness [Nm/rad].
    gains : CascadedGains

    Returns
    -------
    ndarray of complex, shape (5n,)
        Poles [rad/s].
    """
    return _sort_poles(np.linalg.eigvals(closed_loop_matrix(M, J, K, gains)))


def _joint_participation(F: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues and (5n, n) joint participation (sums of |w_k v_k| over a joint's states)."""
    lam, V = np.linalg.eig(F)
    W = np.linalg.inv(V)  # rows = left eigenvectors, normalised so that W V = I
    p = np.abs(W.T * V)  # p[k, i] = |w_i[k] v_i[k]|, state k, mode i
    p = p / p.sum(axis=0, keepdims=True)
    joint = p.reshape(5, n, -1).sum(axis=0)  # (n, modes)
    order = np.lexsort((lam.imag, -lam.real))
    return lam[order], joint[:, order].T


# --------------------------------------------------------------------------------------------
# report helper
# --------------------------------------------------------------------------------------------
def gains_report(
    model_J: Any,
    model_K: Any,
    M_home: Any,
    gains: CascadedGains,
    joint_names: Sequence[str] | None = None,
) -> dict[str, Any]:
    """JSON-able summary of a cascaded gain set at a posture (CLI-independent).

    Poles: the 5n poles of the linearised *full* loop (:func:`closed_loop_poles`, with the
    full M) are listed at top level as ``"closed_loop_poles"``; each is also assigned to the
    joint with the largest eigenvector participation (sum over that joint's five states of
    ``|w_k v_k|``, w/v left/right eigenvectors), giving ``joints[i]["poles"]`` together with
    ``"participation"`` (that largest share, 0–1). For coupled joints a joint may therefore get
    more or fewer than 5 poles. ``joints[i]["single_joint_poles"]`` are the 5 roots of P(s)
    with m = M_ii (decoupled design model).

    Parameters
    ----------
    model_J, model_K : array_like, shape (n,)
        Motor inertia [kg m²], stiffness [Nm/rad].
    M_home : array_like, shape (n, n)
        Link inertia matrix at the posture [kg m²].
    gains : CascadedGains
    joint_names : sequence of str, optional
        Defaults to ``joint1 … jointn``.

    Returns
    -------
    dict
        ``{"joints": [{"name", "gains", "condition25_rhs", "condition25_margin",
        "condition25_holds", "poles", "participation", "single_joint_poles"}],
        "closed_loop_poles", "stable", "slowest_pole", "pole_assignment"}``; poles as
        ``[[re, im], ...]`` in rad/s.
    """
    n = gains.n
    J = _positive_vector("J", model_J, n)
    K = _positive_vector("K", model_K, n)
    M = _square_matrix("M_home", M_home, n)
    names = list(joint_names) if joint_names is not None else [f"joint{i + 1}" for i in range(n)]
    if len(names) != n:
        raise ValueError(f"joint_names has {len(names)} entries, expected {n}")
    c25 = condition25(gains, K)
    norm = gains.normalised(K)
    poles, part = _joint_participation(closed_loop_matrix(M, J, K, gains), n)
    owner = np.argmax(part, axis=1)
    pz = lambda z: [float(z.real), float(z.imag)]  # noqa: E731
    joints = []
    for i in range(n):
        sel = np.flatnonzero(owner == i)
        joints.append({
            "name": names[i],
            "gains": {
                **{f: float(getattr(gains, f)[i]) for f in GAIN_FIELDS},
                "k_T_over_k": float(norm["k_T_over_k"][i]),
                "k_S_over_k": float(norm["k_S_over_k"][i]),
            },
            "condition25_rhs": float(c25.rhs[i]),
            "condition25_margin": float(c25.margin[i]),
            "condition25_holds": bool(c25.holds[i]),
            "poles": [pz(poles[j]) for j in sel],
            "participation": [float(part[j, i]) for j in sel],
            "single_joint_poles": [pz(z) for z in joint_poles(J[i], K[i], M[i, i], gains.joint(i))],
        })
    return {
        "joints": joints,
        "closed_loop_poles": [pz(z) for z in poles],
        "stable": bool(np.all(poles.real < 0)),
        "slowest_pole": pz(poles[0]),
        "pole_assignment": "largest eigenvector participation of the full linearised loop",
    }
