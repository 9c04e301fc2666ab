"""The deployed controller in real time on loopback, beside the offline simulation of the same config.

    python benchmarks/bench_deploy.py [--controller adaptive] [--robot miro3] [--duration 60] [--port 5611]
                                      [--exclude-s 0.1] [--no-replay] [--inject-stall-ms MS]
                                      [--rt-args "--spin-us 0 --no-warm --cpu 1"] [--robot-sim-cpu N]

Deploys the configuration (paper scenario, periodic trajectory, 3 kHz), simulates it offline, runs
the simulated robot (flexjoint.deploy.robot_sim) against ``flexjoint-rt`` for ``--duration``
seconds (robot-sim pinned to the CPU of the runner's standby thread, off the primary's CPU, unless
``--robot-sim-cpu`` says otherwise; the runner with ``--max-losses 300``, 100 ms, since robot-sim, a
Python process on the same machine, stalls for up to ~21 ms at times, unless ``--rt-args`` sets
it), and prints:

- the runner's statistics (missed periods, step time, wake-up latency, the time from the
  deadline to the command sent, its stalls: wake-ups a period or more late) and the step time of
  the same library in a tight C loop; the runner runs with its defaults unless ``--rt-args`` gives
  more options;
- robot-sim's: the samples where the plant got a command that does not answer that sample's own
  measurement (*held*: the STATE or the COMMAND came late; at every other sample the loop is the
  simulator's), its own stalls;
- the e_θ and e_q RMSE of the real-time run and of the offline run over the same window (e_θ
  against the static θ_d = q_d + K⁻¹g(q_d) in both, the definition robot-sim's run directory
  uses; e_q = q_d − q of the plant in both: the offline run's own ``e_q`` signal is the
  controller's) and their ratio; then the same with the samples from each held sample to ``--exclude-s``
  after it left out (both runs on the same samples);
- ``--replay`` (default): the real-time run replayed in one process from its logged timing (which
  robot sample the controller stepped on in each cycle, which command the plant got at each
  sample) through the same plant and library: bit-identical to the real-time run means the gap is
  the timing alone; with every sample in lockstep it is the offline run.

``--inject-stall-ms MS`` stops the runner for MS ms at half the run (a stall of the controller
process, as this VM's host makes them at random).

Not a test: the numbers depend on the machine and its load (printed). Targets on the project's
2-core VM: missed ≤ 1 %, step_us.p99 ≤ 30 µs, e_θ RMSE within 2× of the offline run.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np

CONFIG = """\
robot = "{robot}"
scenario = "paper"
duration = {duration}
store_rate_hz = 0
[controller]
name = "{controller}"
[trajectory]
name = "periodic"
"""

TIGHT = r"""
#define _GNU_SOURCE
#include <sched.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "flexjoint_controller.h"
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + 1e-9 * t.tv_nsec; }
static int cmp(const void *a, const void *b) { double x = *(const double *)a, y = *(const double *)b; return (x > y) - (x < y); }
int main(int argc, char **argv) {
    fj_controller *c = fj_create(argv[1]);
    if (!c) { fprintf(stderr, "%s\n", fj_last_error()); return 2; }
    struct sched_param sp = {.sched_priority = 80};
    int fifo = sched_setscheduler(0, SCHED_FIFO, &sp) == 0;  /* (as flexjoint-rt, when permitted) */
    double th[64] = {0}, tau[64] = {0}, u[64];
    enum { N = 30000 };
    static double us[N];
    fj_reset(c, 0.0, th, tau);
    for (int k = 0; k < N; k++) {
        double t0 = now();
        fj_step(c, k * fj_period(c), th, tau, NULL, u);
        us[k] = (now() - t0) * 1e6;
    }
    qsort(us, N, sizeof *us, cmp);
    printf("%.3f %.3f %d\n", us[N / 2], us[(int)(0.99 * (N - 1))], fifo);
    return 0;
}
"""


#: the runner's --max-losses in the benchmark (see main)
BENCH_MAX_LOSSES = 300


def load_text():
    return "/".join(f"{x:.2f}" for x in os.getloadavg())


def cpu_times():
    """Per CPU: (steal, total) in clock ticks from /proc/stat (steal: time the host ran something else)."""
    out = {}
    for line in Path("/proc/stat").read_text().splitlines():
        f = line.split()
        if f[0].startswith("cpu") and f[0] != "cpu":
            v = [int(x) for x in f[1:9]]
            out[f[0]] = (v[7], sum(v))
    return out


def steal_text(t0, t1):
    parts = []
    for c in t0:
        if c in t1:
            ds, dt = t1[c][0] - t0[c][0], t1[c][1] - t0[c][1]
            parts.append(f"{c} {100 * ds / max(1, dt):.1f} %")
    return ", ".join(parts)


def replay_timing(cfg, dep_dir, steps, cmd_seq, samples):
    """Run the plant of ``cfg`` and the library of ``dep_dir`` in one process with a given timing.

    ``steps``: the robot samples the controller stepped on, in order (the samples in between are
    held with fj_hold, as flexjoint-rt does); ``cmd_seq[j]``: the robot sample whose step gave the
    command applied at sample j (−1: zero torque, the brake). Returns the plant's RunResult.
    """
    from flexjoint.deploy import load
    from flexjoint.deploy.robot_sim import RobotSim

    rs = RobotSim(cfg)
    c = load(dep_dir)
    n, T = rs.n, rs.T
    meas = {0: (rs.meas.buf[0].copy(), rs.meas.buf[1].copy())}
    c.reset(0.0, *meas[0])
    u_of = {}
    i, last, j = 0, -1, 0
    zero = np.zeros(n)
    while j < samples:
        while i < len(steps) and steps[i] in meas:
            s = steps[i]
            for h in range(last + 1, s):
                c.hold(h * T)
                meas.pop(h, None)
            u_of[s] = c.step(s * T, *meas.pop(s))
            last, i = s, i + 1
        s = int(cmd_seq[j])
        if s >= 0 and s not in u_of:
            raise RuntimeError(f"sample {j}: the command of sample {s} was never computed")
        rs.step(j, u_of[s] if s >= 0 else zero)
        j += 1
        meas[j] = (rs.meas.buf[0].copy(), rs.meas.buf[1].copy())
        if j % 1000 == 0:
            for old in [k for k in u_of if k < s - 1000]:
                del u_of[old]
    return rs.result(samples, "ok", "", {})


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", default="adaptive")
    ap.add_argument("--robot", default="miro3")
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--port", type=int, default=5611)
    ap.add_argument("--spin-us", type=float, default=0.0, help="robot-sim: spin this long before each tick")
    ap.add_argument("--exclude-s", type=float, default=0.1,
                    help="leave out this long after each held sample for the second RMSE [s]")
    ap.add_argument("--replay", action=argparse.BooleanOptionalAction, default=True,
                    help="replay the run from its logged timing in one process (default: on)")
    ap.add_argument("--inject-stall-ms", type=float, default=0.0,
                    help="stop flexjoint-rt (SIGSTOP/SIGCONT) for this long at half the run [ms]")
    ap.add_argument("--rt-args", default="", help="more options of flexjoint-rt, e.g. '--spin-us 0 --no-warm --cpu 1'")
    ap.add_argument("--robot-sim-cpu", type=int, default=None,
                    help="pin robot-sim to this CPU (default: the runner's default standby CPU, the second "
                         "allowed one, so that it does not share the primary's CPU; -1: not pinned)")
    ap.add_argument("--work", default=None, help="working directory (default: a temporary one)")
    a = ap.parse_args(argv)
    from flexjoint.deploy import deploy
    from flexjoint.experiments.config import load_config, resolve_config
    from flexjoint.experiments.runner import build_run
    from flexjoint.robot import rbd
    from flexjoint.sim import RunResult, simulate

    work = Path(a.work or tempfile.mkdtemp(prefix="bench_deploy_"))
    work.mkdir(parents=True, exist_ok=True)
    cfg = work / "run.toml"
    cfg.write_text(CONFIG.format(robot=a.robot, duration=a.duration, controller=a.controller))
    t = time.perf_counter()
    dep = deploy(cfg, work / "dep")
    print(f"deployed {a.controller} on {a.robot} in {time.perf_counter() - t:.1f} s: {dep.out}")
    # offline: the same config simulated
    exp, job, mapping, model = resolve_config(load_config(cfg), str(cfg), base_dir=work)
    plant, ctrl, traj, sc, sensors, rate, u_max = build_run(job)
    off = simulate(plant, ctrl, traj, job.duration, rate_hz=rate, sensors=sensors, u_max=u_max)
    # the library's step in a tight loop (no I/O)
    (work / "tight.c").write_text(TIGHT)
    subprocess.run(["cc", "-O2", "-o", str(work / "tight"), str(work / "tight.c"), "-I", str(dep.out), "-L",
                    str(dep.out), "-lflexjoint_controller", f"-Wl,-rpath,{dep.out}", "-lm"], check=True)
    tight = subprocess.run([str(work / "tight"), str(dep.params)], capture_output=True, text=True,
                           check=True).stdout.split()
    tight_p50, tight_p99, tight_fifo = float(tight[0]), float(tight[1]), tight[2] == "1"
    # real time: robot-sim + flexjoint-rt
    rs_out = work / "robot"
    code = textwrap.dedent(f"""
        import json, sys
        from flexjoint.deploy.robot_sim import run_robot_sim
        info = run_robot_sim({str(cfg)!r}, {a.port}, out={str(rs_out)!r}, wait_s=120, spin_us={a.spin_us})
        print(json.dumps(info))
        """)
    load0 = load_text()
    steal0 = cpu_times()
    rs = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    cpus = sorted(os.sched_getaffinity(0))
    rs_cpu = a.robot_sim_cpu if a.robot_sim_cpu is not None else (cpus[1] if len(cpus) > 1 else -1)
    if rs_cpu >= 0:
        os.sched_setaffinity(rs.pid, {rs_cpu})
    stats = work / "stats.json"
    cycle_log = work / "cycles.f64"
    # robot-sim is a Python process on the same (virtual) machine and stalls for up to ~21 ms at
    # times; the runner's trip rule (k = 60 periods = 20 ms at 3 kHz) is for a robot that stops
    # talking, so the benchmark allows 300 periods (100 ms) unless --rt-args sets --max-losses
    rt_args = a.rt_args.split()
    if "--max-losses" not in rt_args:
        rt_args = ["--max-losses", str(BENCH_MAX_LOSSES), *rt_args]
    rt = subprocess.Popen([str(dep.runner), "--robot", f"127.0.0.1:{a.port}", "--duration", str(a.duration),
                           "--stats", str(stats), "--cycle-log", str(cycle_log), "--connect-timeout", "120",
                           *rt_args],
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = rt.stdout.readline()  # (printed when the run starts)
    injected = None
    if a.inject_stall_ms > 0 and rt.poll() is None:
        t_run = time.monotonic()
        time.sleep(a.duration / 2)
        if rt.poll() is None:
            injected = time.monotonic() - t_run
            rt.send_signal(signal.SIGSTOP)
            time.sleep(a.inject_stall_ms / 1e3)
            rt.send_signal(signal.SIGCONT)
    out, err = rt.communicate()
    rt = subprocess.CompletedProcess(rt.args, rt.returncode, first + out, err)
    rs_info = json.loads(rs.communicate(timeout=120 + 2 * a.duration)[0].strip().splitlines()[-1])
    load1 = load_text()
    steal1 = cpu_times()
    s = json.loads(stats.read_text())
    T = s["period_s"]
    print(rt.stdout.strip())
    if rt.stderr.strip():
        print(rt.stderr.strip())
    print(f"\nload average (1/5/15 min) {load0} before the real-time run, {load1} after it; "
          f"the host's steal time over the run: {steal_text(steal0, steal1)}")
    if injected is not None:
        print(f"injected: flexjoint-rt stopped for {a.inject_stall_ms:g} ms at t = {injected:.2f} s of the run")
    print(f"\nflexjoint-rt ({a.duration:g} s, {1 / T:g} Hz, max losses {s['max_losses']}, SCHED_FIFO {s['sched_fifo']}, "
          f"memory locked {s['memory_locked']}, spin {s['spin_us']:g} us, warm {s['warm']}, cpu {s['cpu']}, "
          f"PM QoS {s['pm_qos']}, standby {'cpu ' + str(s['standby']['cpu']) if s['standby']['on'] else 'off'}, "
          f"exit {rt.returncode}, status {s['status']})")
    print(f"  cycles {s['cycles']}, missed {s['missed']} ({100 * s['missed'] / max(1, s['cycles']):.3f} %), "
          f"lost {s['lost']}, robot samples {s['robot_samples']}, held {s['held_samples']}, "
          f"malformed {s['malformed']}, duplicate {s['duplicate']}, reordered {s['reordered']}")
    if s["standby"]["on"]:
        print(f"  standby (cpu {s['standby']['cpu']}, {s['standby']['delay_us']:g} us after the deadline) ran "
              f"{s['standby']['cycles']} cycles ({100 * s['standby']['cycles'] / max(1, s['cycles']):.2f} %)")
    cs = s["context_switches"]
    print(f"  CPU time {s['cpu_s']:.2f} s ({100 * s['cpu_s'] / a.duration:.0f} % of a core), context switches "
          f"{cs['voluntary']} voluntary, {cs['involuntary']} involuntary")
    st = s["stalls"]
    print(f"  stalls (woke >= 1 period late): {st['count']}, {st['skipped_periods']} periods skipped, "
          f"max {st['max_ms']:.2f} ms, total {st['total_ms']:.2f} ms")
    for k in ("step_us", "wake_latency_us", "command_us"):
        v = s[k]
        print(f"  {k:16s} p50 {v['p50']:8.2f}  p99 {v['p99']:8.2f}  p999 {v['p999']:8.2f}  max {v['max']:8.2f}")
    print(f"  offline: fj_step in a tight C loop (SCHED_FIFO {tight_fifo}) p50 {tight_p50:.2f}, p99 {tight_p99:.2f} us; "
          f"simulated run {off.meta['wall_time_s'] / max(1, off.meta['samples']) * 1e6:.2f} us/sample (whole loop)")
    live = RunResult.load(Path(rs_info["run_dir"]))
    m = live.t.size
    L = live.signals
    age = np.arange(m) - L["cmd_seq"].astype(np.int64)
    held = (age != 0) & (L["cmd_seq"] >= 0)
    gaps = np.diff(L["wall_s"]) / T if m > 1 else np.zeros(0)
    print(f"robot-sim (cpu {rs_cpu if rs_cpu >= 0 else 'any'}): {rs_info['status']}, {rs_info['samples']} samples, commands {rs_info['commands']}, "
          f"held {int(held.sum())} samples (command older than the sample's STATE; max {int(age[held].max()) if held.any() else 0} "
          f"samples old), stalls (a sample >= 2 periods after the previous) {int((gaps >= 2).sum())}, max "
          f"{(gaps.max() if gaps.size else 0) * T * 1e3:.2f} ms; tick p50/p99 {rs_info['tick_us_p50']:.1f}/"
          f"{rs_info['tick_us_p99']:.1f} us")
    K = np.asarray(model.K, float)

    def e_theta_static(res):
        qd = res.signals["q_d"]
        thd = np.array([q + rbd.gravity_torque(model.tree, q) / K for q in qd])
        return thd - res.signals["theta"]

    def e_q(res):  # (the plant's: a controller's run stores its own e_q under that name)
        return res.signals["q_d"] - res.signals["q"]

    t0 = min(2.0, 0.2 * a.duration)
    # the window: from t0 to where the robot braked (a trip) or the end, the same in both runs
    bk = rs_info.get("braked_from_sample")
    t1 = (bk * T) if bk is not None else float(live.t[-1]) + T
    if t1 <= t0 + 0.5:
        t0 = 0.0
    if t1 <= 0.5:
        print("\nthe robot braked before 0.5 s: no RMSE")
        print(f"\nwork directory: {work}")
        return
    e_off_all, e_rt_all = e_theta_static(off), e_theta_static(live)
    win = (live.t >= t0) & (live.t < t1)
    # leave out each held sample and --exclude-s after it
    ex = np.zeros(m, bool)
    w = int(round(a.exclude_s / T))
    for j0 in np.flatnonzero(held):
        ex[j0:j0 + w + 1] = True
    mask = win & ~ex

    def rmse(x, sel):
        return np.sqrt(np.mean(x[:m][sel] ** 2, axis=0)) if sel.any() else np.full(x.shape[1], np.nan)

    def table(title, sel):
        rows = (("e_theta offline", rmse(e_off_all, sel)), ("e_theta real time", rmse(e_rt_all, sel)),
                ("e_q offline", rmse(e_q(off), sel)), ("e_q real time", rmse(e_q(live), sel)))
        print(f"\n{title} [deg]  " + "  ".join(f"joint {i + 1:d}" for i in range(model.n)))
        for name, v in rows:
            print(f"  {name:28s}" + "  ".join(f"{x:7.4f}" for x in np.degrees(v)))
        r = rows[1][1] / rows[0][1]
        print("  e_theta ratio (rt/offline)  " + "  ".join(f"{x:7.3f}" for x in r) + f"   (max {np.nanmax(r):.3f})")

    table(f"RMSE over [{t0:g}, {min(t1, a.duration):.3f}) s", win)
    if not mask.any():
        print(f"\nevery sample of the window is within {a.exclude_s:g} s after one of {int(held[win].sum())} held samples: "
              "no RMSE without them")
    else:
        table(f"RMSE over the same window without {int(ex[win].sum())} samples ({100 * ex[win].mean():.2f} %) from each of "
              f"{int(held[win].sum())} held samples to {a.exclude_s:g} s after it", mask)
    if a.replay:
        cyc = np.fromfile(cycle_log).reshape(-1, 4)
        steps = [int(x) for x in cyc[:, 0] if x >= 0]
        t = time.perf_counter()
        rep = replay_timing(cfg, dep.out, steps, L["cmd_seq"], m)
        mb = bk if bk is not None else m  # (the brake's torque is robot-sim's, not a command)
        same = np.array_equal(rep.signals["theta"][:mb], L["theta"][:mb]) and np.array_equal(rep.signals["u"][:mb],
                                                                                              L["u"][:mb])
        ideal = replay_timing(cfg, dep.out, list(range(m)), np.arange(m), m)
        same_off = np.array_equal(ideal.signals["theta"], off.signals["theta"][:m])
        print(f"\nreplay in one process ({time.perf_counter() - t:.0f} s): the run's logged timing gives the real-time "
              f"run {'bit for bit' if same else 'NOT bit for bit'}; every sample in lockstep gives the offline run "
              f"{'bit for bit' if same_off else 'NOT bit for bit'}")
    print(f"\nwork directory: {work}")


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from _results import capture

    with capture("bench_deploy"):
        main()
