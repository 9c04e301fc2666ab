"""The saved runs a report reads: which signals, loading them (in memory or chunk-wise), their
state, and a small per-process cache for the figure workers."""

from __future__ import annotations

import json
from pathlib import Path

from ..sim.result import LOAD_LIMIT

__all__ = ["REPORT_SIGNALS", "report_columns", "load_runs", "run_state", "run_status", "load_runs_cached"]


#: signals the report always loads (metrics and findings); the figures' signals are added
REPORT_SIGNALS = ("e_theta", "e_q", "tau", "u", "J_hat", "Phi0_hat", "Phi1_hat", "Phi2_hat", "payload_mass", "payload_com_x",
                  "payload_com_y", "payload_com_z")


def report_columns(experiments) -> tuple[str, ...]:
    """The signals the report of ``experiments`` reads (the others stay on disk: less memory).

    Parameters
    ----------
    experiments : sequence of Experiment
        The experiments of the report.
    """
    cols = dict.fromkeys(REPORT_SIGNALS)
    for exp in experiments:
        for fs in exp.figures:
            cols.update(dict.fromkeys(p.signal for p in fs.panels))
            if fs.rmse_bars:
                cols[fs.rmse_bars] = None
    return tuple(cols)


def load_runs(runs_dir, run_ids, columns=None, *, load_limit: int | None = None) -> dict:
    """``{run_id: RunResult, StoredRun or None}`` (None: no readable signals, e.g. a run that failed
    to build, was never run, or is incomplete; :func:`run_state` says why). Never raises for a bad
    run. A run of more than ``load_limit`` stored values is returned as a
    :class:`~flexjoint.sim.result.StoredRun`, which the metrics and the figures read chunk-wise.

    Parameters
    ----------
    runs_dir : pathlib.Path
        Directory holding the run directories.
    run_ids : iterable of str
        The runs to load.
    columns : iterable of str, optional
        Only these signals (default all).
    load_limit : int, optional
        Stored values (rows × columns read) above which a run is read chunk-wise (default
        :data:`flexjoint.sim.result.LOAD_LIMIT`).
    """
    from ..sim import RunResult
    from ..sim.result import StoredRun
    from ..sim.store import run_dir_state

    limit = LOAD_LIMIT if load_limit is None else load_limit  # (a module global: tests lower it)
    out = {}
    for rid in dict.fromkeys(run_ids):
        d = Path(runs_dir) / rid
        out[rid] = None
        if run_dir_state(d)[0] == "complete" and (d / "signals.parquet").exists():
            try:
                lazy = StoredRun(d, columns=columns)
                size = lazy.n_samples * (1 + sum(max(1, w) for w in lazy.widths.values()))
                out[rid] = lazy if size > limit else RunResult.load(d, columns=columns)
            except (OSError, ValueError):
                out[rid] = None
    return out


def run_state(runs_dir, rid) -> tuple[str, str]:
    """``(state, reason)`` of a saved run (see :func:`flexjoint.sim.store.run_dir_state`).

    Parameters
    ----------
    runs_dir : pathlib.Path
        Directory holding the run directories.
    rid : str
        Run id.
    """
    from ..sim.store import run_dir_state

    return run_dir_state(Path(runs_dir) / rid)


def run_status(runs_dir, rid, res) -> tuple[str, str]:
    """``(status, message)`` of a run for the report: the loaded result's, else why there is none
    (``missing``, ``incomplete``) or what its ``meta.json`` says.

    Parameters
    ----------
    runs_dir : pathlib.Path
        Directory holding the run directories.
    rid : str
        Run id.
    res : RunResult, StoredRun or None
        The run as :func:`load_runs` returned it.
    """
    if res is not None:
        return res.status, res.message
    state, why = run_state(runs_dir, rid)
    if state == "absent":
        return "missing", f"no saved result in {Path(runs_dir) / rid}"
    if state == "incomplete":
        return "incomplete", why
    meta = Path(runs_dir) / rid / "meta.json"
    try:
        m = json.loads(meta.read_text())
    except (OSError, ValueError):
        return "incomplete", f"{meta} is unreadable"
    return str(m.get("status", "error")), str(m.get("message", ""))


#: runs read by this process for its figures: {run dir: (file stamp, columns, RunResult)}, the
#: newest last; a worker drawing several figures of the same runs (fig8 and fig9, both figures
#: of an experiment) reads each run once
_RUN_CACHE: dict = {}
_RUN_CACHE_SIZE = 8


def _stamp(d: Path):
    try:
        return tuple((s.st_mtime_ns, s.st_size, s.st_ino) for s in
                     ((d / "meta.json").stat(), (d / "signals.parquet").stat()))
    except OSError:
        return None


def load_runs_cached(runs_dir, run_ids, columns, cache=None, size=_RUN_CACHE_SIZE) -> dict:
    """:func:`load_runs` through ``cache`` (default :data:`_RUN_CACHE`; at most ``size`` runs,
    None: no limit): a run is read again when its files changed (modification time, size,
    inode) or it lacks a requested column.

    Parameters
    ----------
    runs_dir : pathlib.Path
        Directory holding the run directories.
    run_ids : iterable of str
        The runs to load.
    columns : iterable of str
        The signals needed.
    cache : dict, optional
        ``{run dir: (file stamp, columns, run)}`` (default: this process's :data:`_RUN_CACHE`).
    size : int or None
        Runs kept at most (None: no limit).
    """
    cache = _RUN_CACHE if cache is None else cache
    out, want = {}, set(columns)
    for rid in dict.fromkeys(run_ids):
        d = Path(runs_dir) / rid
        st = _stamp(d)
        hit = cache.get(str(d))
        if st is not None and hit is not None and hit[0] == st and want <= hit[1]:
            cache[str(d)] = cache.pop(str(d))  # newest last
            out[rid] = hit[2]
            continue
        out[rid] = load_runs(runs_dir, [rid], columns=columns)[rid]
        cache.pop(str(d), None)
        if st is not None and out[rid] is not None and _stamp(d) == st:
            cache[str(d)] = (st, want, out[rid])
            while size is not None and len(cache) > size:
                cache.pop(next(iter(cache)))
    return out
