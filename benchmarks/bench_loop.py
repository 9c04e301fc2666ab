"""Cost per sample of a whole compiled run (controller + plant + sensors + logging), per controller.

Runs C1 (pid), C2 (cascaded) and C3 (adaptive) on miro3's periodic trajectory in the ``paper``
scenario (filtered, noisy sensors; a run like the reproduction's) for ``--duration`` simulated
seconds through :func:`flexjoint.sim.simulate`, best of ``--repeat`` in one process, and prints
µs per sample and the real-time factor. Each checkout runs in its own subprocess; with
``--src NAME=PATH`` another checkout's ``src`` (put first on ``PYTHONPATH``) is measured too,
alternating with this one ``--rounds`` times (the machine is shared: compare within one run)::

    python benchmarks/bench_loop.py --src base=/tmp/base/src --rounds 2

The ahead-of-time kernels are used where built and current (``flexjoint --kernels``); a
checkout without them warms numba's cache in an unmeasured first run.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from collections import defaultdict

CONTROLLERS = ("pid", "cascaded", "adaptive")

_CHILD = r"""
import json, sys, time
import flexjoint
from flexjoint.control import make_controller
from flexjoint.sim import Plant, get_scenario, simulate
from flexjoint.trajectory import periodic
name, dur, reps = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
m = flexjoint.load_robot("miro3"); sc = get_scenario("paper")
def run(d):
    ctrl = make_controller(name, m)
    t0 = time.perf_counter()
    simulate(Plant(sc.plant_model(m)), ctrl, periodic(m.q_home), d, rate_hz=sc.rate_hz, sensors=sc.sensors,
             u_max=sc.u_max(m))
    return time.perf_counter() - t0
run(0.01)  # (numba's cache or the compiled module loaded, not timed)
best = min(run(dur) for _ in range(reps))
print(json.dumps({"us": best / (dur * sc.rate_hz) * 1e6, "rt": dur / best}))
"""


def measure(src: str | None, name: str, duration: float, repeat: int) -> dict:
    env = dict(os.environ)
    if src:
        env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    p = subprocess.run([sys.executable, "-c", _CHILD, name, str(duration), str(repeat)], env=env,
                       capture_output=True, text=True)
    if p.returncode != 0:
        raise SystemExit(f"{name} ({src or 'this'}) failed:\n{p.stderr[-2000:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0, help="simulated seconds per run")
    ap.add_argument("--repeat", type=int, default=3, help="runs per process (best taken)")
    ap.add_argument("--rounds", type=int, default=1, help="alternations of the checkouts")
    ap.add_argument("--src", action="append", default=[], metavar="NAME=PATH", help="another checkout's src")
    a = ap.parse_args()
    checkouts = [("this", None)] + [tuple(s.split("=", 1)) for s in a.src]
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = float("nan")
    print(f"load average {load:.2f}; miro3, periodic, scenario paper, {a.duration:g} s at 3 kHz, best of "
          f"{a.repeat} x {a.rounds} rounds")
    best: dict = defaultdict(lambda: {"us": float("inf")})
    for _ in range(a.rounds):
        for who, src in checkouts:
            for name in CONTROLLERS:
                r = measure(src, name, a.duration, a.repeat)
                if r["us"] < best[who, name]["us"]:
                    best[who, name] = r
    print(f"{'controller':10s}" + "".join(f"{who:>24s}" for who, _ in checkouts))
    for name in CONTROLLERS:
        row = f"{name:10s}"
        for who, _ in checkouts:
            r = best[who, name]
            row += f"{r['us']:12.2f} us {r['rt']:6.0f}x rt"
        if len(checkouts) > 1:
            row += "   this/" + "/".join(w for w, _ in checkouts[1:]) + " = " + ", ".join(
                f"{best['this', name]['us'] / best[w, name]['us']:.3f}" for w, _ in checkouts[1:])
        print(row)


if __name__ == "__main__":
    from _results import capture

    with capture("bench_loop"):
        main()
