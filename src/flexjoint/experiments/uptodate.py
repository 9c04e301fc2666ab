"""Is there anything to redo in a reproduction's directory? (light: no simulator, no worker)

``flexjoint reproduce`` asks :func:`saved_reproduction` first: when every run it needs is saved
and finished with the same identity, and the report was built from exactly those files by this
code with the same options (:mod:`flexjoint._stamp`), it returns the saved summary at once,
without importing the simulator or starting a worker process.
"""

from __future__ import annotations

import json
from pathlib import Path

__all__ = ["merge_plan", "saved_reproduction"]


def merge_plan(out: Path, exps, scenario, horizon):
    """Experiments of an earlier ``plan.json`` in ``out`` (same scenario and horizon) kept beside
    the requested ones, so that ``--only`` updates a directory instead of shrinking it.

    Parameters
    ----------
    out : pathlib.Path
        The output directory.
    exps : sequence of Experiment
        The requested experiments.
    scenario : str
    horizon : float or None

    Returns
    -------
    (tuple of Experiment, list of str)
        The experiments in paper order, and the ids kept from the earlier plan.
    """
    from .paper import get_experiments

    f = Path(out) / "plan.json"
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


def _finished(job, runs_dir: Path, identity) -> bool:
    """The saved run of ``job`` is finished with the same identity (its files' completeness is
    covered by the report stamp: unchanged since a report read them)."""
    try:
        m = json.loads((runs_dir / job.run_id / "meta.json").read_text())
    except (OSError, ValueError):
        return False
    return (m.get("run_identity") == identity(job) and m.get("status") not in ("interrupted", "error", None)
            and float(m.get("duration") or 0.0) + 1e-9 >= job.duration)


def saved_reproduction(out, *, only=None, scenario: str = "paper", horizon=None, svg: bool = False,
                       store_rate_hz: float | None = 1000.0):
    """The summary of the reproduction saved in ``out`` if it has nothing to redo, else None.

    Parameters
    ----------
    out : pathlib.Path
        The output directory.
    only : sequence of str, optional
        Experiment ids (default all).
    scenario : str
        A scenario name (a scenario file is never taken as unchanged here).
    horizon : float, optional
    svg : bool
    store_rate_hz : float or None

    Returns
    -------
    dict or None
        The saved summary, with ``reused_runs``, ``kept_experiments`` and ``report_up_to_date``.
    """
    from .._stamp import report_up_to_date
    from .paper import get_experiments
    from .spec import expand_runs

    out = Path(out)
    if not (out / "summary.json").exists() or not (out / "plan.json").exists():
        return None
    exps, merged = merge_plan(out, get_experiments(only), scenario, horizon)
    jobs_req, _ = expand_runs(get_experiments([e.id for e in exps if not only or e.id in only]), scenario,
                              horizon=horizon, store_rate_hz=store_rate_hz)
    _, mapping = expand_runs(exps, scenario, horizon=horizon, store_rate_hz=store_rate_hz)
    done = report_up_to_date(out, mapping, scenario, svg=svg)
    if done is None:
        return None
    from .runner import job_identity

    if not all(_finished(j, out / "runs", job_identity) for j in jobs_req):
        return None
    done["reused_runs"] = [j.run_id for j in jobs_req]
    done["kept_experiments"] = merged
    done["report_up_to_date"] = True
    return done
