"""Warm ``reproduce``: figures drawn by the run workers as runs finish vs a second pool afterwards.

Each measurement is a fresh process running ``flexjoint.report.reproduce.reproduce(out,
fresh=True)`` (numba's cache warm: run the command once before). Variant ``after``: the figures
are drawn in a separate process pool once every run is done (the behaviour before the
follow-ups); ``overlap``: the run workers draw an experiment's figures as soon as its runs are
saved (``run_jobs(after=...)``, the default). The variants alternate, ``--repeat`` times each;
printed: wall time, CPU time (user+sys of the process and its workers), and the simulation
phase's wall time from ``summary.json``; and whether the ``summary.json`` numbers are the same.

Run: ``python benchmarks/bench_reproduce_figures.py [--repeat 2] [--horizon H]``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

CHILD = r"""
import json, resource, sys, time
from pathlib import Path
import flexjoint.report.figure_jobs as FJ
from flexjoint.report.reproduce import reproduce

if __name__ == "__main__":
    variant, out, horizon = sys.argv[1], sys.argv[2], (float(sys.argv[3]) if sys.argv[3] != "none" else None)
    if variant == "after":
        FJ.figure_followups = lambda *a, **k: []
    w0 = time.perf_counter()
    s = reproduce(out, fresh=True, show_progress=False, horizon=horizon)
    w = time.perf_counter() - w0
    ru = [resource.getrusage(r) for r in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)]
    cpu = sum(r.ru_utime + r.ru_stime for r in ru)
    print(json.dumps({"wall": w, "cpu": cpu, "sim_wall": s["simulation_wall_time_s"]}))
"""


def _strip(x):
    if isinstance(x, dict):
        return {k: _strip(v) for k, v in x.items() if "wall_time" not in k and k not in ("software", "reused_runs")}
    if isinstance(x, list):
        return [_strip(v) for v in x]
    return x


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--horizon", type=float, default=None, help="cap every run (s), for a quick check")
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench_repro_"))
    script = tmp / "child.py"
    script.write_text(CHILD)
    res: dict[str, list] = {"after": [], "overlap": []}
    summaries = {}
    for i in range(a.repeat):
        for v in ("after", "overlap"):
            out = tmp / f"{v}{i}"
            p = subprocess.run([sys.executable, str(script), v, str(out), str(a.horizon or "none")],
                               capture_output=True, text=True, check=True)
            r = json.loads(p.stdout.strip().splitlines()[-1])
            res[v].append(r)
            summaries[v] = _strip(json.loads((out / "summary.json").read_text()))
            print(f"{v:>8} #{i + 1}: wall {r['wall']:.2f} s, CPU {r['cpu']:.2f} s (simulation phase {r['sim_wall']:.2f} s)",
                  flush=True)
    for v, rs in res.items():
        print(f"{v:>8}: best wall {min(r['wall'] for r in rs):.2f} s, best CPU {min(r['cpu'] for r in rs):.2f} s")
    print("summary.json numbers identical:", summaries["after"] == summaries["overlap"])


if __name__ == "__main__":
    from _results import capture

    with capture("bench_reproduce_figures"):
        main()
