"""Typed controller options: one frozen dataclass per controller, each field with its default,
unit, bounds or choices and a one-line doc, in one place.

A field is declared with :func:`option`; :class:`ControllerOptions` validates every field on
construction (one message naming the option and what is expected). From the dataclass come a
controller's ``describe()["options"]`` (:meth:`ControllerOptions.to_dict`), the option names that
``make_controller``, run configurations (``[controller.options]``) and sweeps accept
(``Controller.OPTIONS``) and their documentation (:meth:`ControllerOptions.schema`: default, unit,
bounds or choices, one line). Variants by :func:`dataclasses.replace`.

Example::

    @dataclass(frozen=True)
    class PIDOptions(ControllerOptions):
        rate_hz: float = option(3000.0, "control rate", unit="Hz", lo=0.0, lo_open=True)
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

__all__ = ["ControllerOptions", "option", "OptionError", "rate_option", "delay_option", "check_scalar", "check_choice"]


class OptionError(ValueError):
    """An option value outside its type, bounds or choices (the message names the option)."""


def option(default: Any, doc: str, *, unit: str = "", lo: float | None = None, hi: float | None = None,
           lo_open: bool = False, allow_inf: bool = False, choices: tuple | None = None,
           integer: bool = False, nullable: bool = False, validate=None, kind: str | None = None):
    """A field of a :class:`ControllerOptions` dataclass.

    Parameters
    ----------
    default : Any
        Default value.
    doc : str
        One line: what the option does (shown by ``describe()`` and the schema).
    unit : str
        SI unit of a number (``""``: dimensionless or not a number).
    lo, hi : float, optional
        Bounds of a number (``lo`` excluded when ``lo_open``).
    lo_open : bool
        ``lo`` itself is not allowed.
    allow_inf : bool
        ``inf`` is allowed (e.g. "no saturation").
    choices : tuple, optional
        The allowed values of a string option.
    integer : bool
        A whole number (stored as ``int``).
    nullable : bool
        ``None`` is allowed (it means "off" or "derived"; the doc says which).
    validate : callable, optional
        ``validate(name, value) -> value`` for a value that is not a plain number, flag or choice
        (a per-joint vector, a table, "auto"): returns the value to store or raises
        :class:`OptionError`.
    kind : str, optional
        The schema's name of such a value's type (with ``validate``), e.g. ``"float or (n,)"``.
    """
    meta = {"doc": doc, "unit": unit, "lo": lo, "hi": hi, "lo_open": lo_open, "allow_inf": allow_inf,
            "choices": choices, "integer": integer, "nullable": nullable, "validate": validate, "kind": kind}
    return dataclasses.field(default=default, metadata={"flexjoint": meta})


def check_choice(name: str, value, choices):
    """``value`` if it is one of ``choices``, else :class:`OptionError` naming the option.

    Parameters
    ----------
    name : str
        The option.
    value : object
        Its value.
    choices : sequence
        The allowed values.
    """
    if value not in choices:
        raise OptionError(f"option {name} must be one of {list(choices)}, got {value!r}")
    return value


def check_scalar(name: str, value, lo=None, hi=None, *, lo_open=False, allow_inf=False) -> float:
    """``value`` as a float within the bounds, else :class:`OptionError` naming the option.

    Parameters
    ----------
    name : str
        The option.
    value : object
        Its value (anything ``float`` takes).
    lo, hi : float, optional
        Bounds (``lo`` excluded when ``lo_open``).
    lo_open : bool
        ``lo`` itself is not allowed.
    allow_inf : bool
        ``inf`` is allowed.
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise OptionError(f"option {name} must be a number, got {value!r}") from None
    if math.isnan(v) or (math.isinf(v) and not allow_inf):
        raise OptionError(f"option {name} must be finite, got {value!r}")
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise OptionError(f"option {name} must be {'>' if lo_open else '>='} {lo}, got {v}")
    if hi is not None and v > hi:
        raise OptionError(f"option {name} must be <= {hi}, got {v}")
    return v


def _kind(f) -> str:
    m = f.metadata["flexjoint"]
    if m["validate"] is not None:
        return m["kind"] or "custom"
    if m["choices"] is not None:
        return "choice"
    if isinstance(f.default, bool):
        return "bool"
    if m["integer"]:
        return "int"
    return "float"


def _check(f, value):
    m = f.metadata["flexjoint"]
    name = f.name
    kind = _kind(f)
    if value is None and m["nullable"]:
        return None
    if m["validate"] is not None:
        return m["validate"](name, value)
    if kind == "choice":
        return check_choice(name, value, m["choices"])
    if kind == "bool":
        return bool(value)
    if kind == "int":
        lo = m["lo"]
        what = "an integer" + (f" >= {lo:g}" if lo is not None else "")
        try:
            d = int(value)
        except (TypeError, ValueError, OverflowError):
            raise OptionError(f"option {name} must be {what}, got {value!r}") from None
        if d != value or (lo is not None and d < lo) or (m["hi"] is not None and d > m["hi"]):
            raise OptionError(f"option {name} must be {what}" + (f" and <= {m['hi']:g}" if m["hi"] is not None else "")
                              + f", got {value!r}")
        return d
    return check_scalar(name, value, m["lo"], m["hi"], lo_open=m["lo_open"], allow_inf=m["allow_inf"])


@dataclasses.dataclass(frozen=True)
class ControllerOptions:
    """Base class of the controllers' option dataclasses (see the module docstring)."""

    def __post_init__(self):
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, _check(f, getattr(self, f.name)))

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The option names, in declaration order."""
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def from_kwargs(cls, options: "ControllerOptions | None" = None, **kwargs):
        """``options`` (default: the defaults) with ``kwargs`` replaced; an unknown name raises
        :class:`OptionError` listing the valid ones.

        Parameters
        ----------
        options : ControllerOptions, optional
            The options to start from (an instance of this class).
        **kwargs
            Options by name.
        """
        bad = [k for k in kwargs if k not in cls.names()]
        if bad:
            raise OptionError(f"unknown option(s) {bad} for {cls.__name__}; valid options: {', '.join(cls.names())}")
        base = cls() if options is None else options
        if not isinstance(base, cls):
            raise OptionError(f"options must be a {cls.__name__}, got {type(base).__name__}")
        return dataclasses.replace(base, **kwargs) if kwargs else base

    def to_dict(self) -> dict:
        """``{name: value}`` (JSON-able: ``inf`` stays a float)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    @classmethod
    def schema(cls) -> dict:
        """``{name: {type, default, unit, doc, [lo, hi, lo_open, choices]}}`` of every option."""
        out = {}
        for f in dataclasses.fields(cls):
            m = f.metadata["flexjoint"]
            e = {"type": _kind(f) + (" or None" if m["nullable"] else ""), "default": f.default, "unit": m["unit"],
                 "doc": m["doc"]}
            for k in ("lo", "hi", "choices"):
                if m[k] is not None:
                    e[k] = list(m[k]) if k == "choices" else m[k]
            if m["lo"] is not None:
                e["lo_open"] = m["lo_open"]
            out[f.name] = e
        return out


def rate_option(default: float = 3000.0):
    """The ``rate_hz`` field every controller has: its control rate (a controller owns its period).

    Parameters
    ----------
    default : float
        Default rate [Hz].
    """
    return option(default, "control rate; T = 1/rate_hz integrates every state", unit="Hz", lo=0.0, lo_open=True)


def delay_option(default: int = 0):
    """The ``delay_samples`` field of a controller with the delay predictor of :mod:`.delay`.

    Parameters
    ----------
    default : int
        Default horizon [samples].
    """
    return option(default, "measurement delay the controller predicts over (control/delay.py)", unit="samples",
                  lo=0, integer=True)
