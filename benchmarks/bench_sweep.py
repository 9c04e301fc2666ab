"""Sweep throughput: a Monte Carlo of 10 s periodic runs (C2 and C3 on miro3) on 1 and 2 workers.

    python benchmarks/bench_sweep.py                 # 100 plants x 2 controllers = 200 runs
    python benchmarks/bench_sweep.py --samples 20    # quicker
    python benchmarks/bench_sweep.py --serial        # also in-process (no worker processes)

Prints, for 1 and 2 local worker processes (fresh processes each time; numba's disk cache warm):
the wall time, the speed-up of 2 over 1 (the baseline from the same run), and the per-run
overhead beyond the simulation itself — inside the worker (build plant/controller, sensors,
signals, metrics: the run's wall time minus the simulation loop's) and in total (workers x wall
time minus the simulation loops, per run: includes process start, kernel cache loading,
pickling, scheduling). Also prints the machine's load average and the share of a core each run
actually got (CPU time / wall time; below 100 % the machine was shared and the run waited).
C3 is the adaptive controller with its defaults.
"""

from __future__ import annotations

import argparse
import os
import time
import tomllib
from concurrent.futures import ProcessPoolExecutor

SWEEP = """kind = "monte_carlo"
samples = {samples}
seed = 1
[base]
robot = "miro3"
scenario = "paper"
duration = {duration}
window = [{t0}, {duration}]
trajectory = {{ name = "periodic" }}
[[controllers]]
name = "cascaded"
[[controllers]]
name = "adaptive"
[vary]
"scenario.payload_kg" = {{ dist = "uniform", low = 0.0, high = 1.5 }}
"scenario.J_scale" = {{ dist = "uniform", low = 0.8, high = 1.2, relative = true }}
"scenario.friction.*" = {{ dist = "uniform", low = 0.7, high = 1.3, relative = true }}
"scenario.sensors.torque_noise_std" = {{ dist = "uniform", low = 0.5, high = 3.0, relative = true }}
"""


def _spec(samples, duration):
    from flexjoint.sweep import parse_sweep

    return parse_sweep(tomllib.loads(SWEEP.format(samples=samples, duration=duration, t0=min(2.0, duration / 2))))


def _measure(name, spec, executor, workers):
    from flexjoint import sweep

    la0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    df = sweep.run(spec, executor, jobs=workers)
    wall = time.perf_counter() - t0
    la1 = os.getloadavg()[0]
    n = len(df)
    sim = df["sim_wall_time_s"].sum()
    inner = (df["wall_time_s"] - df["sim_wall_time_s"]).median()
    total_over = (wall * workers - sim) / n
    bad = int((df["status"] != "ok").sum())
    share = (df["cpu_time_s"] / df["wall_time_s"]).median()  # < 1: the worker waited for a core
    print(f"{name:<26} {wall:7.1f} s wall   {n / wall:5.2f} runs/s   simulation {sim / n * 1e3:6.0f} ms/run   "
          f"CPU {df['cpu_time_s'].sum() / n * 1e3:5.0f} ms/run   overhead in worker {inner * 1e3:5.1f} ms/run (median)   total overhead {total_over * 1e3:6.0f} ms/run   "
          f"load avg {la0:.1f} -> {la1:.1f}   worker got {100 * share:.0f} % of a core (median)   not ok: {bad}")
    return wall, df


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=100)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--serial", action="store_true", help="also run in this process (no worker processes)")
    a = ap.parse_args()
    from flexjoint import sweep

    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()}")
    t0 = time.perf_counter()
    sweep.run(_spec(2, 0.2), "serial")  # warm the disk cache (compiles only on a fresh install)
    print(f"warm-up (cache check, in-process): {time.perf_counter() - t0:.1f} s")
    spec = _spec(a.samples, a.duration)
    print(f"sweep: {spec.n_runs} runs ({a.samples} plants x C2, C3) of {a.duration:g} s at 3 kHz on miro3, "
          "scenario paper with payload/J/friction/noise varied")
    with ProcessPoolExecutor(max_workers=1, mp_context=__import__("multiprocessing").get_context("spawn")) as ex:
        w1, d1 = _measure("1 worker process", spec, ex, 1)
    w2, d2 = _measure("2 worker processes", spec, None, 2)
    if a.serial:
        _measure("in-process (serial)", spec, "serial", 1)
    cols = [c for c in d1.columns if c not in sweep.TIMING_COLUMNS]
    same = d1[cols].equals(d2[cols])
    print(f"speed-up 2 workers over 1: {w1 / w2:.2f}x   (tables identical apart from timing: {same})")


if __name__ == "__main__":
    from _results import capture

    with capture("bench_sweep"):
        main()
