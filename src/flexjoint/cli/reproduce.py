"""``flexjoint reproduce``: the paper's experiments, their figures, report.html and summary.json."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from .common import FAST_EXIT, check_out_dir, console, escape, fail, interrupted, interrupted_late, rmse_table


def reproduce(
    out: Path = typer.Option(Path("results"), "--out", help="Output directory."),
    only: Optional[str] = typer.Option(None, "--only", help="Comma-separated experiment ids, e.g. fig8,fig10."),
    scenario: str = typer.Option("paper", "--scenario", help="Scenario: paper (default), ideal or a scenario .toml path."),
    jobs: int = typer.Option(0, "--jobs", "-j", min=0, help="Parallel simulation processes (default 0: one per "
                                                           "usable core, at most one per run)."),
    horizon: Optional[float] = typer.Option(None, "--horizon", help="Cap every run at this many seconds (smoke test)."),
    quick: bool = typer.Option(False, "--quick/--no-quick", help="Smoke test: same as --horizon 0.3."),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Show progress bars."),
    fresh: bool = typer.Option(False, "--fresh/--no-fresh", help="Simulate every run again (default: reuse finished runs "
                                                       "saved in OUT with the same settings, i.e. resume)."),
    svg: bool = typer.Option(False, "--svg/--no-svg", help="Also write every figure as SVG (default: PNG only)."),
):
    """Reproduce the paper's experiments (fig3, fig5–fig10): runs, figures, report.html, summary.json.

    Resumes: finished runs already in OUT/runs with the same settings are reused (see --fresh);
    with --only, experiments already in OUT stay in its report."""
    from ..experiments.paper import get_experiments

    ids = [s for s in (only or "").split(",") if s.strip()]
    try:
        get_experiments(ids)
    except ValueError as e:
        fail(f"--only: {e}")
    if quick and horizon is None:
        horizon = 0.3
    if horizon is not None and horizon <= 0:
        fail(f"--horizon: must be > 0 seconds, got {horizon}")
    check_out_dir(out)  # before any work: a file in the way or a read-only directory is one message
    if not fresh:  # nothing to redo: the saved summary, without the simulator or a worker
        from ..experiments.uptodate import saved_reproduction

        done = saved_reproduction(out, only=ids, scenario=scenario, horizon=horizon, svg=svg)
        if done is not None:
            _print_summary(out, done)
            FAST_EXIT[0] = True
            return
    from .._cores import usable_cores
    from ..experiments.runner import Interrupted
    from ..report.reproduce import start_workers

    jobs = jobs or usable_cores()
    # the workers boot while this process loads the simulator (reproduce uses or shuts them down)
    pool = start_workers(jobs, only=ids, scenario=scenario)
    try:
        from ..sim import get_scenario

        try:
            get_scenario(scenario)
        except ValueError as e:
            fail(f"--scenario: {e}")
        from ..report.reproduce import reproduce as run
        from ..experiments.runner import ReportInterrupted, ResourceError
    except BaseException:
        if pool is not None:
            pool.shutdown(terminate=True)
        raise

    resume = (f"flexjoint reproduce --out {out}" + (f" --only {','.join(ids)}" if ids else "")
              + (f" --scenario {scenario}" if scenario != "paper" else "")
              + (f" --horizon {horizon:g}" if horizon is not None else ""))
    try:
        summary = run(out, only=ids, scenario=scenario, workers=jobs, horizon=horizon, show_progress=progress,
                      console=console, fresh=fresh, svg=svg, pool=pool)
        FAST_EXIT[0] = True  # everything is written: the console script may skip the teardown
    except Interrupted as e:
        interrupted(e, resume)
    except ResourceError as e:
        fail(e)
    except ReportInterrupted:
        interrupted_late("building the report", f"flexjoint report {out}")
    _print_summary(out, summary)


def _print_summary(out: Path, summary: dict) -> None:
    """What a reproduction printed: reuse, the RMSE tables, the findings, runs not ok, the files."""
    if summary.get("reused_runs"):
        console.print(f"Reused {len(summary['reused_runs'])} finished run(s) saved in {escape(out / 'runs')} "
                      "(--fresh simulates them again).", highlight=False)
    if summary.get("report_up_to_date"):
        console.print(f"Nothing to redo: the report in {escape(out)} is up to date with these runs.", highlight=False)
    if summary.get("kept_experiments"):
        console.print(f"Kept the earlier experiment(s) {', '.join(summary['kept_experiments'])} of {escape(out)} "
                      "in the report.", highlight=False)
    for eid in ("fig8", "fig10"):
        t = rmse_table(summary, eid)
        if t is not None:
            console.print(t)
    for f in summary.get("findings", []):
        mark = {True: "[green]holds[/]", False: "[red]does not hold[/]", None: "[yellow]not evaluated[/]"}[f["holds"]]
        console.print(f"• {escape(f['claim'])}: {mark}")
    bad = {k: v for k, v in summary["runs"].items() if v["status"] != "ok"}
    for k, v in bad.items():
        console.print(f"[red]run {escape(k)}: {escape(v['status'])}[/] — {escape(v['message'])}")
    wall = summary.get("wall_time_s")  # (None: a report rebuilt after an interrupted reproduction)
    took = "" if summary.get("report_up_to_date") or wall is None else f" ({wall:.1f} s)"
    verb = "Up to date:" if summary.get("report_up_to_date") else "Wrote"
    console.print(f"{verb} {escape(out / 'report.html')}, {escape(out / 'summary.json')}, figures in "
                  f"{escape(out / 'figures')}, signals in {escape(out / 'runs')}{took}.")
