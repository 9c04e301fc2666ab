"""flexjoint — modelling, simulation and control of elastic-joint robots.

Implements Le-Tien & Albu-Schäffer, "Robust Adaptive Tracking Control based on State Feedback
Controller with Integrator Terms for Elastic Joint Robots with Uncertain Parameters".
"""

__version__ = "0.1.0"

from .robot import LuGreParams, RobotFileError, RobotModel, load_robot, shipped_robots  # noqa: E402

__all__ = ["load_robot", "shipped_robots", "RobotModel", "RobotFileError", "LuGreParams", "__version__"]
