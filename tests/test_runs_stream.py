"""Streamed, chunked runs: the numerics do not depend on the chunk size; files are 1-based with units."""

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

import flexjoint
from flexjoint.control import make_controller
from flexjoint.sim import Plant, RunResult, get_scenario, simulate
from flexjoint.sim.sensors import SensorConfig, Sensors
from flexjoint.sim.store import RunDirWriter, SignalStream, run_dir_state
from flexjoint.trajectory import periodic


@pytest.fixture(scope="module")
def setup():
    m = flexjoint.load_robot("miro3")
    sc = get_scenario("paper")
    return m, sc, Plant(sc.plant_model(m))


def test_lazy_noise_blocks_equal_the_eager_draw():
    K = np.array([1.0, 2.0, 3.0])
    cfg = SensorConfig(torque_noise_std=0.3, seed=7)
    eager = Sensors(cfg, K, 1e-3, 1000).noise
    lazy = Sensors(cfg, K, 1e-3, 1000, lazy_noise=True)
    got = np.concatenate([lazy.noise_block(a, min(a + 99, 999))[:100] for a in range(0, 1000, 100)])
    np.testing.assert_array_equal(got, eager)


@pytest.mark.parametrize("name,compiled", [("adaptive", True), ("cascaded", True), ("pid", False)])
def test_chunked_loop_is_bit_identical(setup, name, compiled):
    m, sc, plant = setup
    traj = periodic(m.q_home, duration=0.4)
    a = simulate(plant, make_controller(name, m), traj, 0.4, sensors=sc.sensors, compiled=compiled,
                 chunk_samples=10**6)
    b = simulate(plant, make_controller(name, m), traj, 0.4, sensors=sc.sensors, compiled=compiled,
                 chunk_samples=97)
    assert a.n_samples == b.n_samples == 1200
    assert set(a.signals) == set(b.signals)
    np.testing.assert_array_equal(a.t, b.t)
    for k in a.signals:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_streamed_file_equals_decimated_in_memory_run(setup, tmp_path):
    m, sc, plant = setup
    traj = periodic(m.q_home, duration=0.3)
    full = simulate(plant, make_controller("cascaded", m), traj, 0.3, sensors=sc.sensors)
    w = RunDirWriter(tmp_path / "r")
    st = SignalStream(w.tmp / "signals.parquet", stride=3, drop=("n_sub",))
    res = simulate(plant, make_controller("cascaded", m), traj, 0.3, sensors=sc.sensors, sink=st, chunk_samples=100)
    assert res.meta["streamed"] and res.t.size == 0
    assert st.close() == 300
    RunResult(np.zeros(0), {}, meta=res.meta).save_meta(w.tmp)
    assert not (tmp_path / "r").exists()  # nothing visible before commit
    d = w.commit()
    assert run_dir_state(d) == ("complete", "")
    back = RunResult.load(d)
    np.testing.assert_array_equal(back.t, full.t[::3])
    for k, v in full.signals.items():
        if k != "n_sub":
            np.testing.assert_array_equal(back[k], v[::3], err_msg=k)
    tab = pq.read_table(d / "signals.parquet")
    assert "tau[1]" in tab.column_names and "tau[3]" in tab.column_names and "tau[0]" not in tab.column_names
    info = json.loads(tab.schema.metadata[b"flexjoint"])
    assert info["joint_index_base"] == 1
    assert info["units"]["tau[2]"] == "Nm" and info["units"]["e_q[1]"] == "rad" and info["units"]["t"] == "s"


def test_post_run_assessment_sees_the_same_full_rate_signals_streamed_or_in_memory(setup, tmp_path, monkeypatch):
    """The hook for the run-health assessment (flexjoint.sim.health, issue 7): a streamed run
    (runner) gives it the same full-rate u, u_cmd as an in-memory run (simulate), and its
    verdict becomes the saved status."""
    import flexjoint.experiments.execute as execute
    import flexjoint.experiments.runner as runner
    import flexjoint.sim.loop as loop
    from flexjoint.experiments.spec import RunJob, RunKey, TrajectorySpec

    seen = []

    def fake_assess(t, u, u_cmd, u_max, scale=None):
        seen.append((np.array(t), np.array(u), np.array(u_cmd)))
        return {"status": "saturated", "message": "fake verdict", "n": int(len(t))}

    monkeypatch.setattr(execute, "_health_assess", lambda: fake_assess)  # (the hook execute_job calls)
    monkeypatch.setattr(loop, "_assess", fake_assess)
    job = RunJob("r", RunKey("miro3", "paper", TrajectorySpec.of("periodic"), "cascaded"), 0.2, store_rate_hz=1000.0)
    info = runner.execute_job(job, tmp_path)
    assert info["status"] == "saturated" and info["message"] == "fake verdict"
    back = RunResult.load(tmp_path / "r")
    assert back.status == "saturated" and back.meta["health"]["n"] == 600
    plant, ctrl, traj, sc, sensors, rate, u_max = runner.build_run(job)
    res = simulate(plant, ctrl, traj, 0.2, rate_hz=rate, sensors=sensors, u_max=u_max)
    assert res.status == "saturated"
    (t1, u1, c1), (t2, u2, c2) = seen
    np.testing.assert_array_equal(t1, t2)
    np.testing.assert_array_equal(u1, u2)
    np.testing.assert_array_equal(c1, c2)
