"""Cold start: a first run with an empty numba cache vs the same run warm, and what compiles.

Runs each command twice in a subprocess with ``NUMBA_CACHE_DIR`` set to a fresh empty directory
(with it set, numba neither reads nor writes the ``__pycache__`` caches next to the sources): the
first run compiles every kernel it uses (cold), the second loads them from that cache (warm).
Every numba compile of every process (the CLI and its worker processes) is recorded through
numba's event API (``numba:compile``): function, argument types, total time and self time
(total minus the compiles nested in it). Prints cold and warm wall and CPU (user+sys, children
included) side by side, the compile count, and the top compiles by self time.

With the ahead-of-time kernels that ``pip install`` builds (flexjoint.compiler.aot), the cold run
compiles nothing; ``--jit`` adds each command with them switched off (``FLEXJOINT_AOT=0``: numba
compiles everything, as before), side by side. The first line printed is ``flexjoint --kernels``
(which says whether the kernels are built and current).

Run: ``python benchmarks/bench_coldstart.py [--what simulate,reproduce] [--jit] [--top 25] [--json F]
[--env FLEXJOINT_PARALLEL_COMPILE=0]`` (the last: no helper process and no compile claims, i.e.
one process compiles everything it needs, as before flexjoint.compiler.warmup; run both in one session
to compare on a noisy machine).
Targets: cold simulate ≤ 12 s and ≤ 3× warm; cold reproduce ≤ 40 s; warm
reproduce ≤ 15 s.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: installed into every Python process of the measured command (via PYTHONPATH): appends one
#: JSON line per numba compile to $FJ_COMPILE_LOG
_HOOK = r'''
import os as _os
if _os.environ.get("FJ_COMPILE_LOG"):
    import json as _json
    import time as _time
    from numba.core import event as _event

    class _CompileLog(_event.Listener):
        def __init__(self):
            self.stack = []

        def on_start(self, ev):
            f = ev.data["dispatcher"].py_func
            self.stack.append([_time.perf_counter(), 0.0, f"{f.__module__}.{f.__qualname__}"])

        def on_end(self, ev):
            t0, child, _ = self.stack.pop()
            dt = _time.perf_counter() - t0
            if self.stack:
                self.stack[-1][1] += dt
            d = ev.data["dispatcher"]
            f = d.py_func
            rec = {"fn": f"{f.__module__}.{f.__qualname__}", "args": str(ev.data["args"]),
                   "total": dt, "self": dt - child, "pid": _os.getpid(),
                   "parent": self.stack[-1][2] if self.stack else None}
            with open(_os.environ["FJ_COMPILE_LOG"], "a") as fh:
                fh.write(_json.dumps(rec) + "\n")

    _event.register("numba:compile", _CompileLog())
'''

COMMANDS = {
    "simulate": lambda out: ["flexjoint", "simulate", str(ROOT / "examples/periodic_cascaded.toml"),
                             "--out", str(out / "sim")],
    "reproduce": lambda out: ["flexjoint", "reproduce", "--out", str(out / "repro"), "--no-progress"],
}


def _exe(cmd):
    """The CLI next to this interpreter (the venv's), else from PATH."""
    cand = Path(sys.executable).parent / cmd[0]
    return [str(cand) if cand.exists() else cmd[0]] + cmd[1:]


def run_once(cmd, cache_dir, hook_dir, log, extra_env=None):
    env = dict(os.environ, **(extra_env or {}))
    env["NUMBA_CACHE_DIR"] = str(cache_dir)
    env["FJ_COMPILE_LOG"] = str(log)
    env["PYTHONPATH"] = str(hook_dir) + os.pathsep + env.get("PYTHONPATH", "")
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    p = subprocess.run(_exe(cmd), env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    if p.returncode != 0:
        print(p.stdout[-3000:])
        raise SystemExit(f"{cmd} failed ({p.returncode})")
    recs = [json.loads(line) for line in Path(log).read_text().splitlines()] if Path(log).exists() else []
    return {"wall": wall, "cpu": cpu, "compiles": recs}


def summarise(recs):
    by = defaultdict(lambda: [0, 0.0])
    for r in recs:
        by[r["fn"]][0] += 1
        by[r["fn"]][1] += r["self"]
    return sorted(by.items(), key=lambda kv: -kv[1][1])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--what", default="simulate,reproduce")
    ap.add_argument("--top", type=int, default=25)
    ap.add_argument("--json", default=None, help="write all records to this file")
    ap.add_argument("--keep", default=None, help="copy each run's summary.json into this directory")
    ap.add_argument("--env", action="append", default=[], metavar="KEY=VALUE",
                    help="extra environment of the measured command, e.g. FLEXJOINT_PARALLEL_COMPILE=0 "
                         "(no helper process, no compile claims: the baseline) or NUMBA_OPT=0")
    ap.add_argument("--jit", action="store_true",
                    help="also measure each command with the ahead-of-time kernels switched off "
                         "(FLEXJOINT_AOT=0: numba compiles everything, the baseline), side by side")
    a = ap.parse_args()
    extra = dict(kv.split("=", 1) for kv in a.env)
    v = subprocess.run(_exe(["flexjoint", "--kernels"]), capture_output=True, text=True).stdout
    print(" ".join(v.split()))
    whats = a.what.split(",")
    if a.jit:
        whats = [w2 for w in whats for w2 in (w, w + "+jit")]
    results = {}
    with tempfile.TemporaryDirectory(prefix="fj_cold_") as tmp:
        tmp = Path(tmp)
        (tmp / "hook").mkdir()
        (tmp / "hook" / "sitecustomize.py").write_text(_HOOK)
        for what in whats:
            env = dict(extra, FLEXJOINT_AOT="0") if what.endswith("+jit") else extra
            cache = tmp / f"cache_{what}"
            cache.mkdir()
            res = {}
            for phase in ("cold", "warm"):
                out = tmp / f"out_{what}_{phase}"
                out.mkdir()
                res[phase] = run_once(COMMANDS[what.split("+")[0]](out), cache, tmp / "hook",
                                      tmp / f"log_{what}_{phase}.jsonl", env)
                if a.keep:
                    import shutil

                    Path(a.keep).mkdir(parents=True, exist_ok=True)
                    for s in out.glob("*/summary.json"):
                        shutil.copy(s, Path(a.keep) / f"summary_{what}_{phase}.json")
            results[what] = res
    if extra:
        print("environment:", " ".join(a.env))
    print(f"{'command':<14} {'phase':<5} {'wall s':>8} {'cpu s':>8} {'compiles':>9} {'compile self s':>15}")
    for what, res in results.items():
        for phase in ("cold", "warm"):
            r = res[phase]
            print(f"{what:<14} {phase:<5} {r['wall']:8.1f} {r['cpu']:8.1f} {len(r['compiles']):9d} "
                  f"{sum(c['self'] for c in r['compiles']):15.1f}")
        print(f"{what:<14} cold/warm wall ratio {res['cold']['wall'] / res['warm']['wall']:.2f}")
    for what, res in results.items():
        recs = res["cold"]["compiles"]
        pids = {r["pid"] for r in recs}
        print(f"\n{what} cold: {len(recs)} compiles in {len(pids)} process(es); top {a.top} by self time "
              f"(count, self s; a count > 1 is several specialisations or several processes)")
        for fn, (cnt, s) in summarise(recs)[: a.top]:
            print(f"  {s:7.2f} s  x{cnt:<3d} {fn}")
        top = [r for r in recs if r["parent"] is None and r["total"] > 0.2]
        print(f"  compiled from Python (top level, > 0.2 s incl. nested): "
              + ", ".join(f"{r['fn'].split('.')[-1]} {r['total']:.1f} s" for r in top))
        dup = defaultdict(int)
        for r in recs:
            dup[(r["fn"], r["args"])] += 1
        again = {k: v for k, v in dup.items() if v > 1}
        if again:
            print(f"  same function and argument types compiled more than once (processes or overloads): {len(again)}")
            for (fn, _), v in sorted(again.items(), key=lambda kv: -kv[1])[:10]:
                print(f"    x{v} {fn}")
    if a.json:
        Path(a.json).write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    from _results import capture

    with capture("bench_coldstart"):
        main()
