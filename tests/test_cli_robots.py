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


def test_deploy_refuses_infeasible_default_gains_before_compiling(cli, tmp_path):
    cfg = _cfg(tmp_path, f'robot = "{TWO_LINK}"\nscenario = "paper"\nrate_hz = 250.0\nduration = 1.0\n'
                         '[controller]\nname = "cascaded"\n[trajectory]\nname = "point_to_point"\n'
                         'params = { delta_deg = [20.0, -30.0], t_move = 2.0 }\n')
    out = tmp_path / "dep"
    code, text = cli("deploy", cfg, "--out", out)
    assert code == 2
    assert "unstable sampled loop at 250 Hz" in text and "--robust --delay" in text
    assert not out.exists()  # nothing compiled or written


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


def test_gains_shows_the_check_a_run_makes(cli):
    r = cli("gains", "--robot", TWO_LINK, "--json")
    assert r.code == 0, r
    d = json.loads(r.out)
    assert d["sampled_loop"]["scenario"] == "paper"
    for name in ("cascaded", "adaptive"):
        assert d["sampled_loop"][name]["stable"] is True and d["sampled_loop"][name]["rho"] < 1.0


def test_identified_robot_with_a_changing_scenario_warns(tmp_path):
    from flexjoint import load_robot
    from flexjoint.experiments.config import stacking_warning

    text = TWO_LINK.read_text().replace('name = "two_link"', 'name = "two_link_identified"\nidentified_from = "two_link"', 1)
    (tmp_path / "two_link.urdf").write_text((TWO_LINK.parent / "two_link.urdf").read_text())
    p = tmp_path / "identified.toml"
    p.write_text(text)
    m = load_robot(p)
    w = stacking_warning(m, "paper")
    assert w is not None and "identified on 'two_link'" in w and "0.5 kg payload" in w and "plant_robot = 'two_link'" in w
    assert stacking_warning(m, "paper", plant_robot="two_link") is None
    assert stacking_warning(m, "ideal") is None
    assert stacking_warning(load_robot(TWO_LINK), "paper") is None


EXAMPLES = ROOT / "examples" / "robots"


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["ur5", "panda", "kinova"])
def test_example_robot_runs_finish_ok(cli, tmp_path, robot):
    from flexjoint.robot.model import resolve_description_path

    try:
        resolve_description_path("package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf", ROOT)
    except Exception:
        pytest.skip("example-robot-data not installed (pip install 'flexjoint[robots]')")
    r = cli("simulate", EXAMPLES / robot / "run.toml", "--out", tmp_path / robot, "--json")
    assert r.code == 0, r
    assert json.loads(r.out)["status"] == "ok"


@pytest.mark.parametrize("width", [60, 80, 100, 140, 220])
def test_rmse_table_never_cuts_a_number(width):
    """A reproduce-like table (4 runs with long labels, 3 joints) and a 7-joint one show every
    number in full at any width, as a pipe would print them."""
    import io

    from rich.console import Console

    from flexjoint.cli.common import fmt_num, rmse_table

    for n in (3, 7):
        vals = [1.234567e-5 * (j + 1) for j in range(n)]
        ctrls = {f"c{i}": {"label": f"C{i} a rather long label for run number {i}", "status": "ok",
                           "rmse_e_theta_deg": [v * (i + 1) for v in vals], "rmse_e_q_deg": [v * 3 for v in vals]}
                 for i in range(4)}
        summary = {"experiments": {"fig8": {"window_s": [5.0, 40.0], "controllers": ctrls}}}
        buf = io.StringIO()
        con = Console(file=buf, width=width, force_terminal=False)
        con.print(rmse_table(summary, "fig8", width=width))
        out = buf.getvalue()
        assert max(len(line) for line in out.splitlines()) <= width
        for c in ctrls.values():
            for v in c["rmse_e_theta_deg"] + c["rmse_e_q_deg"]:
                assert fmt_num(v) in out, (width, n, fmt_num(v), out)


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["cascaded", "adaptive"])
@pytest.mark.parametrize("trajectory", ["periodic", "point_to_point"])
def test_kinova_paper_runs_finish_ok_with_the_default_design(cli, tmp_path, controller, trajectory):
    """The Kinova example (continuous joints, a 315 Hz wrist-roll mode) in ``paper`` with gains the
    tool chose: the check before the run passes and the run finishes ok; `flexjoint gains` agrees."""
    from flexjoint.robot.model import resolve_description_path

    try:
        resolve_description_path("package://example-robot-data/robots/kinova_description/robots/kinova.urdf", ROOT)
    except Exception:
        pytest.skip("example-robot-data not installed (pip install 'flexjoint[robots]')")
    robot = EXAMPLES / "kinova" / "kinova.toml"
    cfg = _cfg(tmp_path, f'robot = "{robot}"\nscenario = "paper"\n[controller]\nname = "{controller}"\n'
                         f'[trajectory]\nname = "{trajectory}"\n')
    r = cli("simulate", cfg, "--out", tmp_path / "out", "--json", "--no-progress")
    assert r.code == 0, r
    d = json.loads(r.out)
    assert d["status"] == "ok", d["message"]
    assert d["checks"]["gains"]["stable"] is True and d["checks"]["gains"]["rho"] < 1.0
    g = cli("gains", "--robot", robot, "--json")
    assert g.code == 0, g
    assert json.loads(g.out)["sampled_loop"][controller]["stable"] is True
