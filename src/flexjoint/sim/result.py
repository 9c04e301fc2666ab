"""Run results: named, time-first signals with metadata; save/load; RMSE over a window.

Shapes: ``t`` (N,), every signal (N, n) (per joint) or (N,) (scalar, e.g. the Lyapunov W).
Files: ``<dir>/signals.parquet`` (one column per joint signal, named ``name[i]``, plus ``t``)
and ``<dir>/meta.json`` (status, message, scenario, controller, gains, ... — JSON-able).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["RunResult"]

_COL = re.compile(r"^(.*)\[(\d+)\]$")


def _jsonable(o):
    if isinstance(o, dict):
        return {str(k): _jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if isinstance(o, np.ndarray):
        return _jsonable(o.tolist())
    if isinstance(o, (np.floating,)):
        o = float(o)
    if isinstance(o, float) and not np.isfinite(o):
        return None if np.isnan(o) else ("inf" if o > 0 else "-inf")
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.bool_,)):
        return bool(o)
    return o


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
    status : {"ok", "saturated", "oscillating", "diverged", "interrupted"}
        ``saturated`` / ``oscillating``: the run completed but is not fine (see
        :mod:`flexjoint.sim.health`; numbers in ``meta["health"]``).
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
        """True when every sample was simulated (``ok``, ``saturated`` or ``oscillating``)."""
        return self.status in ("ok", "saturated", "oscillating")

    def window(self, t0: float | None = None, t1: float | None = None) -> np.ndarray:
        """Boolean mask of samples with t0 ≤ t ≤ t1."""
        lo = -np.inf if t0 is None else t0
        hi = np.inf if t1 is None else t1
        return (self.t >= lo - 1e-12) & (self.t <= hi + 1e-12)

    def rmse(self, name: str, t0: float | None = None, t1: float | None = None) -> np.ndarray:
        """Root-mean-square of a signal over [t0, t1], per joint (same unit as the signal)."""
        m = self.window(t0, t1)
        if not np.any(m):
            raise ValueError(f"no samples in the window [{t0}, {t1}] s (run covers {self.t[0]}..{self.t[-1]} s)")
        x = self.signals[name][m]
        return np.sqrt(np.mean(x**2, axis=0))

    def max_abs(self, name: str, t0=None, t1=None) -> np.ndarray:
        """Maximum absolute value over [t0, t1], per joint."""
        return np.max(np.abs(self.signals[name][self.window(t0, t1)]), axis=0)

    # -- persistence ------------------------------------------------------------------------
    def save(self, directory) -> Path:
        """Write ``signals.parquet`` and ``meta.json`` into ``directory`` (created)."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        cols = {"t": self.t}
        for name, x in self.signals.items():
            if x.ndim == 1:
                cols[name] = x
            else:
                for i in range(x.shape[1]):
                    cols[f"{name}[{i}]"] = x[:, i]
        pq.write_table(pa.table(cols), d / "signals.parquet", compression="zstd")
        meta = dict(self.meta)
        meta["status"] = self.status
        meta["message"] = self.message
        (d / "meta.json").write_text(json.dumps(_jsonable(meta), indent=2))
        return d

    @classmethod
    def load(cls, directory) -> "RunResult":
        """Read a result written by :meth:`save`."""
        import pyarrow.parquet as pq

        d = Path(directory)
        tab = pq.read_table(d / "signals.parquet")
        meta = json.loads((d / "meta.json").read_text())
        t = tab.column("t").to_numpy()
        groups: dict[str, dict[int, np.ndarray]] = {}
        scalars: dict[str, np.ndarray] = {}
        for c in tab.column_names:
            if c == "t":
                continue
            m = _COL.match(c)
            if m:
                groups.setdefault(m.group(1), {})[int(m.group(2))] = tab.column(c).to_numpy()
            else:
                scalars[c] = tab.column(c).to_numpy()
        signals = {k: np.stack([v[i] for i in sorted(v)], axis=1) for k, v in groups.items()}
        signals.update(scalars)
        status = meta.pop("status", "ok")
        message = meta.pop("message", "")
        return cls(t=t, signals=signals, meta=meta, status=status, message=message)
