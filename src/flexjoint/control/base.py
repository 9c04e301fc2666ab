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
from ..robot.friction import lugre_psi, lugre_z_step_exact
from . import gains as G

__all__ = [
    "Controller",
    "resolve_cascaded_gains",
    "default_cascaded_gains",
    "resonance_cascaded_gains",
    "PANDA_POLE_PATTERN",
    "as_measurement_buffer",
    "Packed",
    "unpack_tree",
]

#: Legacy fixed normalised pole pattern (poles = ω_r · pattern). No longer used by
#: :func:`default_cascaded_gains` (it violates condition (25) on panda joints 1, 5, 6, 7); kept
#: for reference and backward compatibility of the public name.
PANDA_POLE_PATTERN = (-0.01, -0.1, -0.3, -1.6 + 0.32j, -1.6 - 0.32j)
#: Λ and K_q of the default design (as Table II).
DEFAULT_LAM = 10.0
DEFAULT_KQ = 5.0
#: Family of normalised single-joint pole patterns searched by :func:`default_cascaded_gains`:
#: poles = ω_r · (−b·INTEGRATOR_RATIO, −b, −c·b, −d(1 ± DEFAULT_FAST_PAIR_IMAG j)),
#: ω_r = √(K(1/J + 1/m)). ``b`` is the normalised dominant (bandwidth) pole, tried fastest
#: first; miro3's Table II design has dominant poles ≈ 0.13–0.38 ω_r and integrator poles
#: ≈ 0.02–0.04 of its dominant pole, fast poles ≈ 0.9–1.7 ω_r.
DEFAULT_BANDWIDTHS = (0.4, 0.35, 0.3, 0.25, 0.2, 0.15, 0.1, 0.05)
DEFAULT_MID_RATIOS = (2.0, 3.0, 4.0, 6.0)
DEFAULT_FAST_PAIRS = (1.0, 1.25, 1.6, 2.0, 2.5, 3.2, 4.0)
DEFAULT_FAST_PAIR_IMAG = 0.2
DEFAULT_INTEGRATOR_RATIO = 0.05
#: Required safety factor of condition (25): k_q ≥ DEFAULT_C25_FACTOR · rhs.
DEFAULT_C25_FACTOR = 1.25


def _default_pattern(b: float, c: float, d: float) -> np.ndarray:
    """Normalised pole pattern of the default family (see :data:`DEFAULT_BANDWIDTHS`)."""
    w = DEFAULT_FAST_PAIR_IMAG
    return np.array([-DEFAULT_INTEGRATOR_RATIO * b, -b, -c * b,
                     -d * (1 + w * 1j), -d * (1 - w * 1j)], complex)


def _design_default_joint(J: float, K: float, m: float):
    """Default pole-placement design of one joint (rule in :func:`default_cascaded_gains`).

    Returns ``(JointPoleDesign, (b, c, d), ratio, meets_margin)``; ``ratio`` = k_q / rhs(25).
    Raises :class:`gains.GainDesignError` if no pattern of the family gives positive gains.
    """
    wr = float(np.sqrt(K * (1.0 / J + 1.0 / m)))
    best = None  # fallback: feasible design with the largest (25) ratio
    for b in DEFAULT_BANDWIDTHS:
        for d in DEFAULT_FAST_PAIRS:
            for c in DEFAULT_MID_RATIOS:
                try:
                    des = G.place_joint_poles(J, K, m, wr * _default_pattern(b, c, d),
                                              lam=DEFAULT_LAM, kq=DEFAULT_KQ)
                except G.GainDesignError:
                    continue
                ratio = float(G.condition25(G.CascadedGains.from_joints([des]), [K]).ratio[0])
                if ratio >= DEFAULT_C25_FACTOR:
                    return des, (b, c, d), ratio, True
                if best is None or ratio > best[2]:
                    best = (des, (b, c, d), ratio, False)
    if best is None:
        raise G.GainDesignError(
            f"default gain design: no pole pattern of the default family gives positive gains "
            f"(J={J:g}, K={K:g}, m={m:g}, w_r={wr:.4g} rad/s); give a [gains] table")
    return best


# ---------------------------------------------------------------------------------------------
# gains
# ---------------------------------------------------------------------------------------------
def default_cascaded_gains(model) -> tuple[G.CascadedGains, str]:
    """Cascaded gains of a robot when the user gives none, and how they were obtained.

    Rule: the robot file's ``[gains]`` table if present (miro3: the paper's Table II, k_T and
    k_S de-normalised by K). Otherwise the sampled-data-aware design
    :func:`flexjoint.control.robust_gains.cached_robust_gains` (``gains="robust"``: the
    resonance design below, derated per joint until the sampled loop with the paper's filters,
    noise and up to 3 samples of delay meets a margin) if it is feasible — panda: yes, at
    0 samples with C2's law (its C3 forms fail on joint 7 at every derating level) — computed
    once per process (≈ 6 s for panda). If infeasible, :func:`resonance_cascaded_gains`:
    per joint i, pole placement
    (:func:`gains.place_joint_poles`) at ``m = M_ii(q_home)``, Λ = 10 1/s, K_q = 5 Nm s/rad,
    with poles ``ω_r · (−0.05 b, −b, −c b, −d(1 ± 0.2j))``, ω_r = √(K(1/J+1/m)) the joint
    resonance, searched deterministically over ``b`` in :data:`DEFAULT_BANDWIDTHS` (descending:
    fastest dominant pole first), then ``d`` in :data:`DEFAULT_FAST_PAIRS` (ascending: fast pair
    closest to the resonance first), then ``c`` in :data:`DEFAULT_MID_RATIOS` (ascending). The
    first pattern giving all five designed gains > 0 *and* condition (25) with the safety factor
    ``k_q ≥ 1.25 · rhs`` is taken. If no pattern meets that, the feasible pattern with the
    largest ratio k_q / rhs is taken and the source text says so (and whether (25) then holds
    at all). The full linearised loop at q_home is checked afterwards; the source text states
    the result and the slowest pole.

    Returns
    -------
    (CascadedGains, str)
        The gains and a one-line description of the rule and its outcome (for ``describe()``).
    """
    if model.default_gains is not None:
        return resolve_cascaded_gains(model, dict(model.default_gains)), (
            f"{model.name} robot file [gains] table")
    from .robust_gains import cached_robust_gains

    try:
        r = cached_robust_gains(model)
    except G.GainDesignError:
        r = None
    if r is not None and r.feasible:
        return r.gains, "default for robots without a [gains] table: " + r.text
    g, text = resonance_cascaded_gains(model)
    return g, text + ("; the robust (sampled-data) design is infeasible for this robot" if r is not None else "")


def resonance_cascaded_gains(model) -> tuple[G.CascadedGains, str]:
    """The resonance-scaled pole-pattern design (rule in :func:`default_cascaded_gains`).

    Used by :func:`default_cascaded_gains` when the robust design is infeasible, and as the base
    design of :mod:`flexjoint.control.robust_gains`.
    """
    M = model.M(model.q_home)
    md = np.diag(M)
    K, J = np.asarray(model.K, float), np.asarray(model.J, float)
    designs, notes, fallback = [], [], []
    for i in range(model.n):
        try:
            des, (b, c, d), ratio, ok = _design_default_joint(J[i], K[i], md[i])
        except G.GainDesignError as exc:
            raise G.GainDesignError(f"joint {i + 1}: {exc}") from None
        designs.append(des)
        notes.append(f"joint {i + 1}: b={b:g}, c={c:g}, d={d:g}, k_q/rhs(25)={ratio:.3g}")
        if not ok:
            fallback.append(
                f"joint {i + 1} (best ratio {ratio:.3g}: (25) "
                f"{'holds without the 1.25 margin' if ratio > 1 else 'FAILS'})")
    g = G.CascadedGains.from_joints(designs)
    poles = G.closed_loop_poles(M, J, K, g)
    stable = bool(np.all(poles.real < 0))
    text = (
        "pole placement per joint at m = M_ii(q_home), lam = "
        f"{DEFAULT_LAM:g}, k_q = {DEFAULT_KQ:g}: poles = w_r*(-0.05b, -b, -cb, -d(1+-0.2j)), "
        "w_r = sqrt(K(1/J+1/m)); first (b desc in "
        f"{list(DEFAULT_BANDWIDTHS)}, then d asc in {list(DEFAULT_FAST_PAIRS)}, then c asc in "
        f"{list(DEFAULT_MID_RATIOS)}) with all gains > 0 and k_q >= 1.25*rhs(25); "
        + "; ".join(notes) + "; "
        + (f"margin not met, best-ratio fallback on {', '.join(fallback)}; " if fallback
           else "(25) holds with the 1.25 margin on every joint; ")
        + f"full linearised loop at q_home {'stable' if stable else 'UNSTABLE'}, slowest pole "
        f"{poles[0].real:.4g}{poles[0].imag:+.4g}j rad/s")
    return g, text


def gains_source_of(model, gains: Any) -> str:
    """``describe()["gains_source"]`` of user-given ``gains``: ``"user"``, or the design's text
    for a named design (``"robust"``)."""
    if isinstance(gains, str) and gains == "robust":
        from .robust_gains import cached_robust_gains

        return "gains='robust': " + cached_robust_gains(model).text
    return "user"


def resolve_cascaded_gains(model, gains: Any) -> G.CascadedGains:
    """Turn ``gains`` into :class:`gains.CascadedGains` for ``model`` (validating n).

    Parameters
    ----------
    model : RobotModel
    gains : CascadedGains, mapping or "robust"
        ``"robust"``: :func:`flexjoint.control.robust_gains.cached_robust_gains` (sampled-data-aware
        design, largest feasible delay up to 3 samples). A mapping holds either absolute ``k_I, k_P, k_D, k_T, k_S, k_q, lam`` or the robot-file
        form with ``kT_over_k`` / ``kS_over_k`` (or ``k_T_over_k`` / ``k_S_over_k``) instead of
        ``k_T`` / ``k_S``.

    Raises
    ------
    ValueError
        Naming the missing, unknown or wrong field.
    """
    if isinstance(gains, str):
        if gains != "robust":
            raise ValueError(f"gains: unknown gain design {gains!r}; expected 'robust', a mapping or None")
        from .robust_gains import cached_robust_gains

        g = cached_robust_gains(model).gains
    elif isinstance(gains, G.CascadedGains):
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


#: exact step of ż = u − Ψz over T with u, Ψ held (one implementation: the friction module's)
zstep = _zstep = lugre_z_step_exact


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
        dp = getattr(self, "_dp", None)
        if dp is not None:
            dp[2] = 0.0  # delay predictor (control/delay.py): forget the command history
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

    #: numba kernel ``(t, meas, ref, u, state)`` of the compiled loop (set by subclasses)
    _compiled_kernel = None
    #: cacheable compiled loop with that kernel (set by subclasses)
    _compiled_runner = None

    def compiled(self):
        """The step as a :class:`flexjoint.sim.loop.CompiledStep` for the fully compiled loop.

        The compiled kernel calls the very kernel :meth:`step` calls, on the same buffers, so a
        run gives identical results in both loops.
        """
        from ..sim.loop import CompiledStep

        if self._compiled_kernel is None:
            raise NotImplementedError(f"{type(self).__name__} has no compiled kernel")
        I = self._I
        names = [""] * I.shape[0]
        scalars = []
        for name, v in self.internals.items():
            for r in range(I.shape[0]):
                if np.shares_memory(v, I[r]):
                    if v.ndim == 0:
                        scalars.append((name, r))
                    else:
                        names[r] = name
                    break
            else:
                raise RuntimeError(f"internal {name!r} is not a row of the internals buffer")
        return CompiledStep(type(self)._compiled_kernel, (self._pk.buf, self._pk.ints, self._u), I,
                            tuple(names), tuple(scalars), type(self)._compiled_runner)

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


# ---------------------------------------------------------------------------------------------
# fused Taylor-mode Newton–Euler for the controllers' hot path
# ---------------------------------------------------------------------------------------------
#: max jet order + 1 supported by :func:`fused_jet` work buffers
JET_K1 = 3


def fused_jet_work_size(n: int) -> int:
    """Length of the float64 work buffer of :func:`fused_jet` for n joints."""
    return n * JET_K1 * 9 + 9 * n * JET_K1 * 3 + 4 * JET_K1 * 3 + 2 * JET_K1


@njit(cache=True)
def fused_jet(tree, qj, wj, vj, aj, sym, out, wk):
    """Taylor-mode RNEA / Slotine–Li torque jets in one fused pass (controllers' hot path).

    Same mathematics and conventions as :func:`flexjoint.robot.rbd.rnea_jet` (``sym=False``:
    RNEA(q, w, a), ``vj`` ignored) and :func:`rbd.slotine_li_jet` (``sym=True``: M a + C(q,w) v
    + g with the symmetrised bilinear velocity terms), written as flat loops over a
    caller-owned work buffer ``wk`` (:func:`fused_jet_work_size`), with no allocation and no
    helper calls. Why: rbd's jet kernels cost ~5 µs of fixed overhead per call on the target
    machine (they allocate and pass ~12 views per call), 2 calls per cascaded step; this
    local stand-in is checked against rbd to 1e-12 in the tests and should be dropped once
    rbd's kernels are as fast. Jet order ≤ JET_K1 − 1 = 2.
    """
    K1 = qj.shape[0]
    n = qj.shape[1]
    o = 0
    R = wk[o:o + n * K1 * 9].reshape((n, K1, 3, 3))
    o += n * K1 * 9
    V = wk[o:o + 9 * n * K1 * 3].reshape((9, n, K1, 3))  # om1 vl1 om2 vl2 al ac b f nn
    o += 9 * n * K1 * 3
    Tm = wk[o:o + 4 * K1 * 3].reshape((4, K1, 3))
    o += 4 * K1 * 3
    cs = wk[o:o + 2 * K1].reshape((2, K1))
    par = tree.parent
    g = tree.gravity
    # rotation jets R_i(t) = R0_i Rot(a_i, q_i(t)) = cos·R0(I − aaᵀ) + sin·R0[a]× + R0 a aᵀ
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
                R[i, k, r, 0] = c * A0 + s * B0
                R[i, k, r, 1] = c * A1 + s * B1
                R[i, k, r, 2] = c * A2 + s * B2
            R[i, 0, r, 0] += u * ax
            R[i, 0, r, 1] += u * ay
            R[i, 0, r, 2] += u * az
    nsets = 2 if sym else 1
    for i in range(n):
        p = par[i]
        ax = tree.axis[i, 0]
        ay = tree.axis[i, 1]
        az = tree.axis[i, 2]
        px = tree.p0[i, 0]
        py = tree.p0[i, 1]
        pz = tree.p0[i, 2]
        if p < 0:
            for v in range(6):
                for k in range(K1):
                    V[v, i, k, 0] = 0.0
                    V[v, i, k, 1] = 0.0
                    V[v, i, k, 2] = 0.0
            for k in range(K1):
                for c in range(3):
                    V[5, i, k, c] = -(R[i, k, 0, c] * g[0] + R[i, k, 1, c] * g[1] + R[i, k, 2, c] * g[2])
        else:
            # velocities: om_i = Rᵀ om_p, vl_i = Rᵀ (vl_p + om_p × p0); accelerations likewise
            for sset in range(nsets + 1):
                if sset < nsets:
                    io = 2 * sset      # om index
                    il = 2 * sset + 1  # vl index
                    for k in range(K1):
                        Tm[0, k, 0] = V[il, p, k, 0] + V[io, p, k, 1] * pz - V[io, p, k, 2] * py
                        Tm[0, k, 1] = V[il, p, k, 1] + V[io, p, k, 2] * px - V[io, p, k, 0] * pz
                        Tm[0, k, 2] = V[il, p, k, 2] + V[io, p, k, 0] * py - V[io, p, k, 1] * px
                        for c in range(3):
                            Tm[1, k, c] = V[io, p, k, c]
                else:
                    io = 4  # al
                    il = 5  # ac
                    for k in range(K1):
                        Tm[0, k, 0] = V[5, p, k, 0] + V[4, p, k, 1] * pz - V[4, p, k, 2] * py
                        Tm[0, k, 1] = V[5, p, k, 1] + V[4, p, k, 2] * px - V[4, p, k, 0] * pz
                        Tm[0, k, 2] = V[5, p, k, 2] + V[4, p, k, 0] * py - V[4, p, k, 1] * px
                        for c in range(3):
                            Tm[1, k, c] = V[4, p, k, c]
                for k in range(K1):
                    for c in range(3):
                        sl = 0.0
                        so = 0.0
                        for l in range(k + 1):
                            m_ = k - l
                            sl += (R[i, l, 0, c] * Tm[0, m_, 0] + R[i, l, 1, c] * Tm[0, m_, 1]
                                   + R[i, l, 2, c] * Tm[0, m_, 2])
                            so += (R[i, l, 0, c] * Tm[1, m_, 0] + R[i, l, 1, c] * Tm[1, m_, 1]
                                   + R[i, l, 2, c] * Tm[1, m_, 2])
                        V[il, i, k, c] = sl
                        V[io, i, k, c] = so
            if not sym:
                for v in (2, 3):
                    for k in range(K1):
                        for c in range(3):
                            V[v, i, k, c] = 0.0
        # bilinear acceleration terms: al += (om_p' × a) ⊛ rate, ac += (vl' × a) ⊛ rate
        for k in range(K1):
            s0 = 0.0
            s1 = 0.0
            s2 = 0.0
            t0 = 0.0
            t1 = 0.0
            t2 = 0.0
            for l in range(k + 1):
                m_ = k - l
                if sym:
                    c1 = 0.5 * vj[m_, i]
                    c2 = 0.5 * wj[m_, i]
                    s0 += (V[0, i, l, 1] * az - V[0, i, l, 2] * ay) * c1 + (V[2, i, l, 1] * az - V[2, i, l, 2] * ay) * c2
                    s1 += (V[0, i, l, 2] * ax - V[0, i, l, 0] * az) * c1 + (V[2, i, l, 2] * ax - V[2, i, l, 0] * az) * c2
                    s2 += (V[0, i, l, 0] * ay - V[0, i, l, 1] * ax) * c1 + (V[2, i, l, 0] * ay - V[2, i, l, 1] * ax) * c2
                    t0 += (V[1, i, l, 1] * az - V[1, i, l, 2] * ay) * c1 + (V[3, i, l, 1] * az - V[3, i, l, 2] * ay) * c2
                    t1 += (V[1, i, l, 2] * ax - V[1, i, l, 0] * az) * c1 + (V[3, i, l, 2] * ax - V[3, i, l, 0] * az) * c2
                    t2 += (V[1, i, l, 0] * ay - V[1, i, l, 1] * ax) * c1 + (V[3, i, l, 0] * ay - V[3, i, l, 1] * ax) * c2
                else:
                    c1 = wj[m_, i]
                    s0 += (V[0, i, l, 1] * az - V[0, i, l, 2] * ay) * c1
                    s1 += (V[0, i, l, 2] * ax - V[0, i, l, 0] * az) * c1
                    s2 += (V[0, i, l, 0] * ay - V[0, i, l, 1] * ax) * c1
                    t0 += (V[1, i, l, 1] * az - V[1, i, l, 2] * ay) * c1
                    t1 += (V[1, i, l, 2] * ax - V[1, i, l, 0] * az) * c1
                    t2 += (V[1, i, l, 0] * ay - V[1, i, l, 1] * ax) * c1
            V[4, i, k, 0] += s0 + ax * aj[k, i]
            V[4, i, k, 1] += s1 + ay * aj[k, i]
            V[4, i, k, 2] += s2 + az * aj[k, i]
            V[5, i, k, 0] += t0
            V[5, i, k, 1] += t1
            V[5, i, k, 2] += t2
        for k in range(K1):
            V[0, i, k, 0] += ax * wj[k, i]
            V[0, i, k, 1] += ay * wj[k, i]
            V[0, i, k, 2] += az * wj[k, i]
            if sym:
                V[2, i, k, 0] += ax * vj[k, i]
                V[2, i, k, 1] += ay * vj[k, i]
                V[2, i, k, 2] += az * vj[k, i]
        # body inertia about the joint origin
        m = tree.mass[i]
        cx = tree.com[i, 0]
        cy = tree.com[i, 1]
        cz = tree.com[i, 2]
        hx = m * cx
        hy = m * cy
        hz = m * cz
        c2 = cx * cx + cy * cy + cz * cz
        ixx = tree.Ic[i, 0, 0] + m * (c2 - cx * cx)
        iyy = tree.Ic[i, 1, 1] + m * (c2 - cy * cy)
        izz = tree.Ic[i, 2, 2] + m * (c2 - cz * cz)
        ixy = tree.Ic[i, 0, 1] - m * cx * cy
        ixz = tree.Ic[i, 0, 2] - m * cx * cz
        iyz = tree.Ic[i, 1, 2] - m * cy * cz
        ob = 2 if sym else 0
        vb = 3 if sym else 1
        sc = 0.5 if sym else 1.0
        for k in range(K1):
            # b = ac + sym(om × vl)
            b0 = V[5, i, k, 0]
            b1 = V[5, i, k, 1]
            b2 = V[5, i, k, 2]
            for l in range(k + 1):
                m_ = k - l
                b0 += sc * (V[0, i, l, 1] * V[vb, i, m_, 2] - V[0, i, l, 2] * V[vb, i, m_, 1])
                b1 += sc * (V[0, i, l, 2] * V[vb, i, m_, 0] - V[0, i, l, 0] * V[vb, i, m_, 2])
                b2 += sc * (V[0, i, l, 0] * V[vb, i, m_, 1] - V[0, i, l, 1] * V[vb, i, m_, 0])
                if sym:
                    b0 += 0.5 * (V[2, i, l, 1] * V[1, i, m_, 2] - V[2, i, l, 2] * V[1, i, m_, 1])
                    b1 += 0.5 * (V[2, i, l, 2] * V[1, i, m_, 0] - V[2, i, l, 0] * V[1, i, m_, 2])
                    b2 += 0.5 * (V[2, i, l, 0] * V[1, i, m_, 1] - V[2, i, l, 1] * V[1, i, m_, 0])
            a0 = V[4, i, k, 0]
            a1 = V[4, i, k, 1]
            a2 = V[4, i, k, 2]
            V[7, i, k, 0] = m * b0 + a1 * hz - a2 * hy
            V[7, i, k, 1] = m * b1 + a2 * hx - a0 * hz
            V[7, i, k, 2] = m * b2 + a0 * hy - a1 * hx
            V[8, i, k, 0] = (hy * b2 - hz * b1) + ixx * a0 + ixy * a1 + ixz * a2
            V[8, i, k, 1] = (hz * b0 - hx * b2) + ixy * a0 + iyy * a1 + iyz * a2
            V[8, i, k, 2] = (hx * b1 - hy * b0) + ixz * a0 + iyz * a1 + izz * a2
        # ω × (ω × h) and ω × I ω, symmetrised: Tm[2] = ob × h, Tm[3] = I ob
        for sset in range(nsets):
            oa = 0 if sset == 0 else 2
            obb = ob if sset == 0 else 0
            for k in range(K1):
                w0 = V[obb, i, k, 0]
                w1 = V[obb, i, k, 1]
                w2 = V[obb, i, k, 2]
                Tm[2, k, 0] = w1 * hz - w2 * hy
                Tm[2, k, 1] = w2 * hx - w0 * hz
                Tm[2, k, 2] = w0 * hy - w1 * hx
                Tm[3, k, 0] = ixx * w0 + ixy * w1 + ixz * w2
                Tm[3, k, 1] = ixy * w0 + iyy * w1 + iyz * w2
                Tm[3, k, 2] = ixz * w0 + iyz * w1 + izz * w2
            for k in range(K1):
                f0 = 0.0
                f1 = 0.0
                f2 = 0.0
                n0 = 0.0
                n1 = 0.0
                n2 = 0.0
                for l in range(k + 1):
                    m_ = k - l
                    x0 = V[oa, i, l, 0]
                    x1 = V[oa, i, l, 1]
                    x2 = V[oa, i, l, 2]
                    f0 += x1 * Tm[2, m_, 2] - x2 * Tm[2, m_, 1]
                    f1 += x2 * Tm[2, m_, 0] - x0 * Tm[2, m_, 2]
                    f2 += x0 * Tm[2, m_, 1] - x1 * Tm[2, m_, 0]
                    n0 += x1 * Tm[3, m_, 2] - x2 * Tm[3, m_, 1]
                    n1 += x2 * Tm[3, m_, 0] - x0 * Tm[3, m_, 2]
                    n2 += x0 * Tm[3, m_, 1] - x1 * Tm[3, m_, 0]
                V[7, i, k, 0] += sc * f0
                V[7, i, k, 1] += sc * f1
                V[7, i, k, 2] += sc * f2
                V[8, i, k, 0] += sc * n0
                V[8, i, k, 1] += sc * n1
                V[8, i, k, 2] += sc * n2
    # backward pass
    for i in range(n - 1, -1, -1):
        ax = tree.axis[i, 0]
        ay = tree.axis[i, 1]
        az = tree.axis[i, 2]
        for k in range(K1):
            out[k, i] = ax * V[8, i, k, 0] + ay * V[8, i, k, 1] + az * V[8, i, k, 2]
        p = par[i]
        if p >= 0:
            px = tree.p0[i, 0]
            py = tree.p0[i, 1]
            pz = tree.p0[i, 2]
            for k in range(K1):
                F0 = 0.0
                F1 = 0.0
                F2 = 0.0
                N0 = 0.0
                N1 = 0.0
                N2 = 0.0
                for l in range(k + 1):
                    m_ = k - l
                    for c in range(3):
                        F0 += R[i, l, 0, c] * V[7, i, m_, c]
                        F1 += R[i, l, 1, c] * V[7, i, m_, c]
                        F2 += R[i, l, 2, c] * V[7, i, m_, c]
                        N0 += R[i, l, 0, c] * V[8, i, m_, c]
                        N1 += R[i, l, 1, c] * V[8, i, m_, c]
                        N2 += R[i, l, 2, c] * V[8, i, m_, c]
                V[7, p, k, 0] += F0
                V[7, p, k, 1] += F1
                V[7, p, k, 2] += F2
                V[8, p, k, 0] += N0 + py * F2 - pz * F1
                V[8, p, k, 1] += N1 + pz * F0 - px * F2
                V[8, p, k, 2] += N2 + px * F1 - py * F0
    return out
