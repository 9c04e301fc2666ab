"""Run results: named, time-first signals with metadata; save/load; RMSE over a window.

Shapes: ``t`` (N,), every signal (N, n) (per joint) or (N,) (scalar, e.g. the Lyapunov W).
Files: ``<dir>/signals.parquet`` (one column per joint signal, named ``name[j]`` with joints
numbered from 1, plus ``t``; SI units in the Parquet metadata, see :mod:`flexjoint.sim.store`)
and ``<dir>/meta.json`` (status, message, scenario, controller, gains, ... — JSON-able). Both
are written atomically; in memory, ``signals[name][:, i]`` is joint i + 1.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["RunResult", "StoredRun", "NOT_FINE", "COMPLETED"]

_COL = re.compile(r"^(.*)\[(\d+)\]$")


from .._json import jsonable as _jsonable  # noqa: E402 - (one definition, light)


#: statuses of a run that completed but is not fine (:mod:`flexjoint.sim.health`; ``limit``: a
#: link angle left the robot's position limits)
NOT_FINE = ("saturated", "oscillating", "noisy", "limit")
#: statuses of a run whose every sample was simulated
COMPLETED = ("ok",) + NOT_FINE

#: the report loads a run of up to this many stored values (rows × columns read: 64 MB as
#: float64; the paper's runs hold at most 3.2e6) and reads a longer one chunk-wise
#: (:class:`StoredRun`), so that its memory does not grow with the duration
LOAD_LIMIT = 8_000_000

@dataclass
class RunResult:
    """The outcome of one simulation run.

    Attributes
    ----------
    t : ndarray (N,)
        Sample times [s].
    signals : dict[str, ndarray]
        Named signals, (N, n) per joint or (N,) scalar. Always present: ``q dq theta dtheta tau
        z u u_cmd theta_m tau_m dtheta_m dtau_m q_d dq_d ddq_d d3q_d d4q_d e_q e_theta`` plus
        the controller's internals.
    meta : dict
        JSON-able metadata (robot, controller, gains, scenario, rate, wall time, ...).
    status : {"ok", "saturated", "oscillating", "noisy", "limit", "diverged", "interrupted"}
        ``saturated`` / ``oscillating`` / ``noisy`` / ``limit`` (:data:`NOT_FINE`): the run
        completed but is not fine (see :mod:`flexjoint.sim.health`; numbers in
        ``meta["health"]``; ``limit``: a link angle q left the robot's position limits, the
        first such sample in ``meta["link_limit"]``).
    message : str
        Why a run stopped early or is not fine (empty when ``status == "ok"``).
    """

    t: np.ndarray
    signals: dict[str, np.ndarray]
    meta: dict = field(default_factory=dict)
    status: str = "ok"
    message: str = ""

    def __getitem__(self, name: str) -> np.ndarray:
        return self.signals[name]

    def __contains__(self, name: str) -> bool:
        return name in self.signals

    @property
    def n_samples(self) -> int:
        """Number of samples N."""
        return self.t.size

    @property
    def ok(self) -> bool:
        """True when the run completed and is healthy (``status == "ok"``)."""
        return self.status == "ok"

    @property
    def completed(self) -> bool:
        """True when every sample was simulated (``ok`` or one of :data:`NOT_FINE`)."""
        return self.status in COMPLETED

    def window(self, t0: float | None = None, t1: float | None = None) -> np.ndarray:
        """Boolean mask of samples with t0 ≤ t ≤ t1.

        Parameters
        ----------
        t0, t1 : float, optional
            Start and end of the window [s] (default: the whole run).
        """
        lo = -np.inf if t0 is None else t0
        hi = np.inf if t1 is None else t1
        return (self.t >= lo - 1e-12) & (self.t <= hi + 1e-12)

    def rmse(self, name: str, t0: float | None = None, t1: float | None = None) -> np.ndarray:
        """Root-mean-square of a signal over [t0, t1], per joint (same unit as the signal).

        Parameters
        ----------
        name : str
            Signal name (e.g. ``"e_theta"``).
        t0, t1 : float, optional
            Window [s] (default: the whole run).
        """
        m = self.window(t0, t1)
        if not np.any(m):
            raise ValueError(f"no samples in the window [{t0}, {t1}] s (run covers {self.t[0]}..{self.t[-1]} s)")
        x = self.signals[name][m]
        return np.sqrt(np.mean(x**2, axis=0))

    def max_abs(self, name: str, t0=None, t1=None) -> np.ndarray:
        """Maximum absolute value over [t0, t1], per joint.

        Parameters
        ----------
        name : str
            Signal name.
        t0, t1 : float, optional
            Window [s] (default: the whole run).
        """
        return np.max(np.abs(self.signals[name][self.window(t0, t1)]), axis=0)

    # -- persistence ------------------------------------------------------------------------
    def save(self, directory) -> Path:
        """Write ``signals.parquet`` and ``meta.json`` into ``directory``, atomically.

        The directory is written under a hidden temporary name and renamed into place when
        complete (:class:`flexjoint.sim.store.RunDirWriter`): it is complete or absent, and a
        previous version is replaced. Columns: ``t``, ``name[j]`` with joints numbered from 1,
        units in the Parquet metadata (:mod:`flexjoint.sim.store`).

        Parameters
        ----------
        directory : str or pathlib.Path
            The run directory to write.
        """
        from .store import RunDirWriter, write_table

        w = RunDirWriter(directory)
        try:
            write_table(w.tmp / "signals.parquet", self.t, self.signals)
            self.save_meta(w.tmp)
            return w.commit()
        except BaseException:
            w.abort()
            raise

    def save_meta(self, directory) -> Path:
        """Write only ``meta.json`` (with status and message) into ``directory`` (atomic file).

        Parameters
        ----------
        directory : str or pathlib.Path
            The run directory.
        """
        from .store import atomic_write_json

        meta = dict(self.meta)
        meta["status"] = self.status
        meta["message"] = self.message
        return atomic_write_json(Path(directory) / "meta.json", _jsonable(meta))

    @classmethod
    def load(cls, directory, columns=None) -> "RunResult":
        """Read a result written by :meth:`save` (also files with 0-based joint names).

        Parameters
        ----------
        directory : path
        columns : iterable of str, optional
            Only these signals (plus ``t``); default all.

        Raises
        ------
        FileNotFoundError, ValueError
            Missing or unreadable files (the message names the file).
        """
        import pyarrow.parquet as pq

        from .store import parse_columns

        d = Path(directory)
        sig = d / "signals.parquet"
        try:
            meta = json.loads((d / "meta.json").read_text())
        except FileNotFoundError:
            raise FileNotFoundError(f"{d / 'meta.json'}: not found (incomplete run directory)") from None
        except ValueError as e:
            raise ValueError(f"{d / 'meta.json'}: not valid JSON ({e})") from None
        try:
            # ParquetFile, not pq.read_table: the same table without pyarrow.dataset (and pandas),
            # ~0.3 s CPU of imports in every process that reads a run
            with pq.ParquetFile(sig) as pf:
                if columns is not None:
                    want = set(columns)
                    names = pf.schema_arrow.names
                    cols = [c for c in names if c == "t" or _COL.sub(r"\1", c) in want or c in want]
                    tab = pf.read(columns=cols)
                else:
                    tab = pf.read()
        except FileNotFoundError:
            raise FileNotFoundError(f"{sig}: not found (incomplete run directory)") from None
        except Exception as e:  # noqa: BLE001 - pyarrow raises several types for a damaged file
            raise ValueError(f"{sig}: unreadable ({type(e).__name__}: {e})") from None
        t, signals = parse_columns(tab)
        status = meta.pop("status", "ok")
        message = meta.pop("message", "")
        return cls(t=t, signals=signals, meta=meta, status=status, message=message)

    # -- notebooks ----------------------------------------------------------------------------
    def to_pandas(self, signals=None, *, joint_names: bool = False):
        """A :class:`pandas.DataFrame` indexed by time ``t`` [s], one column per joint signal.

        Columns are ``name[j]`` with joints numbered from 1 (the same as the stored files); the
        SI unit of each column is in ``df.attrs["units"]``.

        Parameters
        ----------
        signals : iterable of str, optional
            Signals to include (default all).
        joint_names : bool
            Name columns ``tau[joint2]`` by the robot's joint names (``meta["joint_names"]`` when
            stored) instead of ``tau[2]``.
        """
        try:
            import pandas as pd
        except ImportError:  # pragma: no cover - pandas is a dependency
            raise ImportError("RunResult.to_pandas needs pandas: pip install pandas") from None
        from .store import signal_columns, unit_of

        sig = {k: v for k, v in self.signals.items() if signals is None or k in set(signals)}
        cols = signal_columns(self.t, sig)
        t = cols.pop("t")
        names = self.meta.get("joint_names") if joint_names else None
        units = {}
        out = {}
        for c, v in cols.items():
            m = _COL.match(c)
            base = m.group(1) if m else c
            if names and m and int(m.group(2)) - 1 < len(names):
                c = f"{base}[{names[int(m.group(2)) - 1]}]"
            out[c] = v
            units[c] = unit_of(base)
        df = pd.DataFrame(out, index=pd.Index(t, name="t"))
        df.attrs["units"] = units
        return df

    def plot(self, signals=("e_q",), joints=None, *, ax=None, degrees: bool = True):
        """Plot signals over time with matplotlib (for notebooks); returns the figure.

        Parameters
        ----------
        signals : str or sequence of str
            One subplot per signal (default ``e_q``).
        joints : sequence of int, optional
            1-based joint numbers (default all).
        ax : matplotlib Axes or sequence of Axes, optional
            Where to draw (one per signal); default a new figure.
        degrees : bool
            Show angles (unit ``rad``) in degrees.
        """
        import matplotlib.pyplot as plt

        from .store import unit_of

        if isinstance(signals, str):
            signals = (signals,)
        missing = [s for s in signals if s not in self.signals]
        if missing:
            raise KeyError(f"no signal {missing[0]!r}; available: {', '.join(sorted(self.signals))}")
        if ax is None:
            # constrained layout: the time label, the y labels and the title stay inside the figure
            fig, axes = plt.subplots(len(signals), 1, sharex=True, squeeze=False, layout="constrained",
                                     figsize=(7.0, 2.2 * len(signals) + 0.6))
            axes = axes[:, 0]
        else:
            axes = np.atleast_1d(ax)
            fig = axes[0].figure
        for a, name in zip(axes, signals):
            x = self.signals[name]
            unit = unit_of(name)
            scale = 1.0
            if degrees and unit.startswith("rad"):
                scale, unit = 180.0 / np.pi, "deg" + unit[3:]
            if x.ndim == 1:
                a.plot(self.t, x * scale, lw=0.9, label=name)
            else:
                for j in (joints or range(1, x.shape[1] + 1)):
                    a.plot(self.t, x[:, j - 1] * scale, lw=0.9, label=f"joint {j}")
            a.set_ylabel(f"{name} [{unit}]" if unit else name)
            a.grid(True, lw=0.3, alpha=0.6)
            a.legend(fontsize=8, loc="best")
        axes[-1].set_xlabel("time [s]")
        title = self.meta.get("run_id") or self.meta.get("robot", "")
        if title:
            fig.suptitle(f"{title} ({self.status})", fontsize=10)
        return fig


class StoredRun:
    """A saved run read chunk-wise from its files: the report's view of a run too long to load.

    Holds the run's metadata and the row-group index of ``signals.parquet`` (first and last time
    of each row group), never its signals: :meth:`chunks` reads the rows of a time window a few
    row groups at a time, :meth:`window` reads a short window into a :class:`RunResult`. Memory
    stays flat whatever the run's duration (the report's metrics and figures use these,
    :mod:`flexjoint.experiments.metrics` and :mod:`flexjoint.report.figures`).

    Attributes
    ----------
    directory : Path
    meta : dict
        As :attr:`RunResult.meta`.
    status, message : str
        As :attr:`RunResult.status` / :attr:`RunResult.message`.
    n_samples : int
        Stored rows N.
    t_end : float
        Time of the last stored row [s] (0 when empty).
    widths : dict[str, int]
        Signal name -> number of joints (0 for a scalar signal).
    """

    #: rows read per step of :meth:`chunks` (a batch of row groups; 2**18 rows × a few columns: a few MB)
    BATCH_ROWS = 1 << 18

    def __init__(self, directory, columns=None):
        """Read the run's ``meta.json`` and the row-group index of its ``signals.parquet``.

        Parameters
        ----------
        directory : pathlib.Path
            The run directory.
        columns : iterable of str, optional
            Only these signals (default all).
        """
        import pyarrow.parquet as pq

        from .store import file_info

        d = Path(directory)
        self.directory = d
        try:
            meta = json.loads((d / "meta.json").read_text())
        except FileNotFoundError:
            raise FileNotFoundError(f"{d / 'meta.json'}: not found (incomplete run directory)") from None
        except ValueError as e:
            raise ValueError(f"{d / 'meta.json'}: not valid JSON ({e})") from None
        self.status = meta.pop("status", "ok")
        self.message = meta.pop("message", "")
        self.meta = meta
        sig = d / "signals.parquet"
        try:
            md = pq.ParquetFile(sig).metadata
            schema = pq.read_schema(sig)
        except FileNotFoundError:
            raise FileNotFoundError(f"{sig}: not found (incomplete run directory)") from None
        except Exception as e:  # noqa: BLE001 - pyarrow raises several types for a damaged file
            raise ValueError(f"{sig}: unreadable ({type(e).__name__}: {e})") from None
        self._path = sig
        self._base = int(file_info(schema).get("joint_index_base", 0))
        want = None if columns is None else set(columns)
        self._cols: dict[str, list[str]] = {}  # signal -> its columns in joint order ([name] for a scalar)
        joints: dict[str, dict[int, str]] = {}
        for c in schema.names:
            if c == "t":
                continue
            m = _COL.match(c)
            name = m.group(1) if m else c
            if want is not None and name not in want:
                continue
            if m:
                joints.setdefault(name, {})[int(m.group(2)) - self._base] = c
            else:
                self._cols[name] = [c]
        for name, js in joints.items():
            self._cols[name] = [js[i] for i in sorted(js)]
        self.widths = {k: (0 if not _COL.match(v[0]) else len(v)) for k, v in self._cols.items()}
        it = schema.names.index("t")
        # row groups: (first row, rows, t min, t max); t is increasing, so the stats bound each group
        self._groups = []
        row = 0
        for g in range(md.num_row_groups):
            rg = md.row_group(g)
            st = rg.column(it).statistics
            if rg.num_rows:
                lo, hi = (st.min, st.max) if st is not None and st.has_min_max else (-np.inf, np.inf)
                self._groups.append((g, row, rg.num_rows, float(lo), float(hi)))
            row += rg.num_rows
        self.n_samples = row
        self.t_end = 0.0
        if self._groups:
            hi = self._groups[-1][4]
            self.t_end = hi if np.isfinite(hi) else float(self._read([self._groups[-1][0]], [])[0][-1])

    # the parts of RunResult's interface the report uses
    @property
    def signals(self) -> dict:
        """``{name: None}`` of the stored signals (membership tests only; values via :meth:`chunks`)."""
        return dict.fromkeys(self._cols)

    def __contains__(self, name: str) -> bool:
        return name in self._cols

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def completed(self) -> bool:
        return self.status in COMPLETED

    def _file(self):
        """The open Parquet file (opened once: its footer indexes every row group and column)."""
        if getattr(self, "_pf", None) is None:
            import pyarrow.parquet as pq

            self._pf = pq.ParquetFile(self._path)
        return self._pf

    def __getstate__(self):  # picklable (a figure worker gets it): the open file stays behind
        return {k: v for k, v in self.__dict__.items() if k != "_pf"}

    def count(self, t0: float = -np.inf, t1: float = np.inf) -> int:
        """Rows with t0 ≤ t ≤ t1 (±1e-9 s): from the row-group index, reading ``t`` only for the
        row groups that the window cuts.

        Parameters
        ----------
        t0, t1 : float
            Time window [s].

        Returns
        -------
        int
        """
        n = 0
        for g, _, rows, lo, hi in self._groups:
            if hi < t0 - 1e-9 or lo > t1 + 1e-9:
                continue
            if lo >= t0 - 1e-9 and hi <= t1 + 1e-9:
                n += rows
            else:
                t = self._read([g], [])[0]
                n += int(np.count_nonzero((t >= t0 - 1e-9) & (t <= t1 + 1e-9)))
        return n

    def _read(self, groups, names):
        from .store import _column_numpy

        cols = ["t"] + [c for n in names for c in self._cols[n]]
        tab = self._file().read_row_groups(groups, columns=cols)
        t = np.asarray(_column_numpy(tab.column("t")), dtype=float)
        out = {}
        for n in names:
            parts = [_column_numpy(tab.column(c)) for c in self._cols[n]]
            out[n] = parts[0] if self.widths[n] == 0 else np.stack(parts, axis=1)
        return t, out

    def chunks(self, names, t0: float = -np.inf, t1: float = np.inf, *, batch_rows: int | None = None):
        """Yield ``(i0, t, {name: array})`` for the stored rows with t0 ≤ t ≤ t1 (±1e-9 s), in order.

        ``i0`` is the global row index of the chunk's first row; arrays are ``(m, n)`` (joint
        signals) or ``(m,)`` (scalars), in the stored dtype.

        Parameters
        ----------
        names : iterable of str
            Signals to read (unknown names are skipped; none: ``t`` only).
        t0, t1 : float
            Time window [s].
        batch_rows : int, optional
            Rows in memory at a time, about (default :data:`BATCH_ROWS`).

        Yields
        ------
        (int, ndarray, dict)
        """
        names = [n for n in names if n in self._cols]
        batch_rows = batch_rows or self.BATCH_ROWS
        sel = [g for g in self._groups if g[4] >= t0 - 1e-9 and g[3] <= t1 + 1e-9]
        k = 0
        while k < len(sel):
            batch = [sel[k]]
            rows = sel[k][2]
            k += 1
            while k < len(sel) and rows + sel[k][2] <= batch_rows and sel[k][1] == batch[-1][1] + batch[-1][2]:
                batch.append(sel[k])
                rows += sel[k][2]
                k += 1
            t, sig = self._read([g[0] for g in batch], names)
            m = (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
            if not np.any(m):
                continue
            a, b = int(np.argmax(m)), int(m.size - np.argmax(m[::-1]))  # t increases: one run of rows
            yield batch[0][1] + a, t[a:b], {n: v[a:b] for n, v in sig.items()}

    def window(self, t0: float, t1: float, names=None) -> RunResult:
        """The rows with t0 ≤ t ≤ t1 as a :class:`RunResult` (for short windows).

        Parameters
        ----------
        t0, t1 : float
            Time window [s].
        names : iterable of str, optional
            Signals (default all).

        Returns
        -------
        RunResult
        """
        names = list(self._cols) if names is None else [n for n in names if n in self._cols]
        ts, parts = [], []
        for _, t, sig in self.chunks(names, t0, t1):
            ts.append(t)
            parts.append(sig)
        if not ts:
            t = np.zeros(0)
            sig = {n: np.zeros((0, self.widths[n]) if self.widths[n] else 0) for n in names}
        else:
            t = np.concatenate(ts)
            sig = {n: np.concatenate([p[n] for p in parts]) for n in names}
        return RunResult(t=t, signals=sig, meta=self.meta, status=self.status, message=self.message)

    def first_time(self) -> float:
        """Time of the first stored row [s] (0 when empty)."""
        if not self._groups:
            return 0.0
        lo = self._groups[0][3]
        return lo if np.isfinite(lo) else float(self._read([self._groups[0][0]], [])[0][0])
