"""Run storage: atomic files, run directories that are complete or absent, streamed signals.

- :func:`atomic_write_text` / :func:`atomic_write_json`: write a temporary sibling, then
  ``os.replace`` it (readers see the old file or the new one, never half of one).
- :class:`RunDirWriter`: a run directory is written under a hidden temporary name
  (``.<name>.tmp-<pid>-<rand>``) and renamed into place by :meth:`RunDirWriter.commit` after its
  ``meta.json`` (the last file) is written. Interrupted at any moment, ``runs/`` holds complete run
  directories and, possibly, hidden temporaries that readers ignore (:func:`is_run_dir`) and the
  next writer of the same run removes.
- :class:`SignalStream`: appends decimated chunks of signals to ``signals.parquet`` (one row group
  per chunk), so a run's memory does not grow with its duration.
- Column names (:func:`signal_columns`): ``t`` and ``name[j]`` with **1-based** joint numbers
  ``j = 1..n`` (as in the report); scalar signals keep their name. The Parquet schema metadata
  key ``flexjoint`` holds ``{"joint_index_base": 1, "units": {column: unit}}``. Files written
  before this convention (0-based, no metadata) are still read (:func:`parse_columns`).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import uuid
from pathlib import Path

import numpy as np

__all__ = ["SIGNAL_UNITS", "INDEX_BASE", "atomic_write_text", "atomic_write_json", "RunDirWriter",
           "SignalStream", "signal_columns", "parse_columns", "read_signals", "write_table", "Tap", "tee", "unit_of", "is_run_dir", "run_dir_state"]

#: joint numbers in stored column names start here
INDEX_BASE = 1
_META_KEY = b"flexjoint"
_COL = re.compile(r"^(.*)\[(\d+)\]$")

#: SI unit of each known signal (a column's unit is its signal's); controller internals not
#: listed have unit "" (see the controller's documentation)
SIGNAL_UNITS = {
    "t": "s",
    "q": "rad", "theta": "rad", "q_d": "rad", "theta_d": "rad", "e_q": "rad", "e_theta": "rad", "z": "rad",
    "theta_m": "rad", "theta_meas": "rad", "z0_hat": "rad", "z1_hat": "rad",
    "dq": "rad/s", "dtheta": "rad/s", "dq_d": "rad/s", "dtheta_d": "rad/s", "dtheta_m": "rad/s",
    "s_theta": "rad/s", "s_q": "rad/s",
    "ddq_d": "rad/s^2", "d3q_d": "rad/s^3", "d4q_d": "rad/s^4",
    "tau": "Nm", "u": "Nm", "u_cmd": "Nm", "tau_m": "Nm", "tau_meas": "Nm", "tau_d": "Nm", "tau_f_hat": "Nm", "dtau_m": "Nm/s",
    "Phi0_hat": "Nm/rad", "Phi1_hat": "Nm s/rad", "Phi2_hat": "Nm s/rad",
    "n_sub": "1",
}


def unit_of(signal: str) -> str:
    """SI unit of a signal name ("" when unknown).

    Parameters
    ----------
    signal : str
        Signal name (``tau``, ``e_theta``, ...).
    """
    return SIGNAL_UNITS.get(signal, "")


# -- atomic files -----------------------------------------------------------------------------
def _tmp_sibling(path: Path) -> Path:
    return path.with_name(f".{path.name}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}")


def atomic_write_text(path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (temporary sibling, fsync, ``os.replace``).

    Parameters
    ----------
    path : str or pathlib.Path
        The file.
    text : str
        Its content.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _tmp_sibling(path)
    try:
        with open(tmp, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def atomic_write_json(path, obj, **kw) -> Path:
    """:func:`atomic_write_text` of ``json.dumps(obj, indent=2, **kw)``.

    Parameters
    ----------
    path : str or pathlib.Path
        The file.
    obj : object
        JSON-serialisable data.
    **kw
        Passed to :func:`json.dumps`.
    """
    return atomic_write_text(path, json.dumps(obj, indent=2, **kw))


# -- run directories ----------------------------------------------------------------------------
def is_run_dir(d) -> bool:
    """A visible directory (not a writer's hidden temporary).

    Parameters
    ----------
    d : pathlib.Path
        A directory entry.
    """
    d = Path(d)
    return d.is_dir() and not d.name.startswith(".")


def run_dir_state(d) -> tuple[str, str]:
    """``(state, reason)`` of a run directory: ``"complete"`` (meta.json readable, and
    signals.parquet readable unless the run failed before producing samples), ``"incomplete"``
    (with the reason) or ``"absent"``.

    Parameters
    ----------
    d : pathlib.Path
        The run directory.
    """
    d = Path(d)
    if not d.exists():
        return "absent", f"{d} does not exist"
    meta = d / "meta.json"
    if not meta.exists():
        return "incomplete", f"{meta} is missing (the run was interrupted before it was saved)"
    try:
        m = json.loads(meta.read_text())
    except (OSError, ValueError) as e:
        return "incomplete", f"{meta} is not valid JSON ({e})"
    sig = d / "signals.parquet"
    if not sig.exists():
        if m.get("status") == "error":
            return "complete", ""
        return "incomplete", f"{sig} is missing"
    try:
        import pyarrow.parquet as pq

        pq.read_metadata(sig)
    except Exception as e:  # noqa: BLE001 - any unreadable file is an incomplete run
        return "incomplete", f"{sig} is unreadable ({type(e).__name__}: {e})"
    return "complete", ""


class RunDirWriter:
    """Write one run directory atomically.

    Files go into :attr:`tmp` (a hidden sibling of ``directory``); :meth:`commit` replaces
    ``directory`` by it (a previous version is moved aside first and removed after), :meth:`abort`
    removes it. Stale temporaries of the same run left by an interrupted writer are removed.

    Parameters
    ----------
    directory : str or pathlib.Path
        The run directory to write.
    """

    def __init__(self, directory):
        self.final = Path(directory)
        self.final.parent.mkdir(parents=True, exist_ok=True)
        for old in self.final.parent.glob(f".{self.final.name}.tmp-*"):
            shutil.rmtree(old, ignore_errors=True)
        self.tmp = self.final.parent / f".{self.final.name}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        self.tmp.mkdir()

    def commit(self) -> Path:
        """Move the finished directory into place and return its final path."""
        trash = None
        if self.final.exists():
            trash = self.final.parent / f".{self.final.name}.tmp-old-{uuid.uuid4().hex[:8]}"
            os.rename(self.final, trash)
        os.rename(self.tmp, self.final)
        if trash is not None:
            shutil.rmtree(trash, ignore_errors=True)
        return self.final

    def abort(self) -> None:
        """Remove the temporary directory."""
        shutil.rmtree(self.tmp, ignore_errors=True)


# -- columns ------------------------------------------------------------------------------------
def signal_columns(t, signals: dict) -> dict:
    """``{column: 1-D array}``: ``t`` then ``name[j]`` (j = 1..n) per joint signal.

    Parameters
    ----------
    t : (N,) ndarray
        Times [s].
    signals : dict
        ``{name: (N,) or (N, n) array}``.
    """
    cols = {"t": np.asarray(t)}
    for name, x in signals.items():
        x = np.asarray(x)
        if x.ndim == 1:
            cols[name] = x
        else:
            for i in range(x.shape[1]):
                cols[f"{name}[{i + INDEX_BASE}]"] = x[:, i]
    return cols


def _schema_meta(columns) -> dict:
    units = {}
    for c in columns:
        m = _COL.match(c)
        units[c] = unit_of(m.group(1) if m else c)
    return {_META_KEY: json.dumps({"joint_index_base": INDEX_BASE, "units": units}).encode()}


def file_info(schema) -> dict:
    """The ``flexjoint`` schema metadata of a stored table ({} for files without it)."""
    md = schema.metadata or {}
    raw = md.get(_META_KEY)
    return json.loads(raw) if raw else {}


def _column_numpy(col) -> np.ndarray:
    """``col.to_numpy()`` of a float column without nulls, read from its buffers (the same
    values, and a read-only view for one chunk as pyarrow gives): pyarrow's ``to_numpy`` imports
    pandas (~0.3 s CPU in every process that reads a run). Other columns: ``to_numpy``."""
    import pyarrow as pa

    dt = {pa.float64(): np.float64, pa.float32(): np.float32}.get(col.type)
    if dt is None or col.null_count or not col.num_chunks or any(ch.offset for ch in col.chunks):
        return col.to_numpy()
    parts = [np.frombuffer(ch.buffers()[1], dtype=dt, count=len(ch)) for ch in col.chunks]
    if len(parts) > 1:
        return np.concatenate(parts)
    parts[0].flags.writeable = False  # a view of pyarrow's memory, as to_numpy's zero-copy result
    return parts[0]


def parse_columns(tab) -> tuple[np.ndarray, dict]:
    """``(t, signals)`` of a stored table, joint signals stacked to (N, n) in joint order.

    Files with the ``flexjoint`` metadata use its ``joint_index_base`` (1); older files without
    it are 0-based.

    Parameters
    ----------
    tab : pyarrow.Table
        A table read from a signals file.
    """
    base = int(file_info(tab.schema).get("joint_index_base", 0))
    t = _column_numpy(tab.column("t"))
    groups: dict[str, dict[int, np.ndarray]] = {}
    scalars: dict[str, np.ndarray] = {}
    for c in tab.column_names:
        if c == "t":
            continue
        m = _COL.match(c)
        if m:
            groups.setdefault(m.group(1), {})[int(m.group(2)) - base] = _column_numpy(tab.column(c))
        else:
            scalars[c] = _column_numpy(tab.column(c))
    signals = {k: np.stack([v[i] for i in sorted(v)], axis=1) for k, v in groups.items()}
    signals.update(scalars)
    return t, signals


def read_signals(path, columns=None) -> tuple[np.ndarray, dict]:
    """``(t, signals)`` of a stored ``signals.parquet`` (e.g. a stream just closed, before the
    run's ``meta.json`` exists: for a post-run assessment); ``columns``: signal names or all.

    Parameters
    ----------
    path : str or pathlib.Path
        The ``signals.parquet`` file.
    columns : iterable of str, optional
        Signal names to read (default all).
    """
    import pyarrow.parquet as pq

    if columns is None:
        return parse_columns(pq.read_table(path))
    want = set(columns)
    names = pq.read_schema(path).names
    cols = [c for c in names if c == "t" or _COL.sub(r"\1", c) in want]
    return parse_columns(pq.read_table(path, columns=cols))


def write_table(path, t, signals) -> None:
    """Write a whole table (``t`` + signals) to a Parquet file (zstd) with units metadata.

    Parameters
    ----------
    path : str or pathlib.Path
        The Parquet file.
    t : (N,) ndarray
        Times [s].
    signals : dict
        ``{name: (N,) or (N, n) array}``.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    cols = signal_columns(t, signals)
    tab = pa.table(cols).replace_schema_metadata(_schema_meta(cols))
    pq.write_table(tab, path, **PARQUET_OPTIONS)


#: Parquet writer options: zstd, no dictionary encoding (noisy float signals have no repeated
#: values: trying a dictionary per column made writing 5x slower and the files 1.5x larger, measured
#: on a 80 s C3 run: 0.23 s / 19.9 MB vs 0.044 s / 13.1 MB; the values are the same, lossless)
PARQUET_OPTIONS = {"compression": "zstd", "use_dictionary": False}


class SignalStream:
    """Append chunks of a run's signals to one Parquet file, decimated, at constant memory.

    Parameters
    ----------
    path : path
        The Parquet file (written in place: put it in a :class:`RunDirWriter` temporary).
    stride : int
        Keep global samples k with k % stride == 0 (the store rate is rate / stride).
    drop : iterable of str
        Signals not stored.
    dtype : numpy dtype, optional
        Stored dtype of the signals (``t`` stays float64); None = as given.

    Use as ``sink(k0, t, signals)`` of :func:`flexjoint.sim.simulate`: ``k0`` is the global
    index of the chunk's first sample.
    """

    def __init__(self, path, *, stride: int = 1, drop=(), dtype=None):
        self.path = Path(path)
        self.stride = max(1, int(stride))
        self.drop = set(drop)
        self.dtype = dtype
        self.rows = 0
        #: global index of the first sample not yet written
        self.next_k = 0
        self.columns: list[str] | None = None
        self._writer = None

    def __call__(self, k0: int, t, signals: dict) -> None:
        self.write(k0, t, signals)

    def write(self, k0: int, t, signals: dict) -> None:
        """Store samples k0 … k0+len(t)-1 whose global index is a multiple of ``stride``.

        Samples before :attr:`next_k` (already written: a chunk given again after an interrupted
        write) are skipped, so the file never holds a sample twice.

        Parameters
        ----------
        k0 : int
            Global index of the first sample of the chunk.
        t : (N,) ndarray
            Times of the chunk [s].
        signals : dict
            ``{name: (N, n) array}`` of the chunk.
        """
        import pyarrow as pa
        import pyarrow.parquet as pq

        k0 = int(k0)
        m = len(t)
        skip = max(0, self.next_k - k0)
        if skip >= m:
            return
        off = skip + ((-(k0 + skip)) % self.stride)
        sl = slice(off, None, self.stride)
        sig = {k: (np.asarray(v)[sl].astype(self.dtype) if self.dtype is not None else np.asarray(v)[sl])
               for k, v in signals.items() if k not in self.drop}
        cols = signal_columns(np.asarray(t)[sl], sig)
        if self.columns is not None and list(cols) != self.columns:
            raise ValueError(f"chunk columns {list(cols)} differ from the first chunk's {self.columns}")
        tab = pa.table(cols).replace_schema_metadata(_schema_meta(list(cols)))
        if self._writer is None:
            self._writer = pq.ParquetWriter(self.path, tab.schema, **PARQUET_OPTIONS)
            self.columns = list(cols)
        if tab.num_rows:
            self._writer.write_table(tab)
        self.rows += tab.num_rows
        self.next_k = k0 + m

    def close(self) -> int:
        """Finish the file (also when nothing was written: an empty table) and return the rows."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None
        elif not self.path.exists():
            write_table(self.path, np.zeros(0), {})
        return self.rows


class Tap:
    """A ``simulate`` sink keeping some signals at the full control rate (e.g. ``u`` and
    ``u_cmd`` for a post-run health assessment) while another sink streams the rest; memory
    ``len(names) × n × 8`` bytes per sample. Skips samples already received.

    Parameters
    ----------
    names : iterable of str
        The signals to keep.
    """

    def __init__(self, names):
        self.names = tuple(names)
        self.t, self.parts, self.next_k = [], [], 0

    def __call__(self, k0: int, t, signals: dict) -> None:
        skip = max(0, self.next_k - int(k0))
        if skip >= len(t):
            return
        self.t.append(np.asarray(t)[skip:])
        self.parts.append({k: np.asarray(signals[k])[skip:] for k in self.names if k in signals})
        self.next_k = int(k0) + len(t)

    def result(self) -> tuple[np.ndarray, dict]:
        """``(t, {name: array})`` of every sample received."""
        if not self.parts:
            return np.zeros(0), {}
        return np.concatenate(self.t), {k: np.concatenate([p[k] for p in self.parts]) for k in self.parts[0]}


def tee(*sinks):
    """One ``simulate`` sink that gives every chunk to each of ``sinks`` in turn.

    Parameters
    ----------
    *sinks : callable
        ``simulate`` sinks (``sink(k0, t, signals)``).
    """
    def sink(k0, t, signals):
        for s in sinks:
            s(k0, t, signals)
    return sink
