"""What every command of the ``flexjoint`` command line shares: the consoles, the one-line error
(exit 2), markup escaping, the Ctrl-C handling (exit 130) and the RMSE table."""

from __future__ import annotations

import os
import sys

import typer
from rich.console import Console
from rich.table import Table

from .._ctrlc import caused_by_ctrl_c, flush_and_exit

__all__ = ["console", "err_console", "fail", "warn", "check_out_dir", "escape", "ctrl_c", "exit_interrupted_reported",
           "interrupted", "interrupted_late", "rmse_table", "fmt_num", "exit_interrupted", "exit_done", "REPORTED",
           "FAST_EXIT"]

def _width(stream):
    """Console width: the terminal's, else ``COLUMNS`` if set, else 120 (a pipe or a file)."""
    return None if stream.isatty() or os.environ.get("COLUMNS", "").isdigit() else 120


console = Console(width=_width(sys.stdout))
err_console = Console(stderr=True, width=_width(sys.stderr))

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
        except (KeyboardInterrupt, ImportError, RuntimeError) as e:  # (a Ctrl-C while a class is
            if not caused_by_ctrl_c(e):  # made surfaces as "RuntimeError: Error calling __set_name__")
                raise
            when = "before any run was started" if isinstance(e, KeyboardInterrupt) else "while loading modules"
            err_console.print(f"[yellow]Interrupted[/] {when}; runs saved earlier are kept. "
                              "Run the command again to continue.", highlight=False)
            raise exit_interrupted_reported() from None

    return wrapper


def fail(msg, code: int = 2):
    """Print ``error: MSG`` (one line, to stderr) and leave with ``code`` (default 2: bad input).

    The message is plain text, shown as written: brackets in it (``flexjoint[dask]``, a value
    ``[1, 2]``) are escaped here, never read as markup; callers do not escape.

    Parameters
    ----------
    msg : object
        The message (``str(msg)``).
    code : int
        Exit code.
    """
    err_console.print(f"[bold red]error:[/] {escape(msg)}", highlight=False, soft_wrap=True)
    raise typer.Exit(code)


def warn(msg) -> None:
    """Print ``warning: MSG`` to stderr (plain text, escaped like :func:`fail`).

    Parameters
    ----------
    msg : object
        The message.
    """
    err_console.print(f"[yellow]warning:[/] {escape(msg)}", highlight=False, soft_wrap=True)


def preflight_or_fail(job, config, force: bool):
    """The checks before a run (:func:`flexjoint.experiments.preflight.preflight`): on a problem,
    fail with its messages (exit 2), or with ``force`` print them as warnings and go on.

    Parameters
    ----------
    job : RunJob
        The resolved run.
    config : path-like
        The configuration file the run came from (named in the messages).
    force : bool
        Run anyway (``--force``).

    Returns
    -------
    Preflight
        The checks' result (gains, limits).
    """
    from ..experiments.preflight import preflight

    try:
        pf = preflight(job)
    except (ValueError, TypeError) as e:
        fail(f"{config}: {e}")
    if not pf.ok:
        lines = pf.messages(str(config))
        if not force:
            fail("\n".join(lines))
        for line in lines:
            err_console.print(f"[yellow]warning (--force):[/] {escape(line)}", highlight=False)
    return pf


def escape(s) -> str:
    """``str(s)`` with rich markup escaped (for text inside a message that has markup of its own).

    Parameters
    ----------
    s : object

    Returns
    -------
    str
    """
    from rich.markup import escape as _esc

    return _esc(str(s))


def check_out_dir(path, *, what: str = "--out", need_bytes: float = 0) -> None:
    """Leave with one message (exit 2) unless ``path`` is a directory this process can write,
    checked before any work (:func:`flexjoint._outputs.check_output_dir`).

    Parameters
    ----------
    path : pathlib.Path
        The output directory (need not exist).
    what : str
        How the message names it.
    need_bytes : float
        Free disk space needed [bytes].
    """
    from .._outputs import OutputError, check_output_dir

    try:
        check_output_dir(path, what=what, need_bytes=need_bytes)
    except OutputError as e:
        fail(e)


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


def fmt_num(v) -> str:
    """A number for a table, never cut: 4 significant digits, scientific notation below 1e-3 and
    from 1e5 (``1.100e-05``), ``—`` for a missing value.

    Parameters
    ----------
    v : float or None
    """
    if v is None:
        return "—"
    v = float(v)
    a = abs(v)
    if a != a or a == float("inf"):
        return str(v)
    if a != 0 and (a < 1e-3 or a >= 1e5):
        return f"{v:.3e}"
    return f"{v:.4g}"


def _num_col(tab, name):
    tab.add_column(name, justify="right", no_wrap=True, overflow="fold")


def rmse_table(summary, exp_id, width=None):
    """The RMSE table of one experiment of a ``summary.json``; None if it has no such experiment.

    One column per joint and signal while the table fits ``width`` (default: the console's), else
    one row per run and signal with a column per joint, else (very narrow) one row per run, signal
    and joint: numbers are never cut (:func:`fmt_num`).

    Parameters
    ----------
    summary : dict
        The ``summary.json`` content.
    exp_id : str
        Experiment id (``run`` for ``simulate``).
    width : int, optional
        Width to fit [characters].
    """
    from ..experiments.paper_numbers import NOT_LEGIBLE, PAPER

    e = summary["experiments"].get(exp_id)
    if not e:
        return None
    n = max((len(c["rmse_e_theta_deg"]) for c in e["controllers"].values() if c.get("rmse_e_theta_deg")), default=3)
    width = console.width if width is None else width
    ctrls = list(e["controllers"].items())
    cells = {k: [fmt_num(v) for v in ((c.get("rmse_e_theta_deg") or [None] * n) + (c.get("rmse_e_q_deg") or [None] * n))]
             for k, c in ctrls}
    paper = "rmse_e_theta_deg" in PAPER.get(exp_id, {})
    title = f"{exp_id}: RMSE over {e['window_s'][0]:g}–{e['window_s'][1]:g} s [deg]"
    label_w = max([3] + [len(c["label"]) for _, c in ctrls])
    num_w = max([5] + [len(x) for v in cells.values() for x in v])
    status_w = max([6] + [len(c["status"]) for _, c in ctrls])
    wide = 4 + label_w + 2 * n * (num_w + 3) + (12 if paper else 0) + status_w + 3
    tab = Table(title=title)
    if wide <= width:
        tab.add_column("run", no_wrap=True, overflow="fold")
        for j in range(n):
            _num_col(tab, f"e_θ{j + 1}")
        for j in range(n):
            _num_col(tab, f"e_q{j + 1}")
        if paper:
            tab.add_column("paper e_θ")
        tab.add_column("status", no_wrap=True)
        for k, c in ctrls:
            row = [c["label"]] + cells[k]
            if paper:
                pv = PAPER[exp_id]["rmse_e_theta_deg"].get(k, "—")
                row.append("n/l" if pv is None else str(pv))
            row.append(c["status"] if c["status"] == "ok" else f"[red]{c['status']}[/]")
            tab.add_row(*row)
        if paper:
            tab.caption = f"paper: n/l = {NOT_LEGIBLE}"
        return tab
    status = {k: (c["status"] if c["status"] == "ok" else f"[red]{c['status']}[/]") for k, c in ctrls}
    caption = f"paper: n/l = {NOT_LEGIBLE}" if paper else None
    paper_of = {k: ("n/l" if PAPER[exp_id]["rmse_e_theta_deg"].get(k, "—") is None
                    else str(PAPER[exp_id]["rmse_e_theta_deg"].get(k, "—"))) for k, _ in ctrls} if paper else {}
    # one row per run and signal, one column per joint (the run's label wraps; numbers are never cut)
    if 4 + 12 + 8 + n * (num_w + 3) + (12 if paper else 0) + status_w + 3 <= width:
        tab.add_column("run", overflow="fold", min_width=12)
        tab.add_column("signal", no_wrap=True)
        for j in range(n):
            tab.add_column(f"joint {j + 1}", justify="right", no_wrap=True, min_width=num_w)
        if paper:
            tab.add_column("paper e_θ", no_wrap=True)
        tab.add_column("status", no_wrap=True)
        for k, c in ctrls:
            for i, sig in enumerate(("e_θ", "e_q")):
                row = [c["label"] if i == 0 else "", sig] + cells[k][i * n:(i + 1) * n]
                if paper:
                    row.append(paper_of[k] if i == 0 else "")
                row.append(status[k] if i == 0 else "")
                tab.add_row(*row)
        tab.caption = caption
        return tab
    # narrowest: one row per run, signal and joint
    tab.add_column("run", overflow="fold")
    tab.add_column("signal", no_wrap=True)
    tab.add_column("joint", justify="right", no_wrap=True)
    tab.add_column("RMSE", justify="right", no_wrap=True, min_width=num_w)
    tab.add_column("status", overflow="fold")
    for k, c in ctrls:
        for i, sig in enumerate(("e_θ", "e_q")):
            for j in range(n):
                first = i == 0 and j == 0
                tab.add_row(c["label"] if first else "", sig if j == 0 else "", str(j + 1), cells[k][i * n + j],
                            status[k] if first else "")
    if paper:
        caption += "; paper e_θ: " + ", ".join(f"{c['label']} {paper_of[k]}" for k, c in ctrls)
    tab.caption = caption
    return tab


def exit_done(code: int = 0):  # pragma: no cover - the console script only (tests call main(argv))
    """Leave with ``code`` after a command, running what exit would run (non-daemon threads
    joined, the process pool's exit hooks, every ``atexit`` handler) but not the teardown of the
    imported modules (numba, LLVM, pinocchio, pyarrow: ~0.5 s at the end of ``reproduce``).

    From here on a Ctrl-C cannot kill the process half-way (status -2, no message): it is noted,
    the exit goes on, and the process leaves with 130 and one line saying that everything the
    command wrote is complete.

    Parameters
    ----------
    code : int
        The command's exit code.
    """
    import atexit
    import signal
    import threading

    hit = []
    try:
        signal.signal(signal.SIGINT, lambda *_: hit.append(True))
    except (ValueError, OSError):  # not the main thread: keep the default
        pass
    try:
        threading._shutdown()  # joins threads, runs concurrent.futures' exit hook (its workers exit)
        atexit._run_exitfuncs()
    except KeyboardInterrupt:
        hit.append(True)
    finally:
        if hit and code != 130:
            try:
                err_console.print("[yellow]Interrupted[/] (Ctrl-C) after the command had finished: what it wrote "
                                  "is complete.", highlight=False)
            except Exception:  # noqa: BLE001 - a closed stream: leave anyway
                pass
            code = 130
        flush_and_exit(code)


def exit_interrupted():  # pragma: no cover - exercised by the real-SIGINT test in a subprocess
    """Exit with 130 after a Ctrl-C that was handled (message printed, files consistent).
    CPython may otherwise turn the exit into a kill by SIGINT (status -2) when the interrupt
    first surfaced inside a nested interpreter call; everything is already written and
    flushed, so skip the interpreter's shutdown."""
    flush_and_exit(130)
