"""The ahead-of-time build of flexjoint's run entry points (what ``pip install`` runs, setup.py).

Registers, for each module of :data:`flexjoint.compiler.aot.MODULES`, its workload: 16 samples
of every ``flexjoint reproduce`` run of that module's controller (paper scenario) and two calls of
its ``Controller.step()``, so that the build compiles exactly the entry points, for exactly the
argument types, those runs and a Python loop use
(:func:`flexjoint.compiler.aot.register_workload`).

``python -m flexjoint.experiments.aot_build build --out DIR [--jobs N]``: build every module into
DIR; ``_one CONTROLLER FILE``: one module (what ``build`` runs in a process per module).
"""

from __future__ import annotations

import sys
import time
from functools import partial

from ..compiler import aot

__all__ = ["paper_workload", "main"]


def paper_workload(controller: str, samples: int = 16) -> None:
    """Simulate ``samples`` samples of every ``reproduce`` run of ``controller`` (paper scenario).

    Parameters
    ----------
    controller : str
        ``"pid"``, ``"cascaded"`` or ``"adaptive"``.
    samples : int
        Samples per run.
    """
    import numpy as np

    from ..sim import Measurement
    from ..sim.loop import simulate
    from .paper import get_experiments
    from .jobs import build_run
    from .spec import expand_runs

    jobs, _ = expand_runs(get_experiments(), "paper")
    for job in jobs:
        if job.key.controller != controller:
            continue
        plant, ctrl, traj, _sc, sens, rate, u_max = build_run(job)
        simulate(plant, ctrl, traj, samples / rate, rate_hz=rate, sensors=sens, u_max=u_max)
        # Controller.step() from Python (the library's own loop, a user's script), on the
        # measurement and reference types flexjoint makes
        ctrl.reset(0.0)
        model = plant.model
        q0 = np.asarray(model.q_home, float)
        meas = Measurement.from_arrays(q0, np.zeros(model.n), np.zeros(model.n), np.zeros(model.n), 0.0)
        for k in range(2):
            ctrl.step(k / rate, meas, traj.evaluate(k / rate))


for _controller in dict.fromkeys(aot.MODULES.values()):
    aot.register_workload(_controller, partial(paper_workload, _controller))


def main(argv=None) -> int:
    """``build --out DIR [--jobs N]``: build every module; ``_one CONTROLLER FILE``: one module.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default: the command line's).
    """
    import argparse

    ap = argparse.ArgumentParser(prog="python -m flexjoint.experiments.aot_build",
                                 description="Compile flexjoint's run entry points ahead of time.")
    sub = ap.add_subparsers(dest="cmd", required=True)
    b = sub.add_parser("build", help="build every module into --out")
    b.add_argument("--out", required=True)
    b.add_argument("--jobs", "-j", type=int, default=2)
    o = sub.add_parser("_one")
    o.add_argument("controller")
    o.add_argument("out")
    a = ap.parse_args(argv)
    if a.cmd == "_one":
        print(f"{a.out}: {aot.build_one(a.controller, a.out):.1f} s", flush=True)
        return 0
    t0 = time.perf_counter()
    res = aot.build(a.out, "flexjoint.experiments.aot_build", a.jobs)
    for m, r in res.items():
        print(f"{m}: rc {r['rc']}, {r['wall_s']} s {r['stderr']}")
    print(f"built in {time.perf_counter() - t0:.1f} s")
    return max(r["rc"] for r in res.values())


if __name__ == "__main__":
    sys.exit(main())
