"""``flexjoint sweep SWEEP.toml --out DIR``: controllers over many plants (monte_carlo | grid | budget)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Optional

import typer

from .common import console, err_console, escape, exit_interrupted_reported, fail


def sweep_command(
    sweep_file: Path = typer.Argument(..., help="Sweep file (TOML), see the README."),
    out: Optional[Path] = typer.Option(None, "--out", help="Output directory (default: sweeps/<file name>)."),
    jobs: int = typer.Option(0, "--jobs", "-j", min=0, help="Worker processes (default: the usable cores)."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help=(
        "Run on Dask: the address of a running scheduler (e.g. tcp://host:8786), or 'local' to start a "
        "LocalCluster with --jobs workers.")),
    save_signals: bool = typer.Option(False, "--save-signals", help="Also store every run's signals (1 kHz, float32)."),
    yes: bool = typer.Option(False, "--yes", help="Allow sweeps of more than 10,000 runs."),
    fresh: bool = typer.Option(False, "--fresh", help="Ignore rows of a previous run in DIR (default: resume)."),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Show a progress bar."),
    force: bool = typer.Option(False, "--force", help=(
        "Run even if the checks of the base run fail (its reference past the robot's limits, or the tool's own "
        "gains unstable in its sampled loop).")),
):
    """Run controllers over many plants (monte_carlo | grid | budget): runs.parquet, summary.json, figures, report.html.

    Before anything runs, the base run of every controller is checked as `flexjoint simulate` checks a run
    (reference limits; gains the tool chose on the sampled loop): exit 2 unless --force."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    from ..sweep import SweepError, SweepInterrupted, load_sweep, run

    try:
        spec = load_sweep(sweep_file, confirm=yes)
    except SweepError as e:
        fail(escape(str(e)))
    from ..experiments.preflight import preflight

    problems = []
    for job, (label, *_rest) in zip(spec.base_jobs, spec.controllers):
        pf = preflight(job)
        problems += pf.messages(f"{sweep_file}: base run of {label}")
    if problems:
        if not force:
            fail(escape("\n".join(problems)))
        for line in problems:
            err_console.print(f"[yellow]warning (--force):[/] {escape(line)}", highlight=False)
    out = out or Path("sweeps") / sweep_file.stem
    from .._cores import usable_cores

    jobs = jobs or usable_cores()
    executor = scheduler if scheduler else None
    if scheduler:
        try:
            import distributed  # noqa: F401
        except ImportError:
            fail("--scheduler needs Dask: pip install 'flexjoint[dask]'")
    t0 = time.perf_counter()
    bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[bad]}"),
                   TimeElapsedColumn(), TimeRemainingColumn(), console=console, disable=not progress)
    counts = {"bad": 0}
    with bar:
        task = bar.add_task(f"{spec.kind} sweep ({spec.n_runs} runs)", total=spec.n_runs, bad="")

        def prog(done, total, row):
            if row is None:
                bar.console.print(f"Resuming: {done} of {total} runs already in {escape(out / 'runs.parquet')}.")
            if row is not None and row.get("status") != "ok":
                counts["bad"] += 1
            bar.update(task, completed=done, bad=f"[red]{counts['bad']} not ok[/]" if counts["bad"] else "")

        try:
            df = run(spec, executor, out=out, jobs=jobs, progress=prog, save_signals=save_signals, resume=not fresh)
        except SweepInterrupted as e:
            bar.stop()
            err_console.print(f"[yellow]Interrupted.[/] {len(e.table)} of {spec.n_runs} run(s) finished, saved in "
                              f"{escape(e.path)}; run the same command again to run only the missing ones.")
            raise exit_interrupted_reported()
        except OSError as e:
            fail(f"--scheduler: cannot reach {escape(scheduler)}: {escape(e)}" if scheduler else escape(str(e)))
    wall = time.perf_counter() - t0
    from rich.table import Table

    import json

    summary = json.loads((out / "summary.json").read_text())
    tab = Table(title=f"{spec.kind}: worst joint's RMSE of e_θ \\[deg] over the ok runs")
    for c in ("controller", "runs", "ok", "median", "p90", "max"):
        tab.add_column(c, justify="right" if c != "controller" else "left")
    for lab, e in summary["controllers"].items():
        w = e.get("worst_joint_rmse_e_theta_deg") or {}
        tab.add_row(lab, str(e.get("runs", 0)), f"{e.get('ok_fraction', 0) * 100:.0f} %",
                    *(f"{w[k]:.4g}" if w.get(k) is not None else "—" for k in ("median", "p90", "max")))
    console.print(tab)
    if "budget" in summary:
        for lab, b in summary["budget"].items():
            dj = b["dominant_joint"] - 1
            console.print(f"[b]{escape(lab)}[/] error budget (joint {dj + 1}: base {b['rmse_base_deg'][dj]:.4g}°, "
                          f"reference {b['rmse_reference_deg'][dj]:.4g}°):")
            for r in b["rows"]:
                s1, s2 = r["share_removed"][dj], r["share_only"][dj]
                console.print(f"  {r['difference']:<22} one at a time {100 * s1:+6.0f} %   all but one {100 * s2:+6.0f} %"
                              if s1 is not None and s2 is not None else f"  {r['difference']}: —")
    console.print(f"Wrote {escape(out)}/(runs.parquet, summary.json, report.html, figures/) in {wall:.1f} s.")
