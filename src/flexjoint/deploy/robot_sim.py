"""``flexjoint robot-sim``: the configuration's plant and sensors, in real time, as a UDP robot.

It speaks the robot protocol of ``csrc/fj_protocol.h`` (docs/deploy.md) on 127.0.0.1:PORT:

1. waits (``wait_s``, default :data:`WAIT_S` = 60 s, at least 30 s) for the controller's first
   packet (HELLO from ``flexjoint-rt``), answers with STATE 0 — the measurement of the robot at
   rest at home — and counts its duration from then;
2. sample j: takes the newest well-formed COMMAND, applies it (saturated at the torque limit) over
   [t_j, t_j+1) exactly as the simulator's loop does (:func:`flexjoint.sim.loop.advance`: RK4
   plant, sensors with their quantisation, noise, delay), and sends STATE j+1 (the measured θ, τ).
   Sample j starts when the COMMAND answering STATE j (its seq = j) arrives, at the latest 1.5 T
   after sample j−1 started (T while it holds): the robot follows the controller's period, keeps
   its own when the controller is late or silent, and locks on again with the next answer
   (``clock="own"``: every T on the robot's own clock);
3. when no new COMMAND arrives it holds the last one; after max(:data:`HOLD_PERIODS` periods,
   :data:`HOLD_TIME_S`) without one (60 periods at 3 kHz; or on a STOP packet) it *brakes*: the motors are locked where they are by a stiff,
   critically damped motor-side spring (:data:`BRAKE_HZ`, saturated at the torque limit) for
   :data:`BRAKE_S` seconds, then the run ends with status ``controller_lost`` and a message
   saying when and why;
4. writes ``OUT/runs/<run_id>/`` (signals.parquet with the simulator's signals, incl. ``e_theta``
   against the static θ_d = q_d + K⁻¹g(q_d) and the loop's timing per sample, and meta.json with
   the packet counts), which ``flexjoint report OUT`` reads (``flexjoint robot-sim --out`` builds
   that report at the end of the run).
"""

from __future__ import annotations

import gc
import select
import socket
import struct
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numba import njit

__all__ = ["RobotSim", "run_robot_sim", "WAIT_S", "HOLD_PERIODS", "BRAKE_HZ", "BRAKE_S", "pack", "parse",
           "HELLO", "STATE", "COMMAND", "STOP"]

MAGIC = 0x544A4C46
VERSION = 1
HELLO, STATE, COMMAND, STOP = 1, 2, 3, 4
STOP_REASONS = {1: "the runner finished its duration", 2: "the runner tripped", 3: "the controller returned an error"}
HDR = struct.Struct("<IHHIHHdII")  # magic version type seq n code t check pad (32 bytes)
#: default wait for the controller's first packet [s]
WAIT_S = 60.0
#: hold the last command this long without a new COMMAND before braking: max(20 periods, 20 ms),
#: the runner's trip rule (flexjoint.deploy.runtime.max_losses)
HOLD_PERIODS = 20
HOLD_TIME_S = 0.020
#: brake: motor-side lock, natural frequency [Hz] (critically damped)
BRAKE_HZ = 20.0
#: time braked before the run ends [s]
BRAKE_S = 0.5


@njit(cache=True)
def _fnv1a_skip(b, n, s0, s1):
    """FNV-1a (32 bit) of bytes ``b[:n]`` with ``b[s0:s1]`` read as zeros (the checksum field)."""
    h = 2166136261
    for i in range(n):
        x = 0 if s0 <= i < s1 else b[i]
        h = ((h ^ x) * 16777619) & 0xFFFFFFFF
    return h


def _fnv1a(b: bytes) -> int:
    a = np.frombuffer(b, np.uint8)
    return int(_fnv1a_skip(a, a.size, 0, 0))


def pack(type_: int, seq: int, n: int, t: float, *vectors, code: int = 0) -> bytes:
    """One datagram of the robot protocol (header + the vectors as little-endian doubles).

    Parameters
    ----------
    type_ : int
        HELLO, STATE, COMMAND or STOP.
    seq : int
        Sequence number.
    n : int
        Joints.
    t : float
        Time field [s] (HELLO: the period).
    *vectors : (n,) array_like
        The payload (STATE: θ, τ; COMMAND: u).
    code : int
        STOP reason.
    """
    payload = b"".join(np.ascontiguousarray(v, "<f8").tobytes() for v in vectors)
    head = HDR.pack(MAGIC, VERSION, type_, seq & 0xFFFFFFFF, n, code, float(t), 0, 0)
    c = _fnv1a(head + payload)
    return HDR.pack(MAGIC, VERSION, type_, seq & 0xFFFFFFFF, n, code, float(t), c, 0) + payload


def parse(data: bytes, n: int):
    """``(type, seq, code, t, payload (m,) array)`` of a well-formed datagram for n joints, else None.

    Parameters
    ----------
    data : bytes
        A received datagram.
    n : int
        Joints.
    """
    if len(data) < HDR.size:
        return None
    magic, ver, type_, seq, nn, code, t, check, _ = HDR.unpack_from(data)
    if magic != MAGIC or ver != VERSION or nn != n or type_ not in (HELLO, STATE, COMMAND, STOP):
        return None
    m = 2 * n if type_ == STATE else n if type_ == COMMAND else 0
    if len(data) != HDR.size + 8 * m:
        return None
    if int(_fnv1a_skip(np.frombuffer(data, np.uint8), len(data), 24, 28)) != check:
        return None
    return type_, seq, code, t, np.frombuffer(data, "<f8", m, HDR.size)


class _StatePacker:
    """STATE datagrams into one preallocated buffer (no allocation per packet)."""

    def __init__(self, n):
        self.n = n
        self.buf = bytearray(HDR.size + 16 * n)
        self.u8 = np.frombuffer(self.buf, np.uint8)
        self.f64 = np.frombuffer(self.buf, "<f8")

    def pack(self, seq, t, theta, tau):
        n = self.n
        HDR.pack_into(self.buf, 0, MAGIC, VERSION, STATE, seq & 0xFFFFFFFF, n, 0, float(t), 0, 0)
        self.f64[4:4 + n] = theta
        self.f64[4 + n:4 + 2 * n] = tau
        struct.pack_into("<I", self.buf, 24, int(_fnv1a_skip(self.u8, self.u8.size, 24, 28)))
        return self.buf


@dataclass
class Counts:
    commands: int = 0
    malformed: int = 0
    duplicate: int = 0
    reordered: int = 0
    held: int = 0
    other: int = 0
    extra: dict = field(default_factory=dict)


class RobotSim:
    """The plant, sensors and trajectory of a run configuration, stepped one period at a time.

    Parameters
    ----------
    config : path
        A run configuration.
    duration : float, optional
        Run length [s] (default: the configuration's).
    """

    def __init__(self, config, duration=None):
        from ..experiments.config import load_config, resolve_config
        from ..experiments.runner import build_run
        from ..sim.sensors import Measurement, Sensors
        from ..sim.plant import plant_workspace

        config = Path(config)
        cfg = load_config(config)
        self.exp, self.job, self.mapping, self.model = resolve_config(cfg, str(config),
                                                                      base_dir=config.resolve().parent)
        plant, _ctrl, traj, sc, sensors, rate, u_max = build_run(self.job)
        self.plant, self.traj, self.scenario, self.sensors = plant, traj, sc, sensors
        self.rate = float(rate)
        self.T = 1.0 / self.rate
        self.duration = float(duration if duration is not None else self.job.duration)
        self.N = int(round(self.duration * self.rate))
        self.n = plant.n
        self.u_max = np.ascontiguousarray(np.broadcast_to(np.asarray(u_max, float), (self.n,)))
        self.sens = Sensors(sensors, plant.model.K, self.T, self.N + 1)
        self.x = plant.initial_state()
        self.meas = Measurement(self.n)
        self.sens.reset(self.x, self.meas)
        self.args = plant.args()
        self.pw = plant_workspace(self.n)
        self.n_sub = plant.sub_steps(self.rate)
        from ..sim.loop import SLOTS

        self.log = np.zeros((self.N, len(SLOTS), self.n))
        J = np.asarray(plant.model.J, float)
        wb = 2 * np.pi * BRAKE_HZ
        self.brake_k, self.brake_d = J * wb * wb, 2.0 * J * wb

    def step(self, j: int, u) -> int:
        """Log sample j, apply ``u`` over [t_j, t_j+1), measure sample j+1; -1 or a failed joint.

        Parameters
        ----------
        j : int
            Sample number.
        u : (n,) ndarray
            Motor torque command [Nm] (saturated here).
        """
        from ..sim.loop import advance

        tree, J, K, fp, fkind, fric = self.args
        return advance(j, self.x, u, self.u_max, tree, J, K, fp, fkind, fric, self.T, self.n_sub,
                       self.sens.noise, self.sens.params, self.sens.ring, self.sens.state, self.meas.buf, self.log,
                       self.pw)

    def brake_command(self, theta_lock):
        """The brake's motor torque: a critically damped lock at ``theta_lock``.

        Parameters
        ----------
        theta_lock : (n,) ndarray
            Motor angles where the brake engaged [rad].
        """
        n = self.n
        th, dth = self.x[:n], self.x[n:2 * n]
        return self.brake_k * (theta_lock - th) - self.brake_d * dth

    def result(self, samples: int, status: str, message: str, meta: dict, timing: dict | None = None):
        """The run as a :class:`flexjoint.sim.RunResult` (the simulator's signal names).

        Parameters
        ----------
        samples : int
            Samples run.
        status, message : str
            How the run ended.
        meta : dict
            robot-sim's counts, stored as ``meta["robot_sim"]``.
        timing : dict of (samples,) arrays, optional
            Per-sample loop timing stored as scalar signals: ``cmd_seq`` (the STATE seq the
            applied command answers; −1: none or braking), ``cmd_cycle`` (the controller's newest
            cycle), ``wall_s`` (wall time of the sample's start after STATE 0 [s]).
        """
        from ..robot import rbd
        from ..sim import RunResult
        from ..sim.loop import SLOTS

        m = samples
        t = self.T * np.arange(m)
        sig = {name: self.log[:m, j, :].copy() for j, name in enumerate(SLOTS)}
        sig["n_sub"] = sig["n_sub"][:, 0]
        refs = self.traj.evaluate_many(t) if m else np.zeros((0, 5, self.n))
        for j, name in enumerate(("q_d", "dq_d", "ddq_d", "d3q_d", "d4q_d")):
            sig[name] = refs[:, j, :].copy()
        sig["e_q"] = sig["q_d"] - sig["q"]
        K = np.asarray(self.model.K, float)
        thd = np.array([qd + rbd.gravity_torque(self.model.tree, qd) / K for qd in sig["q_d"]]).reshape(m, self.n)
        sig["theta_d"] = thd
        sig["e_theta"] = thd - sig["theta"]
        for drop in ("ddq_d", "d3q_d", "d4q_d", "n_sub", "dtheta_m", "dtau_m"):
            sig.pop(drop, None)
        for name, v in (timing or {}).items():
            sig[name] = np.asarray(v, float)[:m].copy()
        sig["theta_meas"] = sig.pop("theta_m")
        sig["tau_meas"] = sig.pop("tau_m")
        info = {"robot": self.plant.model.name, "n": self.n,
                "joint_names": list(getattr(self.plant.model, "joint_names", ())), "rate_hz": self.rate,
                "duration": self.duration, "samples": int(m), "sensors": self.sensors.to_dict(),
                "u_max": self.u_max.tolist(), "trajectory": self.traj.describe(),
                "scenario": self.scenario.describe(), "controller": {"name": self.job.key.controller,
                                                                     "where": "external (robot-sim)"},
                "run_id": self.job.run_id, "scenario_name": str(self.job.key.scenario),
                "controller_name": self.job.key.controller, "controller_options": dict(self.job.key.options),
                "trajectory_spec": {"name": self.job.key.trajectory.name,
                                    "params": self.job.key.trajectory.kwargs()},
                "robot_sim": meta}
        return RunResult(t=t, signals=sig, meta=info, status=status, message=message)


def realtime_setup(priority: int = 70) -> dict:
    """SCHED_FIFO (``priority``) and locked memory for this process, when permitted; says which.

    Parameters
    ----------
    priority : int
        SCHED_FIFO priority.
    """
    import ctypes
    import os

    got = {"sched_fifo": False, "memory_locked": False}
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        got["sched_fifo"] = True
    except (OSError, AttributeError) as e:
        got["sched_fifo_error"] = str(e)
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.mlockall(3) == 0:  # MCL_CURRENT | MCL_FUTURE
            got["memory_locked"] = True
        else:
            got["memory_locked_error"] = os.strerror(ctypes.get_errno())
    except (OSError, AttributeError) as e:
        got["memory_locked_error"] = str(e)
    return got


def run_robot_sim(config, port: int, *, duration=None, out=None, wait_s: float = WAIT_S, host="127.0.0.1",
                  log=print, realtime: bool = True, spin_us: float = 0.0, clock: str = "controller") -> dict:
    """Serve the robot of ``config`` on UDP ``host:port`` (see the module docstring); returns the meta.

    Parameters
    ----------
    config : path
        A run configuration: robot, scenario (plant and sensors), trajectory, rate.
    port : int
        UDP port.
    duration : float, optional
        Run length from the controller's first packet [s] (default: the configuration's).
    out : path, optional
        Write the run into ``out/runs/<id>/`` (``info["run_dir"]``).
    wait_s : float
        Wait for the controller's first packet [s] (≥ 30).
    host : str
        Address to bind.
    log : callable(str)
        Progress messages.
    realtime : bool
        Ask for SCHED_FIFO and locked memory.
    spin_us : float
        ``clock="own"``: sleep until this long before each deadline, then spin (less wake-up
        jitter, more CPU).
    clock : {"controller", "own"}
        ``"controller"`` (default): sample j starts when the COMMAND answering STATE j (seq j)
        arrives, at the latest 1.5 T after sample j−1 started (T when it is already holding):
        the robot follows the controller's period and holds on its own when the controller is
        late or silent.
        ``"own"``: sample j starts at t₀ + jT on the robot's own clock.
    """
    if wait_s < 30.0:
        raise ValueError(f"wait_s must be >= 30 s, got {wait_s}")
    if clock not in ("controller", "own"):
        raise ValueError(f"clock must be 'controller' or 'own', got {clock!r}")
    lock = clock == "controller"
    rs = RobotSim(config, duration)
    n, T, N = rs.n, rs.T, rs.N
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind((host, int(port)))
    log(f"robot-sim: {rs.plant.model.name}, {n} joints, {rs.rate:g} Hz, {rs.duration:g} s on udp://{host}:{port}; "
        f"waiting up to {wait_s:g} s for the controller")
    # warm the plant kernel (compiles now, not in the loop)
    import copy

    saved = (rs.x.copy(), rs.sens.ring.copy(), rs.sens.state.copy(), rs.meas.buf.copy(), copy.copy(rs.pw))
    rs.step(0, np.zeros(n))
    rs.x[:], rs.sens.ring[...], rs.sens.state[...], rs.meas.buf[...] = saved[:4]
    rs.log[0] = 0.0
    counts = Counts()
    sock.settimeout(wait_s)
    peer = None
    t_wait = time.monotonic()
    while peer is None:
        try:
            data, addr = sock.recvfrom(4096)
        except socket.timeout:
            sock.close()
            raise TimeoutError(f"robot-sim: no packet from a controller within {wait_s:g} s") from None
        p = parse(data, n)
        if p is None:
            counts.malformed += 1
            continue
        if p[0] == HELLO:
            if abs(p[3] - T) > 1e-9 * T:
                log(f"robot-sim: refused a controller at {addr}: period {p[3]:.9g} s, this robot runs at {T:.9g} s")
                continue
            peer = addr
    sock.setblocking(False)
    waited = time.monotonic() - t_wait
    rt = realtime_setup() if realtime else {}
    if realtime and not rt.get("sched_fifo"):
        log(f"robot-sim: SCHED_FIFO not permitted ({rt.get('sched_fifo_error')}): normal scheduling")
    if realtime and not rt.get("memory_locked"):
        log(f"robot-sim: mlockall not permitted ({rt.get('memory_locked_error')}): memory not locked")
    packer = _StatePacker(n)
    packer.pack(1, 0.0, rs.meas.buf[0], rs.meas.buf[1])  # (compiles the checksum now)
    parse(pack(COMMAND, 0, n, 0.0, np.zeros(n)), n)
    sock.sendto(pack(STATE, 0, n, 0.0, rs.meas.buf[0], rs.meas.buf[1]), peer)
    sent0 = time.monotonic_ns()
    start = sent0 + int(round(T * 1e9))
    Tns = int(round(T * 1e9))
    spin_ns = int(max(0.0, min(spin_us, 0.9 * T * 1e6)) * 1e3)
    hold = max(HOLD_PERIODS, int(round(HOLD_TIME_S / T)))
    u = np.zeros(n)
    last_seq = -1
    silent = 0
    status, message = "ok", ""
    brake_from = None
    stop_done = None
    theta_lock = None
    late_ticks = 0
    tick_us = np.zeros(N)
    # per sample: the STATE seq the applied command answers, the controller's newest cycle, the
    # wall time the sample started [s after STATE 0] (the loop's timing, stored with the run)
    cmd_seq = np.full(N, -1, np.int64)
    cmd_cycle = np.full(N, -1, np.int64)
    wall = np.zeros(N)
    j = 0
    gc_was = gc.isenabled()
    gc.disable()
    try:
        prev_start = sent0
        prev_fresh = True
        ctrl_k = -1
        while j < N:
            if lock:  # sample j starts when the answer to STATE j arrives, at the latest 1.5 T (then T) after j-1
                deadline = prev_start + Tns + (Tns // 2 if prev_fresh else 0)
            else:
                deadline = start + j * Tns
                now = time.monotonic_ns()
                if deadline - spin_ns > now:
                    time.sleep((deadline - spin_ns - now) / 1e9)
                while time.monotonic_ns() < deadline:  # (spin_ns > 0: the last part spinning)
                    pass
            fresh = False
            answered = last_seq >= j  # (the answer to STATE j is already here: start at once)
            while True:
                try:
                    data = sock.recv(4096)
                except BlockingIOError:
                    if not lock or answered or brake_from is not None or stop_done is not None:
                        break
                    left = deadline - time.monotonic_ns()
                    if left <= 0:
                        break
                    select.select([sock], [], [], left / 1e9)
                    continue
                except OSError:
                    break
                p = parse(data, n)
                if p is None:
                    counts.malformed += 1
                    continue
                typ, seq, code, t_pkt, payload = p
                if typ == STOP:
                    if code == 1 and j >= N - hold:  # the controller's run ended with this one
                        stop_done = j
                        continue
                    if brake_from is None:
                        brake_from = j
                        message = (f"the controller sent STOP ({STOP_REASONS.get(code, code)}) at t = {j * T:.4f} s; "
                                   "braked")
                    continue
                if typ != COMMAND:
                    counts.other += 1
                    continue
                if last_seq >= 0 and seq != last_seq and ((seq - last_seq) & 0xFFFFFFFF) >= 0x80000000:
                    counts.reordered += 1
                    continue
                # (the controller's clock, logged: the COMMAND's t; the command answering STATE j,
                # its seq = j, starts sample j)
                ctrl_k = max(ctrl_k, int(round(t_pkt / T)))
                if seq == last_seq:
                    counts.duplicate += 1
                else:
                    last_seq = seq
                    u[:] = payload
                    counts.commands += 1
                    fresh = True
                answered = answered or last_seq >= j
            woke = time.monotonic_ns()
            if woke - deadline > Tns:
                late_ticks += 1
            prev_start = woke if lock else deadline
            prev_fresh = fresh
            if not fresh and brake_from is None and stop_done is None:
                silent += 1
                counts.held += 1
                if silent >= hold:
                    brake_from = j
                    message = (f"the controller stopped talking: no COMMAND after t = {(j - silent) * T:.4f} s "
                               f"(last seq {last_seq}); held the last command for {hold} periods, then braked "
                               f"at t = {j * T:.4f} s")
            elif fresh:
                silent = 0
            if brake_from is not None:
                if theta_lock is None:
                    theta_lock = rs.x[:n].copy()
                cmd = rs.brake_command(theta_lock)
                if (j - brake_from) * T >= BRAKE_S:
                    status = "controller_lost"
                    break
            else:
                cmd = u
                cmd_seq[j] = last_seq
            cmd_cycle[j] = ctrl_k
            wall[j] = (woke - sent0) * 1e-9
            bad = rs.step(j, cmd)
            j += 1
            if bad >= 0:
                status, message = "diverged", f"plant diverged at joint {bad % 1000 + 1}, t = {j * T:.4f} s"
                break
            if j < N:
                sock.sendto(packer.pack(j, j * T, rs.meas.buf[0], rs.meas.buf[1]), peer)
            tick_us[j - 1] = (time.monotonic_ns() - woke) / 1e3
    except KeyboardInterrupt:
        status, message = "interrupted", f"interrupted by the user at t = {j * T:.4f} s"
    finally:
        if gc_was:
            gc.enable()
        sock.close()
    if status == "controller_lost" and not message:
        message = "the controller stopped"
    if status == "ok" and stop_done is not None:
        message = f"the controller finished its run at t = {stop_done * T:.4f} s (STOP), {N - stop_done} samples before the end"
    samples = j
    meta = {"port": int(port), "waited_s": round(waited, 3), **rt, "hold_periods": hold, "brake_hz": BRAKE_HZ,
            "brake_s": BRAKE_S, "braked_from_sample": brake_from, "stop_done_sample": stop_done, "commands": counts.commands,
            "malformed": counts.malformed, "duplicate": counts.duplicate, "reordered": counts.reordered,
            "held_periods": counts.held, "late_ticks": late_ticks, "clock": clock,
            "tick_us_p50": float(np.percentile(tick_us[:samples], 50)) if samples else None,
            "tick_us_p99": float(np.percentile(tick_us[:samples], 99)) if samples else None}
    if status == "ok" and brake_from is not None:
        status = "controller_lost"
    res = rs.result(samples, status, message, meta,
                    timing={"cmd_seq": cmd_seq[:samples], "cmd_cycle": cmd_cycle[:samples], "wall_s": wall[:samples]})
    info = {"status": status, "message": message, "samples": samples, **meta}
    if out is not None:
        rd = Path(out) / "runs" / rs.job.run_id
        res.save(rd)
        info["run_dir"] = str(rd)
    return info
