"""Robot models: rigid links (Pinocchio), elastic joints (J, K), friction, robot files."""

from .files import RobotFileError
from .friction import LuGreParams
from .model import RobotModel, load_robot, shipped_robots

__all__ = ["RobotModel", "load_robot", "shipped_robots", "RobotFileError", "LuGreParams"]
