"""Command line: ``flexjoint reproduce | simulate | sweep | report | export | excite | identify | robots |
controllers | gains``
(thin: parse, validate, call).

Exit codes: 0 success; 1 a run failed or diverged (``simulate``); 2 bad input (one message naming
the field and what is expected, no traceback); 130 interrupted by Ctrl-C (finished runs kept).
"""

from __future__ import annotations

import sys

import typer

from .._ctrlc import caused_by_ctrl_c
from . import controllers as _controllers
from . import deploy as _deploy
from . import export as _export
from . import gains as _gains
from . import identify as _identify
from . import report as _report
from . import reproduce as _reproduce
from . import robot_sim as _robot_sim
from . import robots as _robots
from . import simulate as _simulate
from . import sweep as _sweep
from .common import FAST_EXIT, REPORTED, ctrl_c, console, err_console, exit_done, exit_interrupted

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  rich_markup_mode=None,  # plain help: "[s]" stays "[s]", no markup in help texts
                  help="Elastic-joint robots: simulate controllers, reproduce the paper's experiments.")


def _version_cb(value: bool):
    if value:
        import importlib.metadata as md

        try:
            v = md.version("flexjoint")
        except md.PackageNotFoundError:  # pragma: no cover - running from a source tree
            from .. import __version__ as v
        console.print(f"flexjoint {v}", highlight=False)
        raise typer.Exit(0)


def _kernels_cb(value: bool):
    if value:
        from ..compiler import aot

        st = aot.status()
        built = [m for m, s in st.items() if s.endswith("entry points")]
        line = ("ahead-of-time compiled (" + ", ".join(aot.MODULES[m] for m in built) + ")" if built else
                "compiled by numba on first use")
        console.print(f"kernels: {line}; " + "; ".join(f"{m}: {s}" for m, s in st.items()), highlight=False)
        raise typer.Exit(0)


@app.callback()
def _main(version: bool = typer.Option(False, "--version", callback=_version_cb, is_eager=True,
                                       help="Print the version and exit."),
          kernels: bool = typer.Option(False, "--kernels", callback=_kernels_cb, is_eager=True,
                                       help="Say whether the kernels are compiled ahead of time (pip install) "
                                            "and in use, and exit.")):
    """Elastic-joint robots: simulate controllers, reproduce the paper's experiments."""


app.command()(ctrl_c(_reproduce.reproduce))
app.command()(ctrl_c(_report.report))
app.command()(ctrl_c(_simulate.simulate))
app.command()(_robots.robots)
app.command()(_controllers.controllers)
app.command()(_gains.gains)
app.command()(_export.export)
app.command(name="deploy")(ctrl_c(_deploy.deploy))
app.command(name="robot-sim")(_robot_sim.robot_sim)
app.command(name="sweep")(_sweep.sweep_command)
app.add_typer(_identify.excite_app, name="excite")
app.add_typer(_identify.identify_app, name="identify")


def main(argv=None) -> int:
    """Console-script entry point ``flexjoint``.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default: the command line's; given, the exit code is returned instead of
        leaving the process).
    """
    REPORTED[0] = False
    FAST_EXIT[0] = False
    try:
        try:
            app(args=argv, standalone_mode=True)
        except (KeyboardInterrupt, ImportError, RuntimeError) as e:  # while typer builds the command, or inside an
            if not caused_by_ctrl_c(e):                 # extension's import (outside the handlers)
                raise
            raise SystemExit(130) from None
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
        if code == 130 and not REPORTED[0]:
            # typer turns a Ctrl-C outside our handlers (argument parsing, start-up) into a silent exit 130
            err_console.print("[yellow]Interrupted[/] (Ctrl-C) before the command had started its work; "
                              "run it again.", highlight=False)
        if argv is not None:
            return code
        if code == 130:
            exit_interrupted()
        exit_done(code)  # every command: no interpreter teardown for a late Ctrl-C to land in
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
