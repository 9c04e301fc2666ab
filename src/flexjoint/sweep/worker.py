"""One sweep run in a worker: build (with per-process caches), simulate, reduce to one table row.

A worker process keeps, between runs, the loaded robot (URDF parsed once), the sampled reference
trajectory of each (trajectory, duration, rate) and, of course, numba's compiled kernels; per run
it builds only the plant of the run's scenario and a fresh controller (both well under a
millisecond on miro3), so the per-run overhead beyond the simulation is small (see
``benchmarks/bench_sweep.py``). No figure and no signal file is written per run unless the sweep
asked for signals.
"""

from __future__ import annotations

import functools
import os
import time

import numpy as np

__all__ = ["run_task", "row_metrics", "health_columns"]


@functools.lru_cache(maxsize=4)
def _nominal(robot: str):
    from .. import load_robot

    return load_robot(robot)


class _CachedTrajectory:
    """A trajectory whose ``evaluate_many`` on the run's sample times is computed once per process."""

    def __init__(self, traj, n):
        self._traj = traj
        self.n = n
        self.duration = getattr(traj, "duration", None)
        self._t = None
        self._refs = None

    def evaluate(self, t):
        return self._traj.evaluate(t)

    def evaluate_many(self, ts):
        if self._t is None or self._t.shape != ts.shape or not np.array_equal(self._t, ts):
            self._t = ts.copy()
            self._refs = np.ascontiguousarray(self._traj.evaluate_many(ts))
        return self._refs

    def describe(self):
        return self._traj.describe() if hasattr(self._traj, "describe") else str(self._traj)


@functools.lru_cache(maxsize=8)
def _trajectory(robot: str, tspec):
    m = _nominal(robot)
    return _CachedTrajectory(tspec.build(m.q_home, m.q_min, m.q_max), m.n)


def health_columns(health) -> dict:
    """Flatten ``result.meta["health"]`` (if the simulator provides one) into ``health.*`` columns.

    Parameters
    ----------
    health : dict or None
        ``result.meta["health"]``.
    """
    out = {}

    def walk(prefix, v):
        if isinstance(v, dict):
            for k, x in v.items():
                walk(f"{prefix}.{k}", x)
        elif isinstance(v, (bool, int, float, str, np.bool_, np.integer, np.floating)) or v is None:
            out[prefix] = v.item() if hasattr(v, "item") else v
        elif isinstance(v, (list, tuple, np.ndarray)):
            a = list(np.asarray(v).ravel().tolist()) if not isinstance(v, (list, tuple)) else list(v)
            if all(isinstance(x, (bool, int, float, str)) for x in a):
                for j, x in enumerate(a):
                    out[f"{prefix}_{j + 1}"] = x
    if isinstance(health, dict):
        walk("health", health)
    return out


def row_metrics(res, window, u_max, rate_hz) -> dict:
    """The metric columns of one run, computed on every control sample of ``res``.

    ``rmse_e_theta_deg_j``, ``rmse_e_q_deg_j`` (window), ``max_abs_e_theta_deg_j``,
    ``max_abs_e_q_deg_j`` (window), ``max_abs_u_Nm_j`` (applied command, whole run),
    ``time_at_limit_s_j`` (time the *commanded* |u_j| was at or beyond u_max_j, whole run) and
    ``time_at_limit_s`` (any joint), joints numbered from 1. A run that stopped before the window
    gets NaN errors.

    Parameters
    ----------
    res : RunResult
        The run.
    window : (float, float)
        Metric window [s].
    u_max : (n,) array_like
        Torque limits [N m].
    rate_hz : float
        Control rate [Hz].
    """
    n = len(u_max)
    out = {}
    t0, t1 = window
    # the samples with t0 <= t <= t1 (as RunResult.window), as a slice: no mask copies
    i0 = int(np.searchsorted(res.t, t0 - 1e-12, side="left"))
    i1 = int(np.searchsorted(res.t, t1 + 1e-12, side="right"))
    r2d = 180.0 / np.pi
    for sig in ("e_theta", "e_q"):
        if i1 > i0:
            x = res.signals[sig][i0:i1]
            r = np.sqrt(np.einsum("ij,ij->j", x, x) / (i1 - i0)) * r2d
            mx = np.max(np.abs(x), axis=0) * r2d
        else:
            r = mx = np.full(n, np.nan)
        for j in range(n):
            out[f"rmse_{sig}_deg_{j + 1}"] = float(r[j])
        for j in range(n):
            out[f"max_abs_{sig}_deg_{j + 1}"] = float(mx[j])
    N = res.t.size
    umax = np.asarray(u_max, float)
    T = 1.0 / rate_hz
    if N:
        u = res.signals["u"]
        uc = res.signals.get("u_cmd", u)
        umx = np.max(np.abs(u), axis=0)
        at = (uc >= umax * (1.0 - 1e-12)) | (uc <= -umax * (1.0 - 1e-12))
        cnt = np.count_nonzero(at, axis=0)
        anyc = int(np.count_nonzero(at.any(axis=1)))
    else:
        umx, cnt, anyc = np.full(n, np.nan), np.zeros(n, int), 0
    for j in range(n):
        out[f"max_abs_u_Nm_{j + 1}"] = float(umx[j])
    for j in range(n):
        out[f"time_at_limit_s_{j + 1}"] = float(cnt[j] * T)
    out["time_at_limit_s"] = float(anyc * T)
    out["simulated_s"] = float(N * T)
    return out


def run_task(task) -> dict:
    """Simulate one :class:`~flexjoint.sweep.spec.RunTask` and return its row (never raises for a
    bad run: ``status = "error"`` with the message).

    Parameters
    ----------
    task : RunTask
        The run to simulate.
    """
    wall0 = time.perf_counter()
    cpu0 = time.process_time()
    row = {"run": task.index, "plant": task.plant, "controller": task.controller,
           "controller_name": task.controller_name}
    for k, v in task.values:
        row[k] = v
    row["task_key"] = task.key
    try:
        from ..control import make_controller
        from ..sim import Plant, simulate

        nominal = _nominal(task.robot)
        sc = task.scenario
        plant = Plant(sc.plant_model(nominal))
        gains = None if task.gains is None else {k: np.asarray(v, float) for k, v in task.gains}
        from ..control.delay import resolve_delay_option

        opts = resolve_delay_option(dict(task.options), sc.sensors.delay_samples, sc.delay_declared)
        ctrl = make_controller(task.controller_name, nominal, gains, rate_hz=sc.rate_hz, **opts)
        traj = _trajectory(task.robot, task.trajectory)
        u_max = sc.u_max(plant.model)
        build_s = time.perf_counter() - wall0
        res = simulate(plant, ctrl, traj, task.duration, rate_hz=sc.rate_hz, sensors=sc.sensors, u_max=u_max)
        row["status"] = res.status
        row["message"] = res.message
        row.update(row_metrics(res, task.window, u_max, sc.rate_hz))
        row.update(health_columns(res.meta.get("health")))
        row["sim_wall_time_s"] = float(res.meta.get("wall_time_s", np.nan))
        row["build_time_s"] = build_s
        if task.signals_dir:
            from ..experiments.runner import store_result

            store_result(res, os.path.join(task.signals_dir, f"run_{task.index:06d}"), store_rate_hz=1000.0,
                         rate_hz=sc.rate_hz, compact=True,
                         extra_meta={"sweep_run": task.index, "controller_label": task.controller,
                                     "scenario": sc.describe(), "values": dict(task.values)})
    except Exception as e:  # noqa: BLE001 - a failed run is a row with its message; the others go on
        row["status"] = "error"
        row["message"] = f"{type(e).__name__}: {e}"
    row["wall_time_s"] = time.perf_counter() - wall0
    row["cpu_time_s"] = time.process_time() - cpu0
    return row
