"""Joint friction models: LuGre with load-dependent Coulomb level, and Coulomb + viscous.

Symbols (SPEC.md §1, paper eqs. (5)–(11)), all per joint, link-side units:

=============  =====================================================  ============
symbol         meaning                                                unit
=============  =====================================================  ============
``z``          bristle deflection (internal friction state)           rad
``sigma0``     bristle stiffness σ₀                                   Nm/rad
``sigma1``     bristle damping σ₁                                     Nm s/rad
``f_v``        viscous coefficient                                    Nm s/rad
``f_c``        Coulomb level                                          Nm
``f_l``        load-dependent Coulomb coefficient (h_z = f_c + f_l|τ|)  1
``f_s, v_s``   Stribeck level and velocity (plant only; f_s = f_c off) Nm, rad/s
``psi``        Ψ = σ₀|θ̇|/h_z  (eq. 8)                                1/s
=============  =====================================================  ============

(5)  τ_f = σ₀ z + σ₁ ż + f_v θ̇
(6)  ż = θ̇ − Ψ z,  Ψ = σ₀ |θ̇| / h_z,  h_z = f_c + (f_s − f_c) exp(−(θ̇/v_s)²) + f_l |τ|

The exact update of z over a step T with θ̇ and h_z held (unconditionally stable for the stiff
bristle dynamics) is ``z ← e^{−ΨT} z + (1 − e^{−ΨT}) θ̇/Ψ`` (→ ``z + T θ̇`` as Ψ → 0).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from numba import njit

__all__ = [
    "LuGreParams",
    "lugre_hz",
    "lugre_psi",
    "lugre_zdot",
    "lugre_tau_f",
    "lugre_z_step_exact",
]


def _arr(x, n=None, name="value"):
    a = np.array(x, dtype=float).reshape(-1)
    if n is not None and a.shape != (n,):
        raise ValueError(f"{name} must have {n} entries, got {a.size}")
    return a


@dataclass(frozen=True)
class LuGreParams:
    """LuGre friction parameters, one entry per joint (SI, link side).

    Parameters
    ----------
    f_c, f_l, f_v, sigma0, sigma1 : array_like, shape (n,)
        Coulomb level [Nm], load coefficient [-], viscous [Nm s/rad], bristle stiffness
        [Nm/rad] and damping [Nm s/rad] (paper Table I).
    f_s : array_like, optional
        Stribeck (static) level [Nm]; defaults to ``f_c`` (no Stribeck bump: the paper's model).
    v_s : array_like, optional
        Stribeck velocity [rad/s] (only matters where ``f_s != f_c``). Default 0.02.
    """

    f_c: np.ndarray
    f_l: np.ndarray
    f_v: np.ndarray
    sigma0: np.ndarray
    sigma1: np.ndarray
    f_s: np.ndarray = field(default=None)  # type: ignore[assignment]
    v_s: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self):
        n = np.size(self.f_c)
        for name in ("f_c", "f_l", "f_v", "sigma0", "sigma1"):
            a = _arr(getattr(self, name), n, name)
            if not np.all(np.isfinite(a)) or np.any(a < 0):
                raise ValueError(f"friction {name} must be finite and >= 0, got {a.tolist()}")
            object.__setattr__(self, name, a)
        if np.any(self.f_c <= 0):
            raise ValueError(f"friction f_c must be > 0 (h_z divides by it), got {self.f_c.tolist()}")
        f_s = self.f_c.copy() if self.f_s is None else _arr(self.f_s, n, "f_s")
        v_s = np.full(n, 0.02) if self.v_s is None else _arr(self.v_s, n, "v_s") * np.ones(n)
        if np.any(f_s <= 0) or np.any(v_s <= 0):
            raise ValueError("friction f_s and v_s must be > 0")
        object.__setattr__(self, "f_s", f_s)
        object.__setattr__(self, "v_s", v_s)
        for name in ("f_c", "f_l", "f_v", "sigma0", "sigma1", "f_s", "v_s"):
            getattr(self, name).setflags(write=False)

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.f_c.size

    @property
    def sigma2(self) -> np.ndarray:
        """σ₂ = σ₁ + f_v [Nm s/rad] (eq. 9)."""
        return self.sigma1 + self.f_v

    def scaled(self, *, f_c=1.0, f_l=1.0, f_v=1.0, sigma0=1.0, sigma1=1.0) -> "LuGreParams":
        """Return a copy with each parameter multiplied by the given factor (f_s scales with f_c).

        Parameters
        ----------
        f_c, f_l, f_v, sigma0, sigma1 : float
            Factors of the Coulomb level, load term, viscous friction, bristle stiffness and bristle
            damping (1 = unchanged).
        """
        return replace(
            self,
            f_c=self.f_c * f_c,
            f_l=self.f_l * f_l,
            f_v=self.f_v * f_v,
            sigma0=self.sigma0 * sigma0,
            sigma1=self.sigma1 * sigma1,
            f_s=self.f_s * f_c,
        )

    def packed(self) -> np.ndarray:
        """Parameters as a (7, n) array ``[f_c, f_l, f_v, sigma0, sigma1, f_s, v_s]`` for kernels."""
        return np.ascontiguousarray(
            np.stack([self.f_c, self.f_l, self.f_v, self.sigma0, self.sigma1, self.f_s, self.v_s])
        )

    def to_dict(self) -> dict:
        """JSON-able dict of lists."""
        return {k: getattr(self, k).tolist() for k in ("f_c", "f_l", "f_v", "sigma0", "sigma1", "f_s", "v_s")}


# --- numba kernels (scalar per joint, used by plant and controllers) -------------------------


@njit(cache=True, inline="always")
def lugre_hz(fp, i, dtheta, tau):
    """h_z of joint ``i`` [Nm] from packed params ``fp`` (7, n), velocity [rad/s], torque [Nm].

    Parameters
    ----------
    fp : (7, n) float64
        Packed LuGre parameters of every joint (``LuGreParams.packed``).
    i : int
        Joint index (0-based).
    dtheta : float
        Motor velocity θ̇ [rad/s].
    tau : float
        Joint torque τ [N m] (load term f_l|τ|).
    """
    f_c = fp[0, i]
    f_s = fp[5, i]
    h = f_c + fp[1, i] * abs(tau)
    if f_s != f_c:
        x = dtheta / fp[6, i]
        h += (f_s - f_c) * np.exp(-x * x)
    return h


@njit(cache=True, inline="always")
def lugre_psi(fp, i, dtheta, tau):
    """Ψ of joint ``i`` [1/s] (eq. 8).

    Parameters
    ----------
    fp : (7, n) float64
        Packed LuGre parameters of every joint.
    i : int
        Joint index (0-based).
    dtheta : float
        Motor velocity θ̇ [rad/s].
    tau : float
        Joint torque τ [N m].
    """
    return fp[3, i] * abs(dtheta) / lugre_hz(fp, i, dtheta, tau)


@njit(cache=True, inline="always")
def lugre_zdot(fp, i, z, dtheta, tau):
    """ż of joint ``i`` [rad/s] (eq. 6).

    Parameters
    ----------
    fp : (7, n) float64
        Packed LuGre parameters of every joint.
    i : int
        Joint index (0-based).
    z : float
        Bristle state [rad].
    dtheta : float
        Motor velocity θ̇ [rad/s].
    tau : float
        Joint torque τ [N m].
    """
    return dtheta - lugre_psi(fp, i, dtheta, tau) * z


@njit(cache=True, inline="always")
def lugre_tau_f(fp, i, z, dtheta, tau):
    """Friction torque τ_f of joint ``i`` [Nm] (eq. 5).

    Parameters
    ----------
    fp : (7, n) float64
        Packed LuGre parameters of every joint.
    i : int
        Joint index (0-based).
    z : float
        Bristle state [rad].
    dtheta : float
        Motor velocity θ̇ [rad/s].
    tau : float
        Joint torque τ [N m].
    """
    zd = dtheta - lugre_psi(fp, i, dtheta, tau) * z
    return fp[3, i] * z + fp[4, i] * zd + fp[2, i] * dtheta


@njit(cache=True, inline="always")
def lugre_z_step_exact(z, dtheta, psi, T):
    """Exact step of ż = θ̇ − Ψz over ``T`` with θ̇, Ψ held (unconditionally stable).

    Parameters
    ----------
    z : float
        Bristle state at the start of the step [rad].
    dtheta : float
        Motor velocity θ̇, held over the step [rad/s].
    psi : float
        Ψ, held over the step [1/s].
    T : float
        Step length [s].
    """
    x = psi * T
    if x < 1e-8:
        # series of (1 - e^{-x})/psi = T (1 - x/2 + ...)
        return z * (1.0 - x) + dtheta * T * (1.0 - 0.5 * x)
    e = np.exp(-x)
    return e * z + (1.0 - e) * dtheta / psi
