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

One concept a module: :mod:`.jobs` (what a run needs), :mod:`.storage` (how it is stored and
reused), :mod:`.resources` (what it needs of memory and disk), :mod:`.execute` (one run),
:mod:`.interrupts` (Ctrl-C), :mod:`.pool` (the worker processes); this module schedules the runs
and their follow-ups over the workers with progress bars (:func:`run_jobs`) and gives the names
of them all.
"""

from __future__ import annotations

import json
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path

from .. import _timeline as _tl
from .execute import execute_job
from .interrupts import Interrupted, ReportInterrupted, check_interrupt, install_interrupt_hook
from .jobs import build_run, start_offset
from .pool import FollowUp, Pool, _init_worker, _light_spawn, _worker, start_pool
from .resources import ResourceError, check_resources, estimate_job
from .storage import (COMPACT_DROP, DROP_SIGNALS, HEALTH_SIGNALS, MEASUREMENT_SIGNALS, job_identity, reusable,
                      store_result)

__all__ = ["COMPACT_DROP", "DROP_SIGNALS", "FollowUp", "HEALTH_SIGNALS", "Interrupted", "MEASUREMENT_SIGNALS", "Pool",
           "ReportInterrupted", "ResourceError", "build_run", "check_interrupt", "check_resources", "estimate_job",
           "execute_job", "install_interrupt_hook", "job_identity", "reusable", "run_jobs", "start_offset",
           "start_pool", "store_result"]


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
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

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
