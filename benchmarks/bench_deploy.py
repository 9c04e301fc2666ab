"""The deployed controller in real time on loopback, beside the offline simulation of the same config.

    python benchmarks/bench_deploy.py [--controller adaptive] [--robot miro3] [--duration 60] [--port 5611]

Deploys the configuration (paper scenario, periodic trajectory, 3 kHz), starts the simulated robot
(flexjoint.deploy.robot_sim) and ``flexjoint-rt`` for ``--duration`` seconds, and prints the
runner's statistics (missed periods, step time, wake-up latency), the step time of the same
library in a tight C loop (offline), and the e_θ / e_q RMSE of the real-time run against the
offline simulation (e_θ against the static θ_d = q_d + K⁻¹g(q_d) in both). Not a test: the
numbers depend on the machine and its load. Targets on the project's 2-core VM: missed ≤ 1 %,
step_us.p99 ≤ 30 µs, e_θ RMSE within 2× of the offline run.
"""

from __future__ import annotations

import argparse
import json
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
#include <stdio.h>
#include <time.h>
#include "flexjoint_controller.h"
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + 1e-9 * t.tv_nsec; }
int main(int argc, char **argv) {
    fj_controller *c = fj_create(argv[1]);
    if (!c) { fprintf(stderr, "%s\n", fj_last_error()); return 2; }
    double th[64] = {0}, tau[64] = {0}, u[64];
    int N = 30000;
    fj_reset(c, 0.0, th, tau);
    double t0 = now();
    for (int k = 0; k < N; k++) fj_step(c, k * fj_period(c), th, tau, NULL, u);
    printf("%.3f\n", (now() - t0) / N * 1e6);
    return 0;
}
"""


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", default="adaptive")
    ap.add_argument("--robot", default="miro3")
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--port", type=int, default=5611)
    ap.add_argument("--spin-us", type=float, default=0.0, help="robot-sim: spin this long before each tick")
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
    tight_us = float(subprocess.run([str(work / "tight"), str(dep.params)], capture_output=True, text=True,
                                    check=True).stdout)
    # real time: robot-sim + flexjoint-rt
    rs_out = work / "robot"
    code = textwrap.dedent(f"""
        import json, sys
        from flexjoint.deploy.robot_sim import run_robot_sim
        info = run_robot_sim({str(cfg)!r}, {a.port}, out={str(rs_out)!r}, wait_s=120, spin_us={a.spin_us})
        print(json.dumps(info))
        """)
    rs = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    stats = work / "stats.json"
    rt = subprocess.run([str(dep.runner), "--robot", f"127.0.0.1:{a.port}", "--duration", str(a.duration),
                         "--stats", str(stats), "--connect-timeout", "120"], capture_output=True, text=True)
    rs_info = json.loads(rs.communicate(timeout=120 + 2 * a.duration)[0].strip().splitlines()[-1])
    s = json.loads(stats.read_text())
    print(rt.stdout.strip())
    if rt.stderr.strip():
        print(rt.stderr.strip())
    print(f"\nflexjoint-rt ({a.duration:g} s, {1 / s['period_s']:g} Hz, SCHED_FIFO {s['sched_fifo']}, "
          f"memory locked {s['memory_locked']}, exit {rt.returncode}, status {s['status']})")
    print(f"  cycles {s['cycles']}, missed {s['missed']} ({100 * s['missed'] / max(1, s['cycles']):.3f} %), "
          f"lost {s['lost']}, malformed {s['malformed']}, duplicate {s['duplicate']}, reordered {s['reordered']}")
    for k in ("step_us", "wake_latency_us"):
        v = s[k]
        print(f"  {k:16s} p50 {v['p50']:8.2f}  p99 {v['p99']:8.2f}  p999 {v['p999']:8.2f}  max {v['max']:8.2f}")
    print(f"  offline: fj_step in a tight C loop {tight_us:.2f} us/step; simulated run "
          f"{off.meta['wall_time_s'] / max(1, off.meta['samples']) * 1e6:.2f} us/sample (whole loop)")
    print(f"robot-sim: {rs_info['status']}, {rs_info['samples']} samples, commands {rs_info['commands']}, "
          f"held {rs_info['held_periods']}, late ticks {rs_info['late_ticks']}, tick p50/p99 "
          f"{rs_info['tick_us_p50']:.1f}/{rs_info['tick_us_p99']:.1f} us")
    live = RunResult.load(Path(rs_info["run_dir"]))
    K = np.asarray(model.K, float)

    def e_theta_static(res):
        qd = res.signals["q_d"]
        thd = np.array([q + rbd.gravity_torque(model.tree, q) / K for q in qd])
        return thd - res.signals["theta"]

    t0 = min(2.0, 0.2 * a.duration)
    # the window: from t0 to where the robot braked (a trip) or the end, the same in both runs
    bk = rs_info.get("braked_from_sample")
    t1 = (bk * live.meta["rate_hz"] ** -1) if bk is not None else float(live.t[-1]) + 1.0
    if t1 <= t0 + 0.5:
        t0 = 0.0
    if t1 <= 0.5:
        print("\nthe robot braked before 0.5 s: no RMSE")
        print(f"\nwork directory: {work}")
        return

    def rmse(x, t, lo):
        m = (t >= lo) & (t < t1)
        return np.sqrt(np.mean(x[m] ** 2, axis=0))

    e_off = rmse(e_theta_static(off), off.t, t0)
    e_rt = rmse(live.signals["e_theta"], live.t, t0)
    q_off = rmse(off.signals["e_q"], off.t, t0)
    q_rt = rmse(live.signals["e_q"], live.t, t0)
    print(f"\nRMSE over [{t0:g}, {min(t1, a.duration):.3f}) s [deg]  " + "  ".join(f"joint {i + 1:d}" for i in range(model.n)))
    for name, v in (("e_theta offline", e_off), ("e_theta real time", e_rt), ("e_q offline", q_off),
                    ("e_q real time", q_rt)):
        print(f"  {name:28s}" + "  ".join(f"{x:7.4f}" for x in np.degrees(v)))
    print("  e_theta ratio (rt/offline)  " + "  ".join(f"{x:7.3f}" for x in e_rt / e_off))
    print(f"\nwork directory: {work}")


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from _results import capture

    with capture("bench_deploy"):
        main()
