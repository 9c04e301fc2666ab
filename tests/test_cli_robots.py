"""The command line with robots of any size: tables to a pipe, --json, refusals before a run, --force."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TWO_LINK = ROOT / "examples" / "two_link" / "two_link.toml"


def _cfg(tmp_path, text, name="run.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_seven_joint_simulate_to_a_pipe_shows_every_number(cli, tmp_path, monkeypatch):
    monkeypatch.delenv("COLUMNS", raising=False)
    cfg = _cfg(tmp_path, 'robot = "panda"\nscenario = "ideal"\nduration = 0.2\n[controller]\nname = "pid"\n'
                         '[trajectory]\nname = "periodic"\n')
    r = cli("simulate", cfg, "--out", tmp_path / "out", "--no-progress")
    assert r.code == 0, r
    assert "…" not in r.out
    c = json.loads((tmp_path / "out" / "summary.json").read_text())["experiments"]["run"]["controllers"]["pid"]
    from flexjoint.cli.common import fmt_num

    for key in ("rmse_e_theta_deg", "rmse_e_q_deg"):
        assert len(c[key]) == 7
        for v in c[key]:
            assert fmt_num(v) in r.out, (fmt_num(v), r.out)


def test_fmt_num_keeps_small_and_large_numbers():
    from flexjoint.cli.common import fmt_num

    assert fmt_num(1.1e-05) == "1.100e-05"
    assert fmt_num(0.02415) == "0.02415"
    assert fmt_num(123456.0) == "1.235e+05"
    assert fmt_num(None) == "—"


def test_simulate_json_prints_the_summary(cli, tmp_path):
    cfg = _cfg(tmp_path, f'robot = "{TWO_LINK}"\nscenario = "ideal"\nduration = 0.2\n[controller]\nname = "pid"\n'
                         '[trajectory]\nname = "point_to_point"\nparams = { delta_deg = [5.0, -5.0] }\n')
    r = cli("simulate", cfg, "--out", tmp_path / "out", "--json")
    assert r.code == 0, r
    d = json.loads(r.out)
    assert d["status"] == "ok" and len(d["rmse_e_theta_deg"]) == 2 and d["run_id"]


def test_infeasible_default_gains_are_refused_before_anything_runs(cli, tmp_path):
    cfg = _cfg(tmp_path, f'robot = "{TWO_LINK}"\nscenario = "paper"\nrate_hz = 250.0\nduration = 1.0\n'
                         '[controller]\nname = "cascaded"\n[trajectory]\nname = "point_to_point"\n'
                         'params = { delta_deg = [20.0, -30.0], t_move = 2.0 }\n')
    out = tmp_path / "out"
    r = cli("simulate", cfg, "--out", out)
    code, text = r
    assert code == 2
    assert "unstable sampled loop at 250 Hz" in text and "rate_hz" in text and "--robust --delay" in text
    assert not (out / "runs").exists()  # nothing simulated


def test_reference_past_a_limit_is_refused_then_forced(cli, tmp_path):
    # two_link: q_home = (-30, 60) deg, elbow limit 2.5 rad = 143.24 deg; +100 deg goes past it
    cfg = _cfg(tmp_path, f'robot = "{TWO_LINK}"\nscenario = "ideal"\nduration = 5.0\n[controller]\nname = "pid"\n'
                         '[trajectory]\nname = "point_to_point"\n'
                         'params = { delta_deg = [0.0, 100.0], t_start = 0.0, t_move = 4.0 }\n')
    code, text = cli("simulate", cfg, "--out", tmp_path / "out")
    assert code == 2
    assert "joint 2 (elbow): the reference reaches 143.2" in text and "upper position limit 143.239 deg" in text
    assert "--force" in text and not (tmp_path / "out" / "runs").exists()
    code, text = cli("simulate", cfg, "--out", tmp_path / "out", "--force", "--no-progress")
    assert code == 0, text
    c = json.loads((tmp_path / "out" / "summary.json").read_text())["experiments"]["run"]["controllers"]["pid"]
    assert c["status"] == "limit" and "joint 2 (elbow): the link angle reaches" in c["message"]
