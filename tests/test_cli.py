"""CLI: each bad-input case gives one clear message naming the field, exit code 2, no traceback."""

from __future__ import annotations

import json
import textwrap

import pytest


GOOD = """
robot = "miro3"
scenario = "ideal"
duration = 0.2
[controller]
name = "cascaded"
[trajectory]
name = "point_to_point"
"""


def _cfg(tmp_path, text, name="run.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


BAD_CASES = {
    "unknown key": (GOOD.replace('duration = 0.2', 'duration = 0.2\nspeed = 3'), ["speed", "unknown key"]),
    "unknown nested key": (GOOD.replace('name = "cascaded"', 'name = "cascaded"\ngain = 3'),
                           ["controller.gain", "unknown key", "gains"]),
    "wrong type": (GOOD.replace("duration = 0.2", 'duration = "long"'), ["duration", "number"]),
    "wrong length": (GOOD + '[controller.gains]\nk_P = [1.0, 2.0]\nk_I=1\nk_D=1\nk_T=1\nk_S=1\nk_q=1\nlam=1\n',
                     ["controller.gains.k_P", "expected 3 values"]),
    "wrong length trajectory": (GOOD.replace('name = "point_to_point"', 'name = "point_to_point"\nparams = { delta = [0.1, 0.2] }'),
                                ["trajectory", "delta"]),
    "unknown robot": (GOOD.replace('robot = "miro3"', 'robot = "r2d2"'), ["robot", "r2d2"]),
    "unknown controller": (GOOD.replace('name = "cascaded"', 'name = "lqr"'), ["controller.name", "lqr", "cascaded"]),
    "unknown controller option": (GOOD.replace('name = "cascaded"', 'name = "cascaded"\noptions = { turbo = true }'),
                                  ["controller.options", "turbo"]),
    "unknown trajectory": (GOOD.replace('name = "point_to_point"', 'name = "zigzag"'), ["trajectory", "zigzag", "periodic"]),
    "non-positive gain": (GOOD + '[controller.gains]\nk_P = [1.0, -5.0, 2.0]\n', ["controller.gains.k_P[2]", "> 0", "-5"]),
    "zero gain pid": (GOOD.replace('"cascaded"', '"pid"') + '[controller.gains]\nk_P = 0\nk_I = 1\nk_D = 1\n',
                      ["controller.gains.k_P", "> 0"]),
    "missing controller": (GOOD.replace('[controller]\nname = "cascaded"\n', ''), ["controller", "missing"]),
    "toml syntax": ("robot = \n", ["TOML"]),
}


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_bad_config_exit_2_with_clear_message(tmp_path, cli, case):
    text, must = BAD_CASES[case]
    p = _cfg(tmp_path, text)
    code, out = cli("simulate", str(p), "--out", str(tmp_path / "o"), "--no-progress")
    assert code == 2, out
    assert "Traceback" not in out
    for m in must:
        assert m in out, (case, m, out)
    assert not (tmp_path / "o" / "summary.json").exists()


def test_missing_config_file(tmp_path, cli):
    code, out = cli("simulate", str(tmp_path / "nope.toml"))
    assert code == 2 and "no such file" in out and "Traceback" not in out


def test_simulate_good_config_writes_result_plots_summary(tmp_path, cli):
    via = tmp_path / "via.csv"
    via.write_text("t, q1_deg, q2_deg, q3_deg\n0, 0, -20, 70\n1, 5, -10, 60\n2, 0, -20, 70\n")
    p = _cfg(tmp_path, GOOD.replace('name = "point_to_point"', 'file = "via.csv"'))
    code, out = cli("simulate", str(p), "--out", str(tmp_path / "o"), "--no-progress")
    assert code == 0, out
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    c = s["experiments"]["run"]["controllers"]["cascaded"]
    assert c["status"] == "ok" and len(c["rmse_e_theta_deg"]) == 3
    assert (tmp_path / "o" / "report.html").exists()
    assert (tmp_path / "o" / "figures" / "run_e_theta.png").exists()
    assert (tmp_path / "o" / "runs" / c["run_id"] / "signals.parquet").exists()


def test_simulate_divergence_reported_exit_1(tmp_path, cli):
    p = _cfg(tmp_path, GOOD.replace('"cascaded"', '"pid"').replace("duration = 0.2", "duration = 0.5")
             + "[controller.gains]\nk_P = 1e9\nk_I = 1\nk_D = 1\n")
    code, out = cli("simulate", str(p), "--out", str(tmp_path / "o"), "--no-progress")
    assert code == 1
    assert "diverged" in out and "t =" in out
    assert (tmp_path / "o" / "summary.json").exists()


def test_robots_lists_shipped(cli):
    r = cli("robots", "--json")
    assert r.code == 0
    names = [r["name"] for r in json.loads(r.out)["robots"]]
    assert "miro3" in names and "panda" in names


def test_gains_json_miro3_table2(cli):
    r = cli("gains", "--robot", "miro3", "--json")
    assert r.code == 0
    d = json.loads(r.out)
    assert len(d["joints"]) == 3
    for j in d["joints"]:
        assert {"name", "gains", "condition25_rhs", "condition25_holds", "poles"} <= set(j)
        assert j["condition25_holds"]
    assert d["joints"][0]["gains"]["k_P"] == 8443.0
    assert d["stable"]


def test_gains_json_panda_default_and_user_poles(cli):
    r = cli("gains", "--robot", "panda", "--json")
    assert r.code == 0 and len(json.loads(r.out)["joints"]) == 7
    # the single-joint poles of Table II's gains, placed again, give Table II back
    sj = [j["single_joint_poles"] for j in json.loads(cli("gains", "--robot", "miro3", "--json").out)["joints"]]
    args = []
    for p in sj:
        args += ["--poles", ",".join(f"{complex(a, b)}".strip("()") for a, b in p)]
    r = cli("gains", "--robot", "miro3", "--json", *args)
    assert r.code == 0, r.err
    d = json.loads(r.out)
    assert "pole placement" in d["gains_source"]
    kp = [j["gains"]["k_P"] for j in d["joints"]]
    assert kp == pytest.approx([8443, 7268, 7714], rel=0.01)


def test_gains_relative_poles(cli):
    cap = cli("gains", "--robot", "panda", "--json", "--relative", "--poles", "-0.01,-0.1,-0.3,-1.6+0.32j,-1.6-0.32j")
    assert cap.code == 0, cap.err
    d = json.loads(cap.out)  # JSON on stdout, warnings on stderr
    assert "resonance" in d["gains_source"] and d["stable"]
    # condition (25) fails on 4 of 7 joints with these poles: a warning names them (not silence)
    bad = [j["name"] for j in d["joints"] if not j["condition25_holds"]]
    assert len(bad) == 4
    err = " ".join(cap.err.split())
    assert "warning:" in err and "condition (25)" in err and "4 of 7 joints" in err
    for name in bad:
        assert name in err


def test_gains_default_has_no_warning(cli):
    r = cli("gains", "--robot", "miro3")
    assert r.code == 0 and "warning" not in r.err


@pytest.mark.parametrize("argv,must", [
    (["gains", "--robot", "r2d2"], "r2d2"),
    (["gains", "--poles", "-1,-2"], "5 poles"),
    (["gains", "--poles", "-1,-2,x,4,5"], "--poles"),
    (["gains", "--poles", "1,2,3,4,5"], "--poles"),
    (["reproduce", "--only", "fig4"], "fig4"),
    (["reproduce", "--scenario", "mars"], "mars"),
])
def test_bad_cli_arguments_exit_2(cli, argv, must):
    code, out = cli(*argv)
    assert code == 2, out
    assert must in out and "Traceback" not in out


@pytest.mark.parametrize("name", ["periodic_cascaded.toml", "via_points.toml", "two_link/run.toml"])
def test_shipped_example_configs_are_valid(name):
    from pathlib import Path

    from flexjoint.experiments.config import load_config, resolve_config

    p = Path(__file__).resolve().parents[1] / "examples" / name
    exp, job, mapping, model = resolve_config(load_config(p), str(p), base_dir=p.parent)
    assert job.duration > 0 and exp.runs[0].controller in ("pid", "cascaded", "adaptive")
