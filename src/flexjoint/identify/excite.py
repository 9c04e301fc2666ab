"""Excitation design: trajectories that make friction and rigid-body parameters identifiable.

Both designs are written as run configurations that ``flexjoint simulate`` runs (the trajectory
kinds ``segments`` and ``fourier`` of :mod:`flexjoint.trajectory.excite`); a real robot can run
the same trajectory (``q_d`` in the run's signals, or evaluate it from the TOML).

- :func:`friction_excitation`: every joint at once, constant-velocity strokes at logarithmically
  spaced speeds in both directions (each stroke long enough for the bristle state to settle,
  ≥ 8 h_z/σ₀ of the robot file's friction), over a wide range of the joint so that the gravity
  load |τ| — the load term f_l|τ| — varies at constant velocity, then small back-and-forth
  presliding motions of 0.15…3 × h_z/σ₀.
- :func:`rigid_excitation`: a band-limited Fourier series per joint (Swevers et al.), optimised
  for the condition number of the stacked base regressor (columns scaled to unit norm) within
  position, velocity and acceleration limits.

Symbols: ``z_ss = h_z/σ₀`` steady bristle deflection [rad], ``R`` half range of motion [rad].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from ..robot import rbd
from ..trajectory.excite import fourier, segments
from .rigid import base_columns, stacked_regressor

__all__ = ["friction_excitation", "rigid_excitation", "ExcitationDesign", "design_to_toml"]


@dataclass(frozen=True)
class ExcitationDesign:
    """A designed excitation: the trajectory parameters for a run config and its figures of merit.

    Attributes
    ----------
    kind : str
        ``"segments"`` or ``"fourier"`` (trajectory name).
    params : dict
        Trajectory parameters (SI, rad; flat lists).
    duration : float
        Run length [s].
    identifiability : dict
        Predicted identifiability (JSON-able): speeds, |τ| ranges, condition numbers, ...
    """

    kind: str
    params: dict
    duration: float
    identifiability: dict


def _half_range(model, frac=0.5, cap=0.5):
    lo = np.asarray(model.q_min) - model.q_home
    hi = np.asarray(model.q_max) - model.q_home
    R = np.minimum(np.minimum(-lo, hi) * 0.8, cap)
    R = np.where(np.isfinite(R), R, cap)
    return np.maximum(R, 0.02)


def friction_excitation(model, *, speeds=None, stroke_s: float = 2.0, presliding=(0.15, 0.4, 0.8, 1.5, 3.0),
                        presliding_half_period: float = 0.5, blend: float = 0.2) -> ExcitationDesign:
    """Constant-velocity strokes and presliding motions of every joint at once.

    Parameters
    ----------
    model : RobotModel
        The robot (nominal friction only sizes the strokes and amplitudes).
    speeds : sequence of float, optional
        Stroke speeds [rad/s]; default 0.02 … 1.0 rad/s, 7 logarithmically spaced values
        (capped at 0.8 × the URDF velocity limit).
    stroke_s : float
        Target stroke duration [s] (longer at low speed, so that each stroke covers ≥ 8 z_ss).
    presliding : sequence of float
        Presliding amplitudes in multiples of each joint's z_ss = f_s/σ₀.
    presliding_half_period : float
        Duration of one presliding stroke [s].
    blend : float
        Velocity blend width [s].

    Returns
    -------
    ExcitationDesign
    """
    n = model.n
    fr = model.friction
    vlim = np.asarray(model.pin_model.velocityLimit, float)
    vmax = float(np.min(np.where(vlim > 0, 0.8 * vlim, 1.0)))
    if speeds is None:
        speeds = np.logspace(math.log10(0.02), math.log10(min(1.0, vmax)), 7)
    speeds = np.asarray(speeds, float)
    R = _half_range(model)
    zss = np.maximum(fr.f_s, fr.f_c) / fr.sigma0
    Lmin = np.maximum(8.0 * zss, 0.02)
    times = [1.0]
    pts = [np.zeros(n)]
    levels = []
    for v in speeds:
        T = max(float(np.max(Lmin / v)), min(stroke_s, float(np.min(2 * R / v))))
        L = np.minimum(v * T, 2 * R)
        # to +L/2, to −L/2, to +L/2 at the level's speed (the first leg from where we are)
        for target in (0.5 * L, -0.5 * L, 0.5 * L):
            d = float(np.max(np.abs(target - pts[-1]) / np.maximum(L / T, 1e-9)))
            times.append(times[-1] + max(d, 2 * blend))
            pts.append(target.copy())
        levels.append({"speed_rad_s": (L / T).tolist(), "stroke_rad": L.tolist(), "stroke_s": T})
    # back to the centre, rest, then presliding back-and-forth
    times.append(times[-1] + max(float(np.max(np.abs(pts[-1]) / 0.2)), 0.5))
    pts.append(np.zeros(n))
    times.append(times[-1] + 1.0)
    pts.append(np.zeros(n))
    P = presliding_half_period
    for a in presliding:
        A = a * zss
        for s in (1, -1, 1, -1):
            times.append(times[-1] + (P if len(pts) and not np.any(pts[-1]) and s == 1 else 2 * P))
            pts.append(s * A)
        times.append(times[-1] + P)
        pts.append(np.zeros(n))
    times.append(times[-1] + 1.0)
    pts.append(np.zeros(n))
    times = np.array(times)
    offs = np.array(pts)
    traj = segments(model.q_home, times, offs.reshape(-1), blend=blend, duration=float(times[-1] + 1.0))
    # predicted load variation at constant velocity: gravity torque along the strokes
    tt = np.linspace(0, traj.duration, 4000)
    r = traj.evaluate_many(tt)
    g = np.array([rbd.gravity_torque(model.tree, q) for q in r[:, 0]])
    ident = {
        "levels": levels,
        "presliding_amplitudes_rad": [(a * zss).tolist() for a in presliding],
        "abs_gravity_torque_range_Nm": [[float(np.min(np.abs(g[:, i]))), float(np.max(np.abs(g[:, i])))]
                                        for i in range(n)],
        "max_speed_rad_s": np.max(np.abs(r[:, 1]), axis=0).tolist(),
        "max_accel_rad_s2": np.max(np.abs(r[:, 2]), axis=0).tolist(),
        "note": ("f_l is identifiable for a joint only if |tau| varies at constant velocity: joints without "
                 "gravity load (|g| range ~0) see |tau| only through accelerations and coupling; the identification "
                 "says so when it cannot separate f_l from f_c"),
    }
    params = {"times": times.tolist(), "offsets": offs.reshape(-1).tolist(), "blend": blend,
              "duration": traj.duration}
    return ExcitationDesign("segments", params, traj.duration, ident)


def _scaled_cond(W):
    Wn = W / (np.linalg.norm(W, axis=0) + 1e-300)
    s = np.linalg.svd(Wn, compute_uv=False)
    return float(s[0] / max(s[-1], 1e-300))


def rigid_excitation(model, *, harmonics: int = 5, period: float = 8.0, periods: int = 3, ramp: float = 2.0,
                     qd_max=None, qdd_max: float = 4.0, range_frac: float = 0.5, iters: int | None = None,
                     seed: int = 0, samples: int | None = None) -> ExcitationDesign:
    """Fourier-series excitation optimised for the condition number of the base regressor.

    Parameters
    ----------
    model : RobotModel
    harmonics : int
        Harmonics per joint H (highest frequency H/period Hz).
    period : float
        Fundamental period [s].
    periods : int
        Periods in the run (after the fade-in).
    ramp : float
        Fade-in [s].
    qd_max : float or array, optional
        Velocity limit [rad/s] (default 0.6 × URDF limit, at most 1.5).
    qdd_max : float
        Acceleration limit [rad/s²].
    range_frac : float
        Fraction of the distance from q_home to the nearer joint limit the motion may use (≤ 0.6 rad).
    iters : int, optional
        Optimiser iterations (L-BFGS-B with numerical gradients); default 40 for n ≤ 3 joints,
        15 otherwise (each iteration costs 2nH + 1 cost evaluations).
    seed : int
        Seed of the random starting coefficients.
    samples : int, optional
        Time samples per period for the regressor in the cost; default 120 for n ≤ 3, else 60.

    Returns
    -------
    ExcitationDesign
        ``identifiability`` has the condition number of the stacked, column-scaled base regressor
        before/after optimisation and the base-parameter count.
    """
    n, H = model.n, int(harmonics)
    iters = (40 if n <= 3 else 15) if iters is None else int(iters)
    samples = (120 if n <= 3 else 60) if samples is None else int(samples)
    rng = np.random.default_rng(seed)
    vlim = np.asarray(model.pin_model.velocityLimit, float)
    if qd_max is None:
        qd_max = np.minimum(np.where(vlim > 0, 0.6 * vlim, 1.0), 1.5)
    qd_max = np.broadcast_to(np.asarray(qd_max, float), (n,))
    R = _half_range(model, cap=0.6) * range_frac / 0.5
    R = np.minimum(R, 0.6)
    cols = base_columns(model.tree)
    ts = np.linspace(0.0, period, samples, endpoint=False) + ramp + 0.0
    w = 2 * np.pi / period
    hh = np.arange(1, H + 1)

    def traj_of(x):
        a = x[: n * H].reshape(n, H)
        b = x[n * H:].reshape(n, H)
        return fourier(model.q_home, a, b, period=period, ramp=ramp, duration=ramp + periods * period)

    def series(x):
        a = x[: n * H].reshape(n, H)
        b = x[n * H:].reshape(n, H)
        ph = np.outer(ts, hh * w)
        S, C = np.sin(ph), np.cos(ph)
        q = S @ a.T + C @ b.T
        qd = (C * (hh * w)) @ a.T - (S * (hh * w)) @ b.T
        qdd = -(S * (hh * w) ** 2) @ a.T - (C * (hh * w) ** 2) @ b.T
        return q, qd, qdd

    def viol(x):
        q, qd, qdd = series(x)
        v = (np.maximum(np.abs(q) / R - 1, 0) ** 2).sum() + (np.maximum(np.abs(qd) / qd_max - 1, 0) ** 2).sum() \
            + (np.maximum(np.abs(qdd) / qdd_max - 1, 0) ** 2).sum()
        return v

    def cost(x):
        q, qd, qdd = series(x)
        W = stacked_regressor(model.tree, q + model.q_home, qd, qdd)[:, cols]
        return math.log(_scaled_cond(W)) + 1e3 * viol(x)

    # random start scaled into the limits (amplitudes ∝ 1/h: smooth)
    x0 = rng.standard_normal(2 * n * H) * np.tile(np.repeat(R, H) / np.tile(hh, n), 2) * 0.5
    for _ in range(60):
        if viol(x0) == 0:
            break
        x0 *= 0.85
    c0 = cost(x0)
    sol = minimize(cost, x0, method="L-BFGS-B", options={"maxiter": iters, "maxfun": iters * (2 * n * H + 2) * 2})
    x = sol.x
    for _ in range(60):  # strictly inside the limits
        if viol(x) == 0:
            break
        x *= 0.98
    traj = traj_of(x)
    # check the whole run (fade-in included) on a fine grid
    tt = np.linspace(0, traj.duration, int(traj.duration * 200) + 1)
    r = traj.evaluate_many(tt)
    dq = r[:, 0] - model.q_home
    W = stacked_regressor(model.tree, r[::20, 0], r[::20, 1], r[::20, 2])[:, cols]
    ident = {
        "base_parameters": int(len(cols)),
        "condition_number_scaled": _scaled_cond(W),
        "condition_number_start": float(math.exp(min(c0, 700))),
        "max_abs_offset_rad": np.max(np.abs(dq), axis=0).tolist(),
        "max_speed_rad_s": np.max(np.abs(r[:, 1]), axis=0).tolist(),
        "max_accel_rad_s2": np.max(np.abs(r[:, 2]), axis=0).tolist(),
        "limits": {"range_rad": R.tolist(), "qd_max": qd_max.tolist(), "qdd_max": qdd_max},
    }
    params = {"a": x[: n * H].tolist(), "b": x[n * H:].tolist(), "period": period, "ramp": ramp,
              "duration": traj.duration}
    return ExcitationDesign("fourier", params, traj.duration, ident)


def _toml_val(v):
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_val(x) for x in v) + "]"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    return '"' + str(v).replace("\\", "\\\\").replace('"', '\\"') + '"'


def design_to_toml(design: ExcitationDesign, robot: str, scenario: str = "paper", controller: str = "cascaded",
                   title: str = "") -> str:
    """A ``flexjoint simulate`` run configuration for a design (all trajectory values in rad, s).

    Parameters
    ----------
    design : ExcitationDesign
        The designed excitation (:func:`friction_excitation` or :func:`rigid_excitation`).
    robot : str
        Robot of the run configuration (shipped name or robot file path).
    scenario : str
        Scenario of the run (default ``"paper"``).
    controller : str
        Controller that tracks the excitation (default ``"cascaded"``).
    title : str
        Comment line at the top of the file (default: a generic one).
    """
    lines = [f"# {title}" if title else "# excitation for identification (flexjoint excite)",
             "# trajectory values in rad and s (offsets relative to the robot's q_home)",
             f"robot = {_toml_val(robot)}",
             f"scenario = {_toml_val(scenario)}",
             f"duration = {design.duration!r}",
             "store_rate_hz = 1000.0",
             "",
             "[controller]",
             f"name = {_toml_val(controller)}",
             "",
             "[trajectory]",
             f"name = {_toml_val(design.kind)}",
             "[trajectory.params]"]
    for k, v in design.params.items():
        lines.append(f"{k} = {_toml_val(v)}")
    return "\n".join(lines) + "\n"
