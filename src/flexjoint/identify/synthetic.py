"""A realistic rigid-joint robot log, for tests and benchmarks of identification without a robot.

A 7-axis rigid-joint arm (any shipped robot, usually ``panda``) whose true inertial parameters
differ from its URDF (every body scaled by a random factor, a payload at the tool), driven
along a random band-limited trajectory; the log holds only what a torque-controlled arm records:

- ``q``: encoder noise (σ = ``q_noise``) on the true angle;
- ``tau``: link torque sensor = rigid-body torque + per-joint Coulomb f_c tanh(q̇/ε) and viscous
  f_v q̇ friction (not in the URDF) + a constant sensor offset + white noise (σ = ``tau_noise``);
- ``dq``: the logger's own backward difference of the noisy q over the *nominal* step;
- ``t``: irregular sampling (uniform jitter of ±``jitter`` × T) and randomly dropped samples.

Everything comes from one seeded ``numpy.random.Generator``.
"""

from __future__ import annotations

import numpy as np

from ..robot import rbd
from ..trajectory.excite import fourier
from .logs import Log

__all__ = ["rigid_joint_log"]


def rigid_joint_log(model, duration: float = 20.0, rate_hz: float = 1000.0, *, seed: int = 0,
                    payload: float = 1.5, body_scale: float = 0.15, q_noise: float = 2e-5, tau_noise: float = 0.05,
                    jitter: float = 0.2, drop: float = 0.01, amplitude: float = 0.35, period: float = 10.0,
                    harmonics: int = 4):
    """Generate a rigid-joint log and the truth behind it.

    Parameters
    ----------
    model : RobotModel
        Nominal robot (its URDF is "the nominal model").
    duration, rate_hz : float
        Length [s] and nominal sampling rate [Hz].
    seed : int
    payload : float
        Point mass at the tool point [kg] (unknown to the URDF).
    body_scale : float
        Each body's 10 parameters are multiplied by 1 + U(−body_scale, body_scale) (keeps them
        physically consistent).
    q_noise, tau_noise : float
        Position [rad] and torque [Nm] noise σ.
    jitter : float
        Time-stamp jitter as a fraction of the step.
    drop : float
        Fraction of samples dropped.
    amplitude : float
        Largest Fourier amplitude per joint [rad].
    period : float
        Fundamental period [s].
    harmonics : int

    Returns
    -------
    (Log, dict)
        The log and the truth: ``pi`` (10n,), ``f_c``, ``f_v``, ``offset`` (n,), ``tree``.
    """
    rng = np.random.default_rng(seed)
    n = model.n
    tree = rbd.tree_with_point_mass(model.tree, model.tool_joint, payload, np.asarray(model.tool_point))
    scale = 1.0 + rng.uniform(-body_scale, body_scale, n)
    tree = tree._replace(mass=tree.mass * scale, Ic=tree.Ic * scale[:, None, None])
    pi = np.asarray(rbd.tree_params(tree), float)
    hh = np.arange(1, harmonics + 1)
    a = rng.standard_normal((n, harmonics)) * amplitude / hh / 2.0
    b = rng.standard_normal((n, harmonics)) * amplitude / hh / 2.0
    lo = np.asarray(model.q_min) - model.q_home
    hi = np.asarray(model.q_max) - model.q_home
    traj = fourier(model.q_home, a, b, period=period, ramp=1.0, duration=duration)
    T = 1.0 / rate_hz
    N = int(duration * rate_hz)
    t = np.arange(N) * T + rng.uniform(-jitter, jitter, N) * T
    t[0] = 0.0
    keep = rng.random(N) >= drop
    keep[:2] = True
    t = t[keep]
    r = traj.evaluate_many(t)
    q, dq, ddq = r[:, 0], r[:, 1], r[:, 2]
    if np.any(q - model.q_home < lo) or np.any(q - model.q_home > hi):
        raise ValueError("rigid_joint_log: the random trajectory leaves the joint limits; lower amplitude")
    tau = np.array([rbd.rnea(tree, q[k], dq[k], ddq[k]) for k in range(t.size)])
    f_c = rng.uniform(0.3, 1.5, n)
    f_v = rng.uniform(0.2, 1.0, n)
    off = rng.uniform(-0.5, 0.5, n)
    tau = tau + f_c * np.tanh(dq / 0.01) + f_v * dq + off + rng.normal(0, tau_noise, tau.shape)
    qm = q + rng.normal(0, q_noise, q.shape)
    dqm = np.vstack([np.zeros((1, n)), np.diff(qm, axis=0) / T])
    return Log(t, qm, tau, dqm, source="synthetic rigid-joint log"), {"pi": pi, "f_c": f_c, "f_v": f_v,
                                                                        "offset": off, "tree": tree}
