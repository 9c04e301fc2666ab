"""The params file of a deployed controller (``controller.params``, format version 1).

A text file, read by ``fj_create``; ``#`` starts a comment; tokens are separated by blanks.
Numbers are written as C99 hexadecimal floats (``0x1.921fb54442d18p+1``: exact, read by
``strtod``); decimal numbers are accepted too. Keys, in this order::

    format flexjoint-controller-params 1      # name and version (first line; other versions refused)
    robot NAME SHA256                         # robot identity (refused by a library built for another)
    controller NAME KERNEL_KEY                # controller and the key of the kernels it runs
    n N                                       # joints
    period T                                  # s (1 / rate_hz)
    filter ALPHA_DTHETA ALPHA_DTAU            # the filtered differences: y += α((x − x_prev)/T − y)
    u_offset K                                # where the step writes u in the buffer
    ints COUNT  v0 v1 ...                     # the packed index array: [n, parent(n), offsets]
    buf COUNT                                 # the packed buffer's length, then its segments:
    seg NAME OFFSET SIZE  v0 v1 ...           # one per segment: the robot model (R0 … gravity),
                                              # gains (P), friction model (fp), options (opt), the
                                              # controller's initial state, work and internals
    trajectory none | table FILE SAMPLES T0 CHECKSUM
    end

The buffer holds the controller's state right after ``reset`` (``fj_reset`` restores it). The
trajectory table ``FILE`` (next to the params file) holds SAMPLES × 5 × n little-endian float64
(q_d and 4 derivatives at t = T0 + k·T), as the simulator computes them; CHECKSUM (16 hex digits)
is Σ wᵢ·(2i + 1) mod 2⁶⁴ over its 64-bit words. After the table's end ``fj_step`` holds its last
sample. Retuning = a new params file of the same robot and controller (``flexjoint deploy`` with
the new gains); the library stays.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

__all__ = ["FORMAT", "VERSION", "write_params", "table_checksum", "read_params_header"]

FORMAT = "flexjoint-controller-params"
VERSION = 1


def table_checksum(table: np.ndarray) -> str:
    """The trajectory table's checksum (16 hex digits, see the module docstring).

    Parameters
    ----------
    table : ndarray
        The table (float64).
    """
    w = np.ascontiguousarray(table, dtype="<f8").view("<u8").ravel()
    m = (2 * np.arange(w.size, dtype=np.uint64) + np.uint64(1))
    with np.errstate(over="ignore"):
        return f"{int(np.sum(w * m, dtype=np.uint64)):016x}"


def _row_names(module, seg: str, rows: int):
    names = {"P": "Params", "opt": "Options", "X": "State", "I": "Internals"}.get(seg)
    nt = getattr(module, names, None) if names else None
    if nt is not None and hasattr(nt, "_fields") and len(nt._fields) <= rows:
        return " ".join(nt._fields)
    return None


def write_params(path, ctrl, cstep, *, model, robot_sha, key, name, sensors, trajectory=None, samples=0,
                 config_text=None) -> Path:
    """Write ``path`` (and the trajectory table next to it) for ``ctrl`` right after its reset.

    Parameters
    ----------
    path : path
        The params file.
    ctrl : Controller
        The controller (reset).
    cstep : CompiledStep
        ``ctrl.compiled()``: its packed buffer, index array and command view.
    model : RobotModel
        The nominal robot.
    robot_sha, key, name : str
        Robot identity, kernel key, controller name.
    sensors : SensorConfig
        The filter cut-offs of the measurement processing.
    trajectory : Trajectory, optional
        The built-in trajectory.
    samples : int
        Its length in samples (0: none).
    config_text : str, optional
        The configuration, copied as a comment.
    """
    from ..compiler.packed import TREE_FIELDS
    from ..sim.sensors import lowpass_alpha

    path = Path(path)
    buf, ints, uv = cstep.state
    n = int(model.n)
    T = 1.0 / float(ctrl.rate_hz)
    uoff = (uv.ctypes.data - buf.ctypes.data) // buf.itemsize
    if not (0 <= uoff <= buf.size - n) or not np.shares_memory(uv, buf):
        raise ValueError("the controller's command is not in its packed buffer")
    mod = sys.modules.get(cstep.kernel.py_func.__module__)
    segs = tuple(TREE_FIELDS) + tuple(getattr(mod, "SEGMENTS", ()))
    offs = [int(o) for o in ints[1 + n:]]
    if len(segs) != len(offs):
        segs = tuple(f"s{k}" for k in range(len(offs)))
    ends = offs[1:] + [buf.size]
    L = []
    L.append(f"format {FORMAT} {VERSION}")
    L.append(f"# flexjoint controller parameters: {name} on {model.name}, {ctrl.rate_hz:g} Hz")
    L.append("# format: flexjoint/deploy/params.py (docs/deploy.md); numbers are exact hexadecimal floats")
    if config_text:
        L.append("# deployed from the configuration:")
        L.extend("#   " + ln for ln in config_text.splitlines())
    L.append(f"robot {model.name} {robot_sha}")
    L.append(f"controller {name} {key}")
    L.append(f"n {n}")
    L.append(f"period {T.hex()}  # {T:.9g} s")
    a_th = lowpass_alpha(sensors.dtheta_cutoff_hz, T)
    a_tau = lowpass_alpha(sensors.dtau_cutoff_hz, T)
    L.append(f"filter {float(a_th).hex()} {float(a_tau).hex()}  # dtheta {sensors.dtheta_cutoff_hz:g} Hz, "
             f"dtau {sensors.dtau_cutoff_hz:g} Hz")
    L.append(f"u_offset {uoff}")
    L.append(f"ints {ints.size}")
    L.append(" ".join(str(int(v)) for v in ints))
    L.append(f"buf {buf.size}")
    for s, o, e in zip(segs, offs, ends):
        vals = buf[o:e]
        rows = None
        if s in ("P", "X", "I") and vals.size % n == 0:
            rows = vals.size // n
        rn = _row_names(mod, s, rows if rows else vals.size)
        L.append(f"seg {s} {o} {e - o}" + (f"  # rows: {rn}" if rn else ""))
        per = n if rows else 8
        for k in range(0, vals.size, per):
            L.append("  " + " ".join(float(v).hex() for v in vals[k:k + per]))
    if trajectory is not None and samples > 0:
        t = T * np.arange(samples)
        table = np.ascontiguousarray(trajectory.evaluate_many(t), dtype="<f8")
        tp = path.with_name("trajectory.f64")
        table.tofile(tp)
        L.append(f"trajectory table {tp.name} {samples} {0.0.hex()} {table_checksum(table)}"
                 f"  # {samples} samples, {samples * T:g} s")
    else:
        L.append("trajectory none")
    L.append("end")
    tmp = path.with_suffix(".tmp")
    tmp.write_text("\n".join(L) + "\n")
    tmp.replace(path)
    return path


def read_params_header(path) -> dict:
    """The identity lines of a params file (format, robot, controller, n, period) as a dict.

    Parameters
    ----------
    path : path
        A params file.
    """
    out = {}
    for ln in Path(path).read_text().splitlines():
        ln = ln.split("#", 1)[0].split()
        if not ln:
            continue
        if ln[0] in ("format", "robot", "controller"):
            out[ln[0]] = ln[1:]
        elif ln[0] == "n":
            out["n"] = int(ln[1])
        elif ln[0] == "period":
            out["period"] = float.fromhex(ln[1]) if ln[1].startswith(("0x", "-0x")) else float(ln[1])
        elif ln[0] == "buf":
            break
    return out
