"""The warm-``reproduce`` speed-ups keep results and behaviour: reading runs without pandas, the
figure workers' run cache, workers started early, workers that skip their teardown, the
console-script re-import skipped in spawned workers, the opt-in timeline."""

from __future__ import annotations

import json
import sys
import time
import types

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from flexjoint.experiments import expand_runs, get_experiments
from flexjoint.experiments.runner import run_jobs


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """fig3's two runs (short horizon), run in this process."""
    d = tmp_path_factory.mktemp("runs")
    jobs, mapping = expand_runs(get_experiments(["fig3"]), "paper", horizon=0.05, store_rate_hz=1000.0)
    infos = run_jobs(jobs, d, workers=1, show_progress=False)
    assert [i["status"] for i in infos] == ["ok"] * len(jobs)
    return d, jobs, mapping


def test_column_numpy_is_to_numpy(saved):
    """The buffer read gives pyarrow's to_numpy exactly (values, dtype, writeable flag), for
    one chunk, several chunks and an offset slice, float32 and float64 columns."""
    from flexjoint.sim.store import _column_numpy

    d, jobs, _ = saved
    tab = pq.ParquetFile(d / jobs[0].run_id / "signals.parquet").read()
    assert {str(tab.column(c).type) for c in tab.column_names} == {"float", "double"}
    n = tab.num_rows
    variants = [tab, pa.concat_tables([tab.slice(0, n // 3), tab.slice(n // 3)]), tab.slice(5, n - 10)]
    for t in variants:
        for c in t.column_names:
            a, b = t.column(c).to_numpy(), _column_numpy(t.column(c))
            assert a.dtype == b.dtype and a.shape == b.shape
            np.testing.assert_array_equal(a, b)
            assert a.flags.writeable == b.flags.writeable, (c, t.column(c).num_chunks)
    ints = pa.chunked_array([pa.array([1, 2, None])])  # not a plain float column: pyarrow's own conversion
    np.testing.assert_array_equal(_column_numpy(ints), ints.to_numpy())


def test_load_reads_the_same_arrays_without_pandas(saved):
    """RunResult.load (ParquetFile + buffer views) gives what pq.read_table + to_numpy gave, in
    a fresh process that then has neither pandas nor pyarrow.dataset imported."""
    import subprocess

    from flexjoint.sim import RunResult

    d, jobs, _ = saved
    for j in jobs:
        r = RunResult.load(d / j.run_id)
        tab = pq.read_table(d / j.run_id / "signals.parquet")
        np.testing.assert_array_equal(r.t, tab.column("t").to_numpy())
        for name in ("e_theta", "tau"):
            ref = np.stack([tab.column(f"{name}[{i}]").to_numpy() for i in (1, 2, 3)], axis=1)
            np.testing.assert_array_equal(r.signals[name], ref)
    code = (f"import sys; from flexjoint.sim import RunResult; RunResult.load({str(d / jobs[0].run_id)!r}, "
            "columns=['e_theta']); print('pandas' in sys.modules, 'pyarrow.dataset' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "False"]


def test_figure_run_cache_reuses_and_notices_changed_files(saved, tmp_path):
    import shutil

    from flexjoint.report import runs as build_runs

    d, jobs, _ = saved
    runs = tmp_path / "runs"
    shutil.copytree(d, runs)
    rid = jobs[0].run_id
    cache = {}
    a = build_runs.load_runs_cached(runs, [rid], ("e_theta",), cache=cache, size=None)[rid]
    b = build_runs.load_runs_cached(runs, [rid], ("e_theta",), cache=cache, size=None)[rid]
    assert a is b  # unchanged files: the same object
    c = build_runs.load_runs_cached(runs, [rid], ("e_theta", "tau"), cache=cache, size=None)[rid]
    assert c is not a and "tau" in c.signals  # a column it lacked: read again
    m = json.loads((runs / rid / "meta.json").read_text())
    m["status"] = "diverged"
    (runs / rid / "meta.json").write_text(json.dumps(m))  # the run changed on disk
    e = build_runs.load_runs_cached(runs, [rid], ("e_theta",), cache=cache, size=None)[rid]
    assert e is not c and e.status == "diverged"
    small = {}
    for r in [j.run_id for j in jobs]:
        build_runs.load_runs_cached(runs, [r], ("e_theta",), cache=small, size=1)
    assert len(small) == 1  # bounded


def test_light_spawn_hides_only_the_console_script(monkeypatch):
    from flexjoint import cli
    from flexjoint.experiments.pool import _light_spawn

    script = types.ModuleType("__main__")
    script.__file__ = "/venv/bin/flexjoint"
    script.__spec__ = None
    script.main, script.sys = cli.main, sys
    monkeypatch.setitem(sys.modules, "__main__", script)
    with _light_spawn():
        assert not hasattr(script, "__file__")
    assert script.__file__ == "/venv/bin/flexjoint"

    def own():  # a user's script with its own functions: left alone
        pass

    own.__module__ = "__main__"
    script.own = own
    with _light_spawn():
        assert script.__file__ == "/venv/bin/flexjoint"


def _exit_codes(procs, timeout: float) -> list:
    """Each worker's exit code, waiting up to ``timeout`` s for it to exit.

    Not ``Process.join``: the executor's manager thread joins the same processes, and when its
    ``waitpid`` reaps a worker first, ``join`` in this thread gets ECHILD and returns at once with
    ``exitcode`` still None, until the manager thread has stored the code (seen here about once in
    ten runs: a race of two joiners, not a worker that hangs). So: wait for the process's sentinel
    (it is ready once the process has ended), then for the code to be stored."""
    from multiprocessing.connection import wait

    codes = []
    for p in procs:
        wait([p.sentinel], timeout)
        t_end = time.monotonic() + 10.0
        while p.exitcode is None and wait([p.sentinel], 0) and time.monotonic() < t_end:
            time.sleep(0.01)
        codes.append(p.exitcode)
    return codes


def _stacks(procs) -> str:
    """The Python stacks of the workers still alive (gdb, when there is one), for the failure
    message: a worker that does not exit is a bug to see, not to wait out."""
    import shutil
    import subprocess

    out = []
    for p in procs:
        if p.exitcode is None and shutil.which("gdb"):
            r = subprocess.run(["gdb", "-p", str(p.pid), "-batch", "-ex", "thread apply all py-bt",
                                "-ex", "thread apply all bt 15"], capture_output=True, text=True, timeout=120)
            out.append(f"worker {p.pid}:\n{r.stdout[-6000:]}")
    return "\n".join(out)


def test_early_workers_run_the_reproduction_and_exit(tmp_path):
    """reproduce(pool=start_workers(...)): the same summary as in process; the workers are gone
    (exit code 0, they skip the interpreter teardown); with every run reused the early pool is
    shut down unused."""
    from flexjoint.report.reproduce import reproduce, start_workers

    pool = start_workers(2, only=["fig3"])
    procs = list(pool.executor._processes.values())
    assert len(procs) == 2
    a = reproduce(tmp_path / "a", only=["fig3"], horizon=0.05, show_progress=False, pool=pool)
    # (a worker still booting, i.e. importing, on a loaded machine exits after it)
    assert _exit_codes(procs, 300.0) == [0, 0], _stacks(procs)
    b = reproduce(tmp_path / "b", only=["fig3"], horizon=0.05, workers=1, show_progress=False)
    assert a["experiments"] == b["experiments"]
    assert sorted(p.name for p in (tmp_path / "a" / "figures").iterdir()) == \
        sorted(p.name for p in (tmp_path / "b" / "figures").iterdir())
    pool = start_workers(2, only=["fig3"])
    procs = list(pool.executor._processes.values())
    c = reproduce(tmp_path / "a", only=["fig3"], horizon=0.05, show_progress=False, pool=pool)
    assert len(c["reused_runs"]) == 2
    assert None not in _exit_codes(procs, 20.0), _stacks(procs)
    assert start_workers(1) is None


def test_timeline_is_opt_in(tmp_path, monkeypatch):
    from flexjoint import _timeline as tl

    monkeypatch.delenv("FLEXJOINT_TIMELINE", raising=False)
    with tl.span("x"):
        pass
    f = tmp_path / "tl.jsonl"
    monkeypatch.setenv("FLEXJOINT_TIMELINE", str(f))
    with tl.span("simulate", run="r1"):
        sum(range(1000))
    (rec,) = [json.loads(x) for x in f.read_text().splitlines()]
    assert rec["name"] == "simulate" and rec["run"] == "r1" and rec["t1"] >= rec["t0"] and rec["cpu"] >= 0
    assert abs(tl.process_start() - rec["t0"]) < 3600
