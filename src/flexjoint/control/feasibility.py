r"""Will the loop a run is about to simulate be stable? The sampled-data check done before a run.

:func:`loop_verdict` evaluates the linear sampled-data loop of
:func:`flexjoint.control.stability.sampled_loop` — the plant over one period with the command
held, the sensors' transport delay and filtered derivatives, the controller's discrete updates —
for the controller exactly as the run builds it (gains, rate, friction compensation, delay
predictor), on the run's *plant* (the scenario's true robot), at rest and at the motor
velocities the reference asks for. The adaptive controller is analysed as built (adaptation
frozen, as the analysis always does); the cascaded controller as Controller 2 (the same law with
adaptation off and no friction injection: :data:`~flexjoint.control.robust_gains.CHECK_LAWS`
``"C2"``). A loop with a pole outside the unit circle (ρ ≥ 1) at any operating point is
*unstable*: a run would diverge, and the callers (``simulate``, ``sweep``, ``deploy``) refuse it
before simulating, with :attr:`LoopVerdict.reason` and :attr:`LoopVerdict.suggestion`.

The check applies to gains the tool chose itself (no ``[gains]`` table, no ``gains =`` in the
run); gains a user gave are the user's, and the check is not made (``flexjoint gains`` shows
their loop).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["LoopVerdict", "loop_verdict", "CHECKED_CONTROLLERS"]

#: controllers the check applies to (the PID baseline has its own gain rule and no sampled model)
CHECKED_CONTROLLERS = ("cascaded", "adaptive")


@dataclass(frozen=True)
class LoopVerdict:
    """Outcome of :func:`loop_verdict`.

    Attributes
    ----------
    stable : bool
        ρ < 1 at every operating point checked.
    rho : float
        Largest spectral radius over the operating points.
    worst_joints : tuple of int
        1-based joints that take part (≥ 25 %) in the worst unstable mode (empty if stable).
    reason, suggestion : str
        One line each ('' if stable).
    checks : list of dict
        Per operating point: ``dtheta0`` [rad/s] (per joint), ``rho``, ``decay`` [1/s].
    gains_source : str
        How the gains were obtained (the controller's ``gains_source``).
    """

    stable: bool
    rho: float
    worst_joints: tuple
    reason: str
    suggestion: str
    checks: list = field(default_factory=list)
    gains_source: str = ""

    def message(self) -> str:
        """``reason; suggestion`` (empty when stable)."""
        return "" if self.stable else f"{self.reason}; {self.suggestion}"


def _analysed_controller(controller):
    """An AdaptiveController with ``controller``'s gains, rate, delay compensation and friction
    settings, adaptation off (what :func:`sampled_loop` analyses)."""
    from .adaptive import AdaptiveController
    from .robust_gains import CHECK_LAWS

    if controller.name == "adaptive":
        if np.isfinite(controller.eps):  # S(φ) = φ inside the band: the small-signal loop has eps = inf
            opts = {k: getattr(controller, k) for k in ("friction_injection", "z1_observer", "integrator",
                                                         "psi_source", "observer_velocity", "delay_samples")}
            return AdaptiveController(controller.model, controller.gains, rate_hz=controller.rate_hz,
                                      adaptation=False, **opts)
        return controller
    opts = dict(CHECK_LAWS["C2"])
    opts["delay_samples"] = int(getattr(controller, "delay_samples", 0))
    opts["friction_compensation"] = bool(getattr(controller, "friction_compensation", True))
    opts["integrator"] = getattr(controller, "integrator", "s_theta")
    return AdaptiveController(controller.model, controller.gains, rate_hz=controller.rate_hz,
                              adaptation=False, **opts)


def loop_verdict(controller, plant_model, sensors, *, velocities=None, q0=None) -> LoopVerdict:
    """Stability of the sampled, filtered, delayed loop a run will have (module docstring).

    Parameters
    ----------
    controller : CascadedController or AdaptiveController
        As the run builds it (nominal model, gains, rate, options).
    plant_model : RobotModel
        The true robot of the run (the scenario's plant).
    sensors : SensorConfig
        The run's sensors (filters, ``delay_samples``).
    velocities : sequence of array_like (n,), optional
        Motor velocities of the operating points [rad/s] (default: rest, 0.3 and 1 rad/s on every
        joint); a run passes rest and its reference's peak velocities.
    q0 : array_like (n,), optional
        Posture (default ``q_home``).

    Returns
    -------
    LoopVerdict
    """
    from .robust_gains import loop_margins
    from .stability import sampled_loop

    c = _analysed_controller(controller)
    n = c.n
    vels = [np.zeros(n), np.full(n, 0.3), np.full(n, 1.0)] if velocities is None else [
        np.broadcast_to(np.asarray(v, float), (n,)) for v in velocities]
    checks, worst = [], None
    for v in vels:
        L = sampled_loop(c, plant_model, dtheta0=v, q0=q0, sensors=sensors)
        decay, zmin, _ = loop_margins(L)
        checks.append({"dtheta0": [float(x) for x in v], "rho": float(L.rho), "decay": float(decay),
                       "min_damping": float(zmin)})
        if worst is None or L.rho > worst.rho:
            worst = L
    rho = float(worst.rho)
    src = getattr(controller, "gains_source", "")
    if rho < 1.0:
        return LoopVerdict(True, rho, (), "", "", checks, src)
    part = worst.joint_participation()[0]
    joints = tuple(int(j) + 1 for j in np.flatnonzero(part >= 0.25)) or (int(np.argmax(part)) + 1,)
    mode = worst.continuous_poles()
    hz = float(abs(mode[0].imag) / (2 * np.pi)) if mode.size else 0.0
    d = sensors.delay_samples
    reason = (f"the default gains give an unstable sampled loop at {c.rate_hz:g} Hz with {d} sample(s) of delay "
              f"and the {sensors.dtheta_cutoff_hz:g}/{sensors.dtau_cutoff_hz:g} Hz derivative filters "
              f"(rho = {rho:.4f} >= 1, a {hz:.0f} Hz mode of joint(s) {', '.join(map(str, joints))}); "
              f"gains: {src.split(':')[0] if src else 'default design'}")
    suggestion = ("change what the design can work with: a higher rate (rate_hz), faster derivative filters "
                  "([sensors] dtheta_cutoff_hz/dtau_cutoff_hz), other joint values (J, K) — or give gains: "
                  "`flexjoint gains --robot ROBOT --robust --delay D` designs for D samples, `--poles` places "
                  "your own; put them in [gains] (robot file) or [controller.gains] (run)")
    return LoopVerdict(False, rho, joints, reason, suggestion, checks, src)
