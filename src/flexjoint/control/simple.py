"""A minimal motor-side PD with constant gravity feed-forward (benchmarks, examples, tests).

    u = g(q₀) + k_P (θ₀ + (q_d − q₀) − θ) + k_D (q̇_d − θ̇),   θ₀ = q₀ + K⁻¹ g(q₀)

It shows the cost of the simulator itself (no model evaluation in the loop), and how a
controller offers a compiled step (:class:`flexjoint.compiler.runner.CompiledStep`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..compiler.runner import CompiledStep

__all__ = ["ConstantGravityPD"]


@njit(cache=True)
def _pd_kernel(t, meas, ref, u, state):
    p, ibuf = state  # p rows: k_P, k_D, g0, theta0, q0
    n = u.shape[0]
    for i in range(n):
        th_d = p[3, i] + ref[0, i] - p[4, i]
        u[i] = p[2, i] + p[0, i] * (th_d - meas[0, i]) + p[1, i] * (ref[1, i] - meas[2, i])
        ibuf[0, i] = th_d


class ConstantGravityPD:
    """Motor PD around the equilibrium of ``q0`` (default: home) with constant gravity torque.

    Parameters
    ----------
    model : RobotModel
        Nominal robot.
    k_P : float or array_like
        Proportional gain [Nm/rad].
    k_D : float or array_like
        Derivative gain [Nm s/rad].
    q0 : array_like, optional
        Posture whose gravity torque is fed forward [rad].
    """

    def __init__(self, model, k_P=800.0, k_D=40.0, q0=None):
        n = model.n
        q0 = model.q_home if q0 is None else np.asarray(q0, float)
        g0 = model.g(q0)
        self._p = np.ascontiguousarray(np.stack([np.broadcast_to(k_P, n), np.broadcast_to(k_D, n), g0, q0 + g0 / model.K, q0]).astype(float))
        self._ibuf = np.zeros((1, n))
        self.internals = {"theta_d": self._ibuf[0]}
        self._u = np.zeros(n)

    def reset(self, t0, measurement):
        """No state to reset.

        Parameters
        ----------
        t0 : float
            Start time [s].
        measurement : Measurement
            The first measurement.
        """

    def step(self, t, measurement, reference):
        """Motor torque [Nm] at time ``t``.

        Parameters
        ----------
        t : float
            Time [s].
        measurement : Measurement
            This sample's measurement.
        reference : (5, n) ndarray
            Reference jets q_d … q_d⁽⁴⁾ (only q_d, q̇_d are used).
        """
        _pd_kernel(t, measurement.buf, reference, self._u, (self._p, self._ibuf))
        return self._u

    def compiled(self) -> CompiledStep:
        """The compiled step for the fully compiled loop."""
        return CompiledStep(_pd_kernel, (self._p, self._ibuf), self._ibuf, ("theta_d",))

    def describe(self) -> dict:
        """JSON-able description."""
        return {"name": "constant_gravity_pd", "k_P": self._p[0].tolist(), "k_D": self._p[1].tolist()}
