"""Sampled-data-aware gain design (control/robust_gains.py, issue 7 part C)."""

import numpy as np
import pytest

from flexjoint import load_robot
from flexjoint.control import gains as G
from flexjoint.control import make_controller
from flexjoint.control.robust_gains import ROBUST_DERATING, _ladder, robust_check, robust_gains


@pytest.fixture(scope="module")
def miro3():
    return load_robot("miro3")


@pytest.mark.parametrize("robot", ["miro3", "panda"])
def test_every_derating_level_keeps_condition25(robot):
    m = load_robot(robot)
    M = m.M(m.q_home)
    for i in range(m.n):
        lad = _ladder(m.J[i], m.K[i], M[i, i], 10.0, 5.0)
        assert [x[0] for x in lad] == list(ROBUST_DERATING)
        ratios = [G.condition25(G.CascadedGains.from_joints([x[2]]), [m.K[i]]).ratio[0] for x in lad]
        assert min(ratios) >= 1.25
        # rhs(25) scales with beta: the ratio grows as the gains are derated
        assert np.all(np.diff(ratios) > 0)


def test_robust_design_two_samples_feasible_where_table2_is_not(miro3):
    r = robust_gains(miro3, delay_max=2)
    assert r.feasible
    assert sorted(r.rho_by_delay()) == [0, 1, 2]
    assert all(c["ok"] and c["rho"] < 1 for c in r.checks)
    assert r.condition25.all_hold
    # the same checks on the paper's Table II gains: C3 (recommended form) fails at 2 samples, 1 rad/s
    t2 = robust_check(miro3, G.table2_gains(miro3.K), delays=[2], velocities=(1.0,), laws=("C3",))
    assert t2[0]["rho"] > 1.0 and not t2[0]["ok"]


def test_three_samples_infeasible_on_miro3_is_reported(miro3):
    r = robust_gains(miro3, delay_max=3)
    assert not r.feasible
    assert "INFEASIBLE" in r.text
    assert any(not c["ok"] for c in r.checks)


def test_gains_robust_choice_and_bad_name(miro3):
    c = make_controller("adaptive", miro3, "robust")
    r = robust_gains(miro3, delay_max=2)
    assert c.gains == r.gains
    with pytest.raises(ValueError, match="unknown gain design 'fast'"):
        make_controller("cascaded", miro3, "fast")


def test_bad_options(miro3):
    with pytest.raises(ValueError, match="delay_max"):
        robust_gains(miro3, delay_max=-1)
    with pytest.raises(ValueError, match="laws: unknown law"):
        robust_check(miro3, G.table2_gains(miro3.K), laws=("C9",), delays=[0])
