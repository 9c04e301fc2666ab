"""One run: build it, simulate it streaming its signals to disk, assess its health, save it."""

from __future__ import annotations

import time
import traceback
from pathlib import Path

import numpy as np

from .. import _timeline as _tl
from .jobs import build_run
from .spec import RunJob
from .storage import (COMPACT_DROP, DROP_SIGNALS, MEASUREMENT_SIGNALS, _health_assess, _job_meta,
                      _store_meta, _stride, _with_measurements)

__all__ = ["execute_job"]


class _LinkLimitWatch:
    """A ``simulate`` sink: the first sample of ``q`` past the position limits
    (:func:`flexjoint.trajectory.limits.link_limit_violation` of each chunk until one is found: the
    same earliest sample as over the whole run, at the memory of one chunk)."""

    def __init__(self, model):
        self.model, self.violation, self.next_k = model, None, 0

    def __call__(self, k0, t, signals) -> None:
        skip = max(0, self.next_k - int(k0))
        self.next_k = max(self.next_k, int(k0) + len(t))
        if self.violation is not None or skip >= len(t) or "q" not in signals:
            return
        from ..trajectory.limits import link_limit_violation

        self.violation = link_limit_violation(self.model, np.asarray(t)[skip:], np.asarray(signals["q"])[skip:])


def execute_job(job: RunJob, runs_dir, progress=None) -> dict:
    """Build, simulate and save one run; never raises for a bad run (status ``error``).

    The signals are streamed to disk while the run goes (:class:`flexjoint.sim.store.SignalStream`,
    at the job's store rate), into a hidden temporary directory renamed to ``runs_dir/<run_id>``
    once ``meta.json`` is written: the run directory is complete or absent. A Ctrl-C (in this
    process) keeps the samples so far as a complete run with status ``interrupted`` and then
    re-raises ``KeyboardInterrupt``.

    Parameters
    ----------
    job : RunJob
    runs_dir : path
        Parent directory; the run goes to ``runs_dir/<run_id>``.
    progress : callable(run_id, k, N), optional

    Returns
    -------
    dict
        ``run_id, status, message, path, wall_time_s``.
    """
    from ..sim import RunResult
    from ..sim.store import RunDirWriter, SignalStream, tee

    d = Path(runs_dir) / job.run_id
    t0 = time.perf_counter()
    w = RunDirWriter(d)
    try:
        try:
            with _tl.span("build", run=job.run_id):
                plant, ctrl, traj, sc, sensors, rate, u_max = build_run(job)
        except Exception as e:  # noqa: BLE001 - any build failure is reported, the other runs go on
            msg = f"{type(e).__name__}: {e}"
            meta = {**_job_meta(job), "status": "error", "message": msg, "traceback": traceback.format_exc(),
                    "duration": job.duration}
            RunResult(np.zeros(0), {}, meta=meta, status="error", message=msg).save_meta(w.tmp)
            w.commit()
            return {"run_id": job.run_id, "status": "error", "message": msg, "path": str(d),
                    "wall_time_s": time.perf_counter() - t0}
        from ..sim import simulate

        cb = None
        if progress is not None:
            cb = lambda k, N: progress(job.run_id, k, N)  # noqa: E731
        stride = _stride(job.store_rate_hz, rate)
        stream = SignalStream(w.tmp / "signals.parquet", stride=stride,
                              drop=tuple(d for d in DROP_SIGNALS + (COMPACT_DROP if job.compact else ()) if d not in job.keep),
                              dtype=np.float32 if job.compact else None)
        assess = _health_assess()
        tap = None
        if assess is not None:
            from ..sim.health import HealthMonitor, health_scale  # (lazy: importing this module stays light)

            tap = HealthMonitor(int(round(job.duration * rate)), rate, u_max,
                                scale=health_scale(u_max, plant.model.tau_max), assess_fn=assess)
        limits = _LinkLimitWatch(plant.model) if assess is not None else None
        sink = stream if tap is None else tee(stream, tap, limits)
        if any(m in job.keep for m in MEASUREMENT_SIGNALS):
            sink = _with_measurements(sink)
        with _tl.span("simulate", run=job.run_id):
            res = simulate(plant, ctrl, traj, job.duration, rate_hz=rate, sensors=sensors, u_max=u_max,
                           progress=cb, meta={**_job_meta(job), "scenario": sc.describe()}, sink=sink)
        with _tl.span("stream close", run=job.run_id):
            stream.close()
        meta = dict(res.meta)
        meta.pop("streamed", None)
        meta.update(_store_meta(stride, rate, job.compact, int(res.meta["samples"])))
        status, message = res.status, res.message
        if tap is not None and status == "ok":  # the same assessment as an in-memory run
            with _tl.span("assess", run=job.run_id):
                h = tap.result()
            meta["health"] = h
            if h["status"] != "ok":
                status, message = h["status"], h["message"]
            v = limits.violation
            if v is not None:
                meta["link_limit"] = {"joint": v.joint, "name": v.name, "t": v.t, "q_deg": v.value,
                                      "limit_deg": v.limit}
                if status == "ok":
                    status = "limit"
                    message = (f"joint {v.joint} ({v.name}): the link angle reaches {v.value:.6g} deg at "
                               f"t = {v.t:.4g} s, past its position limit {v.limit:.6g} deg")
        res = RunResult(np.zeros(0), {}, meta=meta, status=status, message=message)
        res.save_meta(w.tmp)
        w.commit()
    except BaseException:
        w.abort()
        raise
    if res.status == "interrupted":
        raise KeyboardInterrupt
    return {"run_id": job.run_id, "status": res.status, "message": res.message, "path": str(d),
            "wall_time_s": time.perf_counter() - t0}
