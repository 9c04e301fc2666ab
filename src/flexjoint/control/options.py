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

__all__ = ["ControllerOptions", "option", "OptionError"]


class OptionError(ValueError):
    """An option value outside its type, bounds or choices (the message names the option)."""


def option(default: Any, doc: str, *, unit: str = "", lo: float | None = None, hi: float | None = None,
           lo_open: bool = False, allow_inf: bool = False, choices: tuple | None = None,
           integer: bool = False):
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
    """
    meta = {"doc": doc, "unit": unit, "lo": lo, "hi": hi, "lo_open": lo_open, "allow_inf": allow_inf,
            "choices": choices, "integer": integer}
    return dataclasses.field(default=default, metadata={"flexjoint": meta})


def _kind(f) -> str:
    m = f.metadata["flexjoint"]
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
    if kind == "choice":
        if value not in m["choices"]:
            raise OptionError(f"option {name} must be one of {list(m['choices'])}, got {value!r}")
        return value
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
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise OptionError(f"option {name} must be a number, got {value!r}") from None
    if math.isnan(v) or (math.isinf(v) and not m["allow_inf"]):
        raise OptionError(f"option {name} must be finite, got {value!r}")
    lo, hi = m["lo"], m["hi"]
    if lo is not None and (v < lo or (m["lo_open"] and v == lo)):
        raise OptionError(f"option {name} must be {'>' if m['lo_open'] else '>='} {lo}, got {v}")
    if hi is not None and v > hi:
        raise OptionError(f"option {name} must be <= {hi}, got {v}")
    return v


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
            e = {"type": _kind(f), "default": f.default, "unit": m["unit"], "doc": m["doc"]}
            for k in ("lo", "hi", "choices"):
                if m[k] is not None:
                    e[k] = list(m[k]) if k == "choices" else m[k]
            if m["lo"] is not None:
                e["lo_open"] = m["lo_open"]
            out[f.name] = e
        return out
