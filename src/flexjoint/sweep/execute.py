"""Executing a sweep: local worker processes (default), a Dask cluster, or in-process; resume.

Every run is independent and deterministic (its seeds come from the sweep seed and the run
index, see :mod:`flexjoint.sweep.spec`), so the table is the same bit for bit whichever executor
runs it and however many workers it has (only the timing columns differ).

Rows are written to ``OUT/runs.parquet`` as they finish (rewritten atomically at most every
``flush_s`` seconds, and at the end). On Ctrl-C the finished rows are written and
:class:`SweepInterrupted` is raised; running the same sweep into the same directory again
reuses every row whose ``task_key`` (a hash of everything that determines the run) matches and
runs only the missing ones.
"""

from __future__ import annotations

import os
import signal
import time
from concurrent.futures import FIRST_COMPLETED, Executor, ProcessPoolExecutor, wait
from pathlib import Path

import numpy as np

from .worker import run_task

__all__ = ["run", "SweepInterrupted", "SweepOutputError", "TIMING_COLUMNS", "load_rows"]

#: columns that depend on the machine, not on the sweep (left out when comparing tables)
TIMING_COLUMNS = ("wall_time_s", "sim_wall_time_s", "build_time_s", "cpu_time_s")


def _check_interrupt():
    """Raise a Ctrl-C that Python dropped inside a C callback (e.g. a pyarrow destructor while a
    row was written) and the CLI's hook remembered (:func:`flexjoint.experiments.runner.check_interrupt`)."""
    from ..experiments.interrupts import check_interrupt

    check_interrupt()


class SweepInterrupted(Exception):
    """Ctrl-C during a sweep; ``table`` holds the finished rows (also written to ``runs.parquet``).

    Parameters
    ----------
    table : list of dict
        The finished rows.
    path : pathlib.Path or None
        Where they were written.
    """

    def __init__(self, table, path):
        super().__init__("interrupted by the user")
        self.table = table
        self.path = path


def _init_worker():
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C
    os.environ.setdefault("OMP_NUM_THREADS", "1")


def _frame(rows):
    import pandas as pd

    if not rows:
        return pd.DataFrame()
    df = pd.DataFrame(sorted(rows, key=lambda r: r["run"]))
    return df.reset_index(drop=True)


class SweepOutputError(OSError):
    """``runs.parquet`` could not be written (read-only, full disk, ...): the finished rows were
    saved in :attr:`saved` instead (a temporary directory), so no finished run is lost.

    Parameters
    ----------
    path : pathlib.Path
        The ``runs.parquet`` that could not be written.
    saved : pathlib.Path
        Where the rows were saved instead.
    rows : int
        Number of finished rows.
    cause : OSError
        The error of the write.
    """

    def __init__(self, path, saved, rows: int, cause: OSError):
        super().__init__(cause.errno, f"{path}: cannot write ({cause.strerror or cause}); the {rows} finished "
                                      f"run(s) are saved in {saved}")
        self.path, self.saved = path, saved


def _write(rows, path: Path):
    """Write the rows to ``path`` atomically (a temporary sibling, then renamed); if that fails,
    into a new temporary directory instead (:class:`SweepOutputError` says where)."""
    df = _frame(rows)
    tmp = path.with_suffix(".parquet.tmp")
    try:
        df.to_parquet(tmp, index=False)
        os.replace(tmp, path)
    except OSError as e:
        from .._outputs import fallback_dir

        try:
            tmp.unlink(missing_ok=True)
        except OSError:
            pass
        saved = fallback_dir("sweep") / path.name
        df.to_parquet(saved, index=False)
        raise SweepOutputError(path, saved, len(df), e) from None
    return df


def load_rows(path) -> list[dict]:
    """The rows of an existing ``runs.parquet`` (empty list if none).

    Parameters
    ----------
    path : pathlib.Path
        The ``runs.parquet`` file.
    """
    import pandas as pd

    p = Path(path)
    if not p.exists():
        return []
    df = pd.read_parquet(p)
    rows = []
    for r in df.to_dict("records"):
        rows.append({k: v for k, v in r.items() if not (isinstance(v, float) and np.isnan(v) and k.startswith("health."))})
    return rows


class _Dask:
    """Adapter: a ``distributed.Client`` (an address, ``"local"`` = a new LocalCluster, or a client)."""

    def __init__(self, scheduler, workers):
        from distributed import Client, LocalCluster

        self.cluster = None
        self.own = True
        if hasattr(scheduler, "submit") and hasattr(scheduler, "gather"):
            self.client, self.own = scheduler, False
        elif scheduler == "local":
            self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                        dashboard_address=None, silence_logs=50)
            self.client = Client(self.cluster)
        else:
            self.client = Client(scheduler, timeout="10s")
        self.workers = len(self.client.scheduler_info().get("workers", {})) or workers

    def run(self, tasks, on_row, stop):
        from distributed import as_completed

        futs = [self.client.submit(run_task, t, pure=False, key=f"flexjoint-run-{t.index}-{t.key}") for t in tasks]
        try:
            for fut in as_completed(futs):
                on_row(fut.result())
                _check_interrupt()
        except KeyboardInterrupt:
            self.client.cancel(futs)
            raise

    def close(self):
        if self.own:
            self.client.close()
            if self.cluster is not None:
                self.cluster.close()


class _Pool:
    """Adapter: local worker processes (spawn), or a given ``concurrent.futures.Executor``."""

    def __init__(self, executor, workers):
        self.own = executor is None
        self.workers = workers
        if executor is None:
            import multiprocessing as mp

            executor = ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"),
                                           initializer=_init_worker)
        self.ex = executor

    def run(self, tasks, on_row, stop):
        todo = list(tasks)
        pending = {}
        window = max(2, 2 * self.workers)  # bounded in-flight work: Ctrl-C stops quickly
        try:
            while todo or pending:
                while todo and len(pending) < window:
                    t = todo.pop(0)
                    pending[self.ex.submit(run_task, t)] = t
                done, _ = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
                _check_interrupt()
                for f in done:
                    t = pending.pop(f)
                    try:
                        on_row(f.result())
                    except Exception as e:  # noqa: BLE001 - a crashed worker: a row with the reason
                        on_row({"run": t.index, "plant": t.plant, "controller": t.controller,
                                "controller_name": t.controller_name, **dict(t.values), "task_key": t.key,
                                "status": "error", "message": f"worker failed: {e!r}"})
        except KeyboardInterrupt:
            procs = list(getattr(self.ex, "_processes", {}).values()) if self.own else []
            self.ex.shutdown(wait=False, cancel_futures=True)
            for p in procs:  # our own worker processes only
                if p.is_alive():
                    p.terminate()
            for p in procs:
                p.join(timeout=2)
            self.own = False
            raise

    def close(self):
        if self.own:
            self.ex.shutdown(wait=True)


class _Serial:
    workers = 1

    def run(self, tasks, on_row, stop):
        for t in tasks:
            on_row(run_task(t))
            _check_interrupt()

    def close(self):
        pass


def _executor(executor, jobs):
    if executor is None or executor == "processes":
        if jobs == 1:
            return _Serial()
        return _Pool(None, jobs)
    if executor == "serial":
        return _Serial()
    if isinstance(executor, Executor):
        return _Pool(executor, jobs)
    if isinstance(executor, str):
        if executor == "dask":
            executor = "local"
        return _Dask(executor, jobs)
    if hasattr(executor, "submit") and hasattr(executor, "gather"):
        return _Dask(executor, jobs)
    raise ValueError(f"executor: expected None, 'processes', 'serial', 'local' or a Dask scheduler address, "
                     f"a concurrent.futures.Executor or a distributed.Client; got {executor!r}")


def run(spec, executor=None, *, out=None, jobs: int | None = None, progress=None, save_signals: bool = False,
        resume: bool = True, flush_s: float = 2.0, confirm: bool = False, report: bool = True):
    """Run a sweep and return its table (one row per run).

    Parameters
    ----------
    spec : Sweep, dict or path
        A parsed sweep (:func:`~flexjoint.sweep.spec.load_sweep`), a sweep table, or a sweep file.
    executor : None, str, Executor or distributed.Client
        None / ``"processes"``: ``jobs`` local worker processes (``jobs=1``: in this process);
        ``"serial"``: in this process; ``"local"``: a new Dask ``LocalCluster`` with ``jobs``
        workers; any other string: the address of a Dask scheduler; a ``concurrent.futures``
        executor; a ``distributed.Client``.
    out : path, optional
        Directory for ``runs.parquet`` (and, with ``report``, ``summary.json``, ``figures/``,
        ``report.html``). Needed for resume and for Ctrl-C to keep rows.
    jobs : int, optional
        Workers (default: the usable cores, flexjoint._cores.usable_cores).
    progress : callable(done, total, row), optional
        Called after each run (``row`` None for rows reused from a previous run).
    save_signals : bool
        Also store each run's signals under ``out/signals/run_<index>/`` (1 kHz, float32).
    resume : bool
        Reuse matching rows of ``out/runs.parquet``.
    report : bool
        Write summary, figures and report (needs ``out``).
    flush_s : float
        Write the finished rows to ``runs.parquet`` at most this often [s].
    confirm : bool
        Allow more than :data:`~flexjoint.sweep.spec.MAX_RUNS` runs.

    Returns
    -------
    pandas.DataFrame
        Sorted by ``run``.

    Raises
    ------
    SweepError
        Invalid sweep (before anything runs).
    SweepInterrupted
        Ctrl-C; the finished rows are in ``runs.parquet`` and in the exception.
    """
    from .spec import Sweep, load_sweep, parse_sweep

    if isinstance(spec, (str, Path)):
        spec = load_sweep(spec, confirm=confirm)
    elif isinstance(spec, dict):
        spec = parse_sweep(spec, confirm=confirm)
    if not isinstance(spec, Sweep):
        raise TypeError(f"spec: expected a Sweep, a sweep table or a path, got {type(spec).__name__}")
    from .._cores import usable_cores

    jobs = jobs or usable_cores()
    t_start = time.perf_counter()
    out = None if out is None else Path(out)
    path = None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        path = out / "runs.parquet"
    if save_signals and out is None:
        raise ValueError("save_signals needs an output directory (out=...)")
    tasks = spec.tasks(signals_dir=(out / "signals") if save_signals else None)
    rows: dict[int, dict] = {}
    if resume and path is not None:
        keys = {t.index: t.key for t in tasks}
        for r in load_rows(path):
            i = int(r["run"])
            if keys.get(i) == r.get("task_key") and r.get("status") not in ("error", "interrupted"):
                rows[i] = r
    reused = len(rows)
    todo = [t for t in tasks if t.index not in rows]
    total = len(tasks)
    if progress is not None and reused:
        progress(reused, total, None)
    last = [time.monotonic()]

    def on_row(r):
        rows[int(r["run"])] = r
        if progress is not None:
            progress(len(rows), total, r)
        if path is not None and time.monotonic() - last[0] > flush_s:
            last[0] = time.monotonic()
            _write(list(rows.values()), path)

    ex = _executor(executor, jobs) if todo else _Serial()
    try:
        ex.run(todo, on_row, None)
    except KeyboardInterrupt:
        df = _write(list(rows.values()), path) if path is not None else _frame(list(rows.values()))
        try:
            ex.close()
        finally:
            raise SweepInterrupted(df, path) from None
    ex.close()
    df = _write(list(rows.values()), path) if path is not None else _frame(list(rows.values()))
    wall = time.perf_counter() - t_start
    if out is not None and report:
        from .report import write_report

        write_report(spec, df, out, wall_time_s=wall, executor=_describe(executor, jobs, ex), reused=reused)
    return df


def _describe(executor, jobs, ex) -> str:
    if isinstance(ex, _Serial):
        return "in-process (1 worker)"
    if isinstance(ex, _Dask):
        return f"Dask ({executor if isinstance(executor, str) else 'client'}, {ex.workers} workers)"
    return f"local processes ({jobs} workers)"
