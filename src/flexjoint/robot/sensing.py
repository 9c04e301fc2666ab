"""The robot's sensors as data: what they measure, their resolution and noise, and the filters
of the derivative estimates — one schema for the simulator (:mod:`flexjoint.sim.sensors`), the
stability analysis (:mod:`flexjoint.control.stability`), scenario files and run configurations.

- :class:`SensorConfig`: the settings (frozen dataclass, validated on construction);
- :class:`SensorsTable`: the same fields as they appear in a TOML table (every one optional;
  a scenario or run configuration fills in what it gives);
- :func:`lowpass_alpha`: the gain of the derivative filters;
- :class:`Measurement`: what a controller sees at one sample.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

__all__ = ["SensorConfig", "SensorsTable", "Measurement", "lowpass_alpha"]


@dataclass(frozen=True)
class SensorConfig:
    """Sensor and filter settings (defaults: ideal sensors with the paper's filters).

    Parameters
    ----------
    encoder_quantum : float
        Motor-position resolution [rad, link side]; 0 = none. Paper robot: 2π/(2¹⁶·160).
    torque_noise_std : float
        Standard deviation of white torque-sensor noise [Nm]; 0 = none.
    torque_quantum : float
        Torque-sensor resolution [Nm]; 0 = none.
    derivatives : {"filtered", "exact"}
        Filtered backward differences (as on the robot) or the exact derivatives (verification).
    dtheta_cutoff_hz, dtau_cutoff_hz : float
        First-order low-pass cut-offs [Hz] of the velocity and torque-rate estimates (paper: 200, 100).
    delay_samples : int
        Transport delay of the measurements [samples].
    seed : int
        Seed of the noise generator.
    """

    encoder_quantum: float = 0.0
    torque_noise_std: float = 0.0
    torque_quantum: float = 0.0
    derivatives: Literal["filtered", "exact"] = "filtered"
    dtheta_cutoff_hz: float = 200.0
    dtau_cutoff_hz: float = 100.0
    delay_samples: int = 0
    seed: int = 0

    def __post_init__(self):
        for name in ("encoder_quantum", "torque_noise_std", "torque_quantum"):
            v = getattr(self, name)
            if not np.isfinite(v) or v < 0:
                raise ValueError(f"sensors.{name} must be finite and >= 0, got {v}")
        for name in ("dtheta_cutoff_hz", "dtau_cutoff_hz"):
            v = getattr(self, name)
            if not np.isfinite(v) or v <= 0:
                raise ValueError(f"sensors.{name} must be > 0 Hz, got {v}")
        if self.derivatives not in ("filtered", "exact"):
            raise ValueError(f"sensors.derivatives must be 'filtered' or 'exact', got {self.derivatives!r}")
        if int(self.delay_samples) != self.delay_samples or self.delay_samples < 0:
            raise ValueError(f"sensors.delay_samples must be an integer >= 0, got {self.delay_samples}")

    def to_dict(self) -> dict:
        """JSON-able dict."""
        return dict(self.__dict__)


def lowpass_alpha(cutoff_hz: float, T: float) -> float:
    """Gain α of the matched-pole first-order low-pass ``y += α (x − y)`` at period ``T`` [s].

    Parameters
    ----------
    cutoff_hz : float
        Cut-off frequency [Hz] (``inf``: α = 1, no filter).
    T : float
        Sample time [s].
    """
    return 1.0 - np.exp(-2.0 * np.pi * cutoff_hz * T)


class Measurement:
    """What the controller sees at one sample: views into one (4, n) buffer.

    Attributes ``theta`` [rad], ``tau`` [Nm], ``dtheta`` [rad/s], ``dtau`` [Nm/s], ``t`` [s].
    The simulator overwrites the buffer every sample: a controller must copy what it keeps.

    Parameters
    ----------
    n : int
        Number of joints.
    """

    __slots__ = ("buf", "theta", "tau", "dtheta", "dtau", "t")

    def __init__(self, n: int):
        self.buf = np.zeros((4, n))
        self.theta, self.tau, self.dtheta, self.dtau = self.buf
        self.t = 0.0

    @classmethod
    def from_arrays(cls, theta, tau, dtheta, dtau, t=0.0) -> "Measurement":
        """A measurement holding copies of the given arrays.

        Parameters
        ----------
        theta : (n,) array_like
            Motor angle [rad].
        tau : (n,) array_like
            Joint torque [N m].
        dtheta : (n,) array_like
            Motor velocity [rad/s].
        dtau : (n,) array_like
            Torque rate [N m/s].
        t : float
            Time [s].
        """
        m = cls(np.size(theta))
        m.buf[0], m.buf[1], m.buf[2], m.buf[3] = theta, tau, dtheta, dtau
        m.t = t
        return m


_Pos = Annotated[float, Field(gt=0, allow_inf_nan=False)]
_NonNeg = Annotated[float, Field(ge=0, allow_inf_nan=False)]


class SensorsTable(BaseModel):
    """A ``[sensors]`` table of a scenario or run configuration: the :class:`SensorConfig` fields,
    each optional (``None``: not given; unknown keys are refused)."""

    # strict: a string, a boolean or a float where a number, a flag or an integer is expected is an
    # error (lax parsing would read "5" as 5, 1 as true, 2.0 as 2); an integer is a number
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)

    encoder_quantum: _NonNeg | None = None
    torque_noise_std: _NonNeg | None = None
    torque_quantum: _NonNeg | None = None
    derivatives: Literal["filtered", "exact"] | None = None
    dtheta_cutoff_hz: _Pos | None = None
    dtau_cutoff_hz: _Pos | None = None
    delay_samples: Annotated[int, Field(ge=0)] | None = None
    seed: int | None = None
