"""Export a saved run to CSV, MATLAB ``.mat`` or Parquet (``flexjoint export RUN_DIR --format ...``).

Every format has the same columns as the stored file: ``t`` [s] and ``name[j]`` with joints
numbered from 1, SI units (angles in rad). Units and the run's metadata travel with the data:

- ``csv``: a second header line with the unit of each column; ``<name>.meta.json`` beside it;
- ``mat``: one matrix per signal (``tau`` is N×n), ``t`` N×1, a struct ``units`` and the run's
  metadata as a JSON string ``meta`` (``scipy.io.savemat``, MATLAB 5 format);
- ``parquet``: one self-contained file: the columns with their units (schema metadata key
  ``flexjoint``, as stored) and the run's metadata — ``meta.json`` with status and message — as
  JSON under the schema metadata key ``flexjoint_meta`` (a run directory keeps them apart).

The default output file is ``<run name>.<format>`` in the working directory (the run directory
belongs to the run store). CSV and Parquet are written one row group at a time (memory does not
grow with the run); written atomically (temporary name, then rename).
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
        Output file; default ``<run name>.<fmt>`` in the working directory.

    Raises
    ------
    ExportError
        Unknown format, ``run_dir`` is not a complete run directory, or ``out`` cannot be written.
    """
    from .._outputs import OutputError, check_output_file
    from .store import run_dir_state

    if fmt not in FORMATS:
        raise ExportError(f"--format: expected one of {', '.join(FORMATS)}, got {fmt!r}")
    d = Path(run_dir)
    state, why = run_dir_state(d)
    if state != "complete" or not (d / "signals.parquet").exists():
        raise ExportError(f"RUN_DIR {d}: not a complete saved run ({why or 'it has no signals (the run failed)'}); "
                          "expected a directory runs/<run_id> written by `flexjoint reproduce` or `simulate`")
    out = Path(out) if out is not None else Path(f"{d.name}.{fmt}")
    try:
        check_output_file(out, need_bytes=(d / "signals.parquet").stat().st_size if fmt == "parquet" else 0)
    except OutputError as e:
        raise ExportError(str(e)) from None
    out.parent.mkdir(parents=True, exist_ok=True)
    meta = json.loads((d / "meta.json").read_text())
    tmp = out.with_name(f".{out.name}.tmp-{os.getpid()}")
    try:
        {"parquet": _parquet, "csv": _csv, "mat": _mat}[fmt](d, tmp, meta)
        if fmt == "csv":
            from .store import atomic_write_text

            atomic_write_text(out.with_name(out.stem + ".meta.json"), json.dumps(meta, indent=2, default=str))
        os.replace(tmp, out)
    except OSError as e:
        raise ExportError(f"--out {out}: cannot write ({e.strerror or e})") from None
    finally:
        if tmp.exists():
            tmp.unlink()
    return out


def _parquet(d: Path, tmp: Path, meta: dict) -> None:
    import pyarrow.parquet as pq

    from .store import PARQUET_OPTIONS

    with pq.ParquetFile(d / "signals.parquet") as pf:
        md = dict(pf.schema_arrow.metadata or {})
        md[b"flexjoint_meta"] = json.dumps(meta, default=str).encode()
        schema = pf.schema_arrow.with_metadata(md)
        with pq.ParquetWriter(tmp, schema, **PARQUET_OPTIONS) as w:
            for g in range(pf.num_row_groups):
                w.write_table(pf.read_row_group(g).replace_schema_metadata(md))


def _csv(d: Path, tmp: Path, meta: dict) -> None:
    import pyarrow.parquet as pq

    from .store import _column_numpy, unit_of

    with pq.ParquetFile(d / "signals.parquet") as pf:
        names = pf.schema_arrow.names
        with open(tmp, "w") as f:
            f.write(",".join(names) + "\n")
            f.write(",".join(f"[{unit_of(c.split('[')[0])}]" for c in names) + "\n")
            for g in range(pf.num_row_groups):
                tab = pf.read_row_group(g)
                if tab.num_rows:
                    data = np.column_stack([np.asarray(_column_numpy(tab.column(c)), float) for c in names])
                    np.savetxt(f, data, delimiter=",", fmt="%.9g")


def _mat(d: Path, tmp: Path, meta: dict) -> None:
    from scipy.io import savemat

    from .result import RunResult
    from .store import unit_of

    res = RunResult.load(d)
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
