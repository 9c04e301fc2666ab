"""Figure drawing cost (vectorised decimation, fixed title height, rc styling) against the straightforward code.

Uses the saved runs of a ``flexjoint reproduce`` directory (``--dir``; without it a fresh
reproduction is made in a temporary directory first). Prints, in the same run:

1. ``envelope`` per call on every saved trace of the longest run (loop vs vectorised, CPU time),
   and that both give the same points;
2. drawing every figure of the reproduction in this process (CPU and wall time, alternating,
   best of ``--repeat`` per figure, summed), in modes: "reference" = the straightforward code
   (per-bucket loop, matplotlib's automatic title placement, ``grid()``/``tick_params()`` per
   axes, Pillow's PNG encoder), "rc-off" = the current code without the rc styling and fixed empty
   label positions (``figures._RC_STYLE = False``), "pil-png" = without our PNG writer
   (``figures._FAST_PNG = False``), optionally "git:REF"
   (``--git-ref main``: that commit's figures.py), and "after" = the current code; and that every
   mode's PNGs are pixel-identical to "after"'s.

Run: ``python benchmarks/bench_figures.py --dir results [--git-ref main] [--repeat 3]``.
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
    ap.add_argument("--git-ref", default=None, help="also draw with this commit's figures.py (e.g. main)")
    a = ap.parse_args()
    d = a.dir
    if d is None:
        d = Path(tempfile.mkdtemp(prefix="bench_figures_")) / "results"
        subprocess.run([sys.executable, "-m", "flexjoint", "reproduce", "--out", str(d), "--no-progress"],
                       check=True)
    import flexjoint.report.envelope as E
    import flexjoint.report.figures as F
    from flexjoint.experiments.paper import get_experiments
    from flexjoint.report.figure_jobs import draw_figures
    from flexjoint.report.runs import load_runs, report_columns

    plan = json.loads((d / "plan.json").read_text())
    exps = get_experiments(plan["experiments"])
    mapping = plan["mapping"]
    ids = [r for m in mapping.values() for r in m.values()]
    runs = load_runs(d / "runs", ids, columns=report_columns(exps))

    # 1. envelope on the longest run's traces
    longest = max((r for r in runs.values() if r is not None), key=lambda r: r.t.size)
    traces = [x[:, j] if x.ndim == 2 else x for x in longest.signals.values() for j in range(x.shape[1] if x.ndim == 2 else 1)]
    res = {}
    for name, fn in (("loop", E._envelope_loop), ("vectorised", E.envelope)) * a.repeat:
        c0, _ = _clock()
        out = [fn(longest.t, np.asarray(y, float)) for y in traces]
        c = time.process_time() - c0
        res[name] = min(res.get(name, np.inf), c)
        res[name + "_out"] = out
    same = all(np.array_equal(p[0], q[0]) and np.array_equal(p[1], q[1], equal_nan=True)
               for p, q in zip(res["loop_out"], res["vectorised_out"]))
    print(f"envelope: {len(traces)} traces of {longest.t.size} samples -> {E.MAX_POINTS} points: "
          f"loop {1e3 * res['loop'] / len(traces):.2f} ms/trace, vectorised {1e3 * res['vectorised'] / len(traces):.3f} "
          f"ms/trace ({res['loop'] / max(res['vectorised'], 1e-9):.0f}x); identical output: {same}")

    # 2. every figure, drawn serially in this process, in each mode: figure by figure, the modes
    #    alternating, best of --repeat per figure and mode (robust to a noisy machine), summed
    from flexjoint.report.figure_jobs import _draw_one

    modes = _modes(F, E, a.git_ref)
    tasks = [(exp, fs) for exp in exps for fs in exp.figures]
    dirs = {name: Path(tempfile.mkdtemp(prefix=f"figs_{name.replace(':', '_')}_")) for name in modes}
    best = {name: np.full((len(tasks), 2), np.inf) for name in modes}
    pngs = {name: [] for name in modes}
    draw_figures(exps[:1], mapping, runs, d / "runs", dirs["after"], plan["scenario"], workers=1)  # warm-up
    for i, (exp, fs) in enumerate(tasks):
        for k in range(a.repeat):
            for name, setup in (modes.items() if k % 2 == 0 else reversed(modes.items())):
                restore = setup()
                try:
                    c0, w0 = _clock()
                    out = _draw_one(exp, fs, mapping[exp.id], d / "runs", dirs[name], plan["scenario"], runs)
                    c, w = time.process_time() - c0, time.perf_counter() - w0
                finally:
                    restore()
                best[name][i] = np.minimum(best[name][i], (c, w))
                if k == 0:
                    pngs[name].extend(out)
    import matplotlib.image as mpimg

    n = len(pngs["after"])
    best = {name: v.sum(axis=0) for name, v in best.items()}
    for name in modes:
        c, w = best[name]
        print(f"draw {n} figures serially, {name:>9}: CPU {c:.2f} s, wall {w:.2f} s"
              + ("" if name == "after" else f"  (after/this CPU: {best['after'][0] / c:.2f})"))
    for name in modes:
        if name == "after":
            continue
        diff = [p.name for p, q in zip(pngs[name], pngs["after"])
                if p.name != q.name or not np.array_equal(mpimg.imread(p), mpimg.imread(q))]
        print(f"PNGs pixel-identical, {name} vs after: {not diff}" + (f" (differ: {diff})" if diff else ""))


def _modes(F, E, git_ref):
    """name -> set-up returning its undo. "reference": the straightforward code path (per-bucket
    decimation loop, matplotlib's automatic title height, grid()/tick_params() per axes, Pillow's
    PNG encoder); "rc-off" / "pil-png": the current code with only F._RC_STYLE / F._FAST_PNG
    switched off; "after": the
    current code; with --git-ref, also "git:REF": REF's figures.py loaded as a module."""

    def patch(**kw):
        def setup():
            old = {k: getattr(F, k) for k in kw}
            for k, v in kw.items():
                setattr(F, k, v)
            return lambda: [setattr(F, k, v) for k, v in old.items()]
        return setup

    modes = {"reference": patch(envelope=E._envelope_loop, _RC={}, _RC_STYLE=False, _FAST_PNG=False),
             "rc-off": patch(_RC_STYLE=False), "pil-png": patch(_FAST_PNG=False)}
    if git_ref:
        import importlib.util

        src = subprocess.run(["git", "-C", str(Path(F.__file__).parent), "show", f"{git_ref}:./figures.py"],
                             capture_output=True, text=True, check=True).stdout
        spec = importlib.util.spec_from_loader("flexjoint.report._figures_git", loader=None)
        G = importlib.util.module_from_spec(spec)
        G.__package__ = "flexjoint.report"
        exec(compile(src, f"{git_ref}:figures.py", "exec"), G.__dict__)
        modes[f"git:{git_ref}"] = patch(draw_figure=G.draw_figure)  # figure_jobs.py looks draw_figure up per call
    modes["after"] = lambda: (lambda: None)
    return modes


if __name__ == "__main__":
    from _results import capture

    with capture("bench_figures"):
        main()
