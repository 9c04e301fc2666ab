r"""Controller protocol, shared numba kernels and gain resolution for the three controllers.

Protocol (docs/DESIGN.md; Drake-like discrete-time semantics)
------------------------------------------------------------
A controller is built from the *nominal* :class:`~flexjoint.robot.model.RobotModel` (what the
controller knows) and gains. It runs at a fixed period ``T = 1/rate_hz``:

* ``reset(t0, measurement)`` — restore the initial state (integrators 0, friction observer 0,
  estimates at their initial values) and clear the internals. Deterministic: after ``reset``
  the same inputs give bit-identical outputs.
* ``step(t, measurement, reference) -> u`` — one sample: ``measurement`` has ``theta, tau,
  dtheta, dtau`` (n,) (see :class:`flexjoint.sim.Measurement`; nothing of it is kept),
  ``reference`` is ``(5, n)`` (row k = k-th derivative of q_d). Returns a fresh ``(n,)`` array of
  motor torques [Nm]. The state is advanced by one period ``T`` (``t`` is only recorded).
* ``internals`` — dict of ``(n,)`` (or 0-d) arrays, updated *in place* by ``step`` (the simulator
  keeps references to them and copies them every sample): e.g. ``theta_d, tau_d, e_theta, e_q,
  s_theta, s_q, tau_f_hat, phi``.
* ``state`` — dict of named *views* of the state arrays (integrators, observers, estimates).
  Writing into them changes the controller (used by tests); ``reset`` restores them.
* ``describe()`` — JSON-able dict: name, gains, options, active projections, notes.

Every step runs as ONE numba ``@njit(cache=True)`` kernel over preallocated arrays; the Python
``step`` only forwards buffers. The rigid-body parts call :mod:`flexjoint.robot.rbd` (Taylor-mode
jets for exact time derivatives, SPEC §3.6).

Symbols (SPEC §1–§5): ``theta`` motor angle [rad], ``tau`` joint torque [Nm], ``q = theta −
K⁻¹tau`` link angle, ``z_hat`` LuGre observer state [rad], ``Psi = σ₀|θ̇|/h_z`` [1/s] (8),
``tau_f_hat`` friction compensation [Nm] (5)/(37), ``phi = ∫ s_θ dt`` [rad s] (17).
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np
from numba import njit

from ..robot import rbd
from ..robot.friction import lugre_psi
from . import gains as G

__all__ = [
    "Controller",
    "resolve_cascaded_gains",
    "default_cascaded_gains",
    "PANDA_POLE_PATTERN",
    "as_measurement_buffer",
    "Packed",
    "unpack_tree",
]

#: Normalised single-joint pole pattern used for robots whose file has no ``[gains]`` table:
#: poles = ω_r · pattern with ω_r = √(K(1/J + 1/m)) the joint resonance (m = M_ii(q_home)).
#: Found by a small grid search on the 7-joint panda for positive gains and a stable full loop.
PANDA_POLE_PATTERN = (-0.01, -0.1, -0.3, -1.6 + 0.32j, -1.6 - 0.32j)
#: Λ and K_q of that design (as Table II).
DEFAULT_LAM = 10.0
DEFAULT_KQ = 5.0


# ---------------------------------------------------------------------------------------------
# gains
# ---------------------------------------------------------------------------------------------
def default_cascaded_gains(model) -> tuple[G.CascadedGains, str]:
    """Cascaded gains of a robot when the user gives none, and how they were obtained.

    Rule: the robot file's ``[gains]`` table if present (miro3: the paper's Table II, k_T and
    k_S de-normalised by K); otherwise pole placement (:func:`gains.place_poles`) per joint at
    ``m = M_ii(q_home)``, poles ``ω_r · PANDA_POLE_PATTERN`` (ω_r the joint resonance
    √(K(1/J+1/m))), Λ = 10 1/s, K_q = 5 Nm s/rad.

    Returns
    -------
    (CascadedGains, str)
        The gains and a one-line description of the rule (for ``describe()``).
    """
    if model.default_gains is not None:
        return resolve_cascaded_gains(model, dict(model.default_gains)), (
            f"{model.name} robot file [gains] table")
    M = model.M(model.q_home)
    md = np.diag(M)
    K, J = np.asarray(model.K), np.asarray(model.J)
    pat = np.asarray(PANDA_POLE_PATTERN, complex)
    poles = [pat * np.sqrt(K[i] * (1.0 / J[i] + 1.0 / md[i])) for i in range(model.n)]
    g = G.place_poles(J, K, md, poles, lam=DEFAULT_LAM, kq=DEFAULT_KQ)
    return g, (
        "pole placement per joint at m = M_ii(q_home): poles = w_r * "
        f"{[str(p) for p in PANDA_POLE_PATTERN]}, w_r = sqrt(K(1/J+1/m)), lam = {DEFAULT_LAM}, "
        f"k_q = {DEFAULT_KQ}")


def resolve_cascaded_gains(model, gains: Any) -> G.CascadedGains:
    """Turn ``gains`` into :class:`gains.CascadedGains` for ``model`` (validating n).

    Parameters
    ----------
    model : RobotModel
    gains : CascadedGains or mapping
        A mapping holds either absolute ``k_I, k_P, k_D, k_T, k_S, k_q, lam`` or the robot-file
        form with ``kT_over_k`` / ``kS_over_k`` (or ``k_T_over_k`` / ``k_S_over_k``) instead of
        ``k_T`` / ``k_S``.

    Raises
    ------
    ValueError
        Naming the missing, unknown or wrong field.
    """
    if isinstance(gains, G.CascadedGains):
        g = gains
    elif isinstance(gains, Mapping):
        d = {k: np.asarray(v, float) for k, v in gains.items()}
        K = np.asarray(model.K, float)
        for norm, ab in (("kT_over_k", "k_T"), ("kS_over_k", "k_S"), ("k_T_over_k", "k_T"),
                         ("k_S_over_k", "k_S")):
            if norm in d:
                if ab in d:
                    raise ValueError(f"gains: give either {ab} or {norm}, not both")
                d[ab] = d.pop(norm) * K
        missing = [f for f in G.GAIN_FIELDS if f not in d]
        extra = [k for k in d if k not in G.GAIN_FIELDS]
        if missing or extra:
            raise ValueError(
                f"gains: missing fields {missing}, unknown fields {extra}; expected "
                f"{list(G.GAIN_FIELDS)} (k_T/k_S absolute, or kT_over_k/kS_over_k)")
        try:
            g = G.CascadedGains(**{f: np.broadcast_to(d[f], (model.n,)).copy() if d[f].ndim == 0
                                   else d[f] for f in G.GAIN_FIELDS})
        except ValueError as e:
            raise ValueError(f"gains: {e}") from None
    else:
        raise ValueError(
            f"gains must be a CascadedGains, a mapping of gain arrays or None, got "
            f"{type(gains).__name__}")
    if g.n != model.n:
        raise ValueError(f"gains have n = {g.n} joints, robot {model.name!r} has {model.n}")
    return g


# ---------------------------------------------------------------------------------------------
# shared kernels
# ---------------------------------------------------------------------------------------------
@njit(cache=True, inline="always")
def saturate_phi(phi, eps, mode):
    """S(φ) of (17): mode 0 → φ; 1 (paper) → φ if |φ| ≤ ε else 0; 2 (smooth) → ε tanh(φ/ε)."""
    if mode == 0:
        return phi
    if mode == 1:
        return phi if abs(phi) <= eps else 0.0
    return eps * np.tanh(phi / eps)


@njit(cache=True)
def lugre_compensation(fp, z, dtheta, tau, T, c, out_tau_f, out_psi):
    """Friction compensation (5) with the observer ż = θ̇ − Ψẑ, exact exponential update.

    For each joint: Ψ from the identified parameters ``fp`` (7, n) at the measured θ̇ and τ;
    ``τ̂_f = σ₀ ẑ + σ₁(θ̇ − Ψẑ) + f_v θ̇`` with ẑ evaluated at ``t_k + c T`` by the exact step
    with θ̇, Ψ held (``c = 0``: the observer state of the sample; ``c = ½``: the mean over the
    hold interval [t_k, t_k+1); ``c = 1``: the updated state, the controllers' default); then
    ẑ ← ẑ(t_k + T). Writes τ̂_f and Ψ per joint.
    """
    n = z.shape[0]
    for i in range(n):
        psi = lugre_psi(fp, i, dtheta[i], tau[i])
        zh = _zstep(z[i], dtheta[i], psi, c * T) if c > 0.0 else z[i]
        out_tau_f[i] = fp[3, i] * zh + fp[4, i] * (dtheta[i] - psi * zh) + fp[2, i] * dtheta[i]
        out_psi[i] = psi
        z[i] = _zstep(z[i], dtheta[i], psi, T)


@njit(cache=True, inline="always")
def _zstep(z, u, psi, T):
    """Exact step of ż = u − Ψz over T with u, Ψ held (unconditionally stable)."""
    x = psi * T
    if x < 1e-8:
        return z * (1.0 - x) + u * T * (1.0 - 0.5 * x)
    e = np.exp(-x)
    return e * z + (1.0 - e) * u / psi


zstep = _zstep


# ---------------------------------------------------------------------------------------------
# base class
# ---------------------------------------------------------------------------------------------
def as_measurement_buffer(measurement, n: int) -> np.ndarray:
    """The (4, n) ``[theta, tau, dtheta, dtau]`` buffer of a measurement (no copy if possible)."""
    buf = getattr(measurement, "buf", None)
    if buf is not None and buf.shape == (4, n) and buf.dtype == np.float64:
        return buf
    b = np.empty((4, n))
    b[0] = measurement.theta
    b[1] = measurement.tau
    b[2] = measurement.dtheta
    b[3] = measurement.dtau
    return b


def _check_choice(name: str, value, choices):
    if value not in choices:
        raise ValueError(f"option {name} must be one of {list(choices)}, got {value!r}")
    return value


def _check_scalar(name: str, value, lo=None, hi=None, *, lo_open=False, allow_inf=False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"option {name} must be a number, got {value!r}") from None
    if np.isnan(v) or (np.isinf(v) and not allow_inf):
        raise ValueError(f"option {name} must be finite, got {value!r}")
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise ValueError(f"option {name} must be {'>' if lo_open else '>='} {lo}, got {v}")
    if hi is not None and v > hi:
        raise ValueError(f"option {name} must be <= {hi}, got {v}")
    return v


class Controller:
    """Base class of the flexjoint controllers (see the module docstring for the protocol).

    Subclasses set ``name``, allocate their arrays in ``__init__`` and implement ``_kernel_step``
    (the call of their numba kernel) and ``_reset_state``.

    Parameters
    ----------
    model : RobotModel
        Nominal robot (what the controller knows).
    rate_hz : float
        Control rate [Hz]; the period T = 1/rate_hz is the integration step of every internal
        state.
    """

    name = "controller"
    #: names of the constructor options (checked by :func:`make_controller`)
    OPTIONS: tuple[str, ...] = ("rate_hz",)

    def __init__(self, model, rate_hz: float = 3000.0):
        self.model = model
        self.n = int(model.n)
        self.rate_hz = _check_scalar("rate_hz", rate_hz, 0.0, lo_open=True)
        self.T = 1.0 / self.rate_hz
        self.tree = model.tree
        self.fp = np.ascontiguousarray(model.friction.packed())
        self._rshape = (5, self.n)
        self.internals: dict[str, np.ndarray] = {}
        self.t = None

    # -- protocol ----------------------------------------------------------------------------
    def reset(self, t0: float = 0.0, measurement=None) -> None:
        """Restore the initial state; ``measurement`` (optional) is checked for its shape only."""
        if measurement is not None:
            as_measurement_buffer(measurement, self.n)
        self._reset_state()
        for v in self.internals.values():
            v[...] = 0.0
        self.t = float(t0)

    def step(self, t: float, measurement, reference) -> np.ndarray:
        """One control sample; returns the motor torque u (n,) [Nm] (a new array)."""
        r = reference
        if r.shape != self._rshape or r.dtype != np.float64:
            r = np.asarray(r, dtype=float)
            if r.shape != self._rshape:
                raise ValueError(f"reference must have shape (5, {self.n}) (q_d..q_d''''), got {r.shape}")
        self.t = t
        self._kernel_step(as_measurement_buffer(measurement, self.n), r)
        return self._u.copy()

    @property
    def state(self) -> dict[str, np.ndarray]:
        """Named views of the controller state (integrators, observers, estimates)."""
        return dict(self._state_views)

    def describe(self) -> dict:
        """JSON-able description: name, gains, options, notes."""
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name!r} on {self.model.name!r}, {self.rate_hz:g} Hz>"

    # -- helpers -----------------------------------------------------------------------------
    def _make_internals(self, names, I):
        """Internals are the row views of the (≥ len(names), n) buffer ``I`` (kept as ``_I``)."""
        self._I = I
        self.internals = {nm: I[k] for k, nm in enumerate(names)}


# ---------------------------------------------------------------------------------------------
# packed storage: one float64 buffer + one int64 index array per controller
# ---------------------------------------------------------------------------------------------
#: Tree fields stored (as float64) at the start of every packed buffer, segments 0..6.
TREE_FIELDS = ("R0", "p0", "axis", "mass", "com", "Ic", "gravity")
N_TREE_SEGMENTS = len(TREE_FIELDS)


class Packed:
    """All arrays of a controller in ONE contiguous float64 buffer (+ one int64 index array).

    Why: numba's dispatcher unboxes every array argument on each call (~0.2–0.3 µs each; the
    8-array ``Tree`` alone costs ~3 µs), which is most of the 15 µs budget of a step. With the
    tree and every parameter/state/work array packed, a step kernel takes 4 arrays
    (``buf, ints, meas, ref``) and rebuilds typed views inside numba at no cost.

    Layout: ``ints = [n, parent (n), offset of segment 0, 1, ...]``; segments 0–6 are the tree
    fields (:data:`TREE_FIELDS`), then the controller's segments in the order given. ``views``
    maps each segment name to a view of ``buf`` with its natural shape (write into it, never
    rebind it).
    """

    def __init__(self, tree, segments):
        n = int(tree.mass.shape[0])
        shapes = [(f, np.shape(getattr(tree, f))) for f in TREE_FIELDS] + list(segments)
        sizes = [int(np.prod(s)) for _, s in shapes]
        offs = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        self.buf = np.zeros(int(offs[-1]))
        self.ints = np.concatenate([[n], np.asarray(tree.parent, np.int64), offs[:-1]]).astype(np.int64)
        self.views = {}
        for (name, shape), o, s in zip(shapes, offs[:-1], sizes):
            self.views[name] = self.buf[o:o + s].reshape(shape)
        for f in TREE_FIELDS:
            self.views[f][...] = getattr(tree, f)
        self.index = {name: k for k, (name, _) in enumerate(shapes)}


@njit(cache=True)
def unpack_tree(buf, ints):
    """The rbd.Tree stored in segments 0–6 of a packed buffer (views, no copy)."""
    n = ints[0]
    b = 1 + n
    o0 = ints[b]
    o1 = ints[b + 1]
    o2 = ints[b + 2]
    o3 = ints[b + 3]
    o4 = ints[b + 4]
    o5 = ints[b + 5]
    o6 = ints[b + 6]
    return rbd.Tree(ints[1:1 + n], buf[o0:o0 + 9 * n].reshape((n, 3, 3)), buf[o1:o1 + 3 * n].reshape((n, 3)),
                    buf[o2:o2 + 3 * n].reshape((n, 3)), buf[o3:o3 + n], buf[o4:o4 + 3 * n].reshape((n, 3)),
                    buf[o5:o5 + 9 * n].reshape((n, 3, 3)), buf[o6:o6 + 3])


@njit(cache=True, inline="always")
def seg2(buf, ints, k, r, c):
    """Segment k of a packed buffer as an (r, c) view."""
    o = ints[1 + ints[0] + k]
    return buf[o:o + r * c].reshape((r, c))


@njit(cache=True, inline="always")
def seg1(buf, ints, k, r):
    """Segment k of a packed buffer as an (r,) view."""
    o = ints[1 + ints[0] + k]
    return buf[o:o + r]


@njit(cache=True, inline="always")
def seg3(buf, ints, k, a, b, c):
    """Segment k of a packed buffer as an (a, b, c) view."""
    o = ints[1 + ints[0] + k]
    return buf[o:o + a * b * c].reshape((a, b, c))
