"""Measured logs for identification: the file format, its validation, and resampling.

Format (CSV or Parquet), one row per sample, SI units, joints numbered 1..n as in the report:

==============  ====================================================  ==========  ==========
column          meaning                                               unit        required
==============  ====================================================  ==========  ==========
``t``           time stamp, strictly increasing                        s           yes
``q{i}``        link angle                                             rad         yes
``dq{i}``       link velocity (differentiated from q if missing)       rad/s       no
``tau{i}``      joint torque sensor, link side                         Nm          yes
``theta{i}``    motor angle, link-side units (elastic joints)          rad         friction
``dtheta{i}``   motor velocity (differentiated if missing)             rad/s       no
``u{i}``        motor torque, link side (elastic joints)               Nm          friction
==============  ====================================================  ==========  ==========

Every problem is one :class:`LogError` whose message names the file and the column or row
(``run.csv: column 'tau2' is missing``, ``run.csv: row 17 (t = 0.016 s): t does not increase``).
Rows are counted from 0 over the data (the CSV header is not a row).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["LogError", "Log", "load_log", "write_log", "log_from_run", "MIN_SAMPLES"]

#: fewest samples accepted in a log
MIN_SAMPLES = 50


class LogError(ValueError):
    """A log file is unusable; the message names the file and the column or row."""


@dataclass(frozen=True, eq=False)
class Log:
    """A validated log, time-first arrays (N,) / (N, n).

    Attributes
    ----------
    t : ndarray (N,)
        Time stamps [s], strictly increasing (possibly jittered, with gaps).
    q, tau : ndarray (N, n)
        Link angle [rad] and link-side joint torque [Nm].
    dq, theta, dtheta, u : ndarray (N, n) or None
        Link velocity [rad/s], motor angle [rad], motor velocity [rad/s], motor torque [Nm];
        None when the log has no such columns.
    source : str
        File name for messages.
    """

    t: np.ndarray
    q: np.ndarray
    tau: np.ndarray
    dq: np.ndarray | None = None
    theta: np.ndarray | None = None
    dtheta: np.ndarray | None = None
    u: np.ndarray | None = None
    source: str = "log"

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.q.shape[1]

    @property
    def N(self) -> int:
        """Number of samples."""
        return self.t.size

    @property
    def has_motor(self) -> bool:
        """True if motor angle and motor torque are logged (elastic joints)."""
        return self.theta is not None and self.u is not None

    def dt_stats(self) -> dict:
        """Median step, relative jitter (std/median) and the largest gap in steps."""
        d = np.diff(self.t)
        med = float(np.median(d))
        return {"median_dt_s": med, "jitter_rel": float(np.std(d) / med), "max_gap_steps": float(d.max() / med)}

    def slice(self, mask) -> "Log":
        """The samples where ``mask`` holds (a new Log).

        Parameters
        ----------
        mask : (N,) bool or index array
            The samples to keep.
        """
        def s(x):
            return None if x is None else x[mask]
        return Log(self.t[mask], self.q[mask], self.tau[mask], s(self.dq), s(self.theta), s(self.dtheta), s(self.u),
                   self.source)

    def resampled(self, rate_hz: float | None = None) -> "Log":
        """Linear interpolation onto a uniform grid (default: 1 / median step) over [t_0, t_N].

        Real loggers jitter and drop samples; filters and differences need a uniform step.

        Parameters
        ----------
        rate_hz : float, optional
            Rate of the uniform grid [Hz] (default: 1 / the median time step).
        """
        med = float(np.median(np.diff(self.t)))
        T = 1.0 / rate_hz if rate_hz else med
        tg = self.t[0] + T * np.arange(int(np.floor((self.t[-1] - self.t[0]) / T + 1e-9)) + 1)

        def r(x):
            if x is None:
                return None
            return np.stack([np.interp(tg, self.t, x[:, i]) for i in range(x.shape[1])], axis=1)
        return Log(tg, r(self.q), r(self.tau), r(self.dq), r(self.theta), r(self.dtheta), r(self.u), self.source)


def _read_table(path: Path) -> dict[str, np.ndarray]:
    import pyarrow as pa

    suf = path.suffix.lower()
    try:
        if suf == ".parquet":
            import pyarrow.parquet as pq

            tab = pq.read_table(path)
        elif suf in (".csv", ".txt"):
            import pyarrow.csv as pc

            tab = pc.read_csv(path, parse_options=pc.ParseOptions(ignore_empty_lines=True),
                              read_options=pc.ReadOptions())
        else:
            raise LogError(f"{path.name}: unknown log type {suf!r}; expected .csv or .parquet")
    except FileNotFoundError:
        raise LogError(f"{path}: log file not found") from None
    except (pa.ArrowInvalid, OSError) as e:
        raise LogError(f"{path.name}: cannot read the log: {e}") from None
    out = {}
    for name in tab.column_names:
        col = tab.column(name)
        key = name.strip()
        try:
            arr = col.to_numpy(zero_copy_only=False).astype(float)
        except (ValueError, TypeError, pa.ArrowInvalid):
            vals = col.to_pylist()
            for k, v in enumerate(vals):
                try:
                    float(v)
                except (TypeError, ValueError):
                    raise LogError(f"{path.name}: row {k}, column {key!r}: not a number: {v!r}") from None
            arr = np.array(vals, float)
        out[key] = arr
    return out


def load_log(path, n: int | None = None, *, require_motor: bool = False) -> Log:
    """Read and validate a log (CSV or Parquet).

    Parameters
    ----------
    path : str or Path
        ``.csv`` or ``.parquet`` file in the format of the module docstring.
    n : int, optional
        Expected number of joints (the robot's); default: as many as ``q1, q2, ...`` columns.
    require_motor : bool
        Require ``theta{i}`` and ``u{i}`` (friction identification of elastic joints).

    Returns
    -------
    Log

    Raises
    ------
    LogError
        Missing column, non-numeric / NaN / inf value (row and column named), time stamps that
        do not increase (row named), fewer than :data:`MIN_SAMPLES` samples, a joint count that
        differs from the robot's.
    """
    path = Path(path)
    cols = _read_table(path)
    name = path.name
    if "t" not in cols:
        raise LogError(f"{name}: column 't' (time [s]) is missing; columns found: {', '.join(cols) or 'none'}")
    if n is None:
        n = 0
        while f"q{n + 1}" in cols:
            n += 1
        if n == 0:
            raise LogError(f"{name}: column 'q1' is missing (expected q1..qn, tau1..taun; columns found: "
                           f"{', '.join(cols)})")
    extra_q = [c for c in cols if c.startswith("q") and c[1:].isdigit() and int(c[1:]) > n]
    if extra_q:
        raise LogError(f"{name}: column {extra_q[0]!r}: the log has more joints than the robot's {n}")

    def group(prefix, required):
        present = [f"{prefix}{i}" in cols for i in range(1, n + 1)]
        if not any(present) and not required:
            return None
        for i, ok in enumerate(present, 1):
            if not ok:
                raise LogError(f"{name}: column '{prefix}{i}' is missing (the robot has {n} joints: "
                               f"{prefix}1..{prefix}{n})")
        return np.stack([cols[f"{prefix}{i}"] for i in range(1, n + 1)], axis=1)

    t = cols["t"]
    q = group("q", True)
    tau = group("tau", True)
    dq = group("dq", False)
    theta = group("theta", require_motor)
    dtheta = group("dtheta", False)
    u = group("u", require_motor)
    N = t.size
    if N < MIN_SAMPLES:
        raise LogError(f"{name}: too few samples: {N} rows, need at least {MIN_SAMPLES}")
    for key, arr in (("t", t[:, None]), ("q", q), ("tau", tau), ("dq", dq), ("theta", theta),
                     ("dtheta", dtheta), ("u", u)):
        if arr is None:
            continue
        bad = ~np.isfinite(arr)
        if bad.any():
            r, c = np.argwhere(bad)[0]
            col = "t" if key == "t" else f"{key}{c + 1}"
            raise LogError(f"{name}: row {r}, column {col!r}: {arr[r, c]} is not a finite number "
                           f"(NaN/inf); drop or fill the sample")
    d = np.diff(t)
    if np.any(d <= 0):
        r = int(np.flatnonzero(d <= 0)[0]) + 1
        raise LogError(f"{name}: row {r}: t = {t[r]:.9g} s does not increase (previous row: {t[r - 1]:.9g} s); "
                       "time stamps must be strictly increasing")
    med = float(np.median(d))
    if np.max(d) > 50 * med:
        r = int(np.argmax(d)) + 1
        raise LogError(f"{name}: row {r}: gap of {d[r - 1]:.4g} s before t = {t[r]:.6g} s (median step {med:.3g} s); "
                       "split the log at the gap")
    return Log(t, q, tau, dq, theta, dtheta, u, name)


def write_log(path, log: Log) -> Path:
    """Write a :class:`Log` as CSV or Parquet (by suffix) in the documented format.

    Parameters
    ----------
    path : str or pathlib.Path
        Output file; ``.csv`` writes CSV, anything else Parquet.
    log : Log
        The log to write.
    """
    import pyarrow as pa

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    cols = {"t": log.t}
    for key in ("q", "dq", "tau", "theta", "dtheta", "u"):
        x = getattr(log, key)
        if x is not None:
            for i in range(x.shape[1]):
                cols[f"{key}{i + 1}"] = x[:, i]
    tab = pa.table(cols)
    if path.suffix.lower() == ".parquet":
        import pyarrow.parquet as pq

        pq.write_table(tab, path, compression="zstd")
    else:
        import pyarrow.csv as pc

        pc.write_csv(tab, path)
    return path


def log_from_run(result, K) -> Log:
    """The log a real robot would record, from a simulated :class:`~flexjoint.sim.RunResult`.

    Only measured signals: motor angle θ (encoder, quantised) and torque τ (sensor, noisy) as the
    controller saw them, the filtered velocities the controller used, the applied motor torque u,
    and q = θ − τ/K, q̇ = θ̇ − τ̇/K (SPEC Remarks 2–3). The plant's true states are not used.

    Parameters
    ----------
    result : RunResult
        A simulated run (:func:`flexjoint.sim.simulate` or :meth:`RunResult.load`).
    K : float or (n,) array_like
        Joint stiffness [N m/rad], to form q = θ − τ/K.
    """
    s = result.signals
    K = np.asarray(K, float)
    theta, tau = s["theta_m"], s["tau_m"]
    dtheta, dtau = s["dtheta_m"], s["dtau_m"]
    return Log(result.t.copy(), theta - tau / K, tau.copy(), dtheta - dtau / K, theta.copy(), dtheta.copy(),
               s["u"].copy(), "simulated")


def write_run_log(run_dir, K, out_dir, csv: bool = False) -> Path:
    """``out_dir/identify.parquet`` (or ``.csv``) from a run saved with the raw measurements kept."""
    from ..sim import RunResult

    res = RunResult.load(run_dir)
    if "theta_m" not in res.signals:
        raise LogError(f"{run_dir}: the run was stored without the raw measurements (theta_m, tau_m)")
    return write_log(Path(out_dir) / ("identify.csv" if csv else "identify.parquet"), log_from_run(res, K))
