"""Run simulation jobs (in parallel over the cores) and save every result under ``runs/<run_id>/``.

Data flows one way: a job (:class:`~flexjoint.experiments.spec.RunJob`) → the simulator →
``OUT/runs/<run_id>/{signals.parquet, meta.json}``. The report is built from these files only.

Parallelism: a ``ProcessPoolExecutor`` (spawn context, default 2 workers); the numba kernels are
cached on disk (``cache=True``), so a worker pays only the cache load. Workers ignore SIGINT: on
Ctrl-C the main process cancels what has not started, terminates its own workers, and reports the
runs already saved (:class:`Interrupted`). Follow-up tasks (:class:`FollowUp`, e.g. the figures of an
experiment) go to the same workers as soon as the runs they read are saved, so they overlap
the remaining runs instead of waiting for all of them. A run that fails to build (unknown option, missing
controller) or diverges is saved with ``status`` ``"error"`` / ``"diverged"`` and a message; the
other runs go on.

Stored signals: every signal of the run except the raw measurements and the higher reference
derivatives (see :data:`DROP_SIGNALS`), at ``store_rate_hz`` (every k-th control sample,
k = round(rate_hz / store_rate_hz); default 1 kHz of the 3 kHz loop) to keep results small.
All numbers of the report are computed from these stored signals.
"""

from __future__ import annotations

import contextlib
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

from .. import _timeline as _tl
from .spec import RunJob

__all__ = ["DROP_SIGNALS", "FollowUp", "Interrupted", "Pool", "ReportInterrupted", "ResourceError", "build_run", "check_resources",
           "estimate_job", "execute_job", "job_identity", "reusable", "run_jobs", "start_pool", "store_result"]

#: not stored (derivable or raw): reference derivatives 2–4, substep counts, raw measurements
DROP_SIGNALS = ("ddq_d", "d3q_d", "d4q_d", "n_sub", "u_cmd", "theta_m", "tau_m", "dtheta_m", "dtau_m", "theta_meas",
                "tau_meas")
#: what the controller received at each control sample (``flexjoint simulate --log-measurements``:
#: ``RunJob.keep`` = these), the motor angle and joint torque as measured (quantised, noisy,
#: delayed) before the controller's own processing; the same values as ``theta_m``, ``tau_m``
MEASUREMENT_SIGNALS = ("theta_meas", "tau_meas")
#: also dropped in compact storage (the reproduction): velocities and sliding variables
COMPACT_DROP = ("dq", "dtheta", "dq_d", "dtheta_d", "s_theta", "s_q")


_DEFERRED = [False]


def install_interrupt_hook() -> None:
    """Keep a Ctrl-C that Python would otherwise drop with an "Exception ignored ... Traceback"
    (a KeyboardInterrupt raised inside a C callback, e.g. while numba compiles or writes its
    cache): remember it and raise it at the next progress update (:func:`check_interrupt`)."""
    import sys

    prev = sys.unraisablehook
    if getattr(prev, "_flexjoint", False):
        return

    def hook(u):
        if u.exc_type is not None and issubclass(u.exc_type, KeyboardInterrupt):
            _DEFERRED[0] = True
            return
        prev(u)

    hook._flexjoint = True
    sys.unraisablehook = hook


def check_interrupt() -> None:
    """Raise a Ctrl-C remembered by :func:`install_interrupt_hook`."""
    if _DEFERRED[0]:
        _DEFERRED[0] = False
        raise KeyboardInterrupt


class ReportInterrupted(Exception):
    """Ctrl-C while the report of saved runs was built (every run is saved)."""

    def __init__(self, out_dir):
        super().__init__("interrupted while building the report")
        self.out_dir = out_dir


class Interrupted(Exception):
    """Ctrl-C during :func:`run_jobs`; ``finished`` lists the infos of the runs already saved."""

    def __init__(self, finished, runs_dir, partial=(), not_started=()):
        super().__init__("interrupted by the user")
        self.finished = finished
        self.runs_dir = runs_dir
        #: run ids saved with status ``interrupted`` (their samples so far; rerun on resume)
        self.partial = list(partial)
        #: run ids not (or not completely) simulated
        self.not_started = list(not_started)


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
    from ..control.delay import resolve_delay_option
    from ..sim import SensorConfig

    k = job.key
    nominal, sc, plant = _models(k.robot, k.scenario)
    if job.plant_robot is not None:
        plant = _models(job.plant_robot, k.scenario)[2]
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
    # "sensors": the user declares the delay; a scenario may declare it to every controller (ideal)
    opts = resolve_delay_option(k.options, sensors.delay_samples, sc.delay_declared)
    ctrl = make_controller(k.controller, nominal, gains, rate_hz=rate, **opts)
    traj = k.trajectory.build(nominal.q_home, nominal.q_min, nominal.q_max)
    return plant, ctrl, traj, sc, sensors, rate, sc.u_max(plant.model)


def store_result(result, directory, *, store_rate_hz=None, rate_hz=None, extra_meta=None, compact=False, keep=()):
    """Save an in-memory result (decimated, without :data:`DROP_SIGNALS`) atomically; return the directory.

    ``compact=True`` also drops :data:`COMPACT_DROP` and stores float32 (7 significant digits:
    ~1e-7 relative, far below the errors reported); every number is computed from what is stored.
    (:func:`execute_job` streams instead, with the same stored content.)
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
    storage settings (JSON-able). The duration is compared separately (longer is fine)."""
    from ..sim.result import jsonable

    k = job.key
    # a scenario from a file or an inline table is identified by its values (a changed file is a new run)
    sc = k.scenario if isinstance(k.scenario, str) else k.scenario.describe()
    return jsonable({"robot": k.robot, "scenario": sc, "plant_robot": job.plant_robot,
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


class ResourceError(ValueError):
    """A run would not fit in memory or on disk (the message gives the figures and what to change)."""


def _gb(b: float) -> str:
    return f"{b / 1e9:.3g} GB"


def estimate_job(job: RunJob) -> dict:
    """Memory and disk a job needs, before running it.

    Returns
    -------
    dict
        ``samples`` (control samples), ``stored_rows``, ``stored_columns``, ``disk_bytes`` (the
        stored Parquet file: raw values + 10 %; measured 1e3/1e4 s runs: 468 MB / 4.7 GB for
        484 MB / 4.84 GB estimated), ``memory_bytes`` (peak: the chunk
        buffers of the loop, or loading the stored signals for the report, whichever is larger,
        plus ~0.3 GB for the libraries).
    """
    from ..sim.loop import CHUNK_SAMPLES, SLOTS

    plant, ctrl, traj, sc, sensors, rate, u_max = build_run(job)
    n = plant.n
    samples = int(round(job.duration * rate))
    stride = _stride(job.store_rate_hz, rate)
    rows = -(-samples // stride)
    drop = set(DROP_SIGNALS + (COMPACT_DROP if job.compact else ())) - set(job.keep)
    names = {s: n for s in SLOTS if s != "n_sub"}
    names.update({s: n for s in ("q_d", "dq_d", "ddq_d", "d3q_d", "d4q_d", "e_q", "e_theta", "theta_d")
                  + MEASUREMENT_SIGNALS})
    for k, v in (getattr(ctrl, "internals", {}) or {}).items():
        names[k] = n if np.ndim(v) >= 1 else 1
    cols = 1 + sum(w for s, w in names.items() if s not in drop)
    all_cols = 1 + sum(names.values())
    item = 4 if job.compact else 8
    disk = int(rows * (8 + (cols - 1) * item) * 1.1)  # +10 %: Parquet pages/metadata (noisy floats hardly compress)
    chunk = min(samples, CHUNK_SAMPLES) * all_cols * 8 * 3
    if _health_assess() is not None:  # u, u_cmd and q at the control rate, and the assessment's copies
        chunk += samples * (len(HEALTH_SIGNALS) + 1) * n * 8 * 3
    report = rows * (8 + (cols - 1) * item) + rows * n * 8 * 4
    return {"samples": samples, "stored_rows": rows, "stored_columns": cols, "disk_bytes": disk,
            "memory_bytes": int(max(chunk, report) + 3e8), "rate_hz": rate, "stored_rate_hz": rate / stride}


def _available_memory() -> float:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return float(line.split()[1]) * 1024
    except OSError:  # pragma: no cover - not Linux
        pass
    try:
        return float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover
        return float("inf")


def check_resources(jobs, runs_dir, *, workers: int = 1) -> list[dict]:
    """Estimate every job (:func:`estimate_job`) and refuse what cannot fit.

    Raises
    ------
    ResourceError
        A job (or ``workers`` of them at once) needs more than 80 % of the available memory, or
        all jobs together more than 90 % of the free disk space under ``runs_dir``. The message
        names the run, its duration and store rate, the figures and what to change.
    """
    import shutil

    ests = [estimate_job(j) for j in jobs]
    p = Path(runs_dir)
    while not p.exists():
        p = p.parent
    free = shutil.disk_usage(p).free
    mem = _available_memory()
    for j, e in zip(jobs, ests):
        what = (f"run {j.run_id}: duration = {j.duration:g} s at {e['rate_hz']:g} Hz is {e['samples']:.3g} control "
                f"samples, stored at {e['stored_rate_hz']:g} Hz: {e['stored_rows']:.3g} rows x {e['stored_columns']} "
                f"columns")
        if e["memory_bytes"] > 0.8 * mem:
            raise ResourceError(f"{what} needs about {_gb(e['memory_bytes'])} of memory (to build its report), but "
                                f"only {_gb(mem)} is available; expected a shorter duration or a lower "
                                f"store_rate_hz (memory ∝ duration × store rate)")
    disk = sum(e["disk_bytes"] for e in ests)
    if disk > 0.9 * free:
        big = max(zip(jobs, ests), key=lambda x: x[1]["disk_bytes"])
        raise ResourceError(f"the runs need up to {_gb(disk)} of disk (largest: {big[0].run_id}, "
                            f"{big[0].duration:g} s stored at {big[1]['stored_rate_hz']:g} Hz, "
                            f"{_gb(big[1]['disk_bytes'])}), but only {_gb(free)} is free under {p}; expected a shorter "
                            f"duration or a lower store_rate_hz")
    if workers > 1 and len(jobs) > 1:
        top = sorted((e["memory_bytes"] for e in ests), reverse=True)[:workers]
        if sum(top) > 0.8 * mem:
            raise ResourceError(f"{workers} runs at once need about {_gb(sum(top))} of memory, only {_gb(mem)} is "
                                f"available; expected fewer --jobs")
    return ests


def start_offset(job: RunJob) -> tuple[float, int]:
    """``(max |q_d(0) − q_home| [deg], joint index)``: how far the reference starts from the
    posture the simulated robot starts in (at rest at q_home)."""
    plant, ctrl, traj, *_ = build_run(job)
    q0 = np.asarray(plant.model.q_home, float)
    d = np.rad2deg(np.abs(np.asarray(traj.evaluate(0.0))[0] - q0))
    j = int(np.argmax(d))
    return float(d[j]), j


#: signals a health assessment reads at the full control rate (kept in memory while streaming)
HEALTH_SIGNALS = ("u", "u_cmd")


def _health_assess():
    """The run-health assessment (:func:`flexjoint.sim.health.assess`)."""
    from ..sim.health import assess

    return assess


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
    from ..sim.store import RunDirWriter, SignalStream, Tap, tee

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
        tap = Tap(HEALTH_SIGNALS + ("q",)) if assess is not None else None
        sink = stream if tap is None else tee(stream, tap)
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
                tt, hs = tap.result()
                from ..sim.health import health_scale  # (lazy: importing this module stays light)

                h = assess(tt, hs["u"], hs["u_cmd"], u_max, scale=health_scale(u_max, plant.model.tau_max))
            meta["health"] = h
            if h["status"] != "ok":
                status, message = h["status"], h["message"]
            if "q" in hs:
                from ..trajectory.limits import link_limit_violation

                v = link_limit_violation(plant.model, tt, hs["q"])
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


def _with_measurements(sink):
    """``sink`` receiving also :data:`MEASUREMENT_SIGNALS` (the measured θ, τ under their own names)."""

    def add(k0, t, signals):
        signals = dict(signals)
        signals["theta_meas"] = signals["theta_m"]
        signals["tau_meas"] = signals["tau_m"]
        sink(k0, t, signals)

    return add


# -- worker process -------------------------------------------------------------------------------
_QUEUE = None


def _init_worker(queue):
    global _QUEUE
    import atexit

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C
    _QUEUE = queue
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    atexit.register(_exit_now)
    if _tl.enabled():
        t0 = _tl.process_start()
        _tl.event("worker boot", t0 or time.time(), time.time(), time.process_time())


def _exit_now() -> None:
    """A worker's last act (atexit): leave without the interpreter's teardown of numba, LLVM,
    pinocchio and matplotlib (~1 s per worker, that ``reproduce`` waited for at its end). By the
    time atexit runs, the worker has returned from the pool's loop and multiprocessing has flushed
    its queues (every result and progress update is sent); nothing else is left to write (runs
    and figures are committed by atomic renames as they finish)."""
    from .._ctrlc import flush_and_exit

    flush_and_exit(0)


def _worker(job: RunJob, runs_dir: str) -> dict:
    last = [0.0]

    def prog(run_id, k, N):
        now = time.monotonic()
        if _QUEUE is not None and (now - last[0] > 0.2 or k >= N):
            last[0] = now
            _QUEUE.put((run_id, k, N))

    return execute_job(job, runs_dir, prog)


@dataclass
class FollowUp:
    """A task for the run workers that needs some runs saved first: ``fn(*args)`` (picklable,
    module-level) is submitted once every run id in ``needs`` has finished (any status) or was
    reused. :func:`run_jobs` fills ``result`` (or ``error``, a message; ``done`` stays False when
    it never ran, e.g. no pool was started, and the caller does the work itself)."""

    needs: frozenset
    fn: object
    args: tuple = ()
    result: object = None
    error: str | None = None
    done: bool = False


@dataclass
class _Bars:
    progress: object
    tasks: dict
    overall: object


@dataclass
class Pool:
    """Worker processes started before :func:`run_jobs` needs them (:func:`start_pool`): they boot
    (interpreter, imports, the runs' models) while the caller checks resources. Pass it to
    :func:`run_jobs` (``pool=``), which uses and shuts it down; :meth:`shutdown` if it is not used."""

    executor: object
    queue: object
    workers: int

    def shutdown(self, terminate: bool = False) -> None:
        procs = list(getattr(self.executor, "_processes", {}).values())
        self.executor.shutdown(wait=not terminate, cancel_futures=True)
        if terminate:
            for p in procs:  # our own worker processes only
                if p.is_alive():
                    p.terminate()
            for p in procs:
                p.join(timeout=2)


def start_pool(workers: int, jobs=(), *, keys=None, imports=()) -> Pool:
    """Start ``workers`` run workers now (spawn context), each importing the simulator and
    building the models of ``jobs`` (or of the ``(robot, scenario)`` pairs ``keys``) first, so
    that their start-up overlaps what the caller does before :func:`run_jobs` (e.g.
    :func:`check_resources`); ``imports``: further modules their follow-ups use (e.g. the
    figures: matplotlib). Importing this module and calling this is light (no simulator
    import in the caller): ``flexjoint reproduce`` starts its workers first thing."""
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    ex = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_init_worker, initargs=(queue,))
    if keys is None:
        keys = [(j.key.robot, j.key.scenario) for j in jobs]
    keys = tuple(dict.fromkeys(keys))
    with _light_spawn():
        for _ in range(workers):  # one task each: the executor spawns a process per task while none is idle
            ex.submit(_prestart, keys, tuple(imports))
    return Pool(ex, queue, workers)


@contextlib.contextmanager
def _light_spawn():
    """Processes spawned inside do not run the ``flexjoint`` console script again.

    A spawned child first runs the parent's ``__main__`` file (as ``__mp_main__``); for the
    ``flexjoint`` command that is the console script, whose ``from flexjoint.cli import main``
    loads the whole CLI (typer, rich, the sweep and identify commands: ~0.2 s CPU per worker)
    that a worker never uses. Only when ``__main__`` is that script (a ``main`` from
    :mod:`flexjoint.cli` and nothing of its own is submitted to the workers) is its ``__file__``
    hidden while the processes start; any other ``__main__`` (a user's script, pytest) is left
    alone."""
    import sys

    m = sys.modules.get("__main__")
    f = getattr(m, "__file__", None)
    fn = getattr(m, "main", None)
    if (f is None or getattr(m, "__spec__", None) is not None
            or getattr(fn, "__module__", None) != "flexjoint.cli"
            or any(callable(v) and getattr(v, "__module__", None) == m.__name__ for v in vars(m).values())):
        yield
        return
    del m.__file__
    try:
        yield
    finally:
        m.__file__ = f


def _prestart(keys, imports=()) -> None:
    """First task of a :func:`start_pool` worker: the imports and models its runs will need,
    then the modules in ``imports`` (while the caller still checks resources, a worker is idle)."""
    import importlib

    with _tl.span("worker prestart"):
        from .. import control, sim  # noqa: F401

        for robot, scenario in keys:
            try:
                _models(robot, scenario)
            except Exception:  # noqa: BLE001 - the run itself reports a bad robot or scenario
                pass
        for m in imports:
            try:
                importlib.import_module(m)
            except Exception:  # noqa: BLE001 - the task that needs it imports (and reports) it again
                pass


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


def run_jobs(jobs, runs_dir, *, workers: int = 2, show_progress: bool = True, console=None,
             fresh: bool = False, after=(), pool: Pool | None = None) -> list[dict]:
    """Run ``jobs``, ``workers`` at a time, saving each under ``runs_dir``.

    A job whose finished run is already saved with the same identity is reused, not simulated
    again (:func:`reusable`; its info has ``reused = True``), unless ``fresh``.

    Parameters
    ----------
    jobs : list of RunJob
    runs_dir : path
    workers : int
        Parallel processes; 1 = in this process (no pool; used by tests).
    show_progress : bool
        Rich progress bars (one per run, and the total).
    console : rich.console.Console, optional
    fresh : bool
        Simulate every job, even those with a reusable saved run.
    after : sequence of FollowUp
        Tasks run in the worker pool as soon as the runs they need are saved (before the runs
        not yet started: one task per worker is in flight at a time). Only with a pool (``workers > 1`` and more than
        one job to run); otherwise they are left undone.
    pool : Pool, optional
        Workers already started by :func:`start_pool` (used instead of a new pool of ``workers``;
        shut down here in every case).

    Returns
    -------
    list of dict
        One info per job (``run_id, status, message, path, wall_time_s``; ``finished_at``, the
        ``time.perf_counter()`` when it was saved, for the runs simulated now), in ``jobs`` order.

    Raises
    ------
    Interrupted
        On Ctrl-C, with the runs already saved.
    """
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    runs_dir = Path(runs_dir)
    runs_dir.mkdir(parents=True, exist_ok=True)
    infos: dict[str, dict] = {}
    all_jobs = list(jobs)
    for j in all_jobs:
        info = None if fresh else reusable(j, runs_dir)
        if info is not None:
            infos[j.run_id] = info
    jobs = [j for j in all_jobs if j.run_id not in infos]

    def _interrupted():
        fin = [infos[j.run_id] for j in all_jobs if j.run_id in infos]
        partial = []
        for j in jobs:
            if j.run_id not in infos:
                try:
                    m = json.loads((runs_dir / j.run_id / "meta.json").read_text())
                    if m.get("status") == "interrupted" and m.get("run_identity") == job_identity(j):
                        partial.append(j.run_id)
                except (OSError, ValueError):
                    pass
        rest = [j.run_id for j in all_jobs if j.run_id not in infos]
        return Interrupted(fin, runs_dir, partial=partial, not_started=rest)
    prog = Progress(TextColumn("{task.description:<44}"), BarColumn(), TextColumn("{task.percentage:>5.1f} %"),
                    TimeElapsedColumn(), console=console, disable=not show_progress, transient=False)
    with prog:
        nre = len(all_jobs) - len(jobs)
        overall = prog.add_task(f"all runs ({len(all_jobs)}{f', {nre} reused' if nre else ''})",
                                total=len(all_jobs), completed=nre)
        tasks = {j.run_id: prog.add_task(f"  {j.run_id} ({j.duration:g} s)", total=1000, visible=True)
                 for j in jobs}

        def upd(run_id, k, N):
            check_interrupt()
            prog.update(tasks[run_id], completed=1000 * k / max(N, 1))

        def done(info):
            info["finished_at"] = time.perf_counter()  # follow-ups may still run after the last run
            infos[info["run_id"]] = info
            st = info["status"]
            desc = f"  {info['run_id']} [{'green' if st == 'ok' else 'red'}]{st}[/]"
            prog.update(tasks[info["run_id"]], completed=1000, description=desc)
            prog.advance(overall)

        if pool is not None and (not jobs or len(jobs) <= 1):
            pool.shutdown()  # nothing to run in parallel
            pool = None
        if not jobs:
            pass
        elif pool is None and (workers <= 1 or len(jobs) <= 1):
            try:
                for j in jobs:
                    check_interrupt()
                    done(execute_job(j, runs_dir, upd))
            except KeyboardInterrupt:
                raise _interrupted() from None
        else:
            import multiprocessing as mp

            if pool is not None:
                ex, queue, workers = pool.executor, pool.queue, pool.workers
            else:
                ctx = mp.get_context("spawn")
                queue = ctx.Queue()
                ex = ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=ctx,
                                         initializer=_init_worker, initargs=(queue,))
            try:
                # at most one task per worker in flight, so a follow-up whose runs are saved goes
                # before the runs not yet started (the figures of an experiment are drawn while
                # other runs go on, not all at the end)
                todo, waiting, pending, follow = _spread_controllers(jobs), list(after), {}, {}
                known = {j.run_id for j in all_jobs}  # a need outside these is a run saved earlier (or missing)
                slots = min(workers, len(jobs))

                def feed():
                    while len(pending) + len(follow) < slots:
                        fu = next((fu for fu in waiting if all(r in infos or r not in known for r in fu.needs)), None)
                        if fu is not None:
                            waiting.remove(fu)
                            try:
                                follow[ex.submit(fu.fn, *fu.args)] = fu
                            except Exception as e:  # noqa: BLE001 - a broken pool: the caller does it
                                fu.error = repr(e)
                        elif todo:
                            j = todo.pop(0)
                            try:
                                pending[ex.submit(_worker, j, str(runs_dir))] = j
                            except Exception as e:  # noqa: BLE001 - a broken pool: report, go on
                                done({"run_id": j.run_id, "status": "error", "message": f"worker failed: {e!r}",
                                      "path": str(runs_dir / j.run_id), "wall_time_s": None})
                        else:
                            return

                with _light_spawn():  # a new executor spawns its processes on these first submits
                    feed()
                while pending or follow:
                    check_interrupt()
                    fin, _ = wait(list(pending) + list(follow), timeout=0.1, return_when=FIRST_COMPLETED)
                    _drain(queue, upd)
                    for f in fin:
                        if f in follow:
                            fu = follow.pop(f)
                            try:
                                fu.result, fu.done = f.result(), True
                            except Exception as e:  # noqa: BLE001 - the caller redoes it (and reports)
                                fu.error = repr(e)
                            continue
                        j = pending.pop(f)
                        try:
                            done(f.result())
                        except Exception as e:  # noqa: BLE001 - a crashed worker: report, go on
                            done({"run_id": j.run_id, "status": "error", "message": f"worker failed: {e!r}",
                                  "path": str(runs_dir / j.run_id), "wall_time_s": None})
                    feed()
                _drain(queue, upd)
                with _tl.span("pool shutdown"):  # the idle workers exit while the caller goes on (report)
                    ex.shutdown(wait=False)
            except KeyboardInterrupt:
                procs = list(getattr(ex, "_processes", {}).values())
                ex.shutdown(wait=False, cancel_futures=True)
                for p in procs:  # our own worker processes only
                    if p.is_alive():
                        p.terminate()
                for p in procs:
                    p.join(timeout=2)
                raise _interrupted() from None
    return [infos[j.run_id] for j in all_jobs]


def _drain(queue, upd):
    import queue as _q

    while True:
        try:
            run_id, k, N = queue.get_nowait()
        except (_q.Empty, EOFError, OSError):
            return
        upd(run_id, k, N)
