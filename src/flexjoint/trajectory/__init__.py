r"""C⁴ desired link trajectories with analytic derivatives up to the 4th order.

The cascaded and adaptive controllers differentiate the link reference four times
(SPEC §9), so every shipped trajectory is C⁴ and provides q_d, q̇_d, q̈_d, q_d⁽³⁾, q_d⁽⁴⁾
analytically.  The one documented exception is :func:`step` (paper Fig. 3).

Symbols (SPEC §9)
-----------------
==============  =====================================================  ==========
symbol          meaning                                                unit
==============  =====================================================  ==========
``q_home``      home (rest) configuration, (n,)                        rad
``b(x)``        C⁴ smoothstep 126x⁵ − 420x⁶ + 540x⁷ − 315x⁸ + 70x⁹       –
``a, c, phi``   amplitude, offset, phase of :func:`periodic`, (n,)     rad
``omega``       2π / period                                            rad/s
``r[k]``        k-th time derivative of q_d, k = 0..4                  rad/sᵏ
==============  =====================================================  ==========

Shapes (docs/DESIGN.md): a reference at one instant is ``(5, n)`` with ``r[k]`` the k-th time
derivative; at N instants ``(N, 5, n)``.

Errors: anything that is not a valid C⁴ trajectory raises :class:`TrajectoryError`
(a :class:`ValueError`) with a message that says what is wrong, where, and what would be right.

Modules (one idea each; import the names from ``flexjoint.trajectory``): :mod:`.base` (base
class, smoothstep, checks), :mod:`.shipped` (periodic, point_to_point, step), :mod:`.spline`
(via-point splines), :mod:`.callables` (user functions), :mod:`.check` (:func:`check_c4`); :mod:`.excite` (the excitation trajectories ``segments`` and ``fourier`` for identification); this
module holds the registry :data:`TRAJECTORIES`.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Any, Callable, Mapping

from numpy.typing import ArrayLike

from .base import NDERIV, HomeTrajectory, Trajectory, TrajectoryError, deg, fade_in, smoothstep  # noqa: F401
from .callables import CallableTrajectory
from .check import check_c4
from .excite import fourier, segments
from .shipped import PeriodicTrajectory, PointToPointTrajectory, StepTrajectory, periodic, point_to_point, step
from .spline import ViaPointSpline

__all__ = [
    "TrajectoryError",
    "Trajectory",
    "smoothstep",
    "deg",
    "PeriodicTrajectory",
    "PointToPointTrajectory",
    "StepTrajectory",
    "ViaPointSpline",
    "CallableTrajectory",
    "periodic",
    "point_to_point",
    "step",
    "check_c4",
    "get_trajectory",
    "trajectory_parameters",
    "TRAJECTORIES",
]


# --------------------------------------------------------------------------------------------
# registry
# --------------------------------------------------------------------------------------------
#: Shipped trajectory factories by name (read-only).
TRAJECTORIES: Mapping[str, Callable[..., Trajectory]] = MappingProxyType(
    {"periodic": periodic, "point_to_point": point_to_point, "step": step, "fourier": fourier, "segments": segments}
)


#: keyword arguments a run passes from the robot file (not user parameters of a trajectory)
ROBOT_KEYWORDS = ("q_min", "q_max")


def trajectory_parameters(name: str) -> list[str]:
    """The user parameters of a shipped trajectory (its factory's keywords after ``q_home``).

    Parameters
    ----------
    name : str
        A shipped trajectory's name (see :data:`TRAJECTORIES`).
    """
    import inspect

    factory = TRAJECTORIES[name]
    return [p for p in list(inspect.signature(factory).parameters)[1:] if p not in ROBOT_KEYWORDS]


def get_trajectory(name: str, q_home: ArrayLike, *, q_min: ArrayLike | None = None,
                   q_max: ArrayLike | None = None, **params: Any) -> Trajectory:
    """Build a shipped trajectory by name.

    Parameters
    ----------
    name : {"periodic", "point_to_point", "step"}
        Trajectory kind.
    q_home : array_like, shape (n,)
        Home configuration [rad].
    q_min, q_max : array_like, shape (n,), optional
        The robot's position limits [rad]; factories that take them size their defaults by
        them (:func:`periodic`, :func:`point_to_point` for n ≠ 3).
    **params
        Keyword parameters of the factory (SI units, rad).

    Returns
    -------
    Trajectory

    Raises
    ------
    TrajectoryError
        Unknown name (the message lists the known names) or unknown parameter.
    """
    try:
        factory = TRAJECTORIES[name]
    except (KeyError, TypeError):
        raise TrajectoryError(
            f"unknown trajectory {name!r}; known trajectories: {', '.join(sorted(TRAJECTORIES))}"
        ) from None
    import inspect

    accepted = trajectory_parameters(name)
    unknown = sorted(set(params) - set(accepted))
    if unknown:
        raise TrajectoryError(
            f"trajectory {name!r}: unknown parameter(s) {', '.join(unknown)}; accepted: "
            f"{', '.join(accepted)}"
        )
    sig = inspect.signature(factory).parameters
    limits = {k: v for k, v in (("q_min", q_min), ("q_max", q_max)) if k in sig and v is not None}
    return factory(q_home, **params, **limits)


