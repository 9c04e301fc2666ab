"""Scenarios: how the true plant differs from the controllers' nominal model (SPEC.md §8).

A scenario is data. ``ideal`` is for verification; ``paper`` is the default for reproducing
Sec. V of the paper and its values are fixed (never tune the plant to flatter a controller).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..robot.model import RobotModel
from .sensors import SensorConfig

__all__ = ["Scenario", "FrictionScale", "get_scenario", "SCENARIOS", "scenario_names"]


@dataclass(frozen=True)
class FrictionScale:
    """Factors applied to the nominal (identified) friction to get the true plant's."""

    f_c: float = 1.0  #: Coulomb level factor
    f_l: float = 1.0  #: load-dependent coefficient factor
    f_v: float = 1.0  #: viscous coefficient factor
    sigma0: float = 1.0  #: bristle stiffness factor
    sigma1: float = 1.0  #: bristle damping factor


@dataclass(frozen=True)
class Scenario:
    """Plant-versus-model differences, sensors, limits and rate of a run.

    Parameters
    ----------
    name : str
    description : str
    payload_kg : float
        Point mass at the tool point, unknown to the controllers [kg].
    J_scale : float
        True motor inertia = J_scale × nominal.
    friction : FrictionScale
        True friction = factors × nominal (Table I).
    stribeck_ratio : float or None
        If set, the true friction has a Stribeck bump f_s = stribeck_ratio × (true f_c).
    v_s : float
        Stribeck velocity [rad/s].
    sensors : SensorConfig
        Sensors and derivative filters (with the noise seed).
    torque_limit : bool
        Saturate |u| at the robot's torque limit (``tau_max`` of its robot file).
    rate_hz : float
        Control rate [Hz].
    """

    name: str
    description: str
    payload_kg: float = 0.0
    J_scale: float = 1.0
    friction: FrictionScale = field(default_factory=FrictionScale)
    stribeck_ratio: float | None = None
    v_s: float = 0.02
    sensors: SensorConfig = field(default_factory=lambda: SensorConfig(derivatives="exact"))
    torque_limit: bool = False
    rate_hz: float = 3000.0

    def plant_model(self, nominal: RobotModel) -> RobotModel:
        """The true robot of this scenario, derived from the controllers' nominal model."""
        m = nominal
        if self.payload_kg:
            m = m.with_payload(self.payload_kg)
        if self.J_scale != 1.0:
            m = m.with_J(m.J * self.J_scale)
        fs = self.friction
        fr = m.friction.scaled(f_c=fs.f_c, f_l=fs.f_l, f_v=fs.f_v, sigma0=fs.sigma0, sigma1=fs.sigma1)
        if self.stribeck_ratio is not None:
            from dataclasses import replace

            fr = replace(fr, f_s=fr.f_c * self.stribeck_ratio, v_s=np.full(m.n, self.v_s))
        return m.with_friction(fr)

    def u_max(self, model: RobotModel) -> np.ndarray:
        """Torque limit applied by the simulator [Nm] (inf where none)."""
        return np.asarray(model.tau_max) if self.torque_limit else np.full(model.n, np.inf)

    def describe(self) -> dict:
        """JSON-able description for reports."""
        return {
            "name": self.name,
            "description": self.description,
            "payload_kg": self.payload_kg,
            "J_scale": self.J_scale,
            "friction_scale": dict(self.friction.__dict__),
            "stribeck_ratio": self.stribeck_ratio,
            "v_s": self.v_s,
            "sensors": self.sensors.to_dict(),
            "torque_limit": self.torque_limit,
            "rate_hz": self.rate_hz,
        }


SCENARIOS: dict[str, Scenario] = {
    "ideal": Scenario(
        name="ideal",
        description="plant = nominal model (paper's LuGre, Table I), exact sensors and derivatives, no delay, no saturation; for verification",
    ),
    "paper": Scenario(
        name="paper",
        description=(
            "nominal model known to the controllers; the plant differs as a real robot would: 0.5 kg payload at the tool, "
            "J +10 %, friction f_c/f_l +20 %, f_v -15 %, sigma0 +10 %, sigma1 -10 %, Stribeck bump f_s = 1.5 f_c (v_s = 0.02 rad/s); "
            "16-bit encoder behind 1:160 gear, torque noise 0.01 Nm + 0.005 Nm quantisation, filtered derivatives (200/100 Hz), |u| <= 200 Nm"
        ),
        payload_kg=0.5,
        J_scale=1.1,
        friction=FrictionScale(f_c=1.2, f_l=1.2, f_v=0.85, sigma0=1.1, sigma1=0.9),
        stribeck_ratio=1.5,
        v_s=0.02,
        sensors=SensorConfig(
            encoder_quantum=2 * np.pi / (2**16 * 160),
            torque_noise_std=0.01,
            torque_quantum=0.005,
            derivatives="filtered",
            dtheta_cutoff_hz=200.0,
            dtau_cutoff_hz=100.0,
            delay_samples=0,
            seed=1,
        ),
        torque_limit=True,
    ),
}


def scenario_names() -> list[str]:
    """Names of the built-in scenarios."""
    return sorted(SCENARIOS)


def get_scenario(name: str) -> Scenario:
    """A built-in scenario by name (``ideal``, ``paper``)."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ValueError(f"unknown scenario {name!r}; known: {', '.join(scenario_names())}") from None
