"""One-command reproduction: expand the paper's experiments to unique runs, run them
(:mod:`flexjoint.experiments.runner`), and build their report from the saved runs (:mod:`.build`)."""

from __future__ import annotations

import threading
import time
from pathlib import Path

from ..experiments.paper import get_experiments
from ..experiments.runner import run_jobs
from ..experiments.spec import expand_runs
from ..experiments.uptodate import merge_plan

__all__ = ["reproduce", "start_workers"]


def start_workers(workers: int = 2, *, only=None, scenario: str = "paper"):
    """Start the run workers of :func:`reproduce` now (a :class:`~flexjoint.experiments.runner.Pool`,
    or None for ``workers <= 1``), before the caller imports the simulator: the CLI calls this
    first thing, so that the workers boot on the second core while it validates its options,
    loads the simulator and checks the resources. Pass the pool to :func:`reproduce` (``pool=``),
    which uses or shuts it down; ``pool.shutdown(terminate=True)`` if it is never passed on.

    Parameters
    ----------
    workers : int
        Number of worker processes.
    only : sequence of str, optional
        Experiment ids that will run (no more workers than runs are started).
    scenario : str
        Scenario of the runs.
    """
    if workers <= 1:
        return None
    from ..experiments.runner import start_pool

    try:
        exps = get_experiments(only)
    except ValueError:
        return None
    workers = min(workers, len(expand_runs(exps, scenario)[0]))  # no idle worker beyond one per run
    if workers <= 1:
        return None
    return start_pool(workers, keys=[(e.robot, scenario) for e in exps], imports=_WORKER_IMPORTS)


#: what the workers of a reproduction import before their first run: the figures (matplotlib, ~0.7 s)
_WORKER_IMPORTS = ("flexjoint.report.figures",)


def reproduce(out_dir, *, only=None, scenario: str = "paper", workers: int = 2, horizon: float | None = None,
              store_rate_hz: float | None = 1000.0, show_progress: bool = True, console=None,
              fresh: bool = False, svg: bool = False, pool=None) -> dict:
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
    pool : flexjoint.experiments.runner.Pool, optional
        Workers started earlier by :func:`start_workers` (used if there are runs to do in
        parallel, else shut down here; shut down in every case).
    show_progress : bool
        Show progress bars (rich) for the runs.
    console : rich.console.Console, optional
        Console for the progress bars and messages.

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

    t0 = time.perf_counter()
    early = pool
    if _tl.enabled():
        _tl.event("cli start -> reproduce()", _tl.process_start() or time.time(), time.time(), time.process_time())
    tl0, tc0 = time.time(), time.process_time()
    try:
        from ..experiments.runner import Interrupted, ReportInterrupted, check_resources, reusable, start_pool
        from ..sim import get_scenario
        from ..sim.store import atomic_write_json
        from .build import build_report
        from .figure_jobs import figure_followups
        from .runs import report_columns

        get_scenario(scenario)  # validate early
        exps = get_experiments(only)
        out = Path(out_dir)
        exps, merged = merge_plan(out, exps, scenario, horizon)
        jobs_req, _ = expand_runs(get_experiments([e.id for e in exps if not only or e.id in only]), scenario,
                                  horizon=horizon, store_rate_hz=store_rate_hz)
        jobs, mapping = expand_runs(exps, scenario, horizon=horizon, store_rate_hz=store_rate_hz)
        todo = [j for j in jobs_req if fresh or reusable(j, out / "runs") is None]
    except BaseException:
        if early is not None:
            early.shutdown(terminate=True)
        raise
    if not todo and not fresh:  # every run is saved: is the report too?
        from .._stamp import report_up_to_date

        done = report_up_to_date(out, mapping, scenario, svg=svg)
        if done is not None:
            if early is not None:
                early.shutdown(terminate=True)
            done["reused_runs"] = [j.run_id for j in jobs_req]
            done["kept_experiments"] = merged
            done["report_up_to_date"] = True
            from ..experiments.uptodate import record

            record(out, done)
            return done
    parallel = workers > 1 and len(todo) > 1
    if early is not None and not parallel:  # nothing to run in parallel (e.g. every run reused)
        early.shutdown(terminate=True)
        early = None
    # the workers start now (unless started earlier): their start-up overlaps the resource check below
    pool = early if early is not None else (start_pool(min(workers, len(todo)), todo, imports=_WORKER_IMPORTS)
                                            if parallel else None)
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
    # the report's runs are read here as they are saved, while the other runs go on
    pre = _Preload(out / "runs", [rid for m in mapping.values() for rid in m.values()], report_columns(exps),
                   new={j.run_id for j in todo})
    pre.start()
    # the run workers draw each experiment's figures as soon as its runs are saved
    drawn = figure_followups(exps, mapping, out / "runs", out / "figures", scenario, svg=svg)
    try:
        with _tl.span("run_jobs"):
            infos = run_jobs(jobs_req, out / "runs", workers=workers, show_progress=show_progress, console=console,
                             fresh=fresh, after=drawn, pool=pool)
    except BaseException:
        # a Ctrl-C in this thread's import can leave Python's import lock taken, and the preloader
        # then waits for it forever inside its own import: the waits are bounded (a daemon thread)
        pre.finish(timeout=PRELOAD_STOP_S[0])
        raise
    pre.finish(timeout=PRELOAD_STOP_S[1])
    preloaded = {} if pre.is_alive() else pre.cache  # still reading: the report reads every run itself
    sim_wall = max((i["finished_at"] for i in infos if "finished_at" in i), default=time.perf_counter()) - t0
    try:
        with _tl.span("build_report"):
            summary = build_report(out, exps, mapping, scenario, wall_time_s=sim_wall, t_start=t0, workers=workers,
                                   svg=svg, drawn=drawn, preloaded=preloaded)
    except KeyboardInterrupt:
        raise ReportInterrupted(out) from None
    summary["reused_runs"] = [i["run_id"] for i in infos if i.get("reused")]
    summary["kept_experiments"] = merged
    atomic_write_json(out / "summary.json", summary, default=str)
    return summary


#: how long reproduce waits for the preloader to stop [s]: interrupted, done
PRELOAD_STOP_S = (2.0, 60.0)


class _Preload(threading.Thread):
    """Reads the report's runs (``columns``) in this process as soon as each is saved, while the
    workers go on: at the end the report finds them in :attr:`cache` (used only where the files
    are unchanged, :func:`flexjoint.report.runs.load_runs_cached`) instead of reading all of
    them after the last run. Also imports the Parquet reader early."""

    def __init__(self, runs_dir, run_ids, columns, new=()):
        super().__init__(daemon=True, name="flexjoint-report-preload")
        self.runs_dir, self.left, self.columns = Path(runs_dir), list(dict.fromkeys(run_ids)), tuple(columns)
        #: runs simulated now: read once saved after this started (not an older directory they replace)
        self.new, self.t0 = set(new), time.time() - 1.0
        self.cache: dict = {}
        self._halt = threading.Event()

    def _ready(self, rid, run_dir_state) -> bool:
        d = self.runs_dir / rid
        if run_dir_state(d)[0] != "complete":
            return False
        try:
            return rid not in self.new or (d / "meta.json").stat().st_mtime >= self.t0
        except OSError:
            return False

    def run(self) -> None:
        try:
            import pyarrow.parquet  # noqa: F401

            from .runs import load_runs_cached
            from ..sim.store import run_dir_state

            while self.left and not self._halt.is_set():
                for rid in [r for r in self.left if self._ready(r, run_dir_state)]:
                    if self._halt.is_set():
                        return
                    load_runs_cached(self.runs_dir, [rid], self.columns, cache=self.cache, size=None)
                    self.left.remove(rid)
                self._halt.wait(0.2)
        except Exception:  # noqa: BLE001 - only a head start: the report reads what is missing
            pass

    def finish(self, timeout: float | None = None) -> None:
        """Stop and wait (the cache is complete for the runs saved so far, or the report reads them).

        Parameters
        ----------
        timeout : float, optional
            Longest wait [s] (default: until it has stopped).
        """
        self._halt.set()
        self.join(timeout)
