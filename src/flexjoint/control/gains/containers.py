r"""Gain containers of the cascaded controller (16)+(22): :class:`CascadedGains` (arrays, one
entry a joint), :class:`JointGains` (one joint), the paper's Table II, and the input checks every
gain module uses. Pure numpy; absolute SI units throughout.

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
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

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
            raise ValueError(f"{name}[{i + 1}] (joint {i + 1}) must be finite, got {v}")
        if not v > 0:
            raise ValueError(f"{name}[{i + 1}] (joint {i + 1}) must be > 0, got {v:g}")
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


def _fmt_poles(p: np.ndarray) -> str:
    return "[" + ", ".join(f"{z.real:.4g}{z.imag:+.4g}j" for z in p) + "]"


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
        """Inverse of :meth:`to_dict`; unknown or missing keys raise ``ValueError``.

        Parameters
        ----------
        d : mapping
            As written by :meth:`to_dict`.
        """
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
        """Scalar gains of joint ``i`` (0-based).

        Parameters
        ----------
        i : int
            Joint index (0-based).
        """
        return JointGains(**{f: float(getattr(self, f)[i]) for f in GAIN_FIELDS})

    @classmethod
    def from_joints(cls, joints: Sequence["JointGains"]) -> "CascadedGains":
        """Stack per-joint :class:`JointGains` (or :class:`JointPoleDesign`) into arrays.

        Parameters
        ----------
        joints : sequence of JointGains or JointPoleDesign
            One entry per joint.
        """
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
