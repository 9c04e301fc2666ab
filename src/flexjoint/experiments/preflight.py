"""Checks made before a run is simulated: gains the tool chose itself, and the reference's limits.

:func:`preflight` builds a run as the runner will (:func:`~flexjoint.experiments.runner.build_run`)
and returns what would make it pointless or unsafe:

* **gains**: when the controller (cascaded or adaptive) runs on gains the tool chose (no
  ``[gains]`` table in the robot file, no gains in the run, or ``gains = "robust"``), the
  sampled, filtered, delayed loop of the run (:func:`flexjoint.control.feasibility.loop_verdict`:
  the run's rate, the scenario's plant, sensors and delay; at rest at q_home and at postures and
  velocities along the reference, :func:`reference_verdict`) must be stable;
* **limits**: the reference within the run's duration must respect the robot's position,
  velocity and torque limits (:func:`flexjoint.trajectory.limits.reference_violations`).

``simulate``, ``sweep`` and ``deploy`` stop with exit 2 and these messages unless ``--force`` is
given (``deploy`` checks the run its configuration describes: the loop a robot would have with the
scenario's sensors, and the built-in trajectory's limits). :func:`gains_verdict` is the same loop
check for a controller as built, without a trajectory.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

__all__ = ["Preflight", "preflight", "gains_verdict", "reference_verdict", "design_verdicts", "PreflightError"]


class PreflightError(ValueError):
    """A run refused before it starts; the message has one line per problem."""


@dataclass(frozen=True)
class Preflight:
    """Outcome of :func:`preflight`.

    Attributes
    ----------
    gains : LoopVerdict or None
        The loop check (None: user gains or a controller without the check).
    limits : list of LimitViolation
    """

    gains: object | None
    limits: list = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """No problem found."""
        return (self.gains is None or self.gains.stable) and not self.limits

    def messages(self, run: str = "") -> list[str]:
        """One line per problem.

        Parameters
        ----------
        run : str
            Prefix of every line (e.g. the run id or the config file); none if empty.
        """
        pre = f"{run}: " if run else ""
        out = []
        if self.gains is not None and not self.gains.stable:
            out.append(pre + self.gains.message())
        out += [pre + v.message() + "; change the trajectory's parameters or the robot file's limits "
                "(or run anyway with --force)" for v in self.limits]
        return out

    def raise_if_failed(self, run: str = "") -> None:
        """Raise :class:`PreflightError` with :meth:`messages` unless :attr:`ok`.

        Parameters
        ----------
        run : str
            Prefix of every line.
        """
        if not self.ok:
            raise PreflightError("\n".join(self.messages(run)))


def _tool_chosen(job, nominal) -> bool:
    if isinstance(job.gains, str):
        return True  # a named design ("robust")
    return job.gains is None and nominal.default_gains is None


def gains_verdict(controller, plant_model, sensors, reference_velocity=None):
    """The loop check of :func:`preflight` for a controller as built, without a reference.

    Parameters
    ----------
    controller : CascadedController or AdaptiveController
    plant_model : RobotModel
        The true robot (a scenario's plant, or the nominal model for a real robot).
    sensors : SensorConfig
        Filters and transport delay of the loop.
    reference_velocity : array_like (n,), optional
        Peak motor velocity of the reference [rad/s]; default 0.3 and 1 rad/s are checked too.

    Returns
    -------
    LoopVerdict
    """
    from ..control.feasibility import loop_verdict

    n = controller.n
    if reference_velocity is None:
        vels = [np.zeros(n), np.full(n, 0.3), np.full(n, 1.0)]
    else:
        v = np.abs(np.broadcast_to(np.asarray(reference_velocity, float), (n,)))
        vels = [np.zeros(n), v] if np.any(v > 0) else [np.zeros(n)]
    return loop_verdict(controller, plant_model, sensors, velocities=vels)


#: postures along the reference at which the loop is checked (besides rest at q_home)
POSTURES = 12


def reference_verdict(controller, plant_model, sensors, trajectory, duration: float):
    """The loop check along a reference: rest at q_home, and :data:`POSTURES` instants spread over
    the run by the golden ratio (the reference's posture and velocity there), the worst of them.

    Parameters
    ----------
    controller : CascadedController or AdaptiveController
    plant_model : RobotModel
    sensors : SensorConfig
    trajectory : Trajectory
    duration : float
        Run length [s].

    Returns
    -------
    LoopVerdict
        The worst point's verdict; ``checks`` holds every point (``t`` [s], ``rho``).
    """
    from ..control.feasibility import loop_verdict

    n = controller.n
    worst = loop_verdict(controller, plant_model, sensors, velocities=[np.zeros(n)])
    checks = [{"t": None, "rho": worst.rho}]
    # golden-ratio spacing: no common period with the reference's (evenly spaced instants would
    # see a periodic reference at a few of its phases only)
    ts = float(duration) * np.mod(0.5 + 0.6180339887498949 * np.arange(POSTURES), 1.0)
    R = trajectory.evaluate_many(ts)
    for k, t in enumerate(ts):
        v = loop_verdict(controller, plant_model, sensors, velocities=[R[k, 1]], q0=R[k, 0])
        checks.append({"t": float(t), "rho": v.rho})
        if v.rho > worst.rho:
            worst = v if v.stable else replace(v, reason=v.reason + f" (at the reference's posture of t = {t:.3g} s)")
    return replace(worst, checks=checks)


def design_verdicts(model, scenario="paper", rate_hz=None, gains=None) -> dict:
    """The loop check of gains on a robot, without a reference (for ``flexjoint gains``).

    Parameters
    ----------
    model : RobotModel
        The nominal robot.
    scenario : str or Scenario
        Plant, sensors and delay of the check (default ``paper``).
    rate_hz : float, optional
        Control rate (default: the scenario's).
    gains : optional
        Gains as :func:`flexjoint.control.make_controller` takes them (default: the robot's).

    Returns
    -------
    dict
        ``{"cascaded": LoopVerdict, "adaptive": LoopVerdict}`` at rest, 0.3 and 1 rad/s, at q_home.
    """
    from ..control import make_controller
    from ..control.delay import resolve_delay_option
    from ..sim import get_scenario

    sc = get_scenario(scenario)
    rate = float(rate_hz or sc.rate_hz)
    out = {}
    for name in ("cascaded", "adaptive"):
        opts = resolve_delay_option({}, sc.sensors.delay_samples, sc.delay_declared)
        ctrl = make_controller(name, model, gains, rate_hz=rate, **opts)
        out[name] = gains_verdict(ctrl, sc.plant_model(model), sc.sensors)
    return out


def preflight(job, *, check_gains: bool = True, check_limits: bool = True) -> Preflight:
    """Check one run before simulating it (module docstring).

    Parameters
    ----------
    job : RunJob
    check_gains, check_limits : bool

    Returns
    -------
    Preflight
    """
    from ..control.feasibility import CHECKED_CONTROLLERS
    from ..trajectory.limits import reference_violations
    from .jobs import _models, build_run

    plant, ctrl, traj, sc, sensors, rate, u_max = build_run(job)
    nominal = _models(job.key.robot, job.key.scenario)[0]
    verdict = None
    if check_gains and ctrl.name in CHECKED_CONTROLLERS and _tool_chosen(job, nominal):
        verdict = reference_verdict(ctrl, plant.model, sensors, traj, float(job.duration))
    limits = reference_violations(nominal, traj, float(job.duration)) if check_limits else []
    return Preflight(verdict, limits)
