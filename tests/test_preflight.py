"""Runs are checked before they start: gains the tool chose (sampled loop) and the reference's limits."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from flexjoint.experiments.config import load_config, resolve_config
from flexjoint.experiments.preflight import PreflightError, preflight

ROOT = Path(__file__).resolve().parents[1]
TWO_LINK = ROOT / "examples" / "two_link" / "two_link.toml"


def _job(tmp_path, text):
    p = tmp_path / "run.toml"
    p.write_text(f'robot = "{TWO_LINK}"\n' + text)
    return resolve_config(load_config(p), str(p), tmp_path)[1]


def test_default_gains_at_a_rate_they_cannot_stand_are_refused(tmp_path):
    body = ('scenario = "paper"\nrate_hz = {rate}\n[controller]\nname = "cascaded"\n[trajectory]\nname = "point_to_point"\n'
            'params = {{ delta_deg = [20.0, -30.0], t_move = 2.0 }}\n')
    ok = preflight(_job(tmp_path, body.format(rate=3000.0)))
    assert ok.ok and ok.gains is not None and ok.gains.stable and ok.gains.rho < 1.0
    bad = preflight(_job(tmp_path, body.format(rate=250.0)))
    assert not bad.ok and not bad.gains.stable and bad.gains.rho > 1.0
    msg = bad.messages()[0]
    assert "unstable sampled loop at 250 Hz" in msg and "rate_hz" in msg and "--robust --delay" in msg
    with pytest.raises(PreflightError, match="unstable sampled loop"):
        bad.raise_if_failed()


def test_user_gains_are_not_second_guessed(tmp_path):
    job = _job(tmp_path, 'scenario = "paper"\nrate_hz = 250.0\n[controller]\nname = "cascaded"\n'
                         '[controller.gains]\nk_I = 10.0\nk_P = 100.0\nk_D = 5.0\nkT_over_k = 0.1\nkS_over_k = 0.001\n'
                         'k_q = 1.0\nlam = 10.0\n[trajectory]\nname = "point_to_point"\nparams = { delta_deg = [20.0, -30.0] }\n')
    assert preflight(job, check_limits=False).gains is None


def test_a_reference_past_a_urdf_limit_names_joint_time_and_value(tmp_path):
    # two_link.urdf: both joints within [-2.5, 2.5] rad = [-143.24, 143.24] deg; q_home = (-30, 60) deg
    job = _job(tmp_path, '[controller]\nname = "cascaded"\n[trajectory]\nname = "point_to_point"\n'
                         'params = { delta_deg = [20.0, 100.0], t_start = 0.5, t_move = 4.0 }\n')
    pf = preflight(job, check_gains=False)
    assert [(v.joint, v.kind) for v in pf.limits] == [(2, "position")]
    v = pf.limits[0]
    assert v.name == "elbow" and 0.5 < v.t < 4.5 and v.value == pytest.approx(143.24, abs=0.2)
    assert v.limit == pytest.approx(np.rad2deg(2.5))
    msg = pf.messages()[0]
    assert msg.startswith("joint 2 (elbow): the reference reaches 143.") and "upper position limit 143.239 deg" in msg
    assert "--force" in msg


def test_velocity_and_torque_limits(tmp_path):
    # 2 rad/s velocity limit (two_link.urdf): 100 deg in 0.2 s moves at ~16 rad/s peak
    job = _job(tmp_path, '[controller]\nname = "cascaded"\n[trajectory]\nname = "point_to_point"\n'
                         'params = { delta_deg = [60.0, 10.0], t_start = 0.5, t_move = 0.2 }\n')
    kinds = {(v.joint, v.kind) for v in preflight(job, check_gains=False).limits}
    assert (1, "velocity") in kinds and (1, "torque") in kinds
