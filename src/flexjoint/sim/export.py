"""Export a saved run to CSV, MATLAB ``.mat`` or Parquet (``flexjoint export RUN_DIR --format ...``).

Every format has the same columns as the stored file: ``t`` [s] and ``name[j]`` with joints
numbered from 1, SI units (angles in rad). Units travel with the data:

- ``csv``: a second header line with the unit of each column; ``meta.json`` beside it;
- ``mat``: one matrix per signal (``tau`` is N×n), ``t`` N×1, a struct ``units`` and the run's
  metadata as a JSON string ``meta`` (``scipy.io.savemat``, MATLAB 5 format);
- ``parquet``: a copy with the units in the schema metadata (as stored).

Written atomically (temporary name, then rename).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

__all__ = ["FORMATS", "ExportError", "export_run"]

FORMATS = ("csv", "mat", "parquet")


class ExportError(ValueError):
    """Bad input to :func:`export_run` (the message names the argument and what is expected)."""


def export_run(run_dir, fmt: str, out=None) -> Path:
    """Write the run saved in ``run_dir`` as ``fmt``; returns the file written.

    Parameters
    ----------
    run_dir : path
        A run directory (``meta.json`` + ``signals.parquet``).
    fmt : {"csv", "mat", "parquet"}
    out : path, optional
        Output file; default ``run_dir/<run name>.<fmt>``.

    Raises
    ------
    ExportError
        Unknown format, or ``run_dir`` is not a complete run directory.
    """
    from .result import RunResult
    from .store import run_dir_state, signal_columns, unit_of

    if fmt not in FORMATS:
        raise ExportError(f"--format: expected one of {', '.join(FORMATS)}, got {fmt!r}")
    d = Path(run_dir)
    state, why = run_dir_state(d)
    if state != "complete" or not (d / "signals.parquet").exists():
        raise ExportError(f"RUN_DIR {d}: not a complete saved run ({why or 'it has no signals (the run failed)'}); "
                          "expected a directory runs/<run_id> written by `flexjoint reproduce` or `simulate`")
    res = RunResult.load(d)
    out = Path(out) if out is not None else d / f"{d.name}.{fmt}"
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp-{os.getpid()}")
    meta = {**res.meta, "status": res.status, "message": res.message}
    try:
        if fmt == "parquet":
            from .store import write_table

            write_table(tmp, res.t, res.signals)
        elif fmt == "csv":
            cols = signal_columns(res.t, res.signals)
            names = list(cols)
            units = []
            for c in names:
                base = c.split("[")[0]
                units.append(unit_of(base))
            data = np.column_stack([np.asarray(cols[c], float) for c in names]) if res.t.size else np.zeros((0, len(names)))
            with open(tmp, "w") as f:
                f.write(",".join(names) + "\n")
                f.write(",".join(f"[{u}]" if u else "[]" for u in units) + "\n")
                np.savetxt(f, data, delimiter=",", fmt="%.9g")
            meta_out = out.with_name(out.stem + ".meta.json")
            meta_out.write_text(json.dumps(meta, indent=2, default=str))
        else:
            from scipy.io import savemat

            mdict = {"t": res.t.reshape(-1, 1)}
            units = {"t": "s"}
            for k, v in res.signals.items():
                key = k if k.isidentifier() else "".join(ch if ch.isalnum() else "_" for ch in k)
                mdict[key] = np.asarray(v, float)
                units[key] = unit_of(k)
            mdict["units"] = units
            mdict["meta"] = json.dumps(meta, default=str)
            mdict["joint_index_base"] = 1
            with open(tmp, "wb") as f:
                savemat(f, mdict, do_compression=True, format="5", oned_as="column")
        os.replace(tmp, out)
    finally:
        if tmp.exists():
            tmp.unlink()
    return out
