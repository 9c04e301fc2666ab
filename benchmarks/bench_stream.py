"""Cost of chunked, streamed runs: the same run (C2 cascaded, paper scenario, periodic) three ways.

1. baseline: one chunk holding the whole run in memory (``chunk_samples = N``, the layout of the
   loop before streaming);
2. the default chunked loop, collected in memory (``sink=None``);
3. streamed to ``signals.parquet`` at 1 kHz (``SignalStream``, as ``flexjoint reproduce`` does),
   memory independent of the duration.

Prints wall time (best of ``--repeat``) and the Python heap peak of each (``tracemalloc``: numpy
buffers are traced). Run: ``python benchmarks/bench_stream.py [--duration 20] [--repeat 3]``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
import tracemalloc
from pathlib import Path

import flexjoint
from flexjoint.control import make_controller
from flexjoint.sim import Plant, get_scenario, simulate
from flexjoint.sim.store import SignalStream
from flexjoint.trajectory import periodic


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    m = flexjoint.load_robot("miro3")
    sc = get_scenario("paper")
    plant = Plant(sc.plant_model(m))
    traj = periodic(m.q_home, duration=a.duration)
    N = int(round(a.duration * sc.rate_hz))
    kw = dict(rate_hz=sc.rate_hz, sensors=sc.sensors, u_max=sc.u_max(plant.model))
    simulate(plant, make_controller("cascaded", m), traj, 0.05, **kw)  # compile / load caches

    def one_chunk():
        return simulate(plant, make_controller("cascaded", m), traj, a.duration, chunk_samples=N, **kw)

    def chunked():
        return simulate(plant, make_controller("cascaded", m), traj, a.duration, **kw)

    def streamed():
        with tempfile.TemporaryDirectory() as d:
            st = SignalStream(Path(d) / "signals.parquet", stride=3, dtype="float32")
            simulate(plant, make_controller("cascaded", m), traj, a.duration, sink=st, **kw)
            st.close()

    rows = []
    for name, fn in (("baseline: one chunk, in memory", one_chunk), ("chunked, in memory", chunked),
                     ("streamed to Parquet (1 kHz, float32)", streamed)):
        best = float("inf")
        for _ in range(a.repeat):
            t0 = time.perf_counter()
            fn()
            best = min(best, time.perf_counter() - t0)
        tracemalloc.start()
        fn()
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        rows.append((name, best, peak))
    base = rows[0][1]
    print(f"{a.duration:g} s simulated ({N} samples at {sc.rate_hz:g} Hz), best of {a.repeat}:")
    for name, w, peak in rows:
        print(f"  {name:<40} {w:7.2f} s  ({w / base:5.2f}x baseline)  heap peak {peak / 1e6:8.1f} MB")


if __name__ == "__main__":
    from _results import capture

    with capture("bench_stream"):
        main()
