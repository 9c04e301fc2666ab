"""Fill numba's cache with every kernel ``flexjoint reproduce`` uses, ahead of a first run.

``python -m flexjoint.experiments.prefill [-j 2]`` (install / image build): a first run afterwards
is warm. The processes share compiles through :mod:`flexjoint.compiler.warmup`'s claims.
"""

from __future__ import annotations

import time


def _prefill_one(job, samples: int) -> tuple[str, float]:
    from ..sim.loop import simulate
    from .jobs import build_run

    t0 = time.process_time()
    plant, ctrl, traj, _sc, sensors, rate, u_max = build_run(job)
    simulate(plant, ctrl, traj, samples / rate, rate_hz=rate, sensors=sensors, u_max=u_max)
    return job.run_id, time.process_time() - t0


def prefill(jobs=None, workers: int = 2, samples: int = 16) -> list:
    """Compile (into numba's cache) every kernel ``jobs`` use by simulating each for ``samples``
    samples in ``workers`` processes (compile claims share the work); default jobs: those of
    ``flexjoint reproduce`` (which include ``examples/periodic_cascaded.toml``'s). Returns
    ``[(run_id, cpu s)]``. A later first run then loads everything from the cache.

    Parameters
    ----------
    jobs : sequence of RunJob, optional
        The runs (default: ``flexjoint reproduce``'s).
    workers : int
        Processes.
    samples : int
        Samples simulated per run.
    """
    from concurrent.futures import ProcessPoolExecutor
    import multiprocessing as mp

    if jobs is None:
        from .paper import get_experiments
        from .spec import expand_runs

        jobs, _ = expand_runs(get_experiments(), "paper")
    first, rest, seen = [], [], set()
    for j in jobs:  # one job of each controller first: the workers compile different kernels
        (rest if j.key.controller in seen else first).append(j)
        seen.add(j.key.controller)
    order = first + rest
    if workers <= 1:
        return [_prefill_one(j, samples) for j in order]
    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as ex:
        return list(ex.map(_prefill_one, order, [samples] * len(order)))


if __name__ == "__main__":  # run the package's module (its functions pickle by that name)
    import argparse

    from flexjoint.experiments import prefill as _pkg

    ap = argparse.ArgumentParser(prog="python -m flexjoint.experiments.prefill",
                                 description="Fill numba's cache with the kernels of flexjoint reproduce "
                                             "(a later first run is then warm).")
    ap.add_argument("--jobs", "-j", type=int, default=2, help="parallel processes")
    a = ap.parse_args()
    t_wall = time.perf_counter()
    for run_id, cpu in _pkg.prefill(workers=a.jobs):
        print(f"{cpu:7.1f} s cpu  {run_id}")
    print(f"prefilled in {time.perf_counter() - t_wall:.1f} s wall")
