"""The report's figures as jobs: drawn by the run workers as soon as an experiment's runs are saved
(:func:`figure_followups`), or by a process pool (:func:`draw_figures`), which draws what is left."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from .. import _timeline as _tl
from .findings import true_estimates
from .runs import load_runs_cached, report_columns, run_status

__all__ = ["figure_followups", "draw_figures", "safe_call"]


def _draw_one(exp, fs, mapping_e, runs_dir, fig_dir, scenario, runs=None, svg=False):
    from .figures import draw_figure

    name = f"{exp.id}_{fs.name}"
    if runs is None:  # a run worker (follow-up): runs another figure of this worker read are reused
        with _tl.span("figure load", figure=name):
            runs = load_runs_cached(runs_dir, mapping_e.values(), report_columns([exp]))
    rr = [(rs, runs.get(mapping_e[rs.key])) for rs in exp.runs]
    refs = None
    if any(p.signal.startswith("payload_") or p.signal in ("J_hat", "Phi0_hat", "Phi1_hat", "Phi2_hat")
           for p in fs.panels):  # C3's estimates vs the scenario's plant
        refs = safe_call(true_estimates, scenario, exp.robot)
    absent = {rs.key: run_status(runs_dir, mapping_e[rs.key], None)[0] for rs, res in rr if res is None}
    with _tl.span("figure draw+save", figure=name):
        return draw_figure(exp, fs, rr, fig_dir, title_suffix=f"scenario {scenario}", svg=svg, references=refs,
                           absent=absent)


def safe_call(fn, *args):
    """``fn(*args)``, or None when it cannot be computed (unknown scenario or robot file).

    Parameters
    ----------
    fn : callable
        The function.
    *args
        Its arguments.
    """
    try:
        return fn(*args)
    except Exception:  # noqa: BLE001 - a reference line is optional
        return None


def figure_followups(experiments, mapping, runs_dir, fig_dir, scenario, *, svg: bool = False) -> list:
    """One :class:`~flexjoint.experiments.runner.FollowUp` per figure, for ``run_jobs(after=...)``:
    the run workers draw an experiment's figures as soon as its runs are saved (overlapping the
    other runs); pass the list to :func:`flexjoint.report.build.build_report` (``drawn``), which
    draws what is left.

    Parameters
    ----------
    experiments : sequence of Experiment
        The experiments whose figures are drawn.
    mapping : dict
        ``{exp id: {run key: run_id}}`` (from ``expand_runs``).
    runs_dir : pathlib.Path
        Directory of the runs.
    fig_dir : pathlib.Path
        Where the figures are written.
    scenario : str
        Scenario name (titles, reference lines).
    svg : bool
        Also write SVG.
    """
    from ..experiments.runner import FollowUp

    tasks = [(exp, fs) for exp in experiments for fs in exp.figures]
    # biggest figures first (most panels x runs), as in draw_figures
    tasks.sort(key=lambda x: -len(x[0].runs) * sum(len(p.joints) for p in x[1].panels) * x[0].duration)
    return [FollowUp(frozenset(mapping[exp.id].values()), _draw_one,
                     (exp, fs, mapping[exp.id], str(runs_dir), str(fig_dir), scenario, None, svg))
            for exp, fs in tasks]


def draw_figures(experiments, mapping, runs, runs_dir, fig_dir, scenario, *, workers: int = 1,
                 svg: bool = False, drawn=()) -> dict:
    """Draw every figure of ``experiments`` (in parallel when ``workers > 1``); ``{exp id: [paths]}``.

    Parameters
    ----------
    experiments : sequence of Experiment
        The experiments whose figures are drawn.
    mapping : dict
        ``{exp id: {run key: run_id}}`` (from ``expand_runs``).
    runs : dict
        ``{run_id: run or None}`` already loaded (from :func:`flexjoint.report.runs.load_runs`).
    runs_dir : pathlib.Path
        Directory of the runs.
    fig_dir : pathlib.Path
        Where the figures are written.
    scenario : str
        Scenario name.
    workers : int
        Processes drawing (1: this process).
    svg : bool
        Also write SVG.
    drawn : sequence of FollowUp
        :func:`figure_followups` already run (by the run workers); those that are done are not
        drawn again.
    """
    order = {(exp.id, fs.name): i for i, (exp, fs) in enumerate((e, f) for e in experiments for f in e.figures)}
    have = {(fu.args[0].id, fu.args[1].name): fu.result for fu in drawn if fu.done}
    if have:
        rest = [replace(e, figures=tuple(f for f in e.figures if (e.id, f.name) not in have)) for e in experiments]
        figs = draw_figures(rest, mapping, runs, runs_dir, fig_dir, scenario, workers=workers, svg=svg)
        for (eid, _), paths in have.items():
            figs.setdefault(eid, []).extend(Path(p) for p in paths)
        for k in figs:
            figs[k].sort(key=lambda p: (order.get((k, p.stem[len(k) + 1:]), 0), p.suffix))
        return figs
    tasks = [(exp, fs) for exp in experiments for fs in exp.figures]
    figs: dict[str, list[Path]] = {exp.id: [] for exp in experiments}
    if workers <= 1 or len(tasks) < 4:
        for exp, fs in tasks:
            figs[exp.id].extend(_draw_one(exp, fs, mapping[exp.id], runs_dir, fig_dir, scenario, runs, svg))
        return figs
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    # biggest figures first (most panels x runs) for load balance
    tasks.sort(key=lambda x: -len(x[0].runs) * sum(len(p.joints) for p in x[1].panels) * x[0].duration)
    ex = ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"), initializer=_ignore_sigint)
    try:
        futs = [(exp, ex.submit(_draw_one, exp, fs, mapping[exp.id], str(runs_dir), str(fig_dir), scenario, None, svg))
                for exp, fs in tasks]
        for exp, f in futs:
            figs[exp.id].extend(f.result())
        ex.shutdown(wait=True)
    except KeyboardInterrupt:  # stop our own drawing processes, then let the caller report
        procs = list(getattr(ex, "_processes", {}).values())
        ex.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            if p.is_alive():
                p.terminate()
        for p in procs:
            p.join(timeout=2)
        raise
    for k in figs:
        figs[k].sort(key=lambda p: (order.get((k, p.stem[len(k) + 1:]), 0), p.suffix))
    return figs


def _ignore_sigint():
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C
