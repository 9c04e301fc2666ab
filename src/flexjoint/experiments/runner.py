"""Run simulation jobs (in parallel over the cores) and save every result under ``runs/<run_id>/``.

Data flows one way: a job (:class:`~flexjoint.experiments.spec.RunJob`) → the simulator →
``OUT/runs/<run_id>/{signals.parquet, meta.json}``. The report is built from these files only.

Parallelism: a ``ProcessPoolExecutor`` (spawn context, default 2 workers); the numba kernels are
cached on disk (``cache=True``), so a worker pays only the cache load. Workers ignore SIGINT: on
Ctrl-C the main process cancels what has not started, terminates its own workers, and reports the
runs already saved (:class:`Interrupted`). A run that fails to build (unknown option, missing
controller) or diverges is saved with ``status`` ``"error"`` / ``"diverged"`` and a message; the
other runs go on.

Stored signals: every signal of the run except the raw measurements and the higher reference
derivatives (see :data:`DROP_SIGNALS`), at ``store_rate_hz`` (every k-th control sample,
k = round(rate_hz / store_rate_hz); default 1 kHz of the 3 kHz loop) to keep results small.
All numbers of the report are computed from these stored signals.
"""

from __future__ import annotations

import functools
import json
import os
import signal
import time
import traceback
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .spec import RunJob

__all__ = ["DROP_SIGNALS", "Interrupted", "build_run", "execute_job", "run_jobs", "store_result"]

#: not stored (derivable or raw): reference derivatives 2–4, substep counts, raw measurements
DROP_SIGNALS = ("ddq_d", "d3q_d", "d4q_d", "n_sub", "u_cmd", "theta_m", "tau_m", "dtheta_m", "dtau_m")
#: also dropped in compact storage (the reproduction): velocities and sliding variables
COMPACT_DROP = ("dq", "dtheta", "dq_d", "dtheta_d", "s_theta", "s_q")


class Interrupted(Exception):
    """Ctrl-C during :func:`run_jobs`; ``finished`` lists the infos of the runs already saved."""

    def __init__(self, finished, runs_dir):
        super().__init__("interrupted by the user")
        self.finished = finished
        self.runs_dir = runs_dir


@functools.lru_cache(maxsize=8)
def _models(robot: str, scenario: str):
    from .. import load_robot
    from ..sim import Plant, get_scenario

    nominal = load_robot(robot)
    sc = get_scenario(scenario)
    return nominal, sc, Plant(sc.plant_model(nominal))


def build_run(job: RunJob):
    """Everything a run needs: ``(plant, controller, trajectory, scenario, sensors, rate_hz, u_max)``.

    Raises
    ------
    ValueError, ImportError
        Unknown robot/scenario/controller/option or invalid gains/trajectory (clear messages).
    """
    from ..control import make_controller
    from ..sim import SensorConfig

    k = job.key
    nominal, sc, plant = _models(k.robot, k.scenario)
    rate = float(job.rate_hz or sc.rate_hz)
    sensors = sc.sensors
    if job.sensors:
        sensors = replace(sensors, **dict(job.sensors))
        sensors = SensorConfig(**sensors.to_dict())  # re-validate
    gains = None
    if isinstance(job.gains, str):  # a named gain design ("robust")
        gains = job.gains
    elif job.gains is not None:
        gains = {kk: np.asarray(v, float) for kk, v in job.gains}
    ctrl = make_controller(k.controller, nominal, gains, rate_hz=rate, **dict(k.options))
    traj = k.trajectory.build(nominal.q_home)
    return plant, ctrl, traj, sc, sensors, rate, sc.u_max(plant.model)


def store_result(result, directory, *, store_rate_hz=None, rate_hz=None, extra_meta=None, compact=False):
    """Save a result (decimated, without :data:`DROP_SIGNALS`) and return the directory.

    ``compact=True`` also drops :data:`COMPACT_DROP` and stores float32 (7 significant digits:
    ~1e-7 relative, far below the errors reported); every number is computed from what is stored.
    """
    from ..sim import RunResult

    stride = 1
    if store_rate_hz and rate_hz:
        stride = max(1, int(round(rate_hz / store_rate_hz)))
    drop = DROP_SIGNALS + (COMPACT_DROP if compact else ())
    dtype = np.float32 if compact else None
    sig = {k: (v[::stride].astype(dtype) if dtype else v[::stride]) for k, v in result.signals.items()
           if k not in drop}
    meta = dict(result.meta)
    meta["stored_dtype"] = "float32" if compact else "float64"
    meta.update(extra_meta or {})
    meta["stored_every_n_samples"] = stride
    meta["stored_rate_hz"] = (rate_hz / stride) if rate_hz else None
    meta["full_rate_samples"] = int(result.t.size)
    out = RunResult(t=result.t[::stride], signals=sig, meta=meta, status=result.status, message=result.message)
    return out.save(directory)


def _job_meta(job: RunJob) -> dict:
    k = job.key
    return {
        "run_id": job.run_id,
        "used_by": list(job.used_by),
        "scenario_name": k.scenario,
        "controller_name": k.controller,
        "controller_options": dict(k.options),
        "trajectory_spec": {"name": k.trajectory.name, "params": k.trajectory.kwargs()},
    }


def execute_job(job: RunJob, runs_dir, progress=None) -> dict:
    """Build, simulate and save one run; never raises for a bad run (status ``error``).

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
    d = Path(runs_dir) / job.run_id
    t0 = time.perf_counter()
    try:
        plant, ctrl, traj, sc, sensors, rate, u_max = build_run(job)
    except Exception as e:  # noqa: BLE001 - any build failure is reported, the other runs go on
        d.mkdir(parents=True, exist_ok=True)
        msg = f"{type(e).__name__}: {e}"
        meta = {**_job_meta(job), "status": "error", "message": msg, "traceback": traceback.format_exc()}
        (d / "meta.json").write_text(json.dumps(meta, indent=2, default=str))
        (d / "signals.parquet").unlink(missing_ok=True)
        return {"run_id": job.run_id, "status": "error", "message": msg, "path": str(d),
                "wall_time_s": time.perf_counter() - t0}
    from ..sim import simulate

    cb = None
    if progress is not None:
        cb = lambda k, N: progress(job.run_id, k, N)  # noqa: E731
    res = simulate(plant, ctrl, traj, job.duration, rate_hz=rate, sensors=sensors, u_max=u_max,
                   progress=cb, meta={**_job_meta(job), "scenario": sc.describe()})
    store_result(res, d, store_rate_hz=job.store_rate_hz, rate_hz=rate, compact=job.compact)
    return {"run_id": job.run_id, "status": res.status, "message": res.message, "path": str(d),
            "wall_time_s": time.perf_counter() - t0}


# -- worker process -------------------------------------------------------------------------------
_QUEUE = None


def _init_worker(queue):
    global _QUEUE
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C
    _QUEUE = queue
    os.environ.setdefault("OMP_NUM_THREADS", "1")


def _worker(job: RunJob, runs_dir: str) -> dict:
    last = [0.0]

    def prog(run_id, k, N):
        now = time.monotonic()
        if _QUEUE is not None and (now - last[0] > 0.2 or k >= N):
            last[0] = now
            _QUEUE.put((run_id, k, N))

    return execute_job(job, runs_dir, prog)


@dataclass
class _Bars:
    progress: object
    tasks: dict
    overall: object


def _spread_controllers(jobs):
    """Submission order for the pool: the first job of each controller kind first, then the rest
    in the given order (longest first). On a fresh install the workers then compile *different*
    numba kernels at the same time and load each other's from the disk cache afterwards, instead
    of both compiling the same one (a cold start is mostly compilation)."""
    first, rest, seen = [], [], set()
    for j in jobs:
        (rest if j.key.controller in seen else first).append(j)
        seen.add(j.key.controller)
    return first + rest


def run_jobs(jobs, runs_dir, *, workers: int = 2, show_progress: bool = True, console=None) -> list[dict]:
    """Run ``jobs``, ``workers`` at a time, saving each under ``runs_dir``.

    Parameters
    ----------
    jobs : list of RunJob
    runs_dir : path
    workers : int
        Parallel processes; 1 = in this process (no pool; used by tests).
    show_progress : bool
        Rich progress bars (one per run, and the total).
    console : rich.console.Console, optional

    Returns
    -------
    list of dict
        One info per job (``run_id, status, message, path, wall_time_s``), in ``jobs`` order.

    Raises
    ------
    Interrupted
        On Ctrl-C, with the runs already saved.
    """
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    runs_dir = Path(runs_dir)
    runs_dir.mkdir(parents=True, exist_ok=True)
    infos: dict[str, dict] = {}
    prog = Progress(TextColumn("{task.description:<44}"), BarColumn(), TextColumn("{task.percentage:>5.1f} %"),
                    TimeElapsedColumn(), console=console, disable=not show_progress, transient=False)
    with prog:
        overall = prog.add_task(f"all runs ({len(jobs)})", total=len(jobs))
        tasks = {j.run_id: prog.add_task(f"  {j.run_id} ({j.duration:g} s)", total=1000, visible=True)
                 for j in jobs}

        def upd(run_id, k, N):
            prog.update(tasks[run_id], completed=1000 * k / max(N, 1))

        def done(info):
            infos[info["run_id"]] = info
            st = info["status"]
            desc = f"  {info['run_id']} [{'green' if st == 'ok' else 'red'}]{st}[/]"
            prog.update(tasks[info["run_id"]], completed=1000, description=desc)
            prog.advance(overall)

        if workers <= 1 or len(jobs) <= 1:
            try:
                for j in jobs:
                    done(execute_job(j, runs_dir, upd))
            except KeyboardInterrupt:
                raise Interrupted([infos[j.run_id] for j in jobs if j.run_id in infos], runs_dir) from None
        else:
            import multiprocessing as mp

            ctx = mp.get_context("spawn")
            queue = ctx.Queue()
            ex = ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=ctx,
                                     initializer=_init_worker, initargs=(queue,))
            try:
                pending = {ex.submit(_worker, j, str(runs_dir)): j for j in _spread_controllers(jobs)}
                while pending:
                    fin, _ = wait(pending, timeout=0.1, return_when=FIRST_COMPLETED)
                    _drain(queue, upd)
                    for f in fin:
                        j = pending.pop(f)
                        try:
                            done(f.result())
                        except Exception as e:  # noqa: BLE001 - a crashed worker: report, go on
                            done({"run_id": j.run_id, "status": "error", "message": f"worker failed: {e!r}",
                                  "path": str(runs_dir / j.run_id), "wall_time_s": None})
                _drain(queue, upd)
                ex.shutdown(wait=True)
            except KeyboardInterrupt:
                procs = list(getattr(ex, "_processes", {}).values())
                ex.shutdown(wait=False, cancel_futures=True)
                for p in procs:  # our own worker processes only
                    if p.is_alive():
                        p.terminate()
                for p in procs:
                    p.join(timeout=2)
                raise Interrupted([infos[j.run_id] for j in jobs if j.run_id in infos], runs_dir) from None
    return [infos[j.run_id] for j in jobs]


def _drain(queue, upd):
    import queue as _q

    while True:
        try:
            run_id, k, N = queue.get_nowait()
        except (_q.Empty, EOFError, OSError):
            return
        upd(run_id, k, N)
