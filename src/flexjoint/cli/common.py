"""What every command of the ``flexjoint`` command line shares: the consoles, the one-line error
(exit 2), markup escaping, the Ctrl-C handling (exit 130) and the RMSE table."""

from __future__ import annotations

import sys

import typer
from rich.console import Console
from rich.table import Table

from .._ctrlc import caused_by_ctrl_c, flush_and_exit

__all__ = ["console", "err_console", "fail", "escape", "ctrl_c", "exit_interrupted_reported", "interrupted",
           "interrupted_late", "rmse_table", "exit_interrupted", "exit_done", "REPORTED", "FAST_EXIT"]

console = Console(width=None if sys.stdout.isatty() else 120)
err_console = Console(stderr=True, width=None if sys.stderr.isatty() else 120)

#: set by a command whose process may leave without the interpreter's teardown (reproduce)
FAST_EXIT = [False]
REPORTED = [False]  # a Ctrl-C message was printed (else main() prints a generic one)


def exit_interrupted_reported():
    """The exit (130) after a Ctrl-C whose message was printed: ``raise exit_interrupted_reported()``."""
    REPORTED[0] = True
    return typer.Exit(130)


def ctrl_c(fn):
    """Ctrl-C in a phase of a command without its own message: a note and exit 130, no traceback.

    Parameters
    ----------
    fn : callable
        The command function (a decorator: returns it wrapped).
    """
    import functools

    @functools.wraps(fn)
    def wrapper(*a, **kw):
        try:
            from ..experiments.interrupts import install_interrupt_hook  # (Ctrl-C may land here)

            install_interrupt_hook()
            return fn(*a, **kw)
        except (KeyboardInterrupt, ImportError) as e:
            if not caused_by_ctrl_c(e):
                raise
            when = "while loading modules" if isinstance(e, ImportError) else "before any run was started"
            err_console.print(f"[yellow]Interrupted[/] {when}; runs saved earlier are kept. "
                              "Run the command again to continue.", highlight=False)
            raise exit_interrupted_reported() from None

    return wrapper


def fail(msg: str, code: int = 2):
    """Print ``error: msg`` on stderr and leave with ``code`` (2: bad input).

    Parameters
    ----------
    msg : str
        One line naming the file, field or option and what is expected (rich markup).
    code : int
        Exit status.
    """
    err_console.print(f"[bold red]error:[/] {msg}", highlight=False, markup=True, soft_wrap=True)
    raise typer.Exit(code)


def escape(s: str) -> str:
    """``s`` with rich markup escaped (a path or a message printed as it is).

    Parameters
    ----------
    s : object
        What to print (converted with ``str``).
    """
    from rich.markup import escape

    return escape(str(s))


def interrupted(exc, resume: str):
    """Ctrl-C during the runs: what is kept and how to continue (exit 130).

    Parameters
    ----------
    exc : flexjoint.experiments.runner.Interrupted
        The interruption (finished, partial and not started runs).
    resume : str
        The command that continues.
    """
    done = [i for i in exc.finished]
    err_console.print(f"[yellow]Interrupted.[/] {len(done)} run(s) finished and saved under "
                      f"{escape(exc.runs_dir)}:", highlight=False)
    for i in done:
        err_console.print(f"  {escape(i['path'])}  ({i['status']}{', reused' if i.get('reused') else ''})",
                          highlight=False)
    for rid in exc.partial:
        err_console.print(f"  {escape(rid)}: samples up to the interrupt saved (status interrupted; simulated "
                          "again on resume)", highlight=False)
    if exc.not_started:
        err_console.print(f"Not finished: {len(exc.not_started)} run(s). Continue with: {escape(resume)} "
                          "(finished runs are reused)", highlight=False)
    raise exit_interrupted_reported()


def interrupted_late(what: str, resume: str):
    """Ctrl-C after the runs (while building the report): every run is saved (exit 130).

    Parameters
    ----------
    what : str
        What was being done ("building the report").
    resume : str
        The command that finishes it.
    """
    err_console.print(f"[yellow]Interrupted[/] while {what}. Every run is saved; the report is incomplete. "
                      f"Finish it with: {escape(resume)}", highlight=False)
    raise exit_interrupted_reported()


def rmse_table(summary, exp_id):
    """The table of RMSEs of experiment ``exp_id`` in ``summary`` (None if it has none).

    Parameters
    ----------
    summary : dict
        A report summary (``summary.json``).
    exp_id : str
        The experiment (``fig8``, ``run``, ...).
    """
    from ..experiments.paper_numbers import NOT_LEGIBLE, PAPER

    e = summary["experiments"].get(exp_id)
    if not e:
        return None
    n = max((len(c["rmse_e_theta_deg"]) for c in e["controllers"].values() if c.get("rmse_e_theta_deg")), default=3)
    tab = Table(title=f"{exp_id}: RMSE over {e['window_s'][0]:g}–{e['window_s'][1]:g} s [deg]")
    tab.add_column("run")
    for j in range(n):
        tab.add_column(f"e_θ{j + 1}", justify="right")
    for j in range(n):
        tab.add_column(f"e_q{j + 1}", justify="right")
    paper = "rmse_e_theta_deg" in PAPER.get(exp_id, {})
    if paper:
        tab.add_column("paper e_θ")
    tab.add_column("status")
    for k, c in e["controllers"].items():
        et = c.get("rmse_e_theta_deg") or [None] * n
        eq = c.get("rmse_e_q_deg") or [None] * n
        row = [c["label"]] + [("—" if v is None else f"{v:.4g}") for v in et + eq]
        if paper:
            pv = PAPER[exp_id]["rmse_e_theta_deg"].get(k, "—")
            row.append("n/l" if pv is None else str(pv))
        row.append(c["status"] if c["status"] == "ok" else f"[red]{c['status']}[/]")
        tab.add_row(*row)
    if paper:
        tab.caption = f"paper: n/l = {NOT_LEGIBLE}"
    return tab


def exit_done():  # pragma: no cover - the console script only (tests call main(argv))
    """Exit 0 after a completed command, running what exit would run (non-daemon threads joined,
    the process pool's exit hooks, every ``atexit`` handler) but not the teardown of the imported
    modules (numba, LLVM, pinocchio, pyarrow: ~0.5 s at the end of ``reproduce``)."""
    import atexit
    import threading

    try:
        threading._shutdown()  # joins threads, runs concurrent.futures' exit hook (its workers exit)
        atexit._run_exitfuncs()
    finally:
        flush_and_exit(0)


def exit_interrupted():  # pragma: no cover - exercised by the real-SIGINT test in a subprocess
    """Exit with 130 after a Ctrl-C that was handled (message printed, files consistent).
    CPython may otherwise turn the exit into a kill by SIGINT (status -2) when the interrupt
    first surfaced inside a nested interpreter call; everything is already written and
    flushed, so skip the interpreter's shutdown."""
    flush_and_exit(130)
