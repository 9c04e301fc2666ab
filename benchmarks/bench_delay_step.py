"""step() time of C2/C3 with delay_samples = 0 (no predictor) and 3 (predictor), same run, interleaved.

Run:  python benchmarks/bench_delay_step.py   (median / p99 wall time of one step() [us], miro3 and panda)
"""
import time

import numpy as np

import flexjoint
from _results import capture
from flexjoint.control import make_controller
from flexjoint.sim import Measurement


def main():
    rng = np.random.default_rng(0)
    for rob in ("miro3", "panda"):
        m = flexjoint.load_robot(rob); n = m.n
        ctrls = {(name, d): make_controller(name, m, delay_samples=d) for name in ("cascaded", "adaptive") for d in (0, 3)}
        N = 4000
        meas = []
        for _ in range(64):
            me = Measurement(n); me.buf[0] = m.q_home + 1e-3 * rng.standard_normal(n); me.buf[1] = rng.normal(0, 5, n)
            me.buf[2] = rng.normal(0, .1, n); me.buf[3] = rng.normal(0, 1, n); meas.append(me)
        ref = np.zeros((5, n)); ref[0] = m.q_home
        times = {k: [] for k in ctrls}
        for k, c in ctrls.items():
            for j in range(200): c.step(0.0, meas[j % 64], ref)
        for rep in range(5):
            for k, c in ctrls.items():
                for j in range(N):
                    t0 = time.perf_counter_ns(); c.step(0.0, meas[j % 64], ref); times[k].append(time.perf_counter_ns() - t0)
        for k, v in times.items():
            print(rob, k, "median us", np.median(v) / 1e3, "p99", np.percentile(v, 99) / 1e3)


if __name__ == "__main__":
    with capture("bench_delay_step"):
        main()
