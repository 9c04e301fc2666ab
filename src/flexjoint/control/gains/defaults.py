"""The default cascaded gains of a robot, and the resolution of user-given gains.

:func:`default_cascaded_gains` (the robot file's ``[gains]``, else the sampled-data-aware design,
else the resonance-scaled pole pattern of :func:`resonance_cascaded_gains`) and
:func:`resolve_cascaded_gains` (a mapping, :class:`CascadedGains` or ``"robust"``).
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from .condition import condition25
from .containers import GAIN_FIELDS, CascadedGains, GainDesignError
from .design import place_joint_poles
from .linear import closed_loop_poles

__all__ = ["default_cascaded_gains", "default_predictor_samples", "resonance_cascaded_gains", "resolve_cascaded_gains", "gains_source_of",
           "design_default_joint", "PANDA_POLE_PATTERN", "DEFAULT_LAM", "DEFAULT_KQ", "DEFAULT_C25_FACTOR"]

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


def design_default_joint(J: float, K: float, m: float):
    """Default pole-placement design of one joint (rule in :func:`default_cascaded_gains`).

    Returns ``(JointPoleDesign, (b, c, d), ratio, meets_margin)``; ``ratio`` = k_q / rhs(25).
    Raises :class:`GainDesignError` if no pattern of the family gives positive gains.

    Parameters
    ----------
    J, K : float
        Motor inertia [kg m²] and joint stiffness [N m/rad].
    m : float
        Link inertia seen by the joint, ``M_ii(q_home)`` [kg m²].
    """
    wr = float(np.sqrt(K * (1.0 / J + 1.0 / m)))
    best = None  # fallback: feasible design with the largest (25) ratio
    for b in DEFAULT_BANDWIDTHS:
        for d in DEFAULT_FAST_PAIRS:
            for c in DEFAULT_MID_RATIOS:
                try:
                    des = place_joint_poles(J, K, m, wr * _default_pattern(b, c, d),
                                              lam=DEFAULT_LAM, kq=DEFAULT_KQ)
                except GainDesignError:
                    continue
                ratio = float(condition25(CascadedGains.from_joints([des]), [K]).ratio[0])
                if ratio >= DEFAULT_C25_FACTOR:
                    return des, (b, c, d), ratio, True
                if best is None or ratio > best[2]:
                    best = (des, (b, c, d), ratio, False)
    if best is None:
        raise GainDesignError(
            f"default gain design: no pole pattern of the default family gives positive gains "
            f"(J={J:g}, K={K:g}, m={m:g}, w_r={wr:.4g} rad/s); give a [gains] table")
    return best


def default_cascaded_gains(model) -> tuple[CascadedGains, str]:
    """Cascaded gains of a robot when the user gives none, and how they were obtained.

    Rule: the robot file's ``[gains]`` table if present (miro3: the paper's Table II, k_T and
    k_S de-normalised by K). Otherwise the sampled-data-aware design
    :func:`flexjoint.control.robust_gains.cached_robust_gains` (``gains="robust"``: the
    resonance design below, derated per joint until the sampled loop with the paper's filters,
    noise and up to 3 samples of delay meets a margin) if it is feasible — panda: yes, at
    0 samples with C2's law (its C3 forms fail on joint 7 at every derating level) — computed
    once per process (≈ 6 s for panda). If infeasible, :func:`resonance_cascaded_gains`:
    per joint i, pole placement
    (:func:`place_joint_poles`) at ``m = M_ii(q_home)``, Λ = 10 1/s, K_q = 5 Nm s/rad,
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
    :mod:`flexjoint.control.rigid_gains` and the others keep the robust design's levels; a joint
    whose elastic mode lies above the derivative filters gets active damping of that mode there
    (k_S = 2 ζ_m ω_r J with the controller's 3-sample predictor: :func:`default_predictor_samples`);
    runs check the sampled loop of these gains before simulating (:mod:`flexjoint.control.feasibility`).

    Parameters
    ----------
    model : RobotModel
        The nominal robot.

    Returns
    -------
    (CascadedGains, str)
        The gains and a one-line description of the rule and its outcome (for ``describe()``).
    """
    g, text, _ = _default_design(model)
    return g, text


def default_predictor_samples(model) -> int:
    """Horizon [samples] of the motor-side predictor (:mod:`flexjoint.control.delay`) the default
    gains of ``model`` assume: 0, or :data:`flexjoint.control.rigid_gains.MODE_PREDICTOR_SAMPLES`
    when a joint on the rigid-link design has its elastic mode above the derivative filters (that
    joint's k_S damps the mode only with the predictor's phase lead). The cascaded controller runs
    the predictor with this horizon when its gains are the default design's and its options do not
    give ``delay_samples``.

    Parameters
    ----------
    model : RobotModel
        The nominal robot.
    """
    return _default_design(model)[2]


def _default_design(model) -> tuple[CascadedGains, str, int]:
    """``(gains, text, predictor samples)`` of :func:`default_cascaded_gains`."""
    if model.default_gains is not None:
        return resolve_cascaded_gains(model, dict(model.default_gains)), (
            f"{model.name} robot file [gains] table"), 0
    from ..robust_gains import cached_robust_gains

    try:
        r = cached_robust_gains(model)
    except GainDesignError:
        r = None
    if r is not None and r.feasible:
        return r.gains, "default for robots without a [gains] table: " + r.text, 0
    if r is not None:  # infeasible joints: the rigid-link design (control/rigid_gains.py)
        from ..robust_gains import DESIGN_SENSORS
        from ..rigid_gains import with_rigid_fallback

        g, text, _, pred = with_rigid_fallback(model, r, DESIGN_SENSORS, r.options.get("rate_hz", 3000.0))
        return g, "default for robots without a [gains] table: " + text, pred
    g, text = resonance_cascaded_gains(model)
    return g, text + ("; the robust (sampled-data) design is infeasible for this robot" if r is not None else ""), 0


def resonance_cascaded_gains(model) -> tuple[CascadedGains, str]:
    """The resonance-scaled pole-pattern design (rule in :func:`default_cascaded_gains`).

    Used by :func:`default_cascaded_gains` when the robust design is infeasible, and as the base
    design of :mod:`flexjoint.control.robust_gains`.

    Parameters
    ----------
    model : RobotModel
        The nominal robot.
    """
    M = model.M(model.q_home)
    md = np.diag(M)
    K, J = np.asarray(model.K, float), np.asarray(model.J, float)
    designs, notes, fallback = [], [], []
    for i in range(model.n):
        try:
            des, (b, c, d), ratio, ok = design_default_joint(J[i], K[i], md[i])
        except GainDesignError as exc:
            raise GainDesignError(f"joint {i + 1}: {exc}") from None
        designs.append(des)
        notes.append(f"joint {i + 1}: b={b:g}, c={c:g}, d={d:g}, k_q/rhs(25)={ratio:.3g}")
        if not ok:
            fallback.append(
                f"joint {i + 1} (best ratio {ratio:.3g}: (25) "
                f"{'holds without the 1.25 margin' if ratio > 1 else 'FAILS'})")
    g = CascadedGains.from_joints(designs)
    poles = closed_loop_poles(M, J, K, g)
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
    for a named design (``"robust"``).

    Parameters
    ----------
    model : RobotModel
        The nominal robot.
    gains : object
        The gains as given (a name, a mapping or :class:`CascadedGains`).
    """
    if isinstance(gains, str) and gains == "robust":
        from ..robust_gains import cached_robust_gains

        return "gains='robust': " + cached_robust_gains(model).text
    return "user"


def resolve_cascaded_gains(model, gains: Any) -> CascadedGains:
    """Turn ``gains`` into :class:`CascadedGains` for ``model`` (validating n).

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
        from ..robust_gains import cached_robust_gains

        g = cached_robust_gains(model).gains
    elif isinstance(gains, CascadedGains):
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
        missing = [f for f in GAIN_FIELDS if f not in d]
        extra = [k for k in d if k not in GAIN_FIELDS]
        if missing or extra:
            raise ValueError(
                f"gains: missing fields {missing}, unknown fields {extra}; expected "
                f"{list(GAIN_FIELDS)} (k_T/k_S absolute, or kT_over_k/kS_over_k)")
        try:
            g = CascadedGains(**{f: np.broadcast_to(d[f], (model.n,)).copy() if d[f].ndim == 0
                                   else d[f] for f in GAIN_FIELDS})
        except ValueError as e:
            raise ValueError(f"gains: {e}") from None
    else:
        raise ValueError(
            f"gains must be a CascadedGains, a mapping of gain arrays or None, got "
            f"{type(gains).__name__}")
    if g.n != model.n:
        raise ValueError(f"gains have n = {g.n} joints, robot {model.name!r} has {model.n}")
    return g
