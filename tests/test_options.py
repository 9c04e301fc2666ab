"""Typed controller options (flexjoint.control.options): defaults, units, validation and docs in one
place per controller; describe() and the option names of make_controller / run configurations
come from them."""

import dataclasses

import numpy as np
import pytest

from flexjoint import load_robot
from flexjoint.control import make_controller
from flexjoint.control.cascaded import CascadedController, CascadedOptions
from flexjoint.control.options import OptionError
from flexjoint.control.pid import PIDController, PIDOptions


@pytest.fixture(scope="module")
def miro3():
    return load_robot("miro3")


@pytest.mark.parametrize("cls", [PIDOptions, CascadedOptions])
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
