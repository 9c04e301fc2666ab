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
#: the one Taylor-mode RNEA / Slotine–Li jet kernel (rbd.jets); controllers import it from here
from ..robot.rbd.jets import JET_K1, fused_jet, fused_jet_work_size  # noqa: F401
from ..robot.friction import lugre_psi, lugre_z_step_exact
from . import gains as G
from .delay import reset_segment
from ..robot.jit import kernel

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
    the result and the slowest pole. When the robust design is infeasible (a joint fails on every
    derating level), those joints get the rigid-link design of
    :mod:`flexjoint.control.rigid_gains` and the others keep the robust design's levels; runs
    check the sampled loop of these gains before simulating (:mod:`flexjoint.control.feasibility`).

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
    if r is not None:  # infeasible joints: the rigid-link design (control/rigid_gains.py)
        from ..sim.scenario import get_scenario
        from .rigid_gains import with_rigid_fallback

        g, text, _ = with_rigid_fallback(model, r, get_scenario("paper").sensors, r.options.get("rate_hz", 3000.0))
        return g, "default for robots without a [gains] table: " + text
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


@kernel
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


@kernel
def runtime_flag(x):
    """``x != 0`` as a plain (non-literal) bool for a constant flag passed to a shared kernel.

    numba compiles a kernel once per *literal* constant argument (``f(..., True)`` and
    ``f(..., False)`` are two compiles of f, each seconds on a cold start); a flag routed
    through this call is a runtime value, so the kernel compiles once for all callers.
    """
    return x != 0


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
        if dp is not None:  # delay predictor: forget the command history
            reset_segment(dp)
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


@njit(cache=True, inline="always")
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


def segment_ids(names) -> range:
    """Segment numbers of a controller's packed segments ``names`` (in the order given to
    :class:`Packed`, after the tree's :data:`N_TREE_SEGMENTS`): module constants such as
    ``S_P, S_X, ... = segment_ids(SEGMENTS)`` that the entry kernels pass to :func:`seg2` & co."""
    return range(N_TREE_SEGMENTS, N_TREE_SEGMENTS + len(names))


@njit(cache=True, inline="always")
def seg_all(buf, ints, k):
    """Segment k of a packed buffer, whole, as a 1-D view (not the last segment)."""
    b = 1 + ints[0] + k
    return buf[ints[b]:ints[b + 1]]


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
