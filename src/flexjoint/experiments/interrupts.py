"""Ctrl-C during runs: a deferred interrupt (one numba or a C callback would drop) and the
exceptions that say what was kept."""

from __future__ import annotations

__all__ = ["install_interrupt_hook", "check_interrupt", "ReportInterrupted", "Interrupted"]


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
    """Ctrl-C while the report of saved runs was built (every run is saved).

    Parameters
    ----------
    out_dir : pathlib.Path
        The output directory.
    """

    def __init__(self, out_dir):
        super().__init__("interrupted while building the report")
        self.out_dir = out_dir


class Interrupted(Exception):
    """Ctrl-C during :func:`run_jobs`; ``finished`` lists the infos of the runs already saved.

    Parameters
    ----------
    finished : list of dict
        Infos of the runs already saved.
    runs_dir : pathlib.Path
        Where the runs are.
    partial : sequence
        Runs interrupted while running.
    not_started : sequence
        Runs not started.
    """

    def __init__(self, finished, runs_dir, partial=(), not_started=()):
        super().__init__("interrupted by the user")
        self.finished = finished
        self.runs_dir = runs_dir
        #: run ids saved with status ``interrupted`` (their samples so far; rerun on resume)
        self.partial = list(partial)
        #: run ids not (or not completely) simulated
        self.not_started = list(not_started)
