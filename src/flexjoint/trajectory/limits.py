r"""A reference against a robot's limits: position, velocity and (estimated) motor torque.

:func:`reference_violations` samples a reference q_d(t) over a run (1 ms steps, at most 20 000
samples plus the end point) and reports, per joint and kind, the first sample past a limit:

* position: q_d outside [q_min, q_max] (the robot file's ``q_min_deg``/``q_max_deg``, else the
  URDF/MJCF limits; a continuous joint has none);
* velocity: |q̇_d| above the joint's velocity limit (``velocity_limit``, else the file's);
* torque: the motor torque the reference needs, estimated on the nominal model as
  u ≈ M(q_d)q̈_d + C(q_d, q̇_d)q̇_d + g(q_d) + J q̈_d + f_c + f_v|q̇_d| (rigid-body inverse
  dynamics plus the motor inertia and steady-state friction; the elastic deflection's
  derivatives are left out), above ``torque_limit``.

Joints are numbered from 1 in the messages, times in s, angles in degrees.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["LimitViolation", "reference_violations", "link_limit_violation"]


@dataclass(frozen=True)
class LimitViolation:
    """The first sample of a reference past one limit of one joint.

    Attributes
    ----------
    joint : int
        1-based joint number.
    name : str
        Joint name.
    kind : str
        ``"position"``, ``"velocity"`` or ``"torque"``.
    t : float
        Time of the first sample past the limit [s].
    value, limit : float
        The reference's value and the limit there (deg, deg/s or Nm).
    """

    joint: int
    name: str
    kind: str
    t: float
    value: float
    limit: float

    def message(self) -> str:
        """One line naming the joint (1-based), the time, the value and the limit."""
        unit = {"position": "deg", "velocity": "deg/s", "torque": "Nm"}[self.kind]
        what = {"position": "reaches", "velocity": "moves at", "torque": "needs about"}[self.kind]
        side = "upper" if self.value > 0 or self.kind != "position" else "lower"
        if self.kind == "position":
            side = "upper" if self.value > self.limit else "lower"
        return (f"joint {self.joint} ({self.name}): the reference {what} {self.value:.6g} {unit} at t = {self.t:.4g} s, "
                f"past its {side + ' ' if self.kind == 'position' else ''}{self.kind} limit {self.limit:.6g} {unit}")


def _times(duration: float) -> np.ndarray:
    n = int(min(20000, max(2, np.ceil(duration / 1e-3))))
    return np.linspace(0.0, duration, n + 1)


def reference_violations(model, trajectory, duration: float, *, kinds=("position", "velocity", "torque")) -> list[LimitViolation]:
    """Limits of ``model`` the reference passes within ``duration`` (module docstring).

    Parameters
    ----------
    model : RobotModel
        The nominal robot (limits, J, friction, rigid-body model).
    trajectory : Trajectory
        The reference (``evaluate_many`` gives q_d and its derivatives).
    duration : float
        Run length [s].
    kinds : sequence of str
        Which limits to check.

    Returns
    -------
    list of LimitViolation
        At most one per joint and kind, in joint order.
    """
    import pinocchio as pin

    ts = _times(float(duration))
    R = trajectory.evaluate_many(ts)  # (N, 5, n)
    q, dq, ddq = R[:, 0], R[:, 1], R[:, 2]
    out: list[LimitViolation] = []
    names = model.joint_names

    def first(mask, col):
        k = np.flatnonzero(mask[:, col])
        return int(k[0]) if k.size else None

    if "position" in kinds:
        lo, hi = np.asarray(model.q_min, float), np.asarray(model.q_max, float)
        bad = (q < lo - 1e-9) | (q > hi + 1e-9)
        for i in range(model.n):
            k = first(bad, i)
            if k is not None:
                lim = hi[i] if q[k, i] > hi[i] else lo[i]
                out.append(LimitViolation(i + 1, names[i], "position", float(ts[k]), float(np.rad2deg(q[k, i])),
                                          float(np.rad2deg(lim))))
    if "velocity" in kinds:
        vmax = np.asarray(model.dq_max, float)
        bad = np.abs(dq) > vmax * (1 + 1e-9)
        for i in range(model.n):
            k = first(bad, i)
            if k is not None:
                out.append(LimitViolation(i + 1, names[i], "velocity", float(ts[k]), float(np.rad2deg(abs(dq[k, i]))),
                                          float(np.rad2deg(vmax[i]))))
    if "torque" in kinds and np.any(np.isfinite(model.tau_max)):
        pm = model.pin_model
        data = pm.createData()
        J = np.asarray(model.J, float)
        fc = np.asarray(model.friction.f_c, float)
        fv = np.asarray(model.friction.f_v, float)
        tau = np.empty_like(q)
        for k in range(ts.size):
            tau[k] = pin.rnea(pm, data, q[k], dq[k], ddq[k])
        u = np.abs(tau + J * ddq) + (fc * (np.abs(dq) > 0)) + fv * np.abs(dq)
        umax = np.asarray(model.tau_max, float)
        bad = u > umax
        for i in range(model.n):
            k = first(bad, i)
            if k is not None:
                out.append(LimitViolation(i + 1, names[i], "torque", float(ts[k]), float(u[k, i]), float(umax[i])))
    out.sort(key=lambda v: (v.joint, ("position", "velocity", "torque").index(v.kind)))
    return out


def link_limit_violation(model, t, q) -> LimitViolation | None:
    """The first sample of a simulated link angle signal outside the position limits, or None.

    Parameters
    ----------
    model : RobotModel
        The robot (its ``q_min``, ``q_max``).
    t : array_like (N,)
        Sample times [s].
    q : array_like (N, n)
        Link angles [rad].

    Returns
    -------
    LimitViolation or None
        The earliest sample past a limit over all joints.
    """
    q = np.asarray(q, float)
    t = np.asarray(t, float)
    if q.size == 0:
        return None
    lo, hi = np.asarray(model.q_min, float), np.asarray(model.q_max, float)
    bad = (q < lo - 1e-9) | (q > hi + 1e-9)
    if not bad.any():
        return None
    rows = np.where(bad.any(axis=0), bad.argmax(axis=0), q.shape[0])
    i = int(np.argmin(rows))
    k = int(rows[i])
    lim = hi[i] if q[k, i] > hi[i] else lo[i]
    return LimitViolation(i + 1, model.joint_names[i], "position", float(t[k]), float(np.rad2deg(q[k, i])),
                          float(np.rad2deg(lim)))
