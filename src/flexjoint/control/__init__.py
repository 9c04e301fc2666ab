"""Controllers of elastic-joint robots (PID baseline, cascaded, robust adaptive) and gain design.

``make_controller(name, model, gains=None, **options)`` builds ``"pid"``, ``"cascaded"`` or
``"adaptive"`` from the nominal robot model; see :mod:`flexjoint.control.base` for the protocol.
"""

from .base import Controller
from .gains.defaults import default_cascaded_gains, resolve_cascaded_gains
from .gains import CascadedGains, condition25, place_joint_poles, place_poles
from .registry import controller_class, controller_names, make_controller


def __getattr__(name):  # lazy: importing a controller compiles nothing, but loads numba kernels
    if name == "PIDController":
        from .pid import PIDController
        return PIDController
    if name == "CascadedController":
        from .cascaded import CascadedController
        return CascadedController
    if name == "AdaptiveController":
        from .adaptive import AdaptiveController
        return AdaptiveController
    raise AttributeError(name)


__all__ = ["Controller", "make_controller", "controller_names", "controller_class",
           "default_cascaded_gains", "resolve_cascaded_gains", "PIDController",
           "CascadedController", "AdaptiveController", "place_joint_poles", "place_poles", "condition25",
           "CascadedGains"]
