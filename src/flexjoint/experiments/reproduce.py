"""One-command reproduction: expand the experiments to unique runs, run them, build the report."""

from __future__ import annotations

import json
import time
from pathlib import Path

from .paper import get_experiments
from .runner import run_jobs
from .spec import expand_runs

__all__ = ["reproduce"]


def reproduce(out_dir, *, only=None, scenario: str = "paper", workers: int = 2, horizon: float | None = None,
              store_rate_hz: float | None = 1000.0, show_progress: bool = True, console=None) -> dict:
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

    Returns
    -------
    dict
        The summary (as written to ``summary.json``).

    Raises
    ------
    ValueError
        Unknown experiment id or scenario.
    flexjoint.experiments.runner.Interrupted
        On Ctrl-C (the runs already finished are saved).
    """
    from ..report.build import build_report
    from ..sim import get_scenario

    t0 = time.perf_counter()
    get_scenario(scenario)  # validate early
    exps = get_experiments(only)
    jobs, mapping = expand_runs(exps, scenario, horizon=horizon, store_rate_hz=store_rate_hz)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    plan = {"scenario": scenario, "experiments": [e.id for e in exps], "horizon_s": horizon,
            "runs": [{"run_id": j.run_id, "duration_s": j.duration, "used_by": list(j.used_by)} for j in jobs],
            "mapping": mapping}
    (out / "plan.json").write_text(json.dumps(plan, indent=2))
    run_jobs(jobs, out / "runs", workers=workers, show_progress=show_progress, console=console)
    sim_wall = time.perf_counter() - t0
    return build_report(out, exps, mapping, scenario, wall_time_s=sim_wall, t_start=t0, workers=workers)
