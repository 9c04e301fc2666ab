"""The sampled-data loop: sensors → controller → zero-order hold → plant, every T seconds.

Semantics of sample k (t_k = t0 + k T), the same as a real-time control task:

1. the sensors produce the measurement m_k of the plant state x(t_k) (with their delay);
2. the controller computes u_k = step(t_k, m_k, r_k) from the reference r_k = q_d…q_d⁽⁴⁾(t_k);
3. u_k is saturated to |u| ≤ u_max and held over [t_k, t_{k+1}) while the plant is integrated.

Logged at sample k: x(t_k), m_k, u_k (commanded and applied), r_k, the controller internals
after step k. A run whose state becomes non-finite (or a link angle exceeds 100 rad) stops,
with ``status="diverged"`` and a message giving the time and the joint; Ctrl-C stops a run
with ``status="interrupted"``. Either way, the samples computed so far are kept. A completed
run is assessed by :func:`flexjoint.sim.health.assess` (``meta["health"]``): one whose command
sits beyond the torque limit or whose torque oscillates gets ``status="saturated"`` or
``"oscillating"`` with a message (its signals and metrics are complete).
"""

from __future__ import annotations

import time
from typing import Callable

import numpy as np
from numba import njit

from ..robot import rbd
from .plant import Plant, plant_step_ws, plant_workspace
from .health import assess as _assess, health_scale
from .result import RunResult
from .sensors import Measurement, SensorConfig, Sensors, sensors_measure
from ..compiler import aot as _aot
from ..compiler import warmup as _warmup
from ..compiler.kernels import kernel
from ..compiler.runner import compiled_runner

__all__ = ["simulate", "control_rate", "DEFAULT_RATE_HZ", "SLOTS", "advance", "runner_for"]

#: slots of the per-sample state log (N, len(SLOTS), n)
SLOTS = ("theta", "dtheta", "q", "dq", "z", "tau", "u", "u_cmd", "theta_m", "tau_m", "dtheta_m", "dtau_m", "n_sub")

_DIVERGE_Q = 100.0  # rad: a link angle beyond this is a diverged run


@kernel
def _advance(k, x, u, u_max, tree, J, K, fp, fkind, fric, T, n_min, noise, sparams, ring, sstate, meas, log, pw):
    """Log sample k, apply saturated u over T, measure sample k+1. Returns -1 or a failed joint.

    ``pw``: the plant's scratch (:func:`flexjoint.sim.plant.plant_workspace`), made once per run."""
    n = J.shape[0]
    for i in range(n):
        log[k, 0, i] = x[i]
        log[k, 1, i] = x[n + i]
        log[k, 2, i] = x[2 * n + i]
        log[k, 3, i] = x[3 * n + i]
        log[k, 4, i] = x[4 * n + i]
        log[k, 5, i] = K[i] * (x[i] - x[2 * n + i])
        log[k, 7, i] = u[i]
        log[k, 8, i] = meas[0, i]
        log[k, 9, i] = meas[1, i]
        log[k, 10, i] = meas[2, i]
        log[k, 11, i] = meas[3, i]
    ua = pw[1][2]  # the saturated input (the workspace's spare row: nothing allocated per sample)
    bad = -1
    for i in range(n):
        v = u[i]
        if not np.isfinite(v):
            bad = i
            v = 0.0
        if v > u_max[i]:
            v = u_max[i]
        elif v < -u_max[i]:
            v = -u_max[i]
        ua[i] = v
        log[k, 6, i] = v
    if bad >= 0:
        return 1000 + bad  # non-finite command
    m = plant_step_ws(tree, J, K, fp, fkind, fric, x, ua, T, n_min, pw)
    for i in range(n):
        log[k, 12, i] = m
    for j in range(x.shape[0]):
        if not np.isfinite(x[j]) or (j >= 2 * n and j < 3 * n and abs(x[j]) > 100.0):
            return j % n
    if k + 1 < noise.shape[0]:
        sensors_measure(x, K, noise[k + 1], sparams, ring, sstate, meas)
    return -1


#: the per-sample advance (the plant side of :func:`flexjoint.compiler.runner.compiled_runner`)
advance = _advance


def runner_for(kernel):
    """The compiled loop of a controller's step ``kernel`` with this simulator's :func:`advance`.

    Parameters
    ----------
    kernel : numba dispatcher
        The controller's step kernel (:class:`flexjoint.compiler.runner.CompiledStep`).
    """
    return compiled_runner(kernel, _advance, plant_workspace)


@njit(cache=True)
def _static_theta_d(tree, K, qd):
    out = np.empty_like(qd)
    for k in range(qd.shape[0]):
        g = rbd.gravity_torque(tree, qd[k])
        for i in range(qd.shape[1]):
            out[k, i] = qd[k, i] + g[i] / K[i]
    return out


def simulate(
    plant: Plant,
    controller,
    trajectory,
    duration: float | None = None,
    *,
    rate_hz: float | None = None,
    sensors: SensorConfig | None = None,
    u_max=None,
    x0: np.ndarray | None = None,
    t0: float = 0.0,
    progress: Callable[[int, int], None] | None = None,
    meta: dict | None = None,
    compiled: bool | None = None,
    sink: Callable[[int, np.ndarray, dict], None] | None = None,
    chunk_samples: int | None = None,
) -> RunResult:
    """Run ``controller`` on ``plant`` along ``trajectory`` at ``rate_hz`` with zero-order hold.

    Parameters
    ----------
    plant : Plant
        The true robot.
    controller : object
        Anything with ``reset(t0, measurement)`` and ``step(t, measurement, reference) -> u``
        (n,) [Nm]. Optional: ``internals`` (dict of (n,) or scalar arrays updated by ``step``)
        and ``describe() -> dict``.
    trajectory : Trajectory
        Gives the reference ``(5, n)`` (q_d … q_d⁽⁴⁾) at every sample.
    duration : float, optional
        Simulated time [s]; defaults to ``trajectory.duration``.
    rate_hz : float, optional
        Control rate [Hz]. Default: the controller's own (``controller.rate_hz``: a controller
        owns its period, which integrates its states), or :data:`DEFAULT_RATE_HZ` for a
        controller without one. Given with a controller that has a rate, it must be that rate
        (else ``ValueError``: a controller run at another rate than it was built for would
        integrate its states with the wrong period). The plant's RK4 sub-steps follow from it
        (:meth:`Plant.sub_steps`).
    sensors : SensorConfig, optional
        Sensor chain; default: exact sensors with exact derivatives.
    u_max : float or array_like, optional
        Motor torque limit [Nm]; default: the plant robot's ``tau_max``.
    x0 : ndarray (5n,), optional
        Initial state; default: at rest at the robot's home posture in static equilibrium, z = 0.
    t0 : float
        Start time [s].
    progress : callable(k, N), optional
        Called about every 1 % of the run.
    meta : dict, optional
        Extra metadata stored in the result.
    compiled : bool, optional
        Run the whole loop in numba when the controller offers ``compiled()`` returning a
        :class:`flexjoint.compiler.runner.CompiledStep` (default: whenever it does). Same
        results, ~10× faster, but the first run in a process pays a few seconds of compilation.
    sink : callable(k0, t, signals), optional
        Receives the run chunk by chunk (``k0`` = global index of the chunk's first sample,
        ``t`` (m,), ``signals`` dict of (m, n)/(m,) arrays), e.g. a
        :class:`flexjoint.sim.store.SignalStream`; the returned result then has no samples
        (``meta["streamed"] = True``) and memory stays flat however long the run. Default:
        collect everything into the result.
    chunk_samples : int, optional
        Samples per chunk (default :data:`CHUNK_SAMPLES`). The numerics do not depend on it.

    Returns
    -------
    RunResult
        Complete, or cut at divergence / interruption (``status`` and ``message`` say why).
    """
    n = plant.n
    if duration is None:
        duration = trajectory.duration
    if not np.isfinite(duration) or duration <= 0:
        raise ValueError(f"duration must be a positive number of seconds, got {duration}")
    rate_hz = control_rate(controller, rate_hz)
    if getattr(trajectory, "n", n) != n:
        raise ValueError(f"trajectory has {trajectory.n} joints, robot has {n}")
    T = 1.0 / rate_hz
    N = int(round(duration * rate_hz))
    C = int(chunk_samples) if chunk_samples else CHUNK_SAMPLES
    C = max(1, min(C, N))
    sensors = sensors if sensors is not None else SensorConfig(derivatives="exact")
    sens = Sensors(sensors, plant.model.K, T, N, lazy_noise=True)
    if u_max is None:
        u_max = plant.model.tau_max
    # one read-only (n,) array whatever was given (a number or per joint), so every call has the
    # argument type of the prebuilt runners
    u_max = np.array(np.broadcast_to(np.asarray(u_max, float), (n,)))
    u_max.setflags(write=False)

    x = plant.initial_state() if x0 is None else np.array(x0, float)
    if x.shape != (5 * n,):
        raise ValueError(f"x0 must have shape ({5 * n},), got {x.shape}")
    meas = Measurement(n)
    sens.reset(x, meas)
    meas.t = t0
    controller.reset(t0, meas)

    collect = None
    if sink is None:
        collect = _Collector()
        sink = collect
    log = np.zeros((C, len(SLOTS), n))
    tree, J, K, fp, fkind, fric = plant.args()
    n_min = plant.sub_steps(rate_hz)
    status, message = "ok", ""
    every = max(1, N // 100)
    k_done = N
    bad = -1
    cstep = controller.compiled() if (compiled is not False and hasattr(controller, "compiled")) else None
    if compiled and cstep is None:
        raise ValueError(f"{type(controller).__name__} has no compiled() step; use compiled=None or False")
    if cstep is not None:
        ilog_c = np.zeros((C,) + cstep.internals.shape)
        u = np.zeros(n)
        run = cstep.runner if cstep.runner is not None else runner_for(cstep.kernel)
    else:
        internals = getattr(controller, "internals", {}) or {}
        ilog_p = {kk: np.zeros((C,) + np.shape(v)) for kk, v in internals.items()}
        ilist = [(ilog_p[kk], v) for kk, v in internals.items()]
        pw = plant_workspace(n)
        step = controller.step
    wall0 = time.perf_counter()
    k = 0  # global index of the next sample
    kc0 = 0
    emitted = 0  # samples already given to the sink
    try:
        for kc0 in range(0, N, C):
            kc1 = min(N, kc0 + C)
            # chunk-local arrays: sample k of the run is row k - kc0 (noise: one row more, for the
            # measurement of the next chunk's first sample)
            t_c = t0 + T * np.arange(kc0, kc1)
            refs = np.ascontiguousarray(trajectory.evaluate_many(t_c))
            noise = sens.noise_block(kc0, kc1)
            nc = kc1 - kc0
            kl = 0
            if cstep is not None:
                adv = (x, u, u_max, tree, J, K, fp, fkind, fric, T, n_min, noise, sens.params, sens.ring,
                       sens.state, meas.buf, log)  # _advance's arguments, inside the runner's
                if kc0 == 0:  # ahead-of-time compiled if built (compiler/aot.py); else, on a cold cache,
                    # _advance in a helper process while this one compiles the kernel
                    run = _aot.resolve(run, (cstep.state, cstep.internals, 0, 1, t_c, refs, *adv, ilog_c))
                    if hasattr(run, "overloads"):
                        _warmup.prepare_runner(run, cstep.kernel, _advance, plant_workspace, adv)
                while kl < nc:
                    kl1 = min(nc, kl + every - ((kc0 + kl) % every))
                    kl, bad = run(cstep.state, cstep.internals, kl, kl1, t_c, refs, *adv, ilog_c)
                    k = kc0 + kl
                    if bad >= 0:
                        break
                    if progress is not None and (k % every == 0 or k == N):
                        progress(k, N)
            else:
                for kl in range(nc):
                    k = kc0 + kl
                    tk = t_c[kl]
                    meas.t = tk
                    uk = step(tk, meas, refs[kl])
                    for buf, v in ilist:
                        buf[kl] = v
                    bad = _advance(kl, x, np.asarray(uk, float), u_max, tree, J, K, fp, fkind, fric, T, n_min,
                                   noise, sens.params, sens.ring, sens.state, meas.buf, log, pw)
                    if bad >= 0:
                        break
                    if progress is not None and k % every == 0:
                        progress(k, N)
                else:
                    kl = nc
                    k = kc1
            if bad >= 0:
                kl += 1  # the diverged sample is kept
                k = kc0 + kl
            _emit(sink, kc0, kl, t_c, refs, log, cstep, ilog_c if cstep is not None else ilog_p, plant)
            emitted = k
            if bad >= 0:
                break
    except KeyboardInterrupt:
        bad = -2
        k = max(k, kc0)
        kl = k - kc0
        if kl > 0:  # (the sinks skip samples they already have)
            _emit(sink, kc0, kl, t_c, refs, log, cstep, ilog_c if cstep is not None else ilog_p, plant)
    if bad == -2:
        k = max(emitted, k)
        k_done = k
        status, message = "interrupted", f"interrupted by the user at t = {t0 + T * min(k, N - 1):.4f} s; {k} of {N} samples kept"
    elif bad >= 0:
        k_done = k
        tk = t0 + T * (k - 1)
        status = "diverged"
        if bad >= 1000:
            message = f"controller returned a non-finite torque for joint {bad - 1000 + 1} at t = {tk:.4f} s"
        else:
            message = (f"plant state diverged (non-finite or |q| > {_DIVERGE_Q:g} rad) at joint {bad + 1} "
                       f"during the sample starting at t = {tk:.4f} s")
    wall = time.perf_counter() - wall0
    if progress is not None:
        progress(k_done, N)

    info = {
        "robot": plant.model.name,
        "n": n,
        "joint_names": list(getattr(plant.model, "joint_names", ())),
        "rate_hz": rate_hz,
        "duration": duration,
        "samples": int(k_done),
        "wall_time_s": wall,
        "realtime_factor": (k_done * T / wall) if wall > 0 else None,
        "sensors": sensors.to_dict(),
        "u_max": u_max.tolist(),
        "trajectory": trajectory.describe() if hasattr(trajectory, "describe") else str(trajectory),
        "controller": controller.describe() if hasattr(controller, "describe") else type(controller).__name__,
        "compiled_loop": cstep is not None,
    }
    if meta:
        info.update(meta)
    if collect is None:
        info["streamed"] = True
        return RunResult(t=np.zeros(0), signals={}, meta=info, status=status, message=message)
    tt, signals = collect.result()
    if status == "ok":
        # run health (flexjoint.sim.health): a completed run that saturates or
        # oscillates says so. A streamed run is assessed by its caller (see runner.execute_job).
        h = _assess(tt, signals["u"], signals["u_cmd"], u_max, scale=health_scale(u_max, plant.model.tau_max))
        info["health"] = h
        if h["status"] != "ok":
            status, message = h["status"], h["message"]
    return RunResult(t=tt, signals=signals, meta=info, status=status, message=message)


#: the control rate of a controller that has none of its own [Hz] (the paper robot's)
DEFAULT_RATE_HZ = 3000.0


def control_rate(controller, rate_hz: float | None = None) -> float:
    """The rate [Hz] a run of ``controller`` goes at: its own (``controller.rate_hz``), which
    ``rate_hz`` (if given) must equal; ``rate_hz`` or :data:`DEFAULT_RATE_HZ` for a controller
    without a rate. Raises ``ValueError`` on a mismatch or a rate that is not > 0.

    Parameters
    ----------
    controller : object
        The controller (its ``rate_hz``, if it has one, is its own rate [Hz]).
    rate_hz : float, optional
        The rate asked for [Hz].
    """
    own = getattr(controller, "rate_hz", None)
    if rate_hz is not None:
        try:
            r = float(rate_hz)
        except (TypeError, ValueError):
            raise ValueError(f"rate_hz must be a number of Hz, got {rate_hz!r}") from None
        if not np.isfinite(r) or r <= 0:
            raise ValueError(f"rate_hz must be > 0, got {rate_hz}")
        if own is not None and r != float(own):
            name = getattr(controller, "name", type(controller).__name__)
            raise ValueError(f"rate mismatch: controller {name!r} was built for {float(own):g} Hz (its states "
                             f"integrate with T = 1/{float(own):g} s) but the loop runs at rate_hz = {r:g} Hz; build "
                             f"the controller with rate_hz={r:g}, or leave rate_hz out (the controller's rate is used)")
        return rate_hz
    return DEFAULT_RATE_HZ if own is None else own


#: samples per chunk of the loop (memory of a run ≈ this × ~(40 + internals) × n × 8 bytes)
CHUNK_SAMPLES = 1 << 15

_REF_NAMES = ("q_d", "dq_d", "ddq_d", "d3q_d", "d4q_d")


def _emit(sink, kc0, m, t_c, refs, log, cstep, ilog, plant):
    """Give samples kc0 … kc0+m-1 (chunk rows 0 … m-1) to ``sink`` as named signals (copies)."""
    if m <= 0:
        return
    sl = slice(0, m)
    signals = {name: log[sl, j, :].copy() for j, name in enumerate(SLOTS)}
    signals["n_sub"] = signals["n_sub"][:, 0]
    for j, name in enumerate(_REF_NAMES):
        signals[name] = refs[sl, j, :].copy()
    signals["e_q"] = signals["q_d"] - signals["q"]
    if cstep is not None:
        for j, name in enumerate(cstep.names):
            if name:
                signals[name] = ilog[sl, j, :].copy()
        for name, j in cstep.scalars:
            signals[name] = ilog[sl, j, 0].copy()
    else:
        for name, buf in ilog.items():
            signals[name] = buf[sl].copy()
    if "e_theta" not in signals:
        if "theta_d" in signals:
            signals["e_theta"] = signals["theta_d"] - signals["theta"]
        else:
            # static motor reference of a rigid-link gravity-compensated robot
            args = (plant.model.tree, np.asarray(plant.model.K), signals["q_d"])
            signals["theta_d"] = _aot.resolve(_static_theta_d, args)(*args)
            signals["e_theta"] = signals["theta_d"] - signals["theta"]
    sink(kc0, t_c[sl].copy(), signals)


class _Collector:
    """The default sink: keeps every chunk and concatenates them at the end."""

    def __init__(self):
        self.t = []
        self.chunks = []
        self.next_k = 0

    def __call__(self, k0, t, signals):
        skip = max(0, self.next_k - k0)  # a chunk given again after an interrupted hand-over
        if skip >= len(t):
            return
        self.t.append(t[skip:])
        self.chunks.append({k: v[skip:] for k, v in signals.items()})
        self.next_k = k0 + len(t)

    def result(self):
        if not self.chunks:
            return np.zeros(0), {}
        if len(self.chunks) == 1:
            return self.t[0], self.chunks[0]
        keys = self.chunks[0].keys()
        return np.concatenate(self.t), {k: np.concatenate([c[k] for c in self.chunks]) for k in keys}
