"""Figure drawing cost: the vectorised min/max decimation against the per-bucket loop it replaced.

Uses the saved runs of a ``flexjoint reproduce`` directory (``--dir``; without it a fresh
reproduction is made in a temporary directory first). Prints, in the same run:

1. ``envelope`` per call on every saved trace of the longest run (loop vs vectorised, CPU time),
   and that both give the same points;
2. drawing every figure of the reproduction in this process (CPU and wall time, alternating,
   best of ``--repeat``): "before" = the per-bucket loop and matplotlib's automatic title
   placement, "after" = the vectorised decimation and a fixed title height; and that the PNGs
   are pixel-identical.

Run: ``python benchmarks/bench_figures.py --dir results``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def _clock():
    return time.process_time(), time.perf_counter()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dir", type=Path, default=None, help="a reproduce output directory (has plan.json, runs/)")
    ap.add_argument("--repeat", type=int, default=2)
    a = ap.parse_args()
    d = a.dir
    if d is None:
        d = Path(tempfile.mkdtemp(prefix="bench_figures_")) / "results"
        subprocess.run([sys.executable, "-m", "flexjoint.cli", "reproduce", "--out", str(d), "--no-progress"],
                       check=True)
    import flexjoint.report.figures as F
    from flexjoint.experiments.paper import get_experiments
    from flexjoint.report.build import draw_figures, load_runs, report_columns

    plan = json.loads((d / "plan.json").read_text())
    exps = get_experiments(plan["experiments"])
    mapping = plan["mapping"]
    ids = [r for m in mapping.values() for r in m.values()]
    runs = load_runs(d / "runs", ids, columns=report_columns(exps))

    # 1. envelope on the longest run's traces
    longest = max((r for r in runs.values() if r is not None), key=lambda r: r.t.size)
    traces = [x[:, j] if x.ndim == 2 else x for x in longest.signals.values() for j in range(x.shape[1] if x.ndim == 2 else 1)]
    res = {}
    for name, fn in (("loop", F._envelope_loop), ("vectorised", F.envelope)) * a.repeat:
        c0, _ = _clock()
        out = [fn(longest.t, np.asarray(y, float)) for y in traces]
        c = time.process_time() - c0
        res[name] = min(res.get(name, np.inf), c)
        res[name + "_out"] = out
    same = all(np.array_equal(p[0], q[0]) and np.array_equal(p[1], q[1], equal_nan=True)
               for p, q in zip(res["loop_out"], res["vectorised_out"]))
    print(f"envelope: {len(traces)} traces of {longest.t.size} samples -> {F.MAX_POINTS} points: "
          f"loop {1e3 * res['loop'] / len(traces):.2f} ms/trace, vectorised {1e3 * res['vectorised'] / len(traces):.3f} "
          f"ms/trace ({res['loop'] / max(res['vectorised'], 1e-9):.0f}x); identical output: {same}")

    # 2. every figure, drawn serially in this process
    new_env, new_rc = F.envelope, F._RC
    best = {}
    pngs = {}
    for name, fn, rc in (("before", F._envelope_loop, {}), ("after", new_env, new_rc)) * a.repeat:
        F.envelope, F._RC = fn, rc
        fig_dir = Path(tempfile.mkdtemp(prefix=f"figs_{name}_"))
        c0, w0 = _clock()
        figs = draw_figures(exps, mapping, runs, d / "runs", fig_dir, plan["scenario"], workers=1)
        c, w = time.process_time() - c0, time.perf_counter() - w0
        b = best.get(name)
        if b is None or c < b[0]:
            best[name] = (c, w)
        pngs[name] = sorted(p for v in figs.values() for p in v)
    F.envelope, F._RC = new_env, new_rc
    import matplotlib.image as mpimg

    ident = all(np.array_equal(mpimg.imread(p), mpimg.imread(q)) for p, q in zip(pngs["before"], pngs["after"]))
    n = len(pngs["before"])
    for name in ("before", "after"):
        c, w = best[name]
        print(f"draw {n} figures serially, {name:>6}: CPU {c:.2f} s, wall {w:.2f} s")
    print(f"PNGs pixel-identical: {ident}")


if __name__ == "__main__":
    main()
