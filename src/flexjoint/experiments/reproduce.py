"""One-command reproduction: expand the experiments to unique runs, run them, build the report."""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

from .paper import get_experiments
from .runner import run_jobs
from .spec import expand_runs

__all__ = ["reproduce"]


def reproduce(out_dir, *, only=None, scenario: str = "paper", workers: int = 2, horizon: float | None = None,
              store_rate_hz: float | None = 1000.0, show_progress: bool = True, console=None,
              fresh: bool = False, svg: bool = False) -> dict:
    """Run the paper experiments (all, or ``only``) in ``scenario`` and write the report.

    Parameters
    ----------
    out_dir : path
        Output directory: ``runs/``, ``figures/``, ``plan.json``, ``summary.json``, ``report.html``.
    only : sequence of str, optional
        Experiment ids (``fig3`` … ``fig10``).
    scenario : str
        ``paper`` (default) or ``ideal``.
    workers : int
        Parallel processes (1 = in process).
    horizon : float, optional
        Cap every run at this many seconds (smoke tests).
    store_rate_hz : float or None
        Rate of the stored signals (None = every control sample).
    fresh : bool
        Simulate every run again; by default a finished run saved in ``out_dir/runs`` with the
        same identity (run key, storage settings, duration ≥ needed) is reused, so an
        interrupted reproduction resumes. Experiments of an earlier reproduction in ``out_dir``
        (same scenario and horizon) stay in the report (``--only`` updates, not shrinks).
    svg : bool
        Also write every figure as SVG (default: PNG only).

    Returns
    -------
    dict
        The summary (as written to ``summary.json``).

    Raises
    ------
    ValueError
        Unknown experiment id or scenario.
    flexjoint.experiments.runner.ResourceError
        A run would not fit in memory or on disk.
    flexjoint.experiments.runner.Interrupted
        On Ctrl-C before or during the runs (the runs already finished are saved).
    flexjoint.experiments.runner.ReportInterrupted
        On Ctrl-C while the report is built (every run is saved; ``flexjoint report`` finishes it).
    """
    from .. import _timeline as _tl
    from ..report.build import build_report, figure_followups
    from ..sim import get_scenario
    from ..sim.store import atomic_write_json
    from .runner import Interrupted, ReportInterrupted, check_resources, reusable, start_pool

    t0 = time.perf_counter()
    if _tl.enabled():
        _tl.event("cli start -> reproduce()", _tl.process_start() or time.time(), time.time(), time.process_time())
    tl0, tc0 = time.time(), time.process_time()
    get_scenario(scenario)  # validate early
    exps = get_experiments(only)
    out = Path(out_dir)
    exps, merged = _merge_plan(out, exps, scenario, horizon)
    jobs_req, _ = expand_runs(get_experiments([e.id for e in exps if not only or e.id in only]), scenario,
                              horizon=horizon, store_rate_hz=store_rate_hz)
    jobs, mapping = expand_runs(exps, scenario, horizon=horizon, store_rate_hz=store_rate_hz)
    # the workers start now: their start-up overlaps the resource check below
    todo = [j for j in jobs_req if fresh or reusable(j, out / "runs") is None]
    pool = start_pool(min(workers, len(todo)), todo) if workers > 1 and len(todo) > 1 else None
    _tl.event("plan + pool start", tl0, time.time(), time.process_time() - tc0)
    try:
        with _tl.span("check resources"):
            check_resources(jobs_req, out / "runs", workers=workers)
        out.mkdir(parents=True, exist_ok=True)
        plan = {"kind": "paper", "scenario": scenario, "experiments": [e.id for e in exps], "horizon_s": horizon,
                "runs": [{"run_id": j.run_id, "duration_s": j.duration, "used_by": list(j.used_by)} for j in jobs],
                "mapping": mapping}
        atomic_write_json(out / "plan.json", plan)
    except KeyboardInterrupt:  # before the runs: nothing new saved
        if pool is not None:
            pool.shutdown(terminate=True)
        raise Interrupted([], out / "runs", not_started=[j.run_id for j in jobs_req]) from None
    except BaseException:
        if pool is not None:
            pool.shutdown(terminate=True)
        raise
    threading.Thread(target=_preload_report, daemon=True).start()  # while the runs go on
    # the run workers draw each experiment's figures as soon as its runs are saved
    drawn = figure_followups(exps, mapping, out / "runs", out / "figures", scenario, svg=svg)
    with _tl.span("run_jobs"):
        infos = run_jobs(jobs_req, out / "runs", workers=workers, show_progress=show_progress, console=console,
                         fresh=fresh, after=drawn, pool=pool)
    sim_wall = max((i["finished_at"] for i in infos if "finished_at" in i), default=time.perf_counter()) - t0
    try:
        with _tl.span("build_report"):
            summary = build_report(out, exps, mapping, scenario, wall_time_s=sim_wall, t_start=t0, workers=workers,
                                   svg=svg, drawn=drawn)
    except KeyboardInterrupt:
        raise ReportInterrupted(out) from None
    summary["reused_runs"] = [i["run_id"] for i in infos if i.get("reused")]
    summary["kept_experiments"] = merged
    atomic_write_json(out / "summary.json", summary, default=str)
    return summary


def _preload_report() -> None:
    """Import the report's Parquet reader (pyarrow.parquet; RunResult.load needs neither
    pyarrow.dataset nor pandas) while this process waits for the runs, instead of after them."""
    try:
        import pyarrow.parquet  # noqa: F401
    except Exception:  # noqa: BLE001 - the report imports (and reports) it again
        pass


def _merge_plan(out: Path, exps, scenario, horizon):
    """Experiments of an earlier ``plan.json`` in ``out`` (same scenario and horizon) are kept
    beside the requested ones, so ``--only`` updates a directory instead of shrinking it.
    Returns ``(experiments in paper order, ids kept from the earlier plan)``."""
    f = out / "plan.json"
    try:
        prev = json.loads(f.read_text())
    except (OSError, ValueError):
        return exps, []
    if prev.get("kind", "paper") != "paper" or prev.get("scenario") != scenario or prev.get("horizon_s") != horizon:
        return exps, []
    want = {e.id for e in exps}
    try:
        old = [i for i in get_experiments(prev.get("experiments", [])) if i.id not in want]
    except ValueError:
        return exps, []
    if not old:
        return exps, []
    ids = want | {e.id for e in old}
    return tuple(e for e in get_experiments(None) if e.id in ids), [e.id for e in old]
