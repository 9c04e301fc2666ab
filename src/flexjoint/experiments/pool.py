"""The run workers: spawned processes that boot while the caller goes on, run jobs and follow-up
tasks, and report progress through a queue."""

from __future__ import annotations

import contextlib
import os
import signal
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

from .. import _timeline as _tl
from .execute import execute_job
from .jobs import _models
from .spec import RunJob

__all__ = ["FollowUp", "Pool", "start_pool"]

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
class Pool:
    """Worker processes started before :func:`run_jobs` needs them (:func:`start_pool`): they boot
    (interpreter, imports, the runs' models) while the caller checks resources. Pass it to
    :func:`run_jobs` (``pool=``), which uses and shuts it down; :meth:`shutdown` if it is not used."""

    executor: object
    queue: object
    workers: int

    def shutdown(self, terminate: bool = False) -> None:
        """Stop the pool: cancel the tasks not started and end the workers.

        Parameters
        ----------
        terminate : bool
            Terminate the worker processes at once instead of waiting for them.
        """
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
    import in the caller): ``flexjoint reproduce`` starts its workers first thing.

    Parameters
    ----------
    workers : int
        Number of worker processes.
    jobs : sequence of RunJob
        Jobs whose models the workers build first.
    keys : sequence of (str, str), optional
        ``(robot, scenario)`` pairs instead of ``jobs``.
    imports : sequence of str
        Further modules each worker imports.
    """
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
