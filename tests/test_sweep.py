"""Sweeps: executors give the same table, interrupt + resume, bad sweep files, budget cases."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from flexjoint import sweep
from flexjoint.cli import main
from flexjoint.sweep import TIMING_COLUMNS, SweepError, SweepInterrupted, load_sweep, parse_sweep

MC = """kind = "monte_carlo"
samples = {samples}
seed = 3
[base]
robot = "miro3"
scenario = "paper"
duration = {duration}
window = [0.1, {duration}]
trajectory = {{ name = "periodic" }}
[[controllers]]
name = "cascaded"
[[controllers]]
name = "adaptive"
options = {{ z1_observer = "paper" }}
[vary]
"scenario.payload_kg" = {{ dist = "uniform", low = 0.0, high = 1.5 }}
"scenario.J_scale" = {{ dist = "uniform", low = 0.8, high = 1.2, relative = true }}
"scenario.friction.*" = {{ dist = "normal", mean = 1.0, std = 0.15, low = 0.7, high = 1.3, relative = true }}
"scenario.sensors.torque_noise_std" = {{ dist = "loguniform", low = 0.5, high = 3.0, relative = true }}
"""


def _write(tmp_path, text, name="s.toml"):
    p = Path(tmp_path) / name
    p.write_text(text)
    return p


def _strip(df):
    return df.drop(columns=[c for c in TIMING_COLUMNS if c in df.columns])


def test_sampling_is_common_and_independent_of_the_sample_count(tmp_path):
    s3 = load_sweep(_write(tmp_path, MC.format(samples=3, duration=0.2)))
    s5 = load_sweep(_write(tmp_path, MC.format(samples=5, duration=0.2), "s5.toml"))
    t3, t5 = s3.tasks(), s5.tasks()
    assert len(t3) == 6 and len(t5) == 10
    assert [t.key for t in t3] == [t.key for t in t5[:6]]
    for a, b in zip(t3[::2], t3[1::2]):  # both controllers of a plant: same plant, same noise
        assert a.scenario == b.scenario and a.values == b.values and a.controller != b.controller
    vals = [dict(t.values) for t in t5[::2]]
    assert len({v["scenario.sensors.seed"] for v in vals}) == 5
    base = s5.base_scenario
    for t, v in zip(t5[::2], vals):
        sc = t.scenario
        assert 0.0 <= sc.payload_kg <= 1.5 and sc.payload_kg == v["scenario.payload_kg"]
        assert sc.J_scale == base.J_scale * v["scenario.J_scale"]
        assert sc.friction.f_v == base.friction.f_v * v["scenario.friction.*"]
        assert 0.7 <= v["scenario.friction.*"] <= 1.3
        assert sc.sensors.torque_noise_std == base.sensors.torque_noise_std * v["scenario.sensors.torque_noise_std"]


@pytest.fixture(scope="module")
def reference_table(tmp_path_factory):
    d = tmp_path_factory.mktemp("ref")
    spec = load_sweep(_write(d, MC.format(samples=2, duration=0.3)))
    return spec, sweep.run(spec, "serial", out=d / "out")


def test_table_columns(reference_table):
    spec, df = reference_table
    assert len(df) == 4 and list(df["run"]) == [0, 1, 2, 3]
    for c in ("controller", "status", "scenario.payload_kg", "scenario.J_scale", "scenario.friction.*",
              "scenario.sensors.torque_noise_std", "rmse_e_theta_deg_1", "rmse_e_theta_deg_3", "rmse_e_q_deg_2",
              "max_abs_e_theta_deg_2", "max_abs_u_Nm_3", "time_at_limit_s", "wall_time_s"):
        assert c in df.columns, c
    assert set(df["status"]) == {"ok"}
    assert np.all(df["rmse_e_theta_deg_2"] > 0)


def test_process_pool_and_dask_localcluster_give_the_same_table(tmp_path, reference_table):
    spec, ref = reference_table
    pool = sweep.run(spec, None, jobs=2)
    pd.testing.assert_frame_equal(_strip(pool), _strip(ref), check_exact=True)
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=50) as cluster:
        # by address, as `flexjoint sweep --scheduler ADDRESS` does
        dk = sweep.run(spec, cluster.scheduler_address, out=tmp_path / "dask")
    pd.testing.assert_frame_equal(_strip(dk), _strip(ref), check_exact=True)
    assert (tmp_path / "dask" / "report.html").exists()


def test_interrupt_keeps_rows_and_rerun_runs_only_the_missing(tmp_path, reference_table):
    spec, ref = reference_table
    out = tmp_path / "out"
    seen = []

    def stop_after_two(done, total, row):
        seen.append(row)
        if len(seen) == 2:
            raise KeyboardInterrupt

    with pytest.raises(SweepInterrupted) as ei:
        sweep.run(spec, "serial", out=out, progress=stop_after_two)
    assert len(ei.value.table) == 2
    assert len(pd.read_parquet(out / "runs.parquet")) == 2
    fresh = []
    df = sweep.run(spec, "serial", out=out, progress=lambda d, t, r: fresh.append(r))
    assert fresh[0] is None and len([r for r in fresh if r is not None]) == 2  # 2 reused, 2 run
    pd.testing.assert_frame_equal(_strip(df), _strip(ref), check_exact=True)
    again = []
    sweep.run(spec, "serial", out=out, progress=lambda d, t, r: again.append(r))
    assert again == [None]  # everything reused


def test_cli_sweep_writes_results(tmp_path):
    f = _write(tmp_path, MC.format(samples=1, duration=0.2))
    out = tmp_path / "o"
    assert main(["sweep", str(f), "--out", str(out), "--jobs", "1", "--no-progress", "--save-signals"]) == 0
    for p in ("runs.parquet", "summary.json", "report.html", "figures/rmse_e_theta.png", "figures/cdf_worst_rmse.png",
              "signals/run_000000/signals.parquet"):
        assert (out / p).exists(), p
    s = json.loads((out / "summary.json").read_text())
    assert s["controllers"]["C2 cascaded"]["runs"] == 1
    assert "data:image/png;base64" in (out / "report.html").read_text()


GRID = """kind = "grid"
[base]
robot = "miro3"
scenario = "paper"
duration = 0.2
trajectory = {{ name = "periodic" }}
[[controllers]]
name = "cascaded"
[vary]
"controller.options.model_scale" = {{ values = [0.4, 1.0] }}
"controller.options.friction_scale" = {{ low = 0.0, high = 1.0, num = {num} }}
"""


def test_grid_sweep_and_heat_map(tmp_path):
    out = tmp_path / "g"
    import tomllib

    df = sweep.run(parse_sweep(tomllib.loads(GRID.format(num=2))), "serial", out=out)
    assert len(df) == 4
    assert sorted(zip(df["controller.options.model_scale"], df["controller.options.friction_scale"])) == \
        [(0.4, 0.0), (0.4, 1.0), (1.0, 0.0), (1.0, 1.0)]
    assert (out / "figures" / "grid_C2_cascaded.png").exists()
    assert len(set(df["rmse_e_theta_deg_2"])) == 4  # the options really act


BUDGET = """kind = "budget"
reference = "ideal"
[base]
robot = "miro3"
scenario = "paper"
duration = 0.3
window = [0.1, 0.3]
trajectory = { name = "periodic" }
[[controllers]]
name = "adaptive"
label = "C3 paper observer"
options = { z1_observer = "paper" }
"""


def test_budget_cases(tmp_path):
    spec = load_sweep(_write(tmp_path, BUDGET))
    labels = [c[4] for c in spec.cases]
    assert labels[:2] == ["base", "reference"]
    groups = ["payload", "motor inertia J", "friction levels", "Stribeck bump", "sensor quantisation",
              "torque noise", "derivative filters", "torque limit"]
    assert labels[2:] == [f"{w} {g}" for g in groups for w in ("without", "only")]
    sc = {c[4]: c[1] for c in spec.cases}
    assert sc["without payload"]["payload_kg"] == 0.0 and sc["without payload"]["J_scale"] == 1.1
    assert sc["only payload"]["payload_kg"] == 0.5 and sc["only payload"]["J_scale"] == 1.0
    assert sc["only Stribeck bump"]["stribeck_ratio"] == 1.5 and "stribeck_ratio" not in sc["without Stribeck bump"]
    assert sc["only derivative filters"]["sensors"]["derivatives"] == "filtered"
    assert sc["only derivative filters"]["sensors"]["torque_noise_std"] == 0.0


def test_budget_run_writes_the_table(tmp_path):
    out = tmp_path / "b"
    text = BUDGET.replace('scenario = "paper"', 'scenario = { extends = "ideal", payload_kg = 1.0, J_scale = 1.2 }')
    df = sweep.run(load_sweep(_write(tmp_path, text)), "serial", out=out)
    assert len(df) == 6
    s = json.loads((out / "summary.json").read_text())
    b = s["budget"]["C3 paper observer"]
    assert [r["difference"] for r in b["rows"]] in (["payload", "motor inertia J"], ["motor inertia J", "payload"])
    for r in b["rows"]:
        # "only X" runs the reference + X; "without X" runs the base - X: with two differences they coincide
        other = [q for q in b["rows"] if q is not r][0]
        assert np.allclose(r["rmse_without_deg"], other["rmse_only_deg"], rtol=0, atol=0)
    assert (out / "figures" / "budget.png").exists()
    assert "Error budget" in (out / "report.html").read_text()


@pytest.mark.parametrize("edit, match", [
    (lambda t: t.replace('"scenario.payload_kg"', '"scenario.payload_mass"'), r's\.toml: vary\."scenario\.payload_mass": unknown field path'),
    (lambda t: t.replace('low = 0.0, high = 1.5', 'low = 2.0, high = 1.5'), r'vary\."scenario\.payload_kg": low > high \(2\.0 > 1\.5\)'),
    (lambda t: t.replace("samples = 2", "samples = 0"), r"s\.toml: samples: must be >= 1, got 0"),
    (lambda t: t.replace('dist = "loguniform"', 'dist = "lognormal"'), r'vary\."scenario\.sensors\.torque_noise_std"\.dist'),
    (lambda t: t.replace("seed = 3", "seed = 3\nsampels = 4"), r"s\.toml: sampels: unknown key; valid keys here: kind, samples"),
    (lambda t: t.replace('name = "cascaded"', 'name = "cascaded"\noptions = { bogus = 1.0 }'), r"s\.toml: controllers\[1\]\.options: unknown option"),
    (lambda t: t.replace('"scenario.J_scale"', '"controller.options.z1_observer"'), r"not an option of C2 cascaded"),
    (lambda t: t.replace('name = "cascaded"', 'name = "adaptive"'), r"controllers\[2\]\.label: 'C3 adaptive' is used twice"),
    (lambda t: t.replace('trajectory = { name = "periodic" }', 'trajectory = { name = "spiral" }'), r"s\.toml: base\.trajectory"),
    (lambda t: t.replace('low = 0.0, high = 1.5', 'low = -1.0, high = 1.5'), r"gives an invalid scenario: .*payload_kg: must be >= 0"),
])
def test_bad_sweep_files_exit_2_before_running(tmp_path, cli, edit, match):
    import re

    f = _write(tmp_path, edit(MC.format(samples=2, duration=0.2)))
    out = tmp_path / "never"
    code, text = cli("sweep", f, "--out", out, "--no-progress")
    assert code == 2
    assert re.search(match, text), text
    assert "Traceback" not in text and not out.exists()


def test_huge_grid_needs_yes(tmp_path, cli):
    text = GRID.format(num=10).replace('values = [0.4, 1.0]', 'low = 0.0, high = 1.2, num = 10000')
    text = text.replace('[vary]', '[vary]\n"scenario.payload_kg" = { low = 0.0, high = 1.0, num = 100 }')
    f = _write(tmp_path, text)
    code, text = cli("sweep", f, "--out", tmp_path / "x", "--no-progress")
    assert code == 2 and "this sweep has 10,000,000 runs" in text
    with pytest.raises(SweepError, match="10,000,000 runs"):
        load_sweep(f)


def test_row_metrics_against_run_result():
    from flexjoint.sim import RunResult
    from flexjoint.sweep.worker import health_columns, row_metrics

    rng = np.random.default_rng(0)
    t = np.arange(3000) / 1000.0
    sig = {"e_theta": rng.standard_normal((3000, 2)) * 1e-3, "e_q": rng.standard_normal((3000, 2)) * 2e-3,
           "u": np.zeros((3000, 2)), "u_cmd": np.zeros((3000, 2))}
    sig["u_cmd"][100:350, 0] = 50.0   # 250 samples beyond the limit on joint 1
    sig["u_cmd"][300:400, 1] = -30.0  # 100 on joint 2, 50 of them overlapping
    sig["u"] = np.clip(sig["u_cmd"], -20.0, 20.0)
    res = RunResult(t=t, signals=sig)
    r = row_metrics(res, (0.5, 2.5), np.array([20.0, 20.0]), 1000.0)
    assert np.allclose([r["rmse_e_theta_deg_1"], r["rmse_e_theta_deg_2"]], np.rad2deg(res.rmse("e_theta", 0.5, 2.5)), rtol=1e-13)
    assert np.allclose([r["max_abs_e_q_deg_1"], r["max_abs_e_q_deg_2"]], np.rad2deg(res.max_abs("e_q", 0.5, 2.5)), rtol=1e-13)
    assert r["max_abs_u_Nm_1"] == 20.0 and r["max_abs_u_Nm_2"] == 20.0
    assert np.isclose(r["time_at_limit_s_1"], 0.25) and np.isclose(r["time_at_limit_s_2"], 0.1)
    assert np.isclose(r["time_at_limit_s"], 0.3)
    assert health_columns({"saturated": True, "fraction": [0.1, 0.2], "osc": {"amp": 1.5}}) == {
        "health.saturated": True, "health.fraction_1": 0.1, "health.fraction_2": 0.2, "health.osc.amp": 1.5}


def test_cli_ctrl_c_keeps_finished_rows(tmp_path, flexjoint_cmd, cli_env, interruptible):
    """A real SIGINT to `flexjoint sweep` with worker processes: exit 130, finished rows kept."""
    import signal
    import subprocess
    import time

    f = _write(tmp_path, MC.format(samples=200, duration=2.0))  # 400 runs: ~25 s of work with compiled kernels
    out = tmp_path / "o"
    here = signal.getsignal(signal.SIGINT)
    p = subprocess.Popen(flexjoint_cmd("sweep", f, "--out", out, "--jobs", "2", "--no-progress"),
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=cli_env, **interruptible)
    t0 = time.monotonic()
    while not (out / "runs.parquet").exists() and p.poll() is None and time.monotonic() - t0 < 300:
        time.sleep(0.05)
    t_sig = time.monotonic() - t0
    p.send_signal(signal.SIGINT)
    stdout, stderr = p.communicate(timeout=120)
    if p.returncode == 0:
        pytest.skip(f"the sweep finished before the interrupt (machine too fast for this check): signal sent "
                    f"{t_sig:.1f} s after the start, the sweep ended {time.monotonic() - t0:.1f} s after it; "
                    f"SIGINT handler of this process: {here!r}")
    assert p.returncode == 130, stderr
    assert "Interrupted." in stderr and "Traceback" not in stderr
    df = pd.read_parquet(out / "runs.parquet")
    assert 0 < len(df) < 400 and set(df["status"]) == {"ok"}
    assert df["rmse_e_theta_deg_2"].notna().all()


def test_readme_sweep_and_scenario_examples_are_valid(tmp_path):
    import re
    import tomllib

    from flexjoint.sim.scenario import Scenario

    root = Path(__file__).parent.parent
    text = "\n".join(p.read_text() for p in [root / "README.md", *sorted((root / "docs").glob("*.md"))])
    blocks = re.findall(r"```toml\n(.*?)```", text, re.S)
    sw = [b for b in blocks if b.startswith('kind = "monte_carlo"')]
    sc = [b for b in blocks if b.startswith('extends = "paper"')]
    assert sw and sc
    spec = parse_sweep(tomllib.loads(sw[0]))
    assert spec.n_runs == 200 and len(spec.paths) == 6
    s = Scenario.from_dict(tomllib.loads(sc[0]))
    assert s.payload_kg == 1.2 and s.sensors.delay_samples == 1
    for f in (Path(__file__).parent.parent / "examples" / "sweeps").glob("*.toml"):
        load_sweep(f)


def test_per_joint_paths(tmp_path):
    text = MC.format(samples=3, duration=0.2).replace(
        '"scenario.J_scale" = {', '"scenario.J_scale[3]" = { dist = "uniform", low = 0.5, high = 0.6 }\n'
        '"scenario.friction.f_c[2]" = { dist = "uniform", low = 2.0, high = 3.0, relative = true }\n"scenario.v_s" = {')
    with pytest.raises(SweepError, match=r'vary\."scenario\.friction\.\*": sets scenario\.friction\.f_c like "scenario\.friction\.f_c\[2\]"'):
        load_sweep(_write(tmp_path, text, "overlap.toml"))
    text = "\n".join(x for x in text.splitlines() if not x.startswith('"scenario.friction.*"'))
    spec = load_sweep(_write(tmp_path, text))
    base = spec.base_scenario
    for t in spec.tasks()[::2]:
        v = dict(t.values)
        assert t.scenario.J_scale == (1.1, 1.1, v["scenario.J_scale[3]"]) and 0.5 <= t.scenario.J_scale[2] <= 0.6
        assert t.scenario.friction.f_c == (1.2, 1.2 * v["scenario.friction.f_c[2]"], 1.2)
        assert t.scenario.v_s == base.v_s * v["scenario.v_s"]
    bad = text.replace('"scenario.J_scale[3]"', '"scenario.J_scale[4]"')
    with pytest.raises(SweepError, match=r'J_scale\[4\]": joint index must be in 1\.\.3'):
        load_sweep(_write(tmp_path, bad, "bad.toml"))
    bad = text.replace('"scenario.J_scale[3]"', '"scenario.payload_kg[1]"')
    with pytest.raises(SweepError, match=r"a joint index \[j\] applies to a per-joint scenario key"):
        load_sweep(_write(tmp_path, bad, "bad2.toml"))
