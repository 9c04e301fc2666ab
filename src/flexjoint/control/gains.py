r"""Gain design and linear analysis for the cascaded controller (Controller 2) and the PID baseline.

Pure numpy/scipy: every function takes plain arrays (``J``, ``K`` of shape ``(n,)``, ``M`` of
shape ``(n, n)``), never a robot model object. Equations are those of ``shared/SPEC.md`` §2, §5,
§6 (paper: Le-Tien & Albu-Schäffer).

Symbols (paper equation numbers)
--------------------------------
==============  =========================================================  ==========
symbol          meaning                                                    unit
==============  =========================================================  ==========
``J``           motor inertia, link-side units, (1)                        kg m²
``K``           joint stiffness, (3)                                       Nm/rad
``m``, ``M``    link inertia (scalar ``M_ii``) / inertia matrix M(q), (2)   kg m²
``k_I``         integral gain on φ = ∫ s_θ dt, (16)-(17)                   Nm/(rad s)
``k_P``         motor position gain, (16)                                  Nm/rad
``k_D``         motor velocity gain, (16)                                  Nm s/rad
``k_T``         torque-error gain, absolute (``k_T = (k_T/k)·k``), (16)    Nm/rad
``k_S``         torque-rate gain, absolute (``k_S = (k_S/k)·k``), (16)     Nm s/rad
``k_q``         link damping of the outer loop, (22)                      Nm s/rad
``lam``         Λ, bandwidth of the sliding variables, (15), (21)          1/s
``A``           A = K_T + K, (20)                                          Nm/rad
==============  =========================================================  ==========

Closed loop used throughout (exact model, exact friction compensation, posture at rest so that
C = 0 and M = M(q₀)), (19) and (24)::

    J ṡ_θ + K_I φ + K_P e_θ + K_D ė_θ + A (e_θ − e_q) + K_S (ė_θ − ė_q) = 0,  φ̇ = s_θ
    K (e_θ − e_q) = M ṡ_q + K_q s_q,   s_θ = ė_θ + Λ e_θ,  s_q = ė_q + Λ e_q

State ordering of :func:`closed_loop_matrix` (documented once, used everywhere here):
``x = [φ, e_θ, ė_θ, e_q, ė_q]`` stacked by *blocks* of n, i.e. ``x[b*n + i]`` is block ``b``
(:data:`STATE_BLOCKS`) of joint ``i``.

Single-joint characteristic polynomial (SPEC §6), verified symbolically
(``det(s I − F)·J m`` with F the 5×5 state matrix of the loop above; sympy, difference ≡ 0)::

    P(s) = [J s²(s+λ) + (k_D+k_S) s² + (k_P+k_T+k+k_I) s + k_I λ]·[m s² + (mλ+k_q) s + k_q λ + k]
           − k s (k_T + k + k_S s)

Derivation: Laplace-transform the two loop equations with zero initial state and
φ = (s+λ)/s · E_θ; multiplying the motor equation by s gives
``a(s) E_θ − s (A + k_S s) E_q = 0`` with ``a(s)`` the first bracket, and the link equation reads
``−k E_θ + b(s) E_q = 0`` with ``b(s)`` the second bracket. ``P = a b − k s (A + k_S s)`` is the
determinant; its leading term is ``J m s⁵`` (deg a = 3, deg b = 2, the coupling term has degree
3), so the SPEC form is exact. It is affine in (k_I, k_P, k_D, k_T, k_S): the columns are
``(s+λ) b``, ``s b``, ``s² b``, ``s (b − k)``, ``s² (b − k)``; the 5×5 system is nonsingular
for k > 0 (s⁰ fixes k_I, s⁴ fixes k_D + k_S, s³ fixes k_P + k_T, then s² fixes k_S and s¹ k_T).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment

__all__ = [
    "GainDesignError",
    "CascadedGains",
    "JointGains",
    "JointPoleDesign",
    "Condition25Result",
    "PIDGains",
    "STATE_BLOCKS",
    "GAIN_FIELDS",
    "table2_gains",
    "characteristic_polynomial",
    "place_joint_poles",
    "place_poles",
    "joint_poles",
    "condition25",
    "closed_loop_matrix",
    "closed_loop_poles",
    "lyapunov_H",
    "lyapunov_W",
    "lyapunov_dissipation",
    "pid_gains",
    "pid_elastic_matrix",
    "gains_report",
]

#: Names of the five state blocks of :func:`closed_loop_matrix`, in order.
STATE_BLOCKS = ("phi", "e_theta", "de_theta", "e_q", "de_q")
#: Field names of :class:`CascadedGains`, in order.
GAIN_FIELDS = ("k_I", "k_P", "k_D", "k_T", "k_S", "k_q", "lam")
_DESIGN_FIELDS = ("k_I", "k_P", "k_D", "k_T", "k_S")

# Table II of the paper (joints 1, 2, 3); k_T and k_S are normalised by k there.
_TABLE2 = {
    "k_I": (1619.0, 1048.4, 1110.7),
    "k_P": (8443.0, 7268.0, 7714.0),
    "k_D": (167.0, 301.0, 330.0),
    "k_T_over_k": (1.590, 2.966, 3.461),
    "k_S_over_k": (0.0068798, 0.0182072, 0.0083539),
    "k_q": (5.0, 5.0, 5.0),
    "lam": (10.0, 10.0, 10.0),
}


class GainDesignError(ValueError):
    """A gain design request that cannot be met (bad poles, non-positive gains, ...)."""


# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------
def _positive_vector(name: str, x: Any, n: int | None = None) -> np.ndarray:
    """Return ``x`` as a float (n,) array, checking finiteness and positivity elementwise."""
    a = np.asarray(x, dtype=float)
    if a.ndim == 0 and n is not None:
        a = np.full(n, float(a))
    if a.ndim != 1:
        raise ValueError(f"{name} must be a 1-D array, got shape {a.shape}")
    if n is not None and a.shape[0] != n:
        raise ValueError(f"{name} must have shape ({n},), got {a.shape}")
    for i, v in enumerate(a):
        if not np.isfinite(v):
            raise ValueError(f"{name}[{i}] must be finite, got {v}")
        if not v > 0:
            raise ValueError(f"{name}[{i}] must be > 0, got {v:g}")
    return a


def _positive_scalar(name: str, x: Any) -> float:
    v = float(x)
    if not np.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v}")
    if not v > 0:
        raise ValueError(f"{name} must be > 0, got {v:g}")
    return v


def _square_matrix(name: str, M: Any, n: int) -> np.ndarray:
    a = np.asarray(M, dtype=float)
    if a.shape != (n, n):
        raise ValueError(f"{name} must have shape ({n}, {n}), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite")
    return a


def _sort_poles(p: np.ndarray) -> np.ndarray:
    """Sort poles slowest first: by real part descending, then imaginary part ascending."""
    p = np.asarray(p, dtype=complex)
    order = np.lexsort((p.imag, -p.real))
    return p[order]


# --------------------------------------------------------------------------------------------
# gain containers
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class CascadedGains:
    """Per-joint gains of the cascaded controller (16)+(22), absolute SI units.

    Parameters
    ----------
    k_I : array_like, shape (n,)
        Integral gain on φ = ∫ s_θ dt [Nm/(rad s)].
    k_P : array_like, shape (n,)
        Motor position gain [Nm/rad].
    k_D : array_like, shape (n,)
        Motor velocity gain [Nm s/rad].
    k_T : array_like, shape (n,)
        Torque-error gain, absolute: ``k_T = (k_T/k)·k`` [Nm/rad] (it multiplies K⁻¹ e_τ).
    k_S : array_like, shape (n,)
        Torque-rate gain, absolute: ``k_S = (k_S/k)·k`` [Nm s/rad].
    k_q : array_like, shape (n,)
        Outer-loop link damping K_q [Nm s/rad].
    lam : array_like, shape (n,)
        Λ [1/s].

    Notes
    -----
    All fields must be finite and > 0 and have the same shape (n,); a 0-d value is broadcast
    to (n,) for convenience. Arrays are stored read-only. Equality compares values.
    """

    k_I: np.ndarray
    k_P: np.ndarray
    k_D: np.ndarray
    k_T: np.ndarray
    k_S: np.ndarray
    k_q: np.ndarray
    lam: np.ndarray

    def __post_init__(self) -> None:
        raw = {f: np.asarray(getattr(self, f), dtype=float) for f in GAIN_FIELDS}
        vec = [a.shape for a in raw.values() if a.ndim >= 1]
        if not vec:
            raise ValueError("CascadedGains: at least one field must be an (n,) array")
        shape = vec[0]
        for f, a in raw.items():
            if a.ndim >= 1 and a.shape != shape:
                raise ValueError(
                    f"CascadedGains: all fields must have the same shape; {f} has shape "
                    f"{a.shape}, the first array field has {shape}"
                )
        n = shape[0] if len(shape) == 1 else None
        if n is None:
            raise ValueError(f"CascadedGains: fields must be 1-D (n,), got shape {shape}")
        if n == 0:
            raise ValueError("CascadedGains: n must be >= 1")
        for f, a in raw.items():
            v = _positive_vector(f, a, n).copy()
            v.setflags(write=False)
            object.__setattr__(self, f, v)

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.k_I.shape[0])

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, CascadedGains):
            return NotImplemented
        return all(np.array_equal(getattr(self, f), getattr(other, f)) for f in GAIN_FIELDS)

    __hash__ = None  # type: ignore[assignment]

    def to_dict(self) -> dict[str, list[float]]:
        """JSON-able dict ``{field: [float, ...]}`` of the absolute gains."""
        return {f: [float(v) for v in getattr(self, f)] for f in GAIN_FIELDS}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "CascadedGains":
        """Inverse of :meth:`to_dict`; unknown or missing keys raise ``ValueError``."""
        missing = [f for f in GAIN_FIELDS if f not in d]
        extra = [k for k in d if k not in GAIN_FIELDS]
        if missing or extra:
            raise ValueError(
                f"CascadedGains.from_dict: missing keys {missing}, unknown keys {extra}; "
                f"expected exactly {list(GAIN_FIELDS)}"
            )
        return cls(**{f: np.asarray(d[f], dtype=float) for f in GAIN_FIELDS})

    def normalised(self, K: Any) -> dict[str, np.ndarray]:
        """Gains in the paper's Table II form.

        Parameters
        ----------
        K : array_like, shape (n,)
            Joint stiffness [Nm/rad].

        Returns
        -------
        dict
            ``k_I, k_P, k_D, k_q, lam`` (absolute) and ``k_T_over_k``, ``k_S_over_k``
            (dimensionless and [s]), each an (n,) array.
        """
        K = _positive_vector("K", K, self.n)
        return {
            "k_I": self.k_I.copy(),
            "k_P": self.k_P.copy(),
            "k_D": self.k_D.copy(),
            "k_T_over_k": self.k_T / K,
            "k_S_over_k": self.k_S / K,
            "k_q": self.k_q.copy(),
            "lam": self.lam.copy(),
        }

    def joint(self, i: int) -> "JointGains":
        """Scalar gains of joint ``i`` (0-based)."""
        return JointGains(**{f: float(getattr(self, f)[i]) for f in GAIN_FIELDS})

    @classmethod
    def from_joints(cls, joints: Sequence["JointGains"]) -> "CascadedGains":
        """Stack per-joint :class:`JointGains` (or :class:`JointPoleDesign`) into arrays."""
        return cls(**{f: np.array([getattr(j, f) for j in joints], float) for f in GAIN_FIELDS})


@dataclass(frozen=True)
class JointGains:
    """Scalar cascaded gains of one joint (same fields and units as :class:`CascadedGains`)."""

    k_I: float
    k_P: float
    k_D: float
    k_T: float
    k_S: float
    k_q: float
    lam: float

    def __post_init__(self) -> None:
        for f in GAIN_FIELDS:
            object.__setattr__(self, f, _positive_scalar(f, getattr(self, f)))


@dataclass(frozen=True)
class JointPoleDesign(JointGains):
    """Result of :func:`place_joint_poles`: the gains plus the requested poles.

    Attributes
    ----------
    poles : tuple of complex
        The five requested closed-loop poles [rad/s], sorted slowest first.
    """

    poles: tuple = field(default=())


def table2_gains(K: Any) -> CascadedGains:
    """The paper's Table II gains (joints 1–3) in absolute SI units.

    Parameters
    ----------
    K : array_like, shape (3,)
        Joint stiffness [Nm/rad], used to de-normalise k_T/k and k_S/k.

    Returns
    -------
    CascadedGains
    """
    K = _positive_vector("K", K, 3)
    t = {k: np.array(v, float) for k, v in _TABLE2.items()}
    return CascadedGains(
        k_I=t["k_I"], k_P=t["k_P"], k_D=t["k_D"],
        k_T=t["k_T_over_k"] * K, k_S=t["k_S_over_k"] * K,
        k_q=t["k_q"], lam=t["lam"],
    )


# --------------------------------------------------------------------------------------------
# single-joint polynomial and pole placement
# --------------------------------------------------------------------------------------------
def _gain_of(g: Any, name: str) -> float:
    if isinstance(g, Mapping):
        return float(g[name])
    return float(getattr(g, name))


def characteristic_polynomial(J: float, K: float, m: float, gains_j: Any) -> np.ndarray:
    """Coefficients of the single-joint characteristic polynomial P(s), highest power first.

    Parameters
    ----------
    J, K, m : float
        Motor inertia [kg m²], stiffness [Nm/rad], link inertia [kg m²].
    gains_j : JointGains or mapping
        Scalar gains ``k_I, k_P, k_D, k_T, k_S, k_q, lam`` (absolute SI).

    Returns
    -------
    ndarray, shape (6,)
        ``[J m, c4, c3, c2, c1, c0]``; roots = closed-loop poles [rad/s].
    """
    kI, kP, kD, kT, kS, kq, lam = (_gain_of(gains_j, f) for f in GAIN_FIELDS)
    k = float(K)
    a = np.array([J, J * lam + kD + kS, kP + kT + k + kI, kI * lam])
    b = np.array([m, m * lam + kq, kq * lam + k])
    return np.polysub(np.polymul(a, b), k * np.array([kS, kT + k, 0.0]))


def _check_poles(poles: Any) -> np.ndarray:
    p = np.atleast_1d(np.asarray(poles, dtype=complex))
    if p.ndim != 1 or p.shape[0] != 5:
        raise GainDesignError(
            f"exactly 5 closed-loop poles are needed for (k_I, k_P, k_D, k_T, k_S), "
            f"got {p.size}"
        )
    if not np.all(np.isfinite(p)):
        raise GainDesignError(f"poles must be finite, got {p}")
    scale = max(1.0, float(np.max(np.abs(p))))
    cost = np.abs(p[:, None] - np.conj(p)[None, :])
    r, c = linear_sum_assignment(cost)
    if cost[r, c].max() > 1e-9 * scale:
        raise GainDesignError(
            f"poles must be closed under complex conjugation (real gains), got {p.tolist()}"
        )
    if np.any(p.real >= 0):
        bad = p[p.real >= 0]
        raise GainDesignError(
            f"poles must lie in the open left half plane, got {bad.tolist()}"
        )
    return p


def place_joint_poles(
    J: float, K: float, m: float, poles: Any, lam: float = 10.0, kq: float = 5.0
) -> JointPoleDesign:
    """Pole placement for one joint: solve for (k_I, k_P, k_D, k_T, k_S) given λ, k_q.

    Matches the s⁰…s⁴ coefficients of P(s) (see the module docstring) with those of
    ``J m Π(s − p_i)``; P is affine in the five gains, so this is one 5×5 linear solve.

    Parameters
    ----------
    J : float
        Motor inertia (link-side units) [kg m²].
    K : float
        Joint stiffness [Nm/rad].
    m : float
        Link inertia at the working point, ``M_ii(q₀)`` [kg m²].
    poles : array_like of complex, shape (5,)
        Desired closed-loop poles [rad/s]: conjugate-closed, Re < 0.
    lam : float, optional
        Λ [1/s] (fixed, not designed). Default 10.
    kq : float, optional
        K_q [Nm s/rad] (fixed, not designed). Default 5.

    Returns
    -------
    JointPoleDesign
        Absolute gains ``k_I, k_P, k_D, k_T, k_S`` plus ``k_q``, ``lam`` and ``poles``.

    Raises
    ------
    GainDesignError
        Not 5 poles, not conjugate-closed, not in the open left half plane, or a solved gain is
        not > 0 (the message names the gain and its value).

    Notes
    -----
    λ and k_q enter the s⁵…s⁰ coefficients too, so not every pole set is reachable with
    positive gains: the sum of the poles is fixed to −(λ + (mλ + k_q)/m + (k_D+k_S)/J) with
    k_D + k_S > 0, and feasible pole sets are tied to the joint resonance √(K(1/J + 1/m)).
    """
    J = _positive_scalar("J", J)
    k = _positive_scalar("K", K)
    m = _positive_scalar("m", m)
    lam = _positive_scalar("lam", lam)
    kq = _positive_scalar("kq", kq)
    p = _check_poles(poles)

    target = J * m * np.real(np.poly(p))  # [Jm, c4, c3, c2, c1, c0]
    b = np.array([m, m * lam + kq, kq * lam + k])
    bk = b - np.array([0.0, 0.0, k])
    # columns (highest first, padded to degree 5): dP/dg for g in (k_I, k_P, k_D, k_T, k_S)
    cols = [
        np.polymul([1.0, lam], b),
        np.polymul([1.0, 0.0], b),
        np.polymul([1.0, 0.0, 0.0], b),
        np.polymul([1.0, 0.0], bk),
        np.polymul([1.0, 0.0, 0.0], bk),
    ]
    # P is affine in the five gains: evaluate it at all-ones and subtract the columns to get
    # P0 (all five designed gains = 0), which JointGains' positivity check would not accept.
    ones = JointGains(1.0, 1.0, 1.0, 1.0, 1.0, kq, lam)
    P1 = characteristic_polynomial(J, k, m, ones)
    Amat = np.zeros((6, 5))
    for j, c in enumerate(cols):
        Amat[6 - len(c):, j] = c
    P0 = P1 - Amat @ np.ones(5)  # P with all five designed gains = 0
    rhs = target - P0
    sol = np.linalg.solve(Amat[1:], rhs[1:])  # s⁴..s⁰ rows; s⁵ = J m holds identically

    resonance = np.sqrt(k * (1.0 / J + 1.0 / m))
    for name, v in zip(_DESIGN_FIELDS, sol):
        if not (np.isfinite(v) and v > 0):
            raise GainDesignError(
                f"pole placement gives {name} = {v:.6g} (must be > 0) for poles "
                f"{_fmt_poles(p)} with J={J:g}, K={k:g}, m={m:g}, lam={lam:g}, kq={kq:g}; "
                f"feasible poles are tied to the joint resonance sqrt(K(1/J+1/m)) = "
                f"{resonance:.4g} rad/s (try poles of comparable magnitude, and a pole sum "
                f"more negative than -(2 lam + kq/m) = {-(2 * lam + kq / m):.4g})"
            )
    return JointPoleDesign(
        *(float(v) for v in sol), kq, lam, poles=tuple(complex(z) for z in _sort_poles(p))
    )


def _fmt_poles(p: np.ndarray) -> str:
    return "[" + ", ".join(f"{z.real:.4g}{z.imag:+.4g}j" for z in p) + "]"


def place_poles(
    J: Any, K: Any, m_diag: Any, poles_per_joint: Sequence[Any], lam: Any = 10.0, kq: Any = 5.0
) -> CascadedGains:
    """Pole placement for every joint (each joint decoupled with its link inertia m_i).

    Parameters
    ----------
    J, K, m_diag : array_like, shape (n,)
        Motor inertias [kg m²], stiffnesses [Nm/rad], link inertias ``diag M(q₀)`` [kg m²].
    poles_per_joint : sequence of n arrays of 5 complex
        Desired poles [rad/s] of each joint.
    lam, kq : float or array_like (n,)
        Λ [1/s] and K_q [Nm s/rad].

    Returns
    -------
    CascadedGains

    Raises
    ------
    GainDesignError
        As :func:`place_joint_poles`, the message prefixed with the joint index.
    """
    J = _positive_vector("J", J)
    n = J.shape[0]
    K = _positive_vector("K", K, n)
    m = _positive_vector("m_diag", m_diag, n)
    lam = _positive_vector("lam", lam, n)
    kq = _positive_vector("kq", kq, n)
    if len(poles_per_joint) != n:
        raise GainDesignError(f"need poles for {n} joints, got {len(poles_per_joint)}")
    designs = []
    for i in range(n):
        try:
            designs.append(place_joint_poles(J[i], K[i], m[i], poles_per_joint[i], lam[i], kq[i]))
        except GainDesignError as exc:
            raise GainDesignError(f"joint {i + 1}: {exc}") from None
    return CascadedGains.from_joints(designs)


def joint_poles(J: float, K: float, m: float, gains_j: Any) -> np.ndarray:
    """The 5 closed-loop poles of one joint (roots of P(s)), sorted slowest first.

    Parameters
    ----------
    J, K, m : float
        Motor inertia [kg m²], stiffness [Nm/rad], link inertia [kg m²].
    gains_j : JointGains, JointPoleDesign or mapping
        Scalar gains (use :meth:`CascadedGains.joint`).

    Returns
    -------
    ndarray of complex, shape (5,)
        Poles [rad/s].
    """
    return _sort_poles(np.roots(characteristic_polynomial(J, K, m, gains_j)))


# --------------------------------------------------------------------------------------------
# stability condition (25) and Lyapunov function
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Condition25Result:
    """Per-joint evaluation of condition (25), K_q > ¼ K A⁻¹ K_S² (Λ K_P⁻¹ + (K_D+K_S)⁻¹).

    Attributes
    ----------
    rhs : ndarray (n,)
        Right-hand side [Nm s/rad].
    k_q : ndarray (n,)
        Left-hand side K_q [Nm s/rad].
    margin : ndarray (n,)
        ``k_q − rhs`` [Nm s/rad]; > 0 where the condition holds.
    ratio : ndarray (n,)
        Safety factor ``k_q / rhs`` (> 1 where it holds; ``inf`` if rhs = 0).
    holds : ndarray of bool (n,)
        ``k_q > rhs``.
    """

    rhs: np.ndarray
    k_q: np.ndarray
    margin: np.ndarray
    ratio: np.ndarray
    holds: np.ndarray

    @property
    def all_hold(self) -> bool:
        """True if (25) holds on every joint (sufficient, not necessary, for stability)."""
        return bool(np.all(self.holds))


def condition25(gains: CascadedGains, K: Any) -> Condition25Result:
    """Evaluate the (dimensionally consistent) stability condition (25) of SPEC §2.

    Parameters
    ----------
    gains : CascadedGains
    K : array_like, shape (n,)
        Joint stiffness [Nm/rad].

    Returns
    -------
    Condition25Result
    """
    K = _positive_vector("K", K, gains.n)
    A = gains.k_T + K
    rhs = 0.25 * K / A * gains.k_S**2 * (gains.lam / gains.k_P + 1.0 / (gains.k_D + gains.k_S))
    with np.errstate(divide="ignore"):
        ratio = np.where(rhs > 0, gains.k_q / np.where(rhs > 0, rhs, 1.0), np.inf)
    return Condition25Result(
        rhs=rhs, k_q=gains.k_q.copy(), margin=gains.k_q - rhs, ratio=ratio,
        holds=gains.k_q > rhs,
    )


def lyapunov_H(gains: CascadedGains, K: Any) -> np.ndarray:
    """The matrix H of Ẇ = −ξᵀHξ − (e_θ−e_q)ᵀKΛ(e_θ−e_q), ξ = [e_θ, ė_θ, e_q, ė_q] (SPEC §2).

    Parameters
    ----------
    gains : CascadedGains
    K : array_like, shape (n,)
        Joint stiffness [Nm/rad].

    Returns
    -------
    ndarray, shape (4n, 4n)
        Symmetric; blocks of n in the order of ξ. H > 0 ⇔ (25) holds on every joint.
    """
    K = _positive_vector("K", K, gains.n)
    n = gains.n
    a = K / (gains.k_T + K)  # K A⁻¹
    lam, kS, kq = gains.lam, gains.k_S, gains.k_q
    D = np.diag
    Z = np.zeros((n, n))
    H14 = D(-0.5 * lam * a * kS)
    H24 = D(-0.5 * a * kS)
    return np.block([
        [D(lam * a * gains.k_P), Z, Z, H14],
        [Z, D(a * (gains.k_D + kS)), Z, H24],
        [Z, Z, D(lam * kq * lam), Z],
        [H14, H24, Z, D(kq)],
    ])


def lyapunov_W(
    gains: CascadedGains,
    J: Any,
    K: Any,
    *,
    e_theta: Any,
    de_theta: Any,
    e_q: Any,
    de_q: Any,
    S: Any,
    M: Any,
    s_theta: Any = None,
    s_q: Any = None,
) -> np.ndarray:
    """Lyapunov function W of SPEC §2 ((26) without its integral term), vectorised over time.

    ``W = ½ s_θᵀKA⁻¹J s_θ + ½(e_θ−e_q)ᵀK(e_θ−e_q) + ½ s_qᵀM s_q
    + ½ e_θᵀKA⁻¹(K_P+ΛK_D+ΛK_S)e_θ + e_qᵀK_qΛe_q + ½ SᵀKA⁻¹K_I S``

    Parameters
    ----------
    gains : CascadedGains
    J, K : array_like, shape (n,)
        Motor inertia [kg m²] and stiffness [Nm/rad].
    e_theta, de_theta, e_q, de_q : array_like, shape (N, n) or (n,)
        Errors [rad] and their rates [rad/s].
    S : array_like, shape (N, n) or (n,)
        Integral state S(φ) [rad s].
    M : array_like, shape (N, n, n) or (n, n)
        Link inertia matrix M(q) per sample [kg m²].
    s_theta, s_q : array_like, optional
        Sliding variables [rad/s]; computed as ``ė + Λ e`` when omitted.

    Returns
    -------
    ndarray, shape (N,) or ()
        W [J].
    """
    K = _positive_vector("K", K, gains.n)
    J = _positive_vector("J", J, gains.n)
    eth = np.asarray(e_theta, float)
    single = eth.ndim == 1
    f = lambda x: np.atleast_2d(np.asarray(x, float))  # noqa: E731
    eth, deth, eq, deq, S = f(eth), f(de_theta), f(e_q), f(de_q), f(S)
    lam = gains.lam
    sth = eth * lam + deth if s_theta is None else f(s_theta)
    sq = eq * lam + deq if s_q is None else f(s_q)
    M = np.asarray(M, float)
    if M.ndim == 2:
        M = np.broadcast_to(M, (eth.shape[0],) + M.shape)
    a = K / (gains.k_T + K)
    d = eth - eq
    W = (
        0.5 * np.sum(a * J * sth**2, axis=-1)
        + 0.5 * np.sum(K * d**2, axis=-1)
        + 0.5 * np.einsum("ti,tij,tj->t", sq, M, sq)
        + 0.5 * np.sum(a * (gains.k_P + lam * gains.k_D + lam * gains.k_S) * eth**2, axis=-1)
        + np.sum(gains.k_q * lam * eq**2, axis=-1)
        + 0.5 * np.sum(a * gains.k_I * S**2, axis=-1)
    )
    return W[0] if single else W


def lyapunov_dissipation(
    gains: CascadedGains, K: Any, *, e_theta: Any, de_theta: Any, e_q: Any, de_q: Any
) -> np.ndarray:
    """−Ẇ predicted by the theory: ξᵀHξ + (e_θ−e_q)ᵀKΛ(e_θ−e_q) (SPEC §2), vectorised.

    Parameters
    ----------
    gains : CascadedGains
    K : array_like, shape (n,)
        Stiffness [Nm/rad].
    e_theta, de_theta, e_q, de_q : array_like, shape (N, n) or (n,)
        Errors [rad] and rates [rad/s].

    Returns
    -------
    ndarray, shape (N,) or ()
        Dissipation rate [W]; ≥ 0 for all states iff (25) holds (and exact identity along the
        nominal closed loop with S(φ) = φ).
    """
    K = _positive_vector("K", K, gains.n)
    eth = np.asarray(e_theta, float)
    single = eth.ndim == 1
    f = lambda x: np.atleast_2d(np.asarray(x, float))  # noqa: E731
    xi = np.concatenate([f(e_theta), f(de_theta), f(e_q), f(de_q)], axis=-1)
    H = lyapunov_H(gains, K)
    d = f(e_theta) - f(e_q)
    out = np.einsum("ti,ij,tj->t", xi, H, xi) + np.sum(K * gains.lam * d**2, axis=-1)
    return out[0] if single else out


# --------------------------------------------------------------------------------------------
# full multi-joint linearised loop
# --------------------------------------------------------------------------------------------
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
# PID baseline (SPEC §5)
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class PIDGains:
    """Gains of the motor-side PID baseline (Controller 1), u = k_P e_θ + k_I ∫e_θ + k_D ė_θ + ….

    Attributes
    ----------
    k_P : ndarray (n,)
        [Nm/rad].
    k_I : ndarray (n,)
        [Nm/(rad s)].
    k_D : ndarray (n,)
        [Nm s/rad].
    rule : str
        Exact description of how the gains were obtained (for the report).
    bandwidth : ndarray (n,)
        ω_b finally used for the PID's dominant double pole [rad/s].
    integrator_pole : ndarray (n,)
        ω_I, magnitude of the PID's integrator pole [rad/s].
    elastic_poles : tuple of ndarray
        Per joint, the 5 poles [rad/s] of the PID on the elastic single-joint model.
    """

    k_P: np.ndarray
    k_I: np.ndarray
    k_D: np.ndarray
    rule: str = ""
    bandwidth: np.ndarray | None = None
    integrator_pole: np.ndarray | None = None
    elastic_poles: tuple = ()

    def __post_init__(self) -> None:
        n = np.asarray(self.k_P).shape[0] if np.asarray(self.k_P).ndim == 1 else None
        for f in ("k_P", "k_I", "k_D"):
            v = _positive_vector(f, getattr(self, f), n).copy()
            v.setflags(write=False)
            object.__setattr__(self, f, v)

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.k_P.shape[0])

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict of gains, rule and design data."""
        d: dict[str, Any] = {f: [float(v) for v in getattr(self, f)] for f in ("k_P", "k_I", "k_D")}
        d["rule"] = self.rule
        if self.bandwidth is not None:
            d["bandwidth"] = [float(v) for v in self.bandwidth]
        if self.integrator_pole is not None:
            d["integrator_pole"] = [float(v) for v in self.integrator_pole]
        d["elastic_poles"] = [[[float(z.real), float(z.imag)] for z in p] for p in self.elastic_poles]
        return d


def pid_elastic_matrix(J: float, K: float, m: float, k_P: float, k_I: float, k_D: float) -> np.ndarray:
    """State matrix of the PID on the motor angle of one elastic joint (linear, at rest).

    States ``[∫e_θ, e_θ, ė_θ, e_q, ė_q]`` (constant set-point, gravity and friction
    compensated): ``J ë_θ = −k_P e_θ − k_I ∫e_θ − k_D ė_θ − K(e_θ − e_q)``,
    ``m ë_q = K(e_θ − e_q)``.

    Parameters
    ----------
    J, K, m : float
        Motor inertia [kg m²], stiffness [Nm/rad], link inertia [kg m²].
    k_P, k_I, k_D : float
        PID gains [Nm/rad], [Nm/(rad s)], [Nm s/rad].

    Returns
    -------
    ndarray, shape (5, 5)
    """
    return np.array([
        [0, 1, 0, 0, 0],
        [0, 0, 1, 0, 0],
        [-k_I / J, -(k_P + K) / J, -k_D / J, K / J, 0],
        [0, 0, 0, 0, 1],
        [0, K / m, 0, -K / m, 0],
    ], dtype=float)


def pid_gains(
    J: Any,
    m: Any,
    K: Any,
    ref_gains: CascadedGains,
    *,
    zeta: float = 1.0,
    reduction: float = 0.8,
    max_reductions: int = 20,
) -> PIDGains:
    """PID baseline gains by a documented, like-for-like pole-placement rule (SPEC §5).

    Rule, per joint i:

    1. Compute the 5 poles of Controller 2 on the single elastic joint (``joint_poles`` with
       ``m_i`` and ``ref_gains``). Its slowest pole is the (real) integrator pole, magnitude
       ω_I; the next slowest pole (or pair) is the dominant one, modulus ω_b (the bandwidth).
    2. Place the three poles of the PID on the *rigid* inertia J + m,
       ``(J+m) s³ + k_D s² + k_P s + k_I = (J+m)(s + ω_I)(s² + 2ζω_b s + ω_b²)``, i.e. the same
       integrator time constant and the same bandwidth as Controller 2, pair damping ζ
       (default 1: critically damped double pole):
       ``k_D = (J+m)(ω_I + 2ζω_b)``, ``k_P = (J+m)(ω_b² + 2ζω_bω_I)``, ``k_I = (J+m)ω_Iω_b²``.
    3. Verify on the elastic single-joint model (motor J, spring K, link m, PID on θ only,
       :func:`pid_elastic_matrix`): if a pole has real part ≥ 0, multiply ω_b by ``reduction``
       and repeat (at most ``max_reductions`` times); every reduction is written into ``rule``.
       (Collocated motor PD with a slow integrator is robust; on miro3 no reduction occurs.)

    Parameters
    ----------
    J, m, K : array_like, shape (n,)
        Motor inertia [kg m²], link inertia at the working point ``M_ii`` [kg m²],
        stiffness [Nm/rad].
    ref_gains : CascadedGains
        Gains of Controller 2 whose bandwidth the PID is given (e.g. Table II).
    zeta : float, optional
        Damping ratio of the PID's dominant pair.
    reduction : float, optional
        Factor applied to ω_b after a failed elastic stability check (0 < reduction < 1).
    max_reductions : int, optional
        Give up (``GainDesignError``) after this many reductions.

    Returns
    -------
    PIDGains
        Gains plus ``rule`` text, bandwidth, integrator pole and elastic poles.
    """
    J = _positive_vector("J", J)
    n = J.shape[0]
    m = _positive_vector("m", m, n)
    K = _positive_vector("K", K, n)
    zeta = _positive_scalar("zeta", zeta)
    if not 0 < reduction < 1:
        raise ValueError(f"reduction must be in (0, 1), got {reduction}")
    if ref_gains.n != n:
        raise ValueError(f"ref_gains has n={ref_gains.n}, expected {n}")
    kP = np.zeros(n); kI = np.zeros(n); kD = np.zeros(n)
    wb_all = np.zeros(n); wI_all = np.zeros(n)
    el_poles = []
    lines = [
        "PID baseline gains (Controller 1), rule: per joint, take Controller 2's single-joint "
        "closed-loop poles (m = M_ii at the working posture, reference gains as given); "
        "w_I = |slowest pole| (its integrator pole), w_b = |next slowest pole| (its dominant "
        "bandwidth). Place the PID's rigid-body poles (inertia J+m, polynomial "
        "(J+m)s^3 + k_D s^2 + k_P s + k_I) at -w_I and at the pair "
        f"s^2 + 2*{zeta:g}*w_b*s + w_b^2, i.e. k_D = (J+m)(w_I+2 zeta w_b), "
        "k_P = (J+m)(w_b^2+2 zeta w_b w_I), k_I = (J+m) w_I w_b^2. Then check the PID on the "
        "elastic single-joint model (motor J, spring K, link m, feedback on theta only); "
        f"if unstable (a pole with real part >= 0), reduce w_b by "
        f"x{reduction:g} and repeat."
    ]
    for i in range(n):
        cp = joint_poles(J[i], K[i], m[i], ref_gains.joint(i))
        wI = float(abs(cp[0]))
        rest = cp[1:]
        wb = float(abs(rest[0]))
        wb0 = wb
        Jt = J[i] + m[i]
        for attempt in range(max_reductions + 1):
            kd = Jt * (wI + 2 * zeta * wb)
            kp = Jt * (wb**2 + 2 * zeta * wb * wI)
            ki = Jt * wI * wb**2
            ep = _sort_poles(np.linalg.eigvals(pid_elastic_matrix(J[i], K[i], m[i], kp, ki, kd)))
            if ep[0].real < 0:
                break
            if attempt == max_reductions:
                raise GainDesignError(
                    f"joint {i + 1}: PID on the elastic joint unstable even at w_b = {wb:.4g} rad/s"
                )
            wb *= reduction
        note = (
            f"joint {i + 1}: Controller 2 poles {_fmt_poles(cp)}; w_I = {wI:.4g}, w_b = {wb0:.4g} "
            f"rad/s"
        )
        if wb != wb0:
            note += f"; elastic check failed, reduced to w_b = {wb:.4g} rad/s"
        else:
            note += "; elastic check passed without reduction"
        note += (
            f"; k_P = {kp:.6g}, k_I = {ki:.6g}, k_D = {kd:.6g}; elastic poles {_fmt_poles(ep)}, "
            f"resonance sqrt(K(1/J+1/m)) = {np.sqrt(K[i] * (1 / J[i] + 1 / m[i])):.4g} rad/s."
        )
        lines.append(note)
        kP[i], kI[i], kD[i], wb_all[i], wI_all[i] = kp, ki, kd, wb, wI
        el_poles.append(ep)
    return PIDGains(
        k_P=kP, k_I=kI, k_D=kD, rule="\n".join(lines), bandwidth=wb_all,
        integrator_pole=wI_all, elastic_poles=tuple(el_poles),
    )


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
