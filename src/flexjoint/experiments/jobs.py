"""What a run job needs: the models of its robot and scenario, the plant, the controller, the
trajectory, the sensors (:func:`build_run`)."""

from __future__ import annotations

import functools
from dataclasses import replace

import numpy as np

from .spec import RunJob

__all__ = ["build_run", "start_offset"]


@functools.lru_cache(maxsize=8)
def _models(robot: str, scenario: str):
    from .. import load_robot
    from ..sim import Plant, get_scenario

    nominal = load_robot(robot)
    sc = get_scenario(scenario)
    return nominal, sc, Plant(sc.plant_model(nominal))


def build_run(job: RunJob):
    """Everything a run needs: ``(plant, controller, trajectory, scenario, sensors, rate_hz, u_max)``.

    Parameters
    ----------
    job : RunJob
        The run.

    Raises
    ------
    ValueError, ImportError
        Unknown robot/scenario/controller/option or invalid gains/trajectory (clear messages).
    """
    from ..control import make_controller
    from ..control.delay import resolve_delay_option
    from ..sim import SensorConfig

    k = job.key
    nominal, sc, plant = _models(k.robot, k.scenario)
    if job.plant_robot is not None:
        plant = _models(job.plant_robot, k.scenario)[2]
    rate = float(job.rate_hz or sc.rate_hz)
    sensors = sc.sensors
    if job.sensors:
        sensors = replace(sensors, **dict(job.sensors))
        sensors = SensorConfig(**sensors.to_dict())  # re-validate
    gains = None
    if isinstance(job.gains, str):  # a named gain design ("robust")
        gains = job.gains
    elif job.gains is not None:
        gains = {kk: np.asarray(v, float) for kk, v in job.gains}
    # "sensors": the user declares the delay; a scenario may declare it to every controller (ideal)
    opts = resolve_delay_option(k.options, sensors.delay_samples, sc.delay_declared)
    ctrl = make_controller(k.controller, nominal, gains, rate_hz=rate, **opts)
    traj = k.trajectory.build(nominal.q_home, nominal.q_min, nominal.q_max)
    return plant, ctrl, traj, sc, sensors, rate, sc.u_max(plant.model)


def start_offset(job: RunJob) -> tuple[float, int]:
    """``(max |q_d(0) − q_home| [deg], joint index)``: how far the reference starts from the
    posture the simulated robot starts in (at rest at q_home).

    Parameters
    ----------
    job : RunJob
        The run.
    """
    plant, ctrl, traj, *_ = build_run(job)
    q0 = np.asarray(plant.model.q_home, float)
    d = np.rad2deg(np.abs(np.asarray(traj.evaluate(0.0))[0] - q0))
    j = int(np.argmax(d))
    return float(d[j]), j
