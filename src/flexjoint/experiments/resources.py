"""Memory and disk a run needs, estimated before it starts; a run that cannot fit is refused."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .jobs import build_run
from .spec import RunJob
from .storage import COMPACT_DROP, DROP_SIGNALS, HEALTH_SIGNALS, MEASUREMENT_SIGNALS, _health_assess, _stride

__all__ = ["ResourceError", "estimate_job", "check_resources"]


class ResourceError(ValueError):
    """A run would not fit in memory or on disk (the message gives the figures and what to change)."""


def _gb(b: float) -> str:
    return f"{b / 1e9:.3g} GB"


def estimate_job(job: RunJob) -> dict:
    """Memory and disk a job needs, before running it.

    Parameters
    ----------
    job : RunJob
        The run.

    Returns
    -------
    dict
        ``samples`` (control samples), ``stored_rows``, ``stored_columns``, ``disk_bytes`` (the
        stored Parquet file: raw values + 10 %; measured 1e3/1e4 s runs: 468 MB / 4.7 GB for
        484 MB / 4.84 GB estimated), ``memory_bytes`` (peak: the chunk
        buffers of the loop, or loading the stored signals for the report, whichever is larger,
        plus ~0.3 GB for the libraries).
    """
    from ..sim.loop import CHUNK_SAMPLES, SLOTS

    plant, ctrl, traj, sc, sensors, rate, u_max = build_run(job)
    n = plant.n
    samples = int(round(job.duration * rate))
    stride = _stride(job.store_rate_hz, rate)
    rows = -(-samples // stride)
    drop = set(DROP_SIGNALS + (COMPACT_DROP if job.compact else ())) - set(job.keep)
    names = {s: n for s in SLOTS if s != "n_sub"}
    names.update({s: n for s in ("q_d", "dq_d", "ddq_d", "d3q_d", "d4q_d", "e_q", "e_theta", "theta_d")
                  + MEASUREMENT_SIGNALS})
    for k, v in (getattr(ctrl, "internals", {}) or {}).items():
        names[k] = n if np.ndim(v) >= 1 else 1
    cols = 1 + sum(w for s, w in names.items() if s not in drop)
    all_cols = 1 + sum(names.values())
    item = 4 if job.compact else 8
    disk = int(rows * (8 + (cols - 1) * item) * 1.1)  # +10 %: Parquet pages/metadata (noisy floats hardly compress)
    chunk = min(samples, CHUNK_SAMPLES) * all_cols * 8 * 3
    if _health_assess() is not None:  # u and u_cmd at the control rate of a segment, and the assessment's copies
        from ..sim.health import SEGMENT_S

        chunk += min(samples, int(2 * SEGMENT_S * rate)) * len(HEALTH_SIGNALS) * n * 8 * 3
    # the report loads a run of up to LOAD_LIMIT values, a longer one is read chunk-wise
    from ..sim.result import LOAD_LIMIT

    report = min(rows * (8 + (cols - 1) * item) + rows * n * 8 * 4, LOAD_LIMIT * 8 * 2)
    return {"samples": samples, "stored_rows": rows, "stored_columns": cols, "disk_bytes": disk,
            "memory_bytes": int(max(chunk, report) + 3e8), "rate_hz": rate, "stored_rate_hz": rate / stride}


def _available_memory() -> float:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return float(line.split()[1]) * 1024
    except OSError:  # pragma: no cover - not Linux
        pass
    try:
        return float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover
        return float("inf")


def check_resources(jobs, runs_dir, *, workers: int = 1) -> list[dict]:
    """Estimate every job (:func:`estimate_job`) and refuse what cannot fit.

    Parameters
    ----------
    jobs : sequence of RunJob
        The runs.
    runs_dir : pathlib.Path
        Where they are written (its file system's free space counts).
    workers : int
        Runs at once.

    Raises
    ------
    ResourceError
        A job (or ``workers`` of them at once) needs more than 80 % of the available memory, or
        all jobs together more than 90 % of the free disk space under ``runs_dir``. The message
        names the run, its duration and store rate, the figures and what to change.
    """
    import shutil

    ests = [estimate_job(j) for j in jobs]
    p = Path(runs_dir)
    while not p.exists():
        p = p.parent
    free = shutil.disk_usage(p).free
    mem = _available_memory()
    for j, e in zip(jobs, ests):
        what = (f"run {j.run_id}: duration = {j.duration:g} s at {e['rate_hz']:g} Hz is {e['samples']:.3g} control "
                f"samples, stored at {e['stored_rate_hz']:g} Hz: {e['stored_rows']:.3g} rows x {e['stored_columns']} "
                f"columns")
        if e["memory_bytes"] > 0.8 * mem:
            raise ResourceError(f"{what} needs about {_gb(e['memory_bytes'])} of memory (to build its report), but "
                                f"only {_gb(mem)} is available; expected a shorter duration or a lower "
                                f"store_rate_hz (memory ∝ duration × store rate)")
    disk = sum(e["disk_bytes"] for e in ests)
    if disk > 0.9 * free:
        big = max(zip(jobs, ests), key=lambda x: x[1]["disk_bytes"])
        raise ResourceError(f"the runs need up to {_gb(disk)} of disk (largest: {big[0].run_id}, "
                            f"{big[0].duration:g} s stored at {big[1]['stored_rate_hz']:g} Hz, "
                            f"{_gb(big[1]['disk_bytes'])}), but only {_gb(free)} is free under {p}; expected a shorter "
                            f"duration or a lower store_rate_hz")
    if workers > 1 and len(jobs) > 1:
        top = sorted((e["memory_bytes"] for e in ests), reverse=True)[:workers]
        if sum(top) > 0.8 * mem:
            raise ResourceError(f"{workers} runs at once need about {_gb(sum(top))} of memory, only {_gb(mem)} is "
                                f"available; expected fewer --jobs")
    return ests
