"""The deploy commands: ``flexjoint deploy``, ``flexjoint robot-sim``, ``flexjoint simulate --log-measurements``."""

from __future__ import annotations

import shutil
import textwrap

import numpy as np
import pytest

pytestmark = pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None,
                                reason="no C compiler")

CFG = """\
robot = "miro3"
scenario = "paper"
duration = 0.2
store_rate_hz = 0
[controller]
name = "pid"
[trajectory]
name = "periodic"
"""


def _cfg(tmp_path, text=CFG, name="run.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def test_simulate_log_measurements_replays_through_the_deployed_library(tmp_path, cli):
    from flexjoint.deploy import load
    from flexjoint.sim import RunResult

    cfg = _cfg(tmp_path)
    r = cli("simulate", cfg, "--out", tmp_path / "o", "--no-progress", "--log-measurements")
    assert r.code == 0, r.out + r.err
    run = next((tmp_path / "o" / "runs").iterdir())
    res = RunResult.load(run)
    for name in ("theta_meas", "tau_meas", "u_cmd"):
        assert res.signals[name].shape == (600, 3)
    import pyarrow.parquet as pq

    cols = pq.read_schema(run / "signals.parquet").names
    assert {"theta_meas[1]", "theta_meas[3]", "tau_meas[2]"} <= set(cols)
    r = cli("deploy", cfg, "--out", tmp_path / "dep")
    assert r.code == 0, r.out + r.err
    assert "Deployed pid on miro3" in r.out
    c = load(tmp_path / "dep")
    U, codes = c.replay(res.t, res.signals["theta_meas"], res.signals["tau_meas"])
    assert (codes == 0).all()
    np.testing.assert_array_equal(U, res.signals["u_cmd"])


def test_simulate_without_log_measurements_stores_none(tmp_path, cli):
    cfg = _cfg(tmp_path)
    r = cli("simulate", cfg, "--out", tmp_path / "o", "--no-progress")
    assert r.code == 0
    import pyarrow.parquet as pq

    run = next((tmp_path / "o" / "runs").iterdir())
    assert not any(c.startswith(("theta_meas", "tau_meas")) for c in pq.read_schema(run / "signals.parquet").names)


def test_deploy_refuses_bad_input(tmp_path, cli):
    r = cli("deploy", tmp_path / "nope.toml", "--out", tmp_path / "d")
    assert r.code == 2 and "no such configuration file" in r.err
    cfg = _cfg(tmp_path, CFG.replace('scenario = "paper"', 'scenario = "ideal"'))
    r = cli("deploy", cfg, "--out", tmp_path / "d")
    assert r.code == 2 and "derivatives" in r.err and "filtered" in r.err
    cfg = _cfg(tmp_path, CFG.replace('name = "pid"', 'name = "pid"\noptions = { nope = 1 }'), "bad.toml")
    r = cli("deploy", cfg, "--out", tmp_path / "d")
    assert r.code == 2 and "controller.options" in r.err


def test_robot_sim_refuses_bad_input(tmp_path, cli):
    cfg = _cfg(tmp_path)
    r = cli("robot-sim", cfg, "--port", "0")
    assert r.code == 2 and "--port" in r.err
    r = cli("robot-sim", cfg, "--port", "5999", "--wait", "10")
    assert r.code == 2 and "at least 30" in r.err
    r = cli("robot-sim", cfg, "--port", "5999", "--duration", "-1")
    assert r.code == 2 and "--duration" in r.err
