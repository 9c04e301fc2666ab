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

__all__ = ["RunResult", "NOT_FINE", "COMPLETED", "jsonable"]

_COL = re.compile(r"^(.*)\[(\d+)\]$")


def jsonable(o):
    """``o`` with numpy arrays and scalars as lists and Python numbers, keys as strings (for JSON).

    Parameters
    ----------
    o : object
        A dict, list, tuple, array or scalar (nested).
    """
    if isinstance(o, dict):
        return {str(k): jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [jsonable(v) for v in o]
    if isinstance(o, np.ndarray):
        return jsonable(o.tolist())
    if isinstance(o, (np.floating,)):
        o = float(o)
    if isinstance(o, float) and not np.isfinite(o):
        return None if np.isnan(o) else ("inf" if o > 0 else "-inf")
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.bool_,)):
        return bool(o)
    return o


#: statuses of a run that completed but is not fine (:mod:`flexjoint.sim.health`; ``limit``: a
#: link angle left the robot's position limits)
NOT_FINE = ("saturated", "oscillating", "noisy", "limit")
#: statuses of a run whose every sample was simulated
COMPLETED = ("ok",) + NOT_FINE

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
        return atomic_write_json(Path(directory) / "meta.json", jsonable(meta))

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
            fig, axes = plt.subplots(len(signals), 1, sharex=True, squeeze=False,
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
