"""The rigid-link design of joints the robust design cannot reach, and its rule for an elastic mode
above the derivative filters (control/rigid_gains.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from flexjoint.control.rigid_gains import (
    FRICTION_MARGIN,
    MODE_DAMPING,
    MODE_FRICTION_MARGIN,
    MODE_PREDICTOR_SAMPLES,
    mode_above_filters,
    rigid_link_bandwidth,
    rigid_link_joint_gains,
)
from flexjoint.robot.sensing import SensorConfig

ROOT = Path(__file__).resolve().parents[1]
KINOVA = ROOT / "examples" / "robots" / "kinova" / "kinova.toml"
PAPER = SensorConfig()  # the paper's 200/100 Hz filters

# the Kinova example's wrist roll (J, K of examples/robots/kinova, m = M_66(q_home)) and its wrist 1
WRIST_ROLL = (0.05, 3000.0, 0.00077764)
WRIST_1 = (0.05, 3000.0, 0.0305)


def test_mode_above_filters_is_the_resonance_against_the_slowest_filter():
    J, K, m = WRIST_ROLL
    assert np.sqrt(K * (1 / J + 1 / m)) / (2 * np.pi) == pytest.approx(315.0, abs=1.0)
    assert mode_above_filters(J, K, m, PAPER)  # 315 Hz > 100 Hz
    assert not mode_above_filters(*WRIST_1, PAPER)  # 63 Hz < 100 Hz
    assert mode_above_filters(*WRIST_1, SensorConfig(dtheta_cutoff_hz=50.0, dtau_cutoff_hz=50.0))
    assert not mode_above_filters(J, K, m, SensorConfig(derivatives="exact"))


def test_mode_damping_sets_k_s_from_the_two_mass_relation():
    """k_S = 2 zeta_m w_r J: tau'' + (k_S/J) tau' + w_r^2 tau = 0 when the link barely moves the motor."""
    J, K, m = WRIST_ROLL
    wb = rigid_link_bandwidth(PAPER, 3000.0)
    plain = rigid_link_joint_gains(J, K, m, wb)
    damped = rigid_link_joint_gains(J, K, m, wb, mode_damping=MODE_DAMPING)
    wr = np.sqrt(K * (1 / J + 1 / m))
    assert damped.k_S == pytest.approx(2 * MODE_DAMPING * wr * J)
    assert damped.k_S > 50 * plain.k_S  # 19.8 against 1e-3 K / w_b = 0.095 Nm s/rad
    for f in ("k_I", "k_P", "k_D", "k_T", "k_q", "lam"):  # only k_S changes
        assert getattr(damped, f) == getattr(plain, f)
    assert MODE_FRICTION_MARGIN > FRICTION_MARGIN and MODE_PREDICTOR_SAMPLES == 3


def _kinova():
    from flexjoint import load_robot

    try:
        return load_robot(KINOVA)
    except Exception as e:  # noqa: BLE001
        pytest.skip(f"example-robot-data not installed (pip install 'flexjoint[robots]'): {e}")


def test_kinova_default_design_damps_the_wrist_roll_mode_and_the_cascaded_controller_runs_the_predictor():
    from flexjoint.control import make_controller
    from flexjoint.control.feasibility import loop_verdict
    from flexjoint.control.gains.defaults import default_cascaded_gains, default_predictor_samples
    from flexjoint.sim import get_scenario

    model = _kinova()
    g, text = default_cascaded_gains(model)
    assert default_predictor_samples(model) == MODE_PREDICTOR_SAMPLES
    assert "joint(s) 6: mode above the 100 Hz derivative filter, damped actively" in text
    J, K = float(model.J[5]), float(model.K[5])
    m = float(model.M(model.q_home)[5, 5])
    assert g.k_S[5] == pytest.approx(2 * MODE_DAMPING * np.sqrt(K * (1 / J + 1 / m)) * J)
    c = make_controller("cascaded", model, rate_hz=3000.0)
    assert c.delay_samples == MODE_PREDICTOR_SAMPLES and "delay_samples = 3" in c.gains_source
    assert make_controller("cascaded", model, rate_hz=3000.0, delay_samples=0).delay_samples == 0  # the user's
    assert make_controller("cascaded", model, g, rate_hz=3000.0).delay_samples == 0  # gains given: no default

    # the posture and velocity of the default point_to_point reference at t = 1.77 s, where the
    # design without the mode rule (and the controller without the predictor) was unstable
    sc = get_scenario("paper")
    plant = sc.plant_model(model)
    q0 = np.deg2rad([285.4, 185.4, 88.4, 253.4, 93.4, 85.4])
    v = [np.full(6, 0.343)]
    assert loop_verdict(c, plant, sc.sensors, velocities=v, q0=q0).rho < 1.0
    wb = rigid_link_bandwidth(PAPER, 3000.0)
    old = rigid_link_joint_gains(J, K, m, wb, FRICTION_MARGIN * float(model.friction.sigma1[5] + model.friction.f_v[5]))
    from flexjoint.control import gains as G

    js = [g.joint(i) for i in range(6)]
    js[5] = old
    c_old = make_controller("cascaded", model, G.CascadedGains.from_joints(js), rate_hz=3000.0)
    bad = loop_verdict(c_old, plant, sc.sensors, velocities=v, q0=q0)
    assert bad.rho > 1.0 and 6 in bad.worst_joints
    # k_S alone, without the predictor's phase lead, does not damp it
    c_nopred = make_controller("cascaded", model, g, rate_hz=3000.0, delay_samples=0)
    assert loop_verdict(c_nopred, plant, sc.sensors, velocities=v, q0=q0).rho > 1.0
