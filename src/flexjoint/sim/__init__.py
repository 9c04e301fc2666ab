"""Simulation: plant integration, sensors and filters, the sampled-data loop, run results."""

from .loop import simulate
from .plant import Plant
from .result import RunResult
from .scenario import FrictionScale, Scenario, ScenarioError, get_scenario, load_scenario, scenario_names
from .sensors import Measurement, SensorConfig, Sensors

__all__ = ["simulate", "Plant", "RunResult", "Scenario", "FrictionScale", "ScenarioError", "get_scenario",
           "load_scenario", "scenario_names",
           "Measurement", "SensorConfig", "Sensors"]
