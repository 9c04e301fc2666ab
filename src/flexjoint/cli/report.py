"""``flexjoint report DIR``: figures, summary.json and report.html again from saved runs (no simulation)."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from .common import console, err_console, escape, fail, interrupted_late


def report(
    out: Path = typer.Argument(..., help="A directory of saved runs: written by `flexjoint reproduce` or "
                                         "`flexjoint simulate`, or any directory holding run directories."),
    jobs: int = typer.Option(0, "--jobs", "-j", min=0, help="Processes drawing the figures (default 0: one per "
                                                           "usable core)."),
    svg: bool = typer.Option(False, "--svg", help="Also write every figure as SVG (default: PNG only)."),
):
    """Rebuild figures, summary.json and report.html from the saved runs (no simulation).

    Incomplete runs (interrupted while being saved) are skipped and named."""
    from .._cores import usable_cores
    from ..report.build import build_report

    jobs = jobs or usable_cores()
    try:
        exps, mapping, scenario, robot, runs_dir, incomplete, prev, findings = _report_plan(out)
    except ValueError as e:
        fail(escape(str(e)))
    for rid, why in incomplete:
        err_console.print(f"[yellow]skipped incomplete run[/] {escape(rid)}: {escape(why)}", highlight=False)
    try:
        s = build_report(out, exps, mapping, scenario, wall_time_s=prev.get("simulation_wall_time_s"),
                         workers=jobs, total_wall_time_s=prev.get("wall_time_s"), findings=findings, robot=robot,
                         runs_dir=runs_dir, svg=svg)
    except KeyboardInterrupt:
        interrupted_late("building the report", f"flexjoint report {out}")
    missing = [rid for rid, r in s["runs"].items() if r["status"] in ("missing", "incomplete")]
    console.print(f"Rebuilt {escape(out / 'report.html')} and {escape(out / 'summary.json')} from "
                  f"{s['saved_runs']} saved run(s)" + (f"; {len(missing)} missing or incomplete: "
                                                       f"{escape(', '.join(missing))}" if missing else "") + ".",
                  highlight=False)


def _report_plan(out: Path):
    """What ``report`` shows: the paper experiments of ``plan.json``, else every saved run."""
    from ..experiments.saved import experiment_from_runs, find_runs

    runs_dir, complete, incomplete = find_runs(out)
    prev = {}
    try:
        prev = json.loads((out / "summary.json").read_text())
    except (OSError, ValueError):
        prev = {}
    try:
        plan = json.loads((out / "plan.json").read_text())
        if plan.get("kind", "paper") == "paper":
            from ..experiments.paper import get_experiments

            exps = get_experiments(plan["experiments"])
            robot = plan.get("robot") or exps[0].robot  # (one robot for the report: the paper's experiments')
            return exps, plan["mapping"], plan["scenario"], robot, runs_dir, incomplete, prev, True
    except (OSError, ValueError, KeyError, TypeError):
        pass
    if not complete:
        raise ValueError(f"{out}: no complete saved run (incomplete: {', '.join(r for r, _ in incomplete)}); "
                         "rerun the command that wrote it")
    exp, mapping, scenario, robot = experiment_from_runs(runs_dir, complete)
    return [exp], mapping, scenario, robot, runs_dir, incomplete, prev, False
