"""How a run is stored under ``runs/<run_id>/`` and when a saved run is reused.

Stored signals: every signal of the run except the raw measurements and the higher reference
derivatives (see :data:`DROP_SIGNALS`), at ``store_rate_hz`` (every k-th control sample,
k = round(rate_hz / store_rate_hz); default 1 kHz of the 3 kHz loop) to keep results small.
All numbers of the report are computed from these stored signals.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .spec import RunJob

__all__ = ["DROP_SIGNALS", "MEASUREMENT_SIGNALS", "COMPACT_DROP", "HEALTH_SIGNALS", "store_result", "job_identity",
           "reusable"]

#: not stored (derivable or raw): reference derivatives 2–4, substep counts, raw measurements
DROP_SIGNALS = ("ddq_d", "d3q_d", "d4q_d", "n_sub", "u_cmd", "theta_m", "tau_m", "dtheta_m", "dtau_m", "theta_meas",
                "tau_meas")
#: what the controller received at each control sample (``flexjoint simulate --log-measurements``:
#: ``RunJob.keep`` = these), the motor angle and joint torque as measured (quantised, noisy,
#: delayed) before the controller's own processing; the same values as ``theta_m``, ``tau_m``
MEASUREMENT_SIGNALS = ("theta_meas", "tau_meas")
#: also dropped in compact storage (the reproduction): velocities and sliding variables
COMPACT_DROP = ("dq", "dtheta", "dq_d", "dtheta_d", "s_theta", "s_q")
#: signals a health assessment reads at the full control rate (kept in memory while streaming)
HEALTH_SIGNALS = ("u", "u_cmd")


def _health_assess():
    """The run-health assessment (:func:`flexjoint.sim.health.assess`)."""
    from ..sim.health import assess

    return assess


def store_result(result, directory, *, store_rate_hz=None, rate_hz=None, extra_meta=None, compact=False, keep=()):
    """Save an in-memory result (decimated, without :data:`DROP_SIGNALS`) atomically; return the directory.

    ``compact=True`` also drops :data:`COMPACT_DROP` and stores float32 (7 significant digits:
    ~1e-7 relative, far below the errors reported); every number is computed from what is stored.
    (:func:`execute_job` streams instead, with the same stored content.)

    Parameters
    ----------
    result : RunResult
        The run's result.
    directory : pathlib.Path
        The run directory to write.
    store_rate_hz : float, optional
        Rate of the stored signals [Hz] (default: every sample).
    rate_hz : float, optional
        Control rate of the run [Hz].
    extra_meta : dict, optional
        Entries added to ``meta.json``.
    compact : bool
        Drop :data:`COMPACT_DROP` and store float32.
    keep : sequence of str
        Signals kept although storage normally drops them.
    """
    from ..sim import RunResult

    stride = _stride(store_rate_hz, rate_hz)
    drop = tuple(d for d in DROP_SIGNALS + (COMPACT_DROP if compact else ()) if d not in keep)
    dtype = np.float32 if compact else None
    sig = {k: (v[::stride].astype(dtype) if dtype else v[::stride]) for k, v in result.signals.items()
           if k not in drop}
    meta = dict(result.meta)
    meta.update(_store_meta(stride, rate_hz, compact, int(result.t.size)))
    meta.update(extra_meta or {})
    out = RunResult(t=result.t[::stride], signals=sig, meta=meta, status=result.status, message=result.message)
    return out.save(directory)


def _stride(store_rate_hz, rate_hz) -> int:
    if store_rate_hz and rate_hz:
        return max(1, int(round(rate_hz / store_rate_hz)))
    return 1


def _store_meta(stride, rate_hz, compact, full_samples) -> dict:
    return {"stored_dtype": "float32" if compact else "float64", "stored_every_n_samples": stride,
            "stored_rate_hz": (rate_hz / stride) if rate_hz else None, "full_rate_samples": full_samples}


def job_identity(job: RunJob) -> dict:
    """What must match for a saved run to be reused (:func:`reusable`): the run's key and its
    storage settings (JSON-able). The duration is compared separately (longer is fine).

    Parameters
    ----------
    job : RunJob
        The run.
    """
    from .._json import jsonable as _jsonable  # (light: no simulator import)

    k = job.key
    # a scenario from a file or an inline table is identified by its values (a changed file is a new run)
    sc = k.scenario if isinstance(k.scenario, str) else k.scenario.describe()
    return _jsonable({"robot": k.robot, "scenario": sc, "plant_robot": job.plant_robot,
                      "keep": list(job.keep), "trajectory": [k.trajectory.name,
                      [list(p) for p in k.trajectory.params]], "controller": k.controller,
                      "options": [list(o) for o in k.options], "rate_hz": job.rate_hz,
                      "gains": (job.gains if isinstance(job.gains, str) else
                                [list(g) for g in job.gains] if job.gains else None),
                      "sensors": [list(x) for x in job.sensors] if job.sensors else None,
                      "store_rate_hz": job.store_rate_hz, "compact": job.compact})


def reusable(job: RunJob, runs_dir) -> dict | None:
    """The info of a saved, finished run of ``job`` that can be reused, else None.

    Reused: a complete run directory whose ``meta.json`` has the same :func:`job_identity`, a
    duration ≥ the job's, and a final status (not ``interrupted``, not ``error``: a run that
    failed to build is retried).

    Parameters
    ----------
    job : RunJob
        The run.
    runs_dir : pathlib.Path
        Where saved runs are.
    """
    from ..sim.store import run_dir_state

    d = Path(runs_dir) / job.run_id
    if run_dir_state(d)[0] != "complete":
        return None
    try:
        m = json.loads((d / "meta.json").read_text())
    except (OSError, ValueError):
        return None
    if m.get("run_identity") != job_identity(job) or m.get("status") in ("interrupted", "error", None):
        return None
    if float(m.get("duration") or 0.0) + 1e-9 < job.duration:
        return None
    return {"run_id": job.run_id, "status": m["status"], "message": m.get("message", ""), "path": str(d),
            "wall_time_s": m.get("wall_time_s"), "reused": True}


def _job_meta(job: RunJob) -> dict:
    k = job.key
    return {
        "run_id": job.run_id,
        "used_by": list(job.used_by),
        "scenario_name": str(k.scenario),
        "controller_name": k.controller,
        "controller_options": dict(k.options),
        "trajectory_spec": {"name": k.trajectory.name, "params": k.trajectory.kwargs()},
        "run_identity": job_identity(job),
    }


def _with_measurements(sink):
    """``sink`` receiving also :data:`MEASUREMENT_SIGNALS` (the measured θ, τ under their own names)."""

    def add(k0, t, signals):
        signals = dict(signals)
        signals["theta_meas"] = signals["theta_m"]
        signals["tau_meas"] = signals["tau_m"]
        sink(k0, t, signals)

    return add
