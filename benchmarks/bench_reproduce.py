"""Warm ``flexjoint reproduce``: wall and CPU time, and where the wall time goes (target: ≤ 15 s).

Runs ``flexjoint reproduce --out <fresh dir> --no-progress`` (the console script next to this
interpreter, as a user runs it; a fresh output directory each time,
so nothing is reused) ``--repeat`` times with ``FLEXJOINT_TIMELINE`` set (see
:mod:`flexjoint._timeline`) and prints, per run: wall and CPU (user+sys of the command and its
worker processes), then a per-process timeline (worker boot, each run's build / simulate / Parquet
close / health assessment, each figure's load / draw / save, the report phases) and the totals
per phase. The numba cache must already be filled (run ``python -m flexjoint.experiments.prefill`` or one
reproduce first; ``--prefill`` does one unmeasured reproduce first).

Baseline in the same session (the machine is noisy): ``--src A=/path/to/other/src`` runs the
same command with ``PYTHONPATH`` pointing at another checkout's ``src`` (it comes before the
editable install), alternating with this checkout, e.g.::

    python benchmarks/bench_reproduce.py --repeat 2 --src base=/tmp/base/src --prefill

Other options: ``--keep DIR`` copies each run's ``summary.json`` there (to compare results with
``--compare``, which ignores wall times, the git commit and the reused/kept lists);
``--timeline`` prints every span, not just the per-phase totals.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run_once(src: str | None, out: Path, log: Path, extra_env=None) -> dict:
    env = dict(os.environ, **(extra_env or {}))
    env["FLEXJOINT_TIMELINE"] = str(log)
    if src:
        env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    exe = Path(sys.executable).parent / "flexjoint"  # the console script, as a user runs it
    cmd = ([str(exe)] if exe.exists() else [sys.executable, "-m", "flexjoint"]) + [
        "reproduce", "--out", str(out), "--no-progress"]
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    p = subprocess.run(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode != 0:
        print(p.stdout[-3000:])
        raise SystemExit(f"{cmd} failed ({p.returncode})")
    recs = [json.loads(x) for x in log.read_text().splitlines()] if log.exists() else []
    return {"wall": wall, "user": r1.ru_utime - r0.ru_utime, "sys": r1.ru_stime - r0.ru_stime, "spans": recs,
            "t_start": time.time() - wall}


def show_timeline(recs, t_start: float, full: bool) -> None:
    if not recs:
        print("  (no timeline: this checkout does not write one)")
        return
    pids = sorted({r["pid"] for r in recs}, key=lambda p: min(r["t0"] for r in recs if r["pid"] == p))
    names = {p: ("parent" if i == 0 else f"worker{i}") for i, p in enumerate(pids)}
    if full:
        for r in sorted(recs, key=lambda r: r["t0"]):
            what = r.get("run") or r.get("figure") or ""
            cpu = f"{r['cpu']:6.2f}" if r.get("cpu") is not None else "     -"
            print(f"  {names[r['pid']]:<8} {r['t0'] - t_start:7.2f} → {r['t1'] - t_start:7.2f}  "
                  f"wall {r['t1'] - r['t0']:6.2f} cpu {cpu}  {r['name']:<20} {what[:60]}")
    tot = defaultdict(lambda: [0, 0.0, 0.0])
    for r in recs:
        t = tot[r["name"]]
        t[0] += 1
        t[1] += r["t1"] - r["t0"]
        t[2] += r.get("cpu") or 0.0
    print(f"  {'phase':<26} {'n':>3} {'wall s':>8} {'cpu s':>8}")
    for k, (n, w, c) in sorted(tot.items(), key=lambda kv: -kv[1][1]):
        print(f"  {k:<26} {n:3d} {w:8.2f} {c:8.2f}")
    for p in pids[1:]:
        rr = sorted((r for r in recs if r["pid"] == p), key=lambda r: r["t0"])
        spans, busy_to = [], None  # union of the spans (nested ones merged)
        for r in rr:
            if spans and r["t0"] <= spans[-1][1]:
                spans[-1][1] = max(spans[-1][1], r["t1"])
            else:
                spans.append([r["t0"], r["t1"]])
        busy = sum(b - a for a, b in spans)
        first, last = spans[0][0] - t_start, spans[-1][1] - t_start
        cpu = sum(r.get("cpu") or 0.0 for r in rr if r["name"] not in ("savefig",))
        print(f"  {names[p]}: alive {first:.2f} → {last:.2f} s, busy {busy:.2f} s, idle {last - first - busy:.2f} s "
              f"between tasks, cpu in tasks {cpu:.2f} s")


def compare(a: Path, b: Path) -> list[str]:
    """Differences between two summary.json files, ignoring times, git commit and resume info."""
    skip = {"wall_time_s", "simulation_wall_time_s", "git_commit", "reused_runs", "kept_experiments"}

    def strip(x):
        if isinstance(x, dict):
            return {k: strip(v) for k, v in x.items() if k not in skip}
        if isinstance(x, list):
            return [strip(v) for v in x]
        return x

    sa, sb = strip(json.loads(a.read_text())), strip(json.loads(b.read_text()))
    diffs = []

    def walk(x, y, path):
        if type(x) is not type(y):
            diffs.append(f"{path}: {x!r} vs {y!r}")
        elif isinstance(x, dict):
            for k in sorted(set(x) | set(y)):
                if k not in x or k not in y:
                    diffs.append(f"{path}/{k}: only in {'first' if k in x else 'second'}")
                else:
                    walk(x[k], y[k], f"{path}/{k}")
        elif isinstance(x, list):
            if len(x) != len(y):
                diffs.append(f"{path}: length {len(x)} vs {len(y)}")
            for i, (u, v) in enumerate(zip(x, y)):
                walk(u, v, f"{path}[{i}]")
        elif x != y:
            diffs.append(f"{path}: {x!r} vs {y!r}")

    walk(sa, sb, "")
    return diffs


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--src", action="append", default=[], metavar="NAME=PATH",
                    help="also run another checkout's src (PYTHONPATH), alternating with this one")
    ap.add_argument("--prefill", action="store_true", help="one unmeasured reproduce per checkout first")
    ap.add_argument("--timeline", action="store_true", help="print every span")
    ap.add_argument("--keep", default=None, help="copy each run's summary.json into this directory")
    ap.add_argument("--compare", nargs=2, default=None, metavar=("A", "B"),
                    help="only compare two summary.json files (ignoring times, git commit)")
    a = ap.parse_args()
    if a.compare:
        d = compare(Path(a.compare[0]), Path(a.compare[1]))
        print("\n".join(d) if d else "identical (ignoring wall times, git commit, reused/kept lists)")
        raise SystemExit(1 if d else 0)
    srcs = [("this", None)] + [tuple(s.split("=", 1)) for s in a.src]
    results = defaultdict(list)
    with tempfile.TemporaryDirectory(prefix="fj_repro_") as tmp:
        tmp = Path(tmp)
        if a.prefill:
            for name, src in srcs:
                run_once(src, tmp / f"prefill_{name}", tmp / f"prefill_{name}.jsonl")
        for i in range(a.repeat):
            for name, src in srcs:
                out = tmp / f"out_{name}_{i}"
                r = run_once(src, out, tmp / f"tl_{name}_{i}.jsonl")
                results[name].append(r)
                print(f"[{name} #{i + 1}] wall {r['wall']:.2f} s, cpu {r['user'] + r['sys']:.2f} s "
                      f"(user {r['user']:.2f}, sys {r['sys']:.2f})")
                show_timeline(r["spans"], r["t_start"], a.timeline)
                if a.keep:
                    Path(a.keep).mkdir(parents=True, exist_ok=True)
                    shutil.copy(out / "summary.json", Path(a.keep) / f"summary_{name}_{i}.json")
    print(f"\n{'checkout':<10} {'runs':>4} {'wall min':>9} {'wall mean':>10} {'cpu min':>8} {'cpu mean':>9}")
    for name, rs in results.items():
        w = [r["wall"] for r in rs]
        c = [r["user"] + r["sys"] for r in rs]
        print(f"{name:<10} {len(rs):4d} {min(w):9.2f} {sum(w) / len(w):10.2f} {min(c):8.2f} {sum(c) / len(c):9.2f}")
    print("target: warm reproduce ≤ 15 s wall")


if __name__ == "__main__":
    from _results import capture

    with capture("bench_reproduce"):
        main()
