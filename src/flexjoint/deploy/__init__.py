"""The tuned controller outside the simulator: a standalone C library of every controller
(:func:`deploy`), its Python handle (:func:`load`), a real-time runner and a simulated robot
speaking the same UDP protocol (docs/deploy.md)."""

from .build import DeployError, Deployment, deploy, deploy_controller
from .library import DeployedController, LibraryError, load

__all__ = ["deploy", "deploy_controller", "load", "DeployError", "Deployment", "DeployedController",
           "LibraryError"]
