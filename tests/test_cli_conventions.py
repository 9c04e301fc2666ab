"""Conventions: --version, simulate overrides, refusal of runs that cannot fit, warnings, export,
`report` on a `simulate` directory, RunResult.to_pandas/plot, 1-based columns, old files."""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pytest

from flexjoint.cli import main

GOOD = """
robot = "miro3"
scenario = "ideal"
duration = 0.2
[controller]
name = "cascaded"
[trajectory]
name = "point_to_point"
"""




def _cfg(tmp_path, text=GOOD, name="run.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def test_version(cli):
    import flexjoint

    code, out = cli("--version")
    assert code == 0 and out == f"flexjoint {flexjoint.__version__}"


@pytest.mark.parametrize("argv,must", [
    (["--duration", "0"], ["--duration", "positive"]),
    (["--duration", "nan"], ["--duration", "positive"]),
    (["--scenario", "mars"], ["--scenario", "mars"]),
    (["--seed", "x"], ["--seed"]),
])
def test_simulate_bad_overrides_exit_2(tmp_path, cli, argv, must):
    code, out = cli("simulate", str(_cfg(tmp_path)), "--out", str(tmp_path / "o"), "--no-progress", *argv)
    assert code == 2, out
    assert "Traceback" not in out
    for m in must:
        assert m in out


def test_simulate_overrides_are_applied(tmp_path, cli):
    code, out = cli("simulate", str(_cfg(tmp_path)), "--out", str(tmp_path / "o"), "--no-progress",
                     "--duration", "0.1", "--scenario", "paper", "--seed", "42")
    assert code == 0, out
    rid = next(p for p in (tmp_path / "o" / "runs").iterdir())
    m = json.loads((rid / "meta.json").read_text())
    assert m["duration"] == 0.1 and m["scenario_name"] == "paper" and m["sensors"]["seed"] == 42


@pytest.mark.parametrize("duration", ["1e9"])
def test_run_that_cannot_fit_is_refused_up_front(tmp_path, cli, duration):
    cfg = _cfg(tmp_path, GOOD.replace("duration = 0.2", f"duration = {duration}"))
    code, out = cli("simulate", str(cfg), "--out", str(tmp_path / "o"), "--no-progress")
    assert code == 2, out
    assert "Traceback" not in out
    assert "run.toml: duration / store_rate_hz:" in out and "GB" in out and "store_rate_hz" in out
    assert not (tmp_path / "o" / "runs").exists() or not any((tmp_path / "o" / "runs").iterdir())


def test_memory_estimate_is_flat_in_the_duration():
    """The report reads a long run chunk-wise and the health assessment works in segments: the
    memory a run needs does not grow with its duration (its disk does)."""
    from flexjoint.experiments.runner import estimate_job
    from flexjoint.experiments.spec import RunJob, RunKey, TrajectorySpec

    k = RunKey("miro3", "paper", TrajectorySpec.of("periodic"), "cascaded")
    e4, e5 = (estimate_job(RunJob("x", k, d, store_rate_hz=1000.0, compact=False)) for d in (1e4, 1e5))
    assert e5["memory_bytes"] == e4["memory_bytes"] < 1.5e9
    assert e5["disk_bytes"] == pytest.approx(10 * e4["disk_bytes"], rel=1e-3)


def test_estimate_grows_with_duration_and_store_rate():
    from flexjoint.experiments.runner import estimate_job
    from flexjoint.experiments.spec import RunJob, RunKey, TrajectorySpec

    k = RunKey("miro3", "paper", TrajectorySpec.of("periodic"), "cascaded")
    a = estimate_job(RunJob("x", k, 10.0, store_rate_hz=1000.0))
    b = estimate_job(RunJob("x", k, 100.0, store_rate_hz=1000.0))
    c = estimate_job(RunJob("x", k, 100.0, store_rate_hz=100.0))
    assert a["stored_rows"] == 10_000 and b["stored_rows"] == 100_000 and c["stored_rows"] == 10_000
    assert b["disk_bytes"] == pytest.approx(10 * a["disk_bytes"], rel=1e-3)
    assert c["disk_bytes"] == pytest.approx(a["disk_bytes"], rel=1e-3)


def test_far_start_warns(tmp_path, cli):
    via = tmp_path / "via.csv"
    via.write_text("t, q1_deg, q2_deg, q3_deg\n0, 0, 10, 70\n1, 0, 10, 70\n")  # q_home is (0, -20, 70) deg
    p = _cfg(tmp_path, GOOD.replace('name = "point_to_point"', 'file = "via.csv"').replace("0.2", "0.05"))
    code, out = cli("simulate", str(p), "--out", str(tmp_path / "o"), "--no-progress")
    assert "warning: the reference starts 30° away from the robot's initial posture at joint 2" in out
    code, out = cli("simulate", str(_cfg(tmp_path)), "--out", str(tmp_path / "o2"), "--no-progress")
    assert "warning" not in out


@pytest.fixture(scope="module")
def sim_dir(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sim")
    p = tmp / "run.toml"
    p.write_text(textwrap.dedent(GOOD))
    assert main(["simulate", str(p), "--out", str(tmp / "o"), "--no-progress"]) == 0
    return tmp / "o"


def test_report_works_on_a_simulate_directory(sim_dir, cli):
    before = json.loads((sim_dir / "summary.json").read_text())
    code, out = cli("report", str(sim_dir), "-j", "1")
    assert code == 0, out and "from 1 saved run(s)" in out
    after = json.loads((sim_dir / "summary.json").read_text())
    c0 = before["experiments"]["run"]["controllers"]["cascaded"]
    c1 = next(iter(after["experiments"]["runs"]["controllers"].values()))
    assert c1["rmse_e_theta_deg"] == c0["rmse_e_theta_deg"]
    assert (sim_dir / "figures" / "runs_e_theta.png").exists()
    # and on the runs/ directory itself, and refuses a directory without runs
    code, out = cli("report", str(sim_dir / "runs"), "-j", "1")
    assert code == 0, out
    code, out = cli("report", str(sim_dir / "figures"), "-j", "1")
    assert code == 2 and "no saved runs found" in out


@pytest.mark.parametrize("fmt", ["csv", "mat", "parquet"])
def test_export_formats_roundtrip(sim_dir, cli, fmt, tmp_path):
    from flexjoint.sim import RunResult

    run = next(p for p in (sim_dir / "runs").iterdir() if not p.name.startswith("."))
    res = RunResult.load(run)
    code, out = cli("export", str(run), "--format", fmt, "--out", str(tmp_path / f"x.{fmt}"))
    assert code == 0, out
    f = tmp_path / f"x.{fmt}"
    if fmt == "csv":
        lines = f.read_text().splitlines()
        head, units = lines[0].split(","), lines[1].split(",")
        assert head[:2] == ["t", "theta[1]"] and units[:2] == ["[s]", "[rad]"]
        data = np.loadtxt(f, delimiter=",", skiprows=2)
        np.testing.assert_allclose(data[:, head.index("tau[3]")], res["tau"][:, 2], rtol=1e-8, atol=1e-12)
    elif fmt == "mat":
        from scipy.io import loadmat

        m = loadmat(f)
        np.testing.assert_array_equal(m["tau"], res["tau"])
        np.testing.assert_array_equal(m["t"][:, 0], res.t)
        assert json.loads(str(m["meta"][0]))["status"] == "ok"
    else:
        back = RunResult.load  # same reader
        import pyarrow.parquet as pq

        tab = pq.read_table(f)
        np.testing.assert_array_equal(tab.column("tau[2]").to_numpy(), res["tau"][:, 1])
        assert back is not None


def test_export_bad_input_exit_2(sim_dir, cli, tmp_path):
    run = next(p for p in (sim_dir / "runs").iterdir() if not p.name.startswith("."))
    code, out = cli("export", str(run), "--format", "xlsx")
    assert code == 2 and "--format: expected one of csv, mat, parquet" in out
    code, out = cli("export", str(tmp_path / "nope"))
    assert code == 2 and "RUN_DIR" in out and "Traceback" not in out


def test_to_pandas_and_plot(sim_dir):
    import matplotlib

    matplotlib.use("Agg")
    from flexjoint.sim import RunResult

    run = next(p for p in (sim_dir / "runs").iterdir() if not p.name.startswith("."))
    res = RunResult.load(run)
    df = res.to_pandas(["tau", "e_q"])
    assert df.index.name == "t" and list(df.columns) == ["tau[1]", "tau[2]", "tau[3]", "e_q[1]", "e_q[2]", "e_q[3]"]
    np.testing.assert_array_equal(df["tau[2]"].to_numpy(), res["tau"][:, 1])
    assert df.attrs["units"]["tau[1]"] == "Nm" and df.attrs["units"]["e_q[3]"] == "rad"
    dfn = res.to_pandas(["tau"], joint_names=True)
    assert list(dfn.columns)[0] == f"tau[{res.meta['joint_names'][0]}]"
    fig = res.plot(["e_q", "tau"])
    assert len(fig.axes) == 2 and fig.axes[0].get_ylabel() == "e_q [deg]" and fig.axes[1].get_ylabel() == "tau [Nm]"
    assert len(fig.axes[1].lines) == 3
    with pytest.raises(KeyError, match="no signal 'nope'"):
        res.plot("nope")


def test_old_zero_based_files_still_load(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    from flexjoint.sim import RunResult

    d = tmp_path / "old"
    d.mkdir()
    t = np.arange(4) * 1e-3
    pq.write_table(pa.table({"t": t, "tau[0]": t + 1, "tau[1]": t + 2, "W": t * 3}), d / "signals.parquet")
    (d / "meta.json").write_text(json.dumps({"status": "ok", "message": ""}))
    r = RunResult.load(d)
    np.testing.assert_array_equal(r["tau"][:, 0], t + 1)
    np.testing.assert_array_equal(r["tau"][:, 1], t + 2)
    np.testing.assert_array_equal(r["W"], t * 3)
    # saved again: 1-based with units
    r.save(tmp_path / "new")
    tab = pq.read_table(tmp_path / "new" / "signals.parquet")
    assert tab.column_names == ["t", "tau[1]", "tau[2]", "W"]
    assert json.loads(tab.schema.metadata[b"flexjoint"])["units"]["tau[1]"] == "Nm"


def test_place_joint_poles_importable():
    from flexjoint.control import gains, place_joint_poles

    assert place_joint_poles is gains.place_joint_poles
    wr = np.sqrt(10000.0 * (1 / 0.5 + 1 / 1.0))
    d = place_joint_poles(0.5, 10000.0, 1.0, [wr * z for z in (-0.01, -0.1, -0.3, -1.6 + 0.32j, -1.6 - 0.32j)])
    assert d is not None


def test_help_texts_match_the_code(cli, monkeypatch):
    monkeypatch.setenv("COLUMNS", "200")
    from flexjoint.control.gains import defaults as base

    code, out = cli("gains", "--help")
    assert code == 0
    # the default pole pattern described is the one default_cascaded_gains searches
    assert "w_r*(-0.05b, -b, -cb, -d(1±0.2j))" in out and "1.25 margin" in out
    assert "−0.05 b, −b, −c b, −d(1 ± 0.2j)" in base.default_cascaded_gains.__doc__
    assert "poles [rad/s]" in out  # units are not swallowed as markup
    code, out = cli("simulate", "--help")
    assert "--seed" in out and "--duration" in out and "duration [s]" in out and "--scenario" in out
    code, out = cli("reproduce", "--help")
    assert "--fresh" in out and "reused" in out


def test_jobs_default_is_the_usable_cores(monkeypatch):
    """`reproduce -j 0` (the default) starts one worker per usable core, at most one per run."""
    import importlib
    import os

    from flexjoint import _cores

    R = importlib.import_module("flexjoint.report.reproduce")

    if hasattr(os, "sched_getaffinity"):
        assert _cores.usable_cores() == len(os.sched_getaffinity(0))
    started = []
    monkeypatch.setattr("flexjoint.experiments.runner.start_pool", lambda w, *a, **k: started.append(w) or "pool")
    assert R.start_workers(64) == "pool" and started == [16]  # the paper reproduction has 16 runs
    assert R.start_workers(2, only=["fig3"]) == "pool" and started[-1] == 2
    assert R.start_workers(1) is None
