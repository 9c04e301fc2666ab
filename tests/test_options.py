"""Typed controller options (flexjoint.control.options): defaults, units, validation and docs in one
place per controller; describe() and the option names of make_controller / run configurations
come from them."""

import dataclasses

import numpy as np
import pytest

from flexjoint import load_robot
from flexjoint.control import make_controller
from flexjoint.control.adaptive import AdaptiveController
from flexjoint.control.adaptive_options import AdaptiveOptions
from flexjoint.control.cascaded import CascadedController, CascadedOptions
from flexjoint.control.options import OptionError
from flexjoint.control.pid import PIDController, PIDOptions


@pytest.fixture(scope="module")
def miro3():
    return load_robot("miro3")


@pytest.mark.parametrize("cls", [PIDOptions, CascadedOptions, AdaptiveOptions])
def test_every_option_is_documented_with_its_default(cls):
    schema = cls.schema()
    assert list(schema) == list(cls.names()) and "rate_hz" in schema
    for name, e in schema.items():
        assert e["doc"], name
        assert e["default"] == getattr(cls(), name) or (np.isinf(e["default"]) and np.isinf(getattr(cls(), name)))
    assert schema["rate_hz"]["unit"] == "Hz" and schema["rate_hz"]["lo_open"] is True
    assert cls().to_dict() == {f.name: f.default for f in dataclasses.fields(cls)}


@pytest.mark.parametrize("kw, msg", [
    ({"zeta": 0.0}, "option zeta must be > 0.0, got 0.0"),
    ({"observer_timing": 1.5}, "option observer_timing must be <= 1.0, got 1.5"),
    ({"friction_scale": "x"}, "option friction_scale must be a number, got 'x'"),
    ({"rate_hz": float("nan")}, "option rate_hz must be finite"),
    ({"delay_samples": 1.5}, "option delay_samples must be an integer >= 0, got 1.5"),
    ({"delay_samples": -1}, "option delay_samples must be an integer >= 0, got -1"),
    ({"bogus": 1}, "unknown option(s) ['bogus'] for PIDOptions; valid options: rate_hz, friction_compensation"),
])
def test_bad_pid_options_name_the_option(kw, msg):
    with pytest.raises(OptionError) as e:
        PIDOptions.from_kwargs(**kw)
    assert msg in str(e.value)
    assert isinstance(e.value, ValueError)


def test_choices_and_inf(miro3):
    with pytest.raises(ValueError, match=r"option integrator must be one of \['s_theta', 'e_theta'\], got 'x'"):
        CascadedOptions(integrator="x")
    assert np.isinf(CascadedOptions().eps)
    with pytest.raises(ValueError, match="option eps must be > 0.0"):
        CascadedOptions(eps=0.0)
    o = dataclasses.replace(CascadedOptions(), model_scale=0.8)
    assert o.model_scale == 0.8 and isinstance(o, CascadedOptions)


def test_controllers_take_the_dataclass_or_names(miro3):
    a = PIDController(miro3, options=PIDOptions(zeta=0.9, friction_scale=0.5))
    b = make_controller("pid", miro3, zeta=0.9, friction_scale=0.5)
    assert a.options == b.options and a.describe()["options"] == b.describe()["options"] == a.options.to_dict()
    assert PIDController.OPTIONS == PIDOptions.names() and CascadedController.OPTIONS == CascadedOptions.names()
    c = make_controller("cascaded", miro3, model_scale=0.6)
    d = c.describe()["options"]
    assert list(d) == list(CascadedOptions.names())
    assert d["model_scale"] == 0.6 and d["eps"] is None and d["saturation"] == "none (S = phi)"
    with pytest.raises(ValueError, match="unknown option"):
        make_controller("cascaded", miro3, zeta=1.0)


def test_flexjoint_controllers_lists_the_options_of_the_dataclasses(cli):
    import json

    r = cli("controllers", "cascaded", "--json")
    assert r.code == 0
    schema = json.loads(r.out)["controllers"]["cascaded"]
    assert list(schema) == list(CascadedOptions.names())
    assert schema["integrator"]["choices"] == ["s_theta", "e_theta"] and schema["eps"]["default"] == "inf"
    code, text = cli("controllers", "pid")
    assert code == 0 and "friction_scale" in text and "damping ratio" in text
    code, text = cli("controllers", "nope")
    assert code == 2 and "unknown controller 'nope'" in text


@pytest.mark.parametrize("kw, msg", [
    ({"gamma_theta": -1.0}, "option gamma_theta must be a number or one per joint, finite and >= 0, got -1.0"),
    ({"gamma_0": [1.0, float("nan")]}, "option gamma_0 must be a number or one per joint"),
    ({"init_scale": {"X": 1}}, "option init_scale: unknown keys ['X']; valid: J, friction, gamma_q"),
    ({"init_scale": {"J": 0.0}}, "option init_scale['J'] must be > 0.0, got 0.0"),
    ({"estimate_bounds": (2.0, 1.0)}, "option estimate_bounds must satisfy 0 <= lo < hi < inf, got (2.0, 1.0)"),
    ({"estimate_bounds": 3}, "option estimate_bounds must be (lo, hi) or None, got 3"),
    ({"z1_kappa": "x"}, "option z1_kappa must be a number > 0, one per joint or 'auto', got 'x'"),
    ({"z1_kappa": 0.0}, "option z1_kappa must be > 0.0, got 0.0"),
    ({"z1_observer": "x"}, "option z1_observer must be one of ['corrected', 'paper', 'scaled'], got 'x'"),
    ({"gamma_q_init": [[1.0]]}, "option gamma_q_init must be finite numbers, 10 per body"),
    ({"delay_samples": -1}, "option delay_samples must be an integer >= 0, got -1"),
    ({"composite_forgetting": -1.0}, "option composite_forgetting must be >= 0.0, got -1.0"),
    ({"adaptation_law": "x"}, "option adaptation_law must be one of ['composite', 'gradient'], got 'x'"),
])
def test_bad_adaptive_options_name_the_option(kw, msg):
    with pytest.raises(OptionError) as e:
        AdaptiveOptions(**kw)
    assert msg in str(e.value)


def test_adaptive_options_from_the_dataclass(miro3):
    o = AdaptiveOptions()
    assert AdaptiveController.OPTIONS == AdaptiveOptions.names() and o.delay_samples == 3
    assert o.z1_kappa == "auto" and o.estimate_bounds == (0.5, 2.0) and np.isinf(o.eps)
    # per-joint values are stored as tuples; the robot's joint count is checked by the controller
    assert AdaptiveOptions(gamma_0=[1, 2, 3]).gamma_0 == (1.0, 2.0, 3.0)
    with pytest.raises(ValueError, match=r"option gamma_0 must be a number or 3 numbers, finite and >= 0"):
        AdaptiveController(miro3, gamma_0=[1.0, 2.0])
    a = AdaptiveController(miro3, options=AdaptiveOptions(friction_injection=0.3, adaptation_law="gradient"))
    b = make_controller("adaptive", miro3, friction_injection=0.3, adaptation_law="gradient")
    assert a.options == b.options
    np.testing.assert_array_equal(a._pk.buf, b._pk.buf)
    d = a.describe()["options"]
    assert list(d)[:len(AdaptiveOptions.names())] == list(AdaptiveOptions.names())
    assert d["friction_injection"] == 0.3 and d["eps"] is None and d["z1_kappa_option"] == "auto"
    assert d["z1_kappa"] == 1000.0 and d["tool_body"] == 2
