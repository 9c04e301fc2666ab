"""Build ``summary.json``, the figures and a self-contained ``report.html`` from saved runs.

Inputs: ``OUT/runs/<run_id>/`` (written by :mod:`flexjoint.experiments.runner`), the experiment
definitions and the run mapping. Nothing here simulates: every number is computed from the
stored signals by :func:`flexjoint.experiments.metrics.run_metrics`, so recomputing it from the
files gives the same value. The runs are read by :mod:`.runs`, the figures drawn by
:mod:`.figure_jobs`, the page written by :mod:`.html`.
"""

from __future__ import annotations

import json
import platform
import sys
import time
from pathlib import Path

from .. import _timeline as _tl
from ..experiments.metrics import run_metrics
from ..sim.store import atomic_write_text
from .figure_jobs import draw_figures
from .findings import evaluate_findings
from .html import report_html
from .runs import load_runs, load_runs_cached, report_columns, run_status

__all__ = ["summarise", "build_report", "software_versions"]


def summarise(experiments, mapping, runs, runs_dir, scenario: str) -> dict:
    """The ``summary.json`` content (without wall time) from loaded runs.

    Parameters
    ----------
    experiments : sequence of Experiment
        The experiments to summarise.
    mapping : dict
        ``{exp id: {run key: run_id}}`` (from ``expand_runs``).
    runs : dict
        ``{run_id: RunResult or None}`` (from :func:`load_runs`).
    runs_dir : pathlib.Path
        Directory of the runs (for the state of missing ones).
    scenario : str
        Scenario name.
    """
    exps = {}
    for exp in experiments:
        ctrls = {}
        for rs in exp.runs:
            rid = mapping[exp.id][rs.key]
            res = runs.get(rid)
            st, msg = run_status(runs_dir, rid, res)
            entry = {"label": rs.label, "controller": rs.controller, "options": dict(rs.options),
                     "run_id": rid, "status": st, "message": msg}
            if res is not None and res.n_samples:
                entry.update(run_metrics(res, exp.window, exp.extra_metrics))
            else:
                entry.update({k: None for k in ("rmse_e_theta_deg", "rmse_e_q_deg", "max_abs_e_theta_deg",
                                                "final_abs_e_theta_deg")})
            ctrls[rs.key] = entry
        exps[exp.id] = {"title": exp.title, "window_s": list(exp.window), "duration_s": exp.duration,
                        "trajectory": exp.trajectory.name, "controllers": ctrls}
    return {"scenario": scenario, "experiments": exps}


def software_versions() -> dict:
    """Versions of Python and the libraries that produced the results."""
    import importlib.metadata as md

    v = {"python": sys.version.split()[0], "platform": platform.platform()}
    for p in ("flexjoint", "numpy", "scipy", "numba", "pin", "matplotlib", "pyarrow", "pydantic", "typer", "rich"):
        try:
            v[p] = md.version(p)
        except md.PackageNotFoundError:
            v[p] = None
    try:
        import subprocess

        root = Path(__file__).resolve().parents[3]
        r = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True,
                           text=True, timeout=5)
        if r.returncode == 0:
            v["git_commit"] = r.stdout.strip()
    except Exception:  # noqa: BLE001 - no git: no commit id
        pass
    return v


def build_report(out_dir, experiments, mapping, scenario: str, *, wall_time_s: float | None = None,
                 t_start: float | None = None, title: str = "flexjoint — reproduction of the paper's Sec. V",
                 findings: bool = True, robot: str = "miro3", workers: int = 1,
                 total_wall_time_s: float | None = None, runs_dir=None, svg: bool = False, drawn=(),
                 preloaded: dict | None = None) -> dict:
    """Write ``figures/``, ``summary.json`` and ``report.html`` under ``out_dir``.

    Parameters
    ----------
    out_dir : path
        Holds ``runs/``.
    experiments : sequence of Experiment
    mapping : dict
        ``{exp id: {run key: run_id}}`` (from ``expand_runs``).
    scenario : str
    wall_time_s : float, optional
        Time of the simulations [s] (the report adds its own time if ``t_start`` is given).
    t_start : float, optional
        ``time.perf_counter()`` at the start of the whole command.
    findings : bool
        Evaluate the paper's findings (reproduction only).
    workers : int
        Processes drawing the figures (each loads the saved runs it needs).
    runs_dir : path, optional
        Where the runs are (default ``out_dir/runs``).
    svg : bool
        Also write every figure as SVG (default: PNG only).
    drawn : sequence of FollowUp
        Figures already drawn by the run workers (:func:`figure_followups`); the rest are drawn here.
    preloaded : dict, optional
        Runs read while they were simulated (a cache of :func:`load_runs_cached`, e.g.
        :mod:`flexjoint.report.reproduce`'s preloader): used where the files are unchanged.
    title : str
        Title of the report.
    robot : str
        Robot of the runs (for the scenario and gains tables).
    total_wall_time_s : float, optional
        Wall time of the original command, kept when a report is rebuilt [s].

    Returns
    -------
    dict
        The summary written to ``summary.json``.
    """
    out = Path(out_dir)
    runs_dir = Path(runs_dir) if runs_dir is not None else out / "runs"
    fig_dir = out / "figures"
    ids = [rid for m in mapping.values() for rid in m.values()]
    with _tl.span("report load"):
        if preloaded is not None:
            runs = load_runs_cached(runs_dir, ids, report_columns(experiments), cache=dict(preloaded), size=None)
        else:
            runs = load_runs(runs_dir, ids, columns=report_columns(experiments))
    with _tl.span("report summarise"):
        summary = summarise(experiments, mapping, runs, runs_dir, scenario)
    with _tl.span("report figures left"):
        figs = draw_figures(experiments, mapping, runs, runs_dir, fig_dir, scenario, workers=workers, svg=svg,
                            drawn=drawn)
    summary["findings"] = evaluate_findings(summary) if findings else []
    summary["runs"] = {rid: dict(zip(("status", "message"), run_status(runs_dir, rid, r)),
                                 wall_time_s=(r.meta.get("wall_time_s") if r is not None else None))
                       for rid, r in runs.items()}
    summary["software"] = software_versions()
    summary["simulation_wall_time_s"] = wall_time_s
    summary["wall_time_s"] = (time.perf_counter() - t_start) if t_start is not None else wall_time_s
    if total_wall_time_s is not None:  # a rebuilt report keeps the time of the original command
        summary["wall_time_s"] = total_wall_time_s
        summary["report_rebuilt_from_saved_runs"] = True
    summary["figures"] = {k: [str(p.relative_to(out)) for p in v] for k, v in figs.items()}
    summary["saved_runs"] = sum(1 for r in runs.values() if r is not None)
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2, default=str))
    with _tl.span("report html"):
        atomic_write_text(out / "report.html", report_html(summary, experiments, figs, runs, scenario, title, robot))
    # what the report was built from (runs, code, options) and what it wrote: a later command with
    # nothing new to show finds it up to date (report_up_to_date) instead of building it again
    from .._stamp import report_stamp

    summary["report_stamp"] = report_stamp(out, runs_dir, mapping, scenario, svg=svg, title=title, findings=findings,
                                           files=[str(p.relative_to(out)) for v in figs.values() for p in v])
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2, default=str))
    return summary
