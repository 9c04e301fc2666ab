"""Registry of the controllers: ``make_controller(name, model, gains=None, **options)``.

Names: ``pid`` (Controller 1, SPEC §5), ``cascaded`` (Controller 2, SPEC §2–§3), ``adaptive``
(Controller 3, SPEC §4). Options are the keyword arguments of the classes (see their docs);
an unknown name or option raises ``ValueError`` listing the valid ones.
"""

from __future__ import annotations

import importlib

__all__ = ["make_controller", "controller_names", "controller_class", "CONTROLLERS"]

#: name -> (module, class)
CONTROLLERS = {
    "pid": ("flexjoint.control.pid", "PIDController"),
    "cascaded": ("flexjoint.control.cascaded", "CascadedController"),
    "adaptive": ("flexjoint.control.adaptive", "AdaptiveController"),
}


def controller_names() -> list[str]:
    """Names of the registered controllers."""
    return list(CONTROLLERS)


def controller_class(name: str):
    """The class registered under ``name`` (``ValueError`` listing the names if unknown).

    Parameters
    ----------
    name : str
        Registered controller name (``pid``, ``cascaded``, ``adaptive``, ...).
    """
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; registered controllers: {', '.join(CONTROLLERS)}")
    mod, cls = CONTROLLERS[name]
    return getattr(importlib.import_module(mod), cls)


def make_controller(name: str, model, gains=None, **options):
    """Build a registered controller from the nominal ``model``.

    Parameters
    ----------
    name : {"pid", "cascaded", "adaptive"}
    model : RobotModel
        Nominal robot (what the controller knows).
    gains : optional
        Gains accepted by the class (``CascadedGains``, ``PIDGains`` or a mapping); None = the
        documented defaults.
    **options
        Keyword options of the class (e.g. ``rate_hz``, ``model_scale``, ``monitor``).

    Returns
    -------
    Controller

    Raises
    ------
    ValueError
        Unknown controller name, unknown option name, or an invalid option/gain value.
    """
    cls = controller_class(name)
    bad = [k for k in options if k not in cls.OPTIONS]
    if bad:
        raise ValueError(
            f"unknown option(s) {bad} for controller {name!r}; valid options: {', '.join(cls.OPTIONS)}")
    return cls(model, gains, **options)
