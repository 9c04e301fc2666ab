r"""Sampled-data-aware gain design: pole placement that survives the filters and 0–d samples of delay.

The resonance-scaled pole-pattern design of :func:`flexjoint.control.gains.defaults.default_cascaded_gains`
places the five single-joint poles (:func:`gains.place_joint_poles`) relative to the joint
resonance ω_r = √(K(1/J + 1/m)) and checks condition (25) — both in continuous time with exact
derivatives. A robot measures θ̇ and τ̇ by filtered backward differences (200/100 Hz in
``paper``) and may see a transport delay of a few samples; then the motor-velocity loop
(gain ≈ (k_D + k_S)/J) is what breaks first (Table II on miro3 joint 1 sits at the boundary with
3 samples of delay, panda's resonance-scaled defaults are unstable on joint 7 already without
delay). :func:`robust_gains` adds the check that matters:

Rule (deterministic). Base design per joint: the default resonance-scaled pole placement
(:func:`flexjoint.control.gains.defaults.design_default_joint`: poles ω_r·(−0.05b, −b, −cb, −d(1 ± 0.2j)),
all gains > 0, condition (25) with ``k_q ≥ 1.25·rhs``; Λ = 10 1/s, K_q = 5 Nm s/rad). Each joint
then has a *derating ladder*: level β ∈ :data:`ROBUST_DERATING` (1 → 0.05) multiplies its five
designed gains (k_I, k_P, k_D, k_T, k_S) by β. The right-hand side of (25) scales with β
(∝ k_S²(Λ/k_P + 1/(k_D + k_S))), so every level keeps (25) — and with it the continuous-time
Lyapunov proof — with at least the base factor; the poles then differ from the placed ones (they
are reported). Why derating and not a slower pole pattern: with positive gains the five poles
cannot be placed much below the resonance (a slower fast pair needs k_T < 0 or breaks (25)); a
scan of 720 patterns (5 bandwidths × 9 fast pairs × 4 mid ratios × 4 K_q up to 320; 86 meet (25)
with the 1.25 factor) found none stable with 3 samples on miro3 joint 3 (best ρ = 1.002; C2
law, 0.3 rad/s, other joints on Table II), while the delay instability is a ~100 Hz
motor-side mode set by the torque and velocity feedback (halving k_T alone removes it on
Table II). Starting with every joint at β = 1, the sampled-data loop
(:func:`flexjoint.control.stability.sampled_loop`, plant = nominal model, estimates frozen) is
evaluated for every *check* (controller law × motor velocity × delay; first only at
``delay_max``, then at every delay 0…``delay_max``); every mode that misses the margin is
assigned to the joints with a participation ≥ 0.25 (at least the largest one), and those
joints step one level down. Repeat until every check meets the margin (feasible) or a joint
that must step down is on its last level (infeasible: the result says so and keeps the iterate
with the fewest failing checks).

Margin: every non-neutral discrete pole λ must satisfy ``|λ| ≤ exp(−σ_min T)`` (decay rate
≥ ``min_decay``, default 0.2 1/s) and every oscillatory mode above 5 Hz must have a damping
ratio −Re s/|s| ≥ ``min_damping`` (default 0.05), s = ln(λ)/T. ρ < 1 alone is no margin:
Table II with 3 samples gives ρ = 1.0000008 on joint 1 (a 107 Hz pair on the unit circle; 5 %
more k_D gives 1.0009, 5 % less gives a stable loop).

Checks (defaults): the law ``"C3"`` = the form recommended by the observer study
(``z1_observer="scaled", z1_kappa=1000, friction_injection=0.5``); ``"C2"`` (Controller 2: C3
with adaptation off and ι = 0, friction compensation on) and ``"gains"`` (no friction
compensation) can be added. Motor velocities 0 (rest), 0.3 and 1 rad/s on every joint, delays
0…3 samples, the sensors' filters (default ``SensorConfig()``: paper's 200/100 Hz), posture
``q_home``, 3 kHz. (C2's friction compensation, Φ̂₂θ̇ on a filtered, delayed θ̇, is unstable in
motion with 3 samples of delay on miro3 for every β tried: 1.0014 at best, β = 0.25.)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ..robot.sensing import SensorConfig, lowpass_alpha
from . import gains as G

__all__ = [
    "RobustGainsResult",
    "robust_gains",
    "robust_check",
    "CHECK_LAWS",
    "loop_margins",
    "crossover",
    "cached_robust_gains",
    "noise_torque",
    "NOISE_FRACTION",
]

#: Derating levels beta of the base design's five gains, tried in this order.
ROBUST_DERATING = (1.0, 0.8, 0.65, 0.5, 0.4, 0.32, 0.25, 0.2, 0.16, 0.125, 0.1, 0.08, 0.063, 0.05)
_C25_FACTOR = 1.25
#: Noise rule: the predicted command noise (:func:`noise_torque`) of a joint must stay below this
#: fraction of its torque limit (1/200: three standard deviations stay well under the 5 % burst
#: level of :mod:`flexjoint.sim.health`; the prediction underestimates the simulated high-passed
#: level ≈ 1.7× on panda's wrist, which the factor covers).
NOISE_FRACTION = 1.0 / 300.0
_PARTICIPATION = 0.25
#: Modes above this frequency [Hz] must meet the damping margin (slow real modes only the decay).
_OSC_HZ = 5.0

#: Controller laws the design is checked with: options of ``AdaptiveController`` (adaptation off),
#: without the delay predictor (C3's default ``delay_samples = 2`` only adds margin, and C1/C2 have
#: none by default): the gains are robust for a controller that does not know the delay.
CHECK_LAWS = {
    "gains": {"friction_injection": 0.0, "friction_compensation": False, "delay_samples": 0},
    "C2": {"friction_injection": 0.0, "delay_samples": 0},
    "C3": {"z1_observer": "scaled", "z1_kappa": 1000.0, "friction_injection": 0.5, "delay_samples": 0},
}


@dataclass(frozen=True, eq=False)
class RobustGainsResult:
    """Outcome of :func:`robust_gains`.

    Attributes
    ----------
    gains : CascadedGains
        The design (the last iterate if infeasible).
    feasible : bool
        Every check meets the margin.
    levels : tuple of float
        Per joint, the dominant-pole level b (× ω_r) finally used.
    patterns : tuple of (b, c, d)
        Per joint, the normalised pattern finally used.
    checks : list of dict
        One per (law, velocity, delay): ``law, dtheta0 [rad/s], delay, rho, decay [1/s],
        min_damping, ok``.
    condition25 : Condition25Result
    iterations : int
    text : str
        One-paragraph description of the rule and its outcome (for ``describe()``).
    options : dict
        The design options (delay_max, velocities, laws, margins, sensors, rate).
    """

    gains: G.CascadedGains
    feasible: bool
    levels: tuple
    patterns: tuple
    checks: list
    condition25: G.Condition25Result
    iterations: int
    text: str
    options: dict = field(default_factory=dict)

    def rho_by_delay(self) -> dict[int, float]:
        """Largest ρ over laws and velocities, per delay [samples]."""
        out: dict[int, float] = {}
        for c in self.checks:
            out[c["delay"]] = max(out.get(c["delay"], 0.0), c["rho"])
        return dict(sorted(out.items()))

    def to_dict(self) -> dict:
        """JSON-able summary."""
        return {"gains": self.gains.to_dict(), "feasible": self.feasible, "levels": list(self.levels),
                "patterns": [list(p) for p in self.patterns], "checks": self.checks,
                "rho_by_delay": {str(k): v for k, v in self.rho_by_delay().items()},
                "condition25_ratio": [float(x) for x in self.condition25.ratio],
                "iterations": self.iterations, "text": self.text, "options": self.options}


def loop_margins(loop) -> tuple[float, float, np.ndarray]:
    """Decay rate [1/s], smallest damping ratio and per-pole pass mask inputs of a SampledLoop.

    Parameters
    ----------
    loop : SampledLoop
        From :func:`flexjoint.control.stability.sampled_loop`.

    Returns
    -------
    (decay, min_damping, poles)
        ``decay = −ln ρ / T``; ``min_damping`` = min over non-neutral poles of −Re s/|s| with
        s = ln λ / T (1 for real poles); ``poles`` = the non-neutral discrete poles.
    """
    lam = loop.poles
    keep = (np.abs(lam - 1.0) >= 1e-7) & (np.abs(lam) > 0)
    lam = lam[keep]
    s = np.log(lam.astype(complex)) / loop.T
    mag = np.abs(s)
    zeta = np.where(mag > 0, -s.real / np.where(mag > 0, mag, 1.0), 1.0)
    return loop.margin, float(zeta.min()) if zeta.size else 1.0, lam


def noise_torque(gains: G.CascadedGains, K, sensors, T: float) -> np.ndarray:
    """Predicted standard deviation of the command's noise per joint [Nm] (white-noise feedthrough).

    The law feeds the measured τ back with gain 1 + k_T/K (τ̂_d's −τ plus K_T K⁻¹ê_τ), its
    filtered derivative with k_S/K, θ with k_P and the filtered θ̇ with k_D. A backward
    difference followed by the matched-pole low-pass y += α(x' − y) has white-noise RMS gain
    (α/T)·√(2/(2 − α)). Noise: σ_τ² = torque_noise_std² + torque_quantum²/12, σ_θ² =
    encoder_quantum²/12 (``sensors``); terms added in quadrature.

    Parameters
    ----------
    gains : CascadedGains
        The gains.
    K : (n,) array_like
        Joint stiffness [N m/rad].
    sensors : SensorConfig
        Noise and quantisation of the sensors, and their filters.
    T : float
        Control period [s].
    """
    K = np.asarray(K, float)
    s_tau = np.hypot(sensors.torque_noise_std, sensors.torque_quantum / np.sqrt(12.0))
    s_th = sensors.encoder_quantum / np.sqrt(12.0)

    def gd(fc):
        a = lowpass_alpha(fc, T)
        return a / T * np.sqrt(2.0 / (2.0 - a))

    if sensors.derivatives == "exact":
        gt = gth = 0.0
    else:
        gt, gth = gd(sensors.dtau_cutoff_hz), gd(sensors.dtheta_cutoff_hz)
    var = (((1.0 + gains.k_T / K) * s_tau) ** 2 + (gains.k_S / K * gt * s_tau) ** 2
           + (gains.k_P * s_th) ** 2 + (gains.k_D * gth * s_th) ** 2)
    return np.sqrt(var)


def _failing_joints(loop, rho_max: float, min_damping: float) -> set[int]:
    lam = loop.poles
    s = np.log(np.where(np.abs(lam) > 0, lam, 1e-300).astype(complex)) / loop.T
    mag = np.abs(s)
    zeta = np.where(mag > 0, -s.real / np.where(mag > 0, mag, 1.0), 1.0)
    neutral = np.abs(lam - 1.0) < 1e-7
    osc = np.abs(s.imag) > 2 * np.pi * _OSC_HZ
    bad = (~neutral) & ((np.abs(lam) > rho_max) | (osc & (zeta < min_damping)))
    if not bad.any():
        return set()
    part = loop.joint_participation()  # sorted like loop.poles
    out: set[int] = set()
    for k in np.flatnonzero(bad):
        js = set(np.flatnonzero(part[k] >= _PARTICIPATION).tolist()) or {int(np.argmax(part[k]))}
        out |= js
    return out


def crossover(J: float, K: float, gains_j) -> float:
    """High-frequency crossover ω_c of the motor loop [rad/s] (the frequency the delay limits).

    Above the joint resonance the link barely moves, τ̇ ≈ Kθ̇, and the law feeds back
    (k_D + k_S)θ̇ and (k_P + k_T + K)θ on the motor inertia J: ω_c solves
    J²ω⁴ = (k_D + k_S)²ω² + (k_P + k_T + K)².

    Parameters
    ----------
    J : float
        Motor inertia [kg m²].
    K : float
        Joint stiffness [N m/rad].
    gains_j : JointGains
        The joint's gains.
    """
    kv = float(gains_j.k_D + gains_j.k_S)
    kp = float(gains_j.k_P + gains_j.k_T + K)
    a = kv * kv / (J * J)
    w2 = 0.5 * (a + np.sqrt(a * a + 4.0 * kp * kp / (J * J)))
    return float(np.sqrt(w2))


def _ladder(J: float, K: float, m: float, lam: float, kq: float) -> list:
    """Derating ladder of one joint: ``[(beta, (b, c, d), JointGains, w_c), ...]``, beta descending.

    Base design: the default resonance-scaled pole placement
    (:func:`flexjoint.control.gains.defaults.design_default_joint`, condition (25) with factor 1.25). Level
    beta multiplies its five designed gains (k_I, k_P, k_D, k_T, k_S) by beta; K_q and Λ are kept.
    The right-hand side of (25) scales with beta (∝ k_S²(Λ/k_P + 1/(k_D + k_S))), so every level
    keeps (25) with at least the base design's factor, and with it the Lyapunov proof.
    """
    from .gains.defaults import DEFAULT_KQ, DEFAULT_LAM, design_default_joint

    des, pat, _, _ = design_default_joint(J, K, m)
    out = []
    for beta in ROBUST_DERATING:
        g = G.JointGains(k_I=beta * des.k_I, k_P=beta * des.k_P, k_D=beta * des.k_D, k_T=beta * des.k_T,
                         k_S=beta * des.k_S, k_q=DEFAULT_KQ, lam=DEFAULT_LAM)
        out.append((beta, pat, g, crossover(J, K, g)))
    return out


def robust_check(model, gains: G.CascadedGains, *, plant_model=None, sensors=None, delay_max: int = 3,
                 velocities: Sequence[float] = (0.0, 0.3, 1.0), laws: Sequence[str] = ("C2", "C3"),
                 rate_hz: float = 3000.0, min_decay: float = 0.2, min_damping: float = 0.05,
                 delays: Sequence[int] | None = None, q0=None) -> list[dict]:
    """Evaluate ``gains`` on every check of the robust design (see module docstring).

    Parameters
    ----------
    model : RobotModel
        Nominal robot (the controller's model).
    gains : CascadedGains
    plant_model : RobotModel, optional
        True plant (default: ``model``).
    sensors : SensorConfig, optional
        Filters (default ``SensorConfig()``: 200/100 Hz); its delay is overridden per check.
    delay_max : int
        Delays 0…delay_max [samples] are checked (unless ``delays`` is given).
    velocities : sequence of float
        Motor velocities of the operating points [rad/s] (same on every joint; 0 = rest).
    laws : sequence of str
        Keys of :data:`CHECK_LAWS`.
    rate_hz : float
        Control rate [Hz].
    min_decay : float
        Required decay rate of the slowest mode [1/s].
    min_damping : float
        Required damping ratio of every mode.
    delays : sequence of int, optional
        Explicit delays to check.
    q0 : array_like, optional
        Posture (default ``q_home``).

    Returns
    -------
    list of dict
        ``law, dtheta0, delay, rho, decay, min_damping, ok, failing_joints`` (0-based).
    """
    from .adaptive import AdaptiveController
    from .stability import sampled_loop

    plant_model = model if plant_model is None else plant_model
    sensors = SensorConfig() if sensors is None else sensors
    dl = list(range(int(delay_max) + 1)) if delays is None else [int(d) for d in delays]
    rho_max = float(np.exp(-min_decay / rate_hz))
    out = []
    for law in laws:
        if law not in CHECK_LAWS:
            raise ValueError(f"laws: unknown law {law!r}; known: {', '.join(CHECK_LAWS)}")
        c = AdaptiveController(model, gains, rate_hz=rate_hz, adaptation=False, **CHECK_LAWS[law])
        for v in velocities:
            for d in dl:
                L = sampled_loop(c, plant_model, dtheta0=float(v), q0=q0, sensors=sensors, delay_samples=d)
                decay, zmin, _ = loop_margins(L)
                fj = _failing_joints(L, rho_max, min_damping)
                out.append({"law": law, "dtheta0": float(v), "delay": d, "rho": float(L.rho), "decay": float(decay),
                            "min_damping": zmin, "ok": not fj, "failing_joints": sorted(fj)})
    return out


def robust_gains(model, *, sensors=None, delay_max: int = 3, velocities: Sequence[float] = (0.0, 0.3, 1.0),
                 laws: Sequence[str] = ("C3",), rate_hz: float = 3000.0, min_decay: float = 0.2,
                 min_damping: float = 0.05, lam: float = 10.0, kq: float = 5.0, plant_model=None,
                 max_iter: int = 40, progress=None, u_max=None) -> RobustGainsResult:
    """Cascaded gains whose sampled-data loop meets the margin for every check (module docstring).

    Parameters
    ----------
    model : RobotModel
        Nominal robot; the design is at ``q_home`` with m = M_ii(q_home).
    sensors : SensorConfig, optional
        Derivative filters (default: the paper's 200/100 Hz); its delay field is ignored. If it
        has noise (torque noise/quantum, encoder quantum), the noise rule applies too: a joint
        whose predicted command noise (:func:`noise_torque`) exceeds ``NOISE_FRACTION`` × its
        torque limit steps down like a joint that misses the margin.
    delay_max : int
        Largest transport delay [samples] the gains must tolerate (default 3).
    velocities : sequence of float
        Motor velocities checked [rad/s] (default rest, 0.3, 1).
    laws : sequence of str
        Controller laws checked (:data:`CHECK_LAWS`; default C2 and the recommended C3 form).
    rate_hz : float
        Control rate [Hz].
    min_decay, min_damping : float
        Margin: decay rate of every mode ≥ ``min_decay`` [1/s], damping ratio ≥ ``min_damping``.
    lam, kq : float
        Λ [1/s] and K_q [Nm s/rad] (fixed, as Table II).
    plant_model : RobotModel, optional
        True plant for the checks (default: the nominal model).
    max_iter : int
        Iteration cap.
    u_max : float or array_like (n,), optional
        Torque limits of the noise rule [Nm] (default ``model.tau_max``).
    progress : callable(str), optional
        Called with a line per iteration.

    Returns
    -------
    RobustGainsResult

    Raises
    ------
    GainDesignError
        If a joint has no pattern with positive gains and condition (25) at all.
    ValueError
        Bad option values (message names the option).
    """
    delay_max = int(delay_max)
    if delay_max < 0:
        raise ValueError(f"delay_max must be an integer >= 0, got {delay_max}")
    if not velocities:
        raise ValueError("velocities: give at least one motor velocity [rad/s]")
    for name, v in (("rate_hz", rate_hz), ("lam", lam), ("kq", kq)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be > 0, got {v}")
    if not (min_decay >= 0 and 0 <= min_damping < 1):
        raise ValueError(f"min_decay must be >= 0 and min_damping in [0, 1), got {min_decay}, {min_damping}")
    n = model.n
    M = model.M(model.q_home)
    J, K = np.asarray(model.J, float), np.asarray(model.K, float)
    ladders = []
    for i in range(n):
        lad = _ladder(J[i], K[i], M[i, i], lam, kq)
        if not lad:
            raise G.GainDesignError(
                f"joint {i + 1}: robust gain design: no pole pattern gives positive gains with "
                f"k_q >= {_C25_FACTOR}*rhs(25) (J={J[i]:g}, K={K[i]:g}, m={M[i, i]:g}); give a [gains] table")
        ladders.append(lad)
    level = [0] * n
    umax = np.asarray(model.tau_max, float) if u_max is None else np.broadcast_to(np.asarray(u_max, float), (n,))
    noise_check = sensors is not None and np.isfinite(umax).all() and (
        sensors.torque_noise_std > 0 or sensors.torque_quantum > 0 or sensors.encoder_quantum > 0)
    kw = dict(plant_model=plant_model, sensors=sensors, velocities=velocities, laws=laws, rate_hz=rate_hz,
              min_decay=min_decay, min_damping=min_damping)

    def current():
        return G.CascadedGains.from_joints([ladders[i][level[i]][2] for i in range(n)])

    feasible = False
    best = None  # (number of failing checks, worst rho, levels, checks)
    it = 0
    stuck: list[int] = []
    checks: list[dict] = []
    while it < max_iter:
        it += 1
        g = current()
        # cheap pass at the largest delay first; the full set only once that passes
        checks = robust_check(model, g, delays=[delay_max], **kw)
        if all(c["ok"] for c in checks):
            checks = robust_check(model, g, delay_max=delay_max, **kw)
        bad = set().union(*(c["failing_joints"] for c in checks))
        if noise_check:
            sn = noise_torque(g, K, sensors, 1.0 / rate_hz)
            noisy = set(np.flatnonzero(sn > NOISE_FRACTION * umax).tolist())
            bad |= noisy
        if progress is not None:
            progress(f"iteration {it}: levels b = {[ladders[i][level[i]][0] for i in range(n)]}, "
                     f"max rho {max(c['rho'] for c in checks):.6f}, failing joints "
                     f"{[j + 1 for j in sorted(bad)] or 'none'}")
        if not bad:
            feasible = True
            break
        score = (sum(not c["ok"] for c in checks), max(c["rho"] for c in checks))
        if best is None or score < best[0]:
            best = (score, list(level), checks)
        stuck = [j for j in bad if level[j] + 1 >= len(ladders[j])]
        if stuck:
            break
        for j in bad:
            level[j] += 1
    if not feasible and best is not None:
        level, checks = best[1], best[2]
    g = current()
    pats = tuple(ladders[i][level[i]][1] for i in range(n))
    c25 = G.condition25(g, K)
    worst = {}
    for c in checks:
        worst[c["delay"]] = max(worst.get(c["delay"], 0.0), c["rho"])
    text = (
        f"robust pole placement (sampled-data check: laws {list(laws)}, motor velocities {list(velocities)} rad/s, "
        f"delays 0..{delay_max} samples, "
        + ("paper 200/100 Hz filters, " if sensors is None else
           f"{sensors.dtheta_cutoff_hz:g}/{sensors.dtau_cutoff_hz:g} Hz filters"
           + (f" and noise rule (command noise <= u_max/{1 / NOISE_FRACTION:.0f}), " if noise_check else ", "))
        + f"{rate_hz:g} Hz; margin decay >= {min_decay:g} 1/s, damping >= {min_damping:g}) at m = M_ii(q_home), "
        f"lam = {lam:g}, k_q = {kq:g}: poles = w_r*(-0.05b, -b, -cb, -d(1+-0.2j)) (default design), "
        f"then the five designed gains x beta per joint; "
        + "; ".join(f"joint {i + 1}: b={p[0]:g}, c={p[1]:g}, d={p[2]:g}, derating beta={ladders[i][level[i]][0]:g}, "
                    f"k_q/rhs(25)={c25.ratio[i]:.3g}" for i, p in enumerate(pats))
        + f"; {'feasible' if feasible else 'INFEASIBLE'} after {it} iteration(s); max rho per delay "
        + ", ".join(f"d={d}: {r:.6f}" for d, r in sorted(worst.items()))
        + ("" if feasible else f"; joints {[j + 1 for j in sorted(stuck)] or '?'} fail even on the slowest level"))
    opts = {"delay_max": delay_max, "velocities": [float(v) for v in velocities], "laws": list(laws),
            "rate_hz": rate_hz, "min_decay": min_decay, "min_damping": min_damping, "lam": lam, "kq": kq,
            "sensors": None if sensors is None else sensors.to_dict()}
    return RobustGainsResult(gains=g, feasible=feasible, levels=tuple(ladders[i][level[i]][0] for i in range(n)),
                             patterns=pats, checks=checks, condition25=c25, iterations=it, text=text, options=opts)


def _model_key(model) -> tuple:
    M = np.asarray(model.M(model.q_home), float)
    fr = model.friction.packed()
    return (model.name, model.n, np.asarray(model.J, float).tobytes(), np.asarray(model.K, float).tobytes(),
            M.round(12).tobytes(), np.asarray(fr, float).tobytes(), np.asarray(model.q_home, float).tobytes())


_CACHE: dict = {}


#: the sensors the ``gains="robust"`` design assumes: the ``paper`` scenario's (200/100 Hz
#: derivative filters, its torque noise and encoder quantum; ``tests/test_robust_gains.py``
#: checks that they are that scenario's)
DESIGN_SENSORS = SensorConfig(encoder_quantum=5.992112452678286e-07, torque_noise_std=0.01, torque_quantum=0.005,
                              derivatives="filtered", dtheta_cutoff_hz=200.0, dtau_cutoff_hz=100.0, delay_samples=0,
                              seed=1)


def cached_robust_gains(model, delay_max: int = 3, sensors: SensorConfig = DESIGN_SENSORS) -> RobustGainsResult:
    """The ``gains="robust"`` design: the largest delay the derating family tolerates.

    Sensors: ``sensors`` (default :data:`DESIGN_SENSORS`, the ``paper`` scenario's: 200/100 Hz
    filters, its torque noise and encoder quantum, so that the noise rule of
    :func:`robust_gains` applies with ``model.tau_max``).

    For the law ``"C3"`` (recommended form), :func:`robust_gains` with ``delay_max`` = 0, 1, …
    up to ``delay_max``, stopping at the first infeasible one; the last feasible result is
    returned. If C3 is infeasible already at 0 samples (panda: joint 7), the law ``"C2"`` at
    0 samples; if that is infeasible too, the C3 result at 0 samples (``feasible=False``). Memoised
    per robot (J, K, M(q_home), friction, q_home), ``delay_max`` and ``sensors``.

    Parameters
    ----------
    model : RobotModel
        The robot.
    delay_max : int
        Largest delay to design for [samples].
    sensors : SensorConfig
        The sensors the design assumes.
    """
    key = (_model_key(model), int(delay_max), sensors)
    if key not in _CACHE:
        first = None
        chosen = None
        for laws in (("C3",), ("C2",)):
            # the C2 fallback (robots where even C3 at 0 samples fails) is designed for 0 samples only
            for d in range(int(delay_max) + 1 if laws == ("C3",) else 1):
                r = robust_gains(model, delay_max=d, laws=laws, sensors=sensors)
                first = r if first is None else first
                if not r.feasible:
                    break
                chosen = r
            if chosen is not None:
                break
        _CACHE[key] = chosen if chosen is not None else first
    return _CACHE[key]
