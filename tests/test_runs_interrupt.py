"""Ctrl-C at any phase of `reproduce` leaves a directory `report` can read; a rerun resumes.

In-process tests raise KeyboardInterrupt (what SIGINT does in Python) at six distinct phases;
one test sends a real SIGINT to a `flexjoint reproduce` subprocess at several moments.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest


ARGS = ["--only", "fig3", "--horizon", "0.4", "--jobs", "1", "--no-progress"]
RUNS = {"step-pid", "step-cascaded"}




def _Once(fn, n=1):
    """``fn``, but raising KeyboardInterrupt on its n-th call (a plain function: binds as a method)."""
    calls = [0]

    def wrapper(*a, **kw):
        calls[0] += 1
        if calls[0] == n:
            raise KeyboardInterrupt
        return fn(*a, **kw)

    return wrapper


def _patch_phase(monkeypatch, phase):
    import flexjoint.report.reproduce as rp
    import flexjoint.report.build as build
    import flexjoint.report.figures as figs
    from flexjoint.sim import store

    if phase == "plan":  # before any run: while writing plan.json
        monkeypatch.setattr(store, "atomic_write_json", _Once(store.atomic_write_json, 1))
    elif phase == "first_run_stream":  # while the first run streams its signals
        monkeypatch.setattr(store.SignalStream, "write", _Once(store.SignalStream.write, 1))
    elif phase == "second_run_stream":
        monkeypatch.setattr(store.SignalStream, "write", _Once(store.SignalStream.write, 2))
    elif phase == "commit":  # a run fully written, interrupted just before its rename
        monkeypatch.setattr(store.RunDirWriter, "commit", _Once(store.RunDirWriter.commit, 2))
    elif phase == "figures":
        monkeypatch.setattr(figs, "draw_figure", _Once(figs.draw_figure, 2))
    elif phase == "report_html":  # summary.json written, report.html not yet
        monkeypatch.setattr(build, "atomic_write_text", _Once(build.atomic_write_text, 2))
    else:  # pragma: no cover
        raise ValueError(phase)
    return rp


PHASES = ["plan", "first_run_stream", "second_run_stream", "commit", "figures", "report_html"]


@pytest.mark.parametrize("phase", PHASES)
def test_interrupt_at_each_phase_then_report_and_resume(tmp_path, cli, monkeypatch, phase):
    out = tmp_path / "r"
    with monkeypatch.context() as m:
        _patch_phase(m, phase)
        code, text = cli("reproduce", "--out", str(out), *ARGS)
    assert code == 130, text
    assert "Traceback" not in text
    assert "Interrupted" in text and ("Continue with: flexjoint reproduce" in text or
                                      "Finish it with: flexjoint report" in text), text
    runs = out / "runs"
    visible = {p.name for p in runs.iterdir() if not p.name.startswith(".")} if runs.exists() else set()
    for name in visible:  # every visible run directory is complete
        assert (runs / name / "meta.json").exists(), (phase, name)
    complete_ok = {n for n in visible if json.loads((runs / n / "meta.json").read_text())["status"] == "ok"}

    # report never shows a traceback: it rebuilds (exit 0) or says clearly that nothing is there (exit 2)
    code, text = cli("report", str(out), "-j", "1")
    assert "Traceback" not in text
    if visible:
        assert code == 0, text
        s = json.loads((out / "summary.json").read_text())
        assert s["saved_runs"] == len(visible)
        assert f"from {len(visible)} saved run(s)" in text
    else:
        assert code == 2 and "error:" in text, text

    # rerun completes only what is missing
    mt = {n: (runs / n / "meta.json").stat().st_mtime_ns for n in complete_ok}
    code, text = cli("reproduce", "--out", str(out), *ARGS)
    assert code == 0, text
    s = json.loads((out / "summary.json").read_text())
    assert set(s["reused_runs"]) == complete_ok
    assert {k for k, v in s["runs"].items() if v["status"] == "ok"} == RUNS
    for n in complete_ok:
        assert (runs / n / "meta.json").stat().st_mtime_ns == mt[n]
    assert not [p for p in runs.iterdir() if p.name.startswith(".")]  # temporaries cleaned up
    assert (out / "report.html").exists()


def test_fresh_reruns_everything(tmp_path, cli):
    out = tmp_path / "r"
    assert cli("reproduce", "--out", str(out), *ARGS)[0] == 0
    code, text = cli("reproduce", "--out", str(out), *ARGS)
    assert code == 0 and "Reused 2 finished run(s)" in text
    code, text = cli("reproduce", "--out", str(out), "--fresh", *ARGS)
    s = json.loads((out / "summary.json").read_text())
    assert code == 0 and s["reused_runs"] == []


def test_longer_or_different_run_is_not_reused(tmp_path, cli):
    out = tmp_path / "r"
    assert cli("reproduce", "--out", str(out), *ARGS)[0] == 0
    args = [a if a != "0.4" else "0.5" for a in ARGS]
    assert cli("reproduce", "--out", str(out), *args)[0] == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["reused_runs"] == []  # needs 0.5 s, the saved runs have 0.4 s


def test_report_names_a_half_written_run_of_an_older_version(tmp_path, cli):
    out = tmp_path / "r"
    assert cli("reproduce", "--out", str(out), *ARGS)[0] == 0
    d = out / "runs" / "step-pid"
    (d / "meta.json").unlink()
    data = (d / "signals.parquet").read_bytes()
    (d / "signals.parquet").write_bytes(data[: len(data) // 2])  # no footer
    code, text = cli("report", str(out), "-j", "1")
    assert code == 0 and "Traceback" not in text
    assert "skipped incomplete run step-pid" in text and "from 1 saved run(s)" in text
    assert "1 missing or incomplete: step-pid" in text
    s = json.loads((out / "summary.json").read_text())
    assert s["runs"]["step-pid"]["status"] == "incomplete"
    # and a rerun replaces it
    code, text = cli("reproduce", "--out", str(out), *ARGS)
    assert code == 0 and json.loads((out / "summary.json").read_text())["reused_runs"] == ["step-cascaded"]


def test_only_updates_instead_of_shrinking(tmp_path, cli):
    out = tmp_path / "r"
    assert cli("reproduce", "--out", str(out), *ARGS)[0] == 0
    args = ["--only", "fig10" if False else "fig6"] + ARGS[2:]
    code, text = cli("reproduce", "--out", str(out), *args)
    assert code == 0, text
    s = json.loads((out / "summary.json").read_text())
    assert set(s["experiments"]) == {"fig3", "fig6"}
    assert "Kept the earlier experiment(s) fig3" in text
    assert json.loads((out / "plan.json").read_text())["experiments"] == ["fig3", "fig6"]


def test_real_sigint_at_several_moments(tmp_path, flexjoint_cmd, cli_env, interruptible):
    """A real SIGINT, at moments spread over a whole `reproduce`, never leaves a directory that
    `report` cannot read, and the last rerun completes only the missing runs."""
    cmd = flexjoint_cmd("reproduce", *ARGS)
    t0 = time.monotonic()
    ref = subprocess.run(cmd + ["--out", str(tmp_path / "ref")], capture_output=True, text=True, env=cli_env,
                         timeout=600)
    total = time.monotonic() - t0
    assert ref.returncode == 0, ref.stderr
    out = tmp_path / "r"
    for frac in (0.15, 0.35, 0.55, 0.75, 0.92):
        p = subprocess.Popen(cmd + ["--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             env=cli_env, **interruptible)
        time.sleep(max(0.5, frac * total))  # (not in the first 0.2 s of interpreter start-up, see README)
        p.send_signal(signal.SIGINT)
        so, se = p.communicate(timeout=300)
        # every phase, also after the command's work (its exit): 0 or 130 with a message, never
        # killed by the signal (-2), no leaked-semaphore warning of the resource tracker
        assert p.returncode in (0, 130), (frac, so, se)
        assert "Traceback" not in so + se and "leaked semaphore" not in se, se
        if p.returncode == 130:
            assert "Interrupted" in se
        if (out / "runs").exists() and any(not q.name.startswith(".") for q in (out / "runs").iterdir()):
            r = subprocess.run(flexjoint_cmd("report", out, "-j", "1"),
                               capture_output=True, text=True, env=cli_env, timeout=300)
            assert r.returncode == 0 and "Traceback" not in r.stdout + r.stderr, r.stderr
    before = {q.parent.name: q.stat().st_mtime_ns for q in (out / "runs").glob("*/meta.json")} if (out / "runs").exists() else {}
    fin = subprocess.run(cmd + ["--out", str(out)], capture_output=True, text=True, env=cli_env, timeout=600)
    assert fin.returncode == 0, fin.stderr
    s = json.loads((out / "summary.json").read_text())
    assert {k for k, v in s["runs"].items() if v["status"] == "ok"} == RUNS
    ok_before = {n for n in before
                 if json.loads((out / "runs" / n / "meta.json").read_text()).get("status") == "ok"
                 and (out / "runs" / n / "meta.json").stat().st_mtime_ns == before[n]}
    assert set(s["reused_runs"]) == ok_before


def test_simulate_interrupted_keeps_partial_run_and_report_reads_it(tmp_path, cli, monkeypatch):
    from flexjoint.sim import store

    cfg = tmp_path / "run.toml"
    cfg.write_text('robot = "miro3"\nscenario = "ideal"\nduration = 0.5\n[controller]\nname = "cascaded"\n'
                   '[trajectory]\nname = "point_to_point"\n')
    out = tmp_path / "o"
    with monkeypatch.context() as m:
        m.setattr(store.SignalStream, "write", _Once(store.SignalStream.write, 1))
        code, text = cli("simulate", str(cfg), "--out", str(out), "--no-progress")
    assert code == 130 and "Traceback" not in text
    assert "samples up to the interrupt are saved" in text and f"flexjoint report {out}" in text
    assert f"Run again with: flexjoint simulate {cfg}" in text
    code, text = cli("report", str(out), "-j", "1")
    assert code == 0, text
    s = json.loads((out / "summary.json").read_text())
    (c,) = s["experiments"]["runs"]["controllers"].values()
    assert c["status"] == "interrupted" and len(c["rmse_e_theta_deg"]) == 3


def test_ctrl_c_swallowed_by_a_c_callback_is_raised_at_the_next_progress_update(monkeypatch):
    """Python drops a KeyboardInterrupt raised inside a C callback (numba compiling) with an
    "Exception ignored" traceback; the hook keeps it and the runner raises it later."""
    import types

    import flexjoint.experiments.runner as runner

    monkeypatch.setattr(sys, "unraisablehook", sys.unraisablehook)
    runner.install_interrupt_hook()
    sys.unraisablehook(types.SimpleNamespace(exc_type=KeyboardInterrupt, exc_value=KeyboardInterrupt(),
                                             exc_traceback=None, err_msg=None, object=None))
    with pytest.raises(KeyboardInterrupt):
        runner.check_interrupt()
    runner.check_interrupt()  # raised once only


def test_ctrl_c_while_a_class_is_made_is_an_interrupt_not_a_traceback(monkeypatch):
    """A Ctrl-C inside a class body's ``__set_name__`` (a dataclass field while a module loads)
    surfaces as ``RuntimeError: Error calling __set_name__``, caused by the KeyboardInterrupt:
    the command's Ctrl-C handler takes it as an interrupt (exit 130); another RuntimeError is
    raised as it is."""
    import typer

    from flexjoint.cli.common import ctrl_c
    from flexjoint.experiments import interrupts

    monkeypatch.setattr(interrupts, "install_interrupt_hook", lambda: None)  # (a command's, not this process's)

    class _Field:
        def __set_name__(self, owner, name):
            raise KeyboardInterrupt

    def loads_a_module():
        class Design:  # noqa: F841 - made for its __set_name__
            poles = _Field()

    with pytest.raises(typer.Exit) as e:
        ctrl_c(loads_a_module)()
    assert e.value.exit_code == 130

    def fails():
        raise RuntimeError("not a Ctrl-C")

    with pytest.raises(RuntimeError, match="not a Ctrl-C"):
        ctrl_c(fails)()


def test_a_preloader_stuck_in_an_import_does_not_hang_reproduce(tmp_path, monkeypatch):
    """A Ctrl-C in the main thread's import can leave Python's import lock taken; the report
    preloader then blocks forever in its own import. reproduce waits for it a bounded time and
    its report reads every run itself (same summary)."""
    import threading

    from flexjoint.report import reproduce as R

    kw = dict(only=["fig3"], horizon=0.05, workers=1, show_progress=False)
    ref = R.reproduce(tmp_path / "ref", **kw)
    stuck = threading.Event()

    def blocked(self):
        stuck.wait(60)  # as in an import whose lock is never released

    monkeypatch.setattr(R._Preload, "run", blocked)
    monkeypatch.setattr(R, "PRELOAD_STOP_S", (0.1, 0.2))
    t0 = time.monotonic()
    s = R.reproduce(tmp_path / "r", **kw)
    stuck.set()
    assert time.monotonic() - t0 < 50
    assert s["experiments"] == ref["experiments"]
