"""Opt-in wall/CPU timeline of a command across its processes (for ``benchmarks/bench_reproduce.py``).

Set ``FLEXJOINT_TIMELINE=<file>``: every :func:`span` then appends one JSON line
``{"pid", "name", "t0", "t1", "cpu", ...}`` to the file (``t0``/``t1``: ``time.time()``, comparable
across processes; ``cpu``: the process's CPU seconds spent in the span). Unset (the default),
:func:`span` does nothing but a dictionary look-up.
"""

from __future__ import annotations

import json
import os
import time
from contextlib import contextmanager

__all__ = ["enabled", "event", "process_start", "span"]


def enabled() -> bool:
    return bool(os.environ.get("FLEXJOINT_TIMELINE"))


def event(name: str, t0: float, t1: float, cpu: float | None = None, **info) -> None:
    """Append one record (no-op unless enabled)."""
    path = os.environ.get("FLEXJOINT_TIMELINE")
    if not path:
        return
    rec = {"pid": os.getpid(), "name": name, "t0": t0, "t1": t1, "cpu": cpu, **info}
    with open(path, "a") as fh:  # one short write per record: lines of processes do not interleave
        fh.write(json.dumps(rec, default=str) + "\n")


@contextmanager
def span(name: str, **info):
    """Record the wall and CPU time of the ``with`` block (no-op unless enabled)."""
    if not os.environ.get("FLEXJOINT_TIMELINE"):
        yield
        return
    t0, c0 = time.time(), time.process_time()
    try:
        yield
    finally:
        event(name, t0, time.time(), time.process_time() - c0, **info)


def process_start() -> float | None:
    """``time.time()`` at which this process was created (Linux ``/proc``), else None."""
    try:
        with open("/proc/self/stat") as fh:
            ticks = int(fh.read().rsplit(")", 1)[1].split()[19])
        with open("/proc/uptime") as fh:
            up = float(fh.read().split()[0])
        return time.time() - (up - ticks / os.sysconf("SC_CLK_TCK"))
    except (OSError, ValueError, IndexError, AttributeError):
        return None
