"""flexjoint — modelling, simulation and control of elastic-joint robots.

Implements Le-Tien & Albu-Schäffer, "Robust Adaptive Tracking Control based on State Feedback
Controller with Integrator Terms for Elastic Joint Robots with Uncertain Parameters".
"""

__version__ = "0.1.0"

_ROBOT_NAMES = ("LuGreParams", "RobotFileError", "RobotModel", "load_robot", "shipped_robots")


def __getattr__(name):  # lazy (PEP 562): `flexjoint --version` or a Ctrl-C at start-up need no pinocchio
    if name in _ROBOT_NAMES:
        from . import robot

        return getattr(robot, name)
    raise AttributeError(f"module 'flexjoint' has no attribute {name!r}")

__all__ = ["load_robot", "shipped_robots", "RobotModel", "RobotFileError", "LuGreParams", "__version__"]
