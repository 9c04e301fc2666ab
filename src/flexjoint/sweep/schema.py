"""The sweep file's schema (pydantic): the tables and keys a sweep TOML may have, read strictly.

:func:`flexjoint.sweep.spec.parse_sweep` validates a file against :class:`SweepFile` first (a
wrong type or an unknown key is one :class:`SweepError` line naming it, with the valid keys), then
checks what the schema cannot say (field paths, distributions, the cases). The reference page
``docs/reference/sweep-file.md`` is generated from :class:`SweepFile`.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from .._errors import format_validation_errors

__all__ = ["SweepError", "SweepFile", "DistCfg", "ControllerSpec", "BaseCfg", "format_sweep_errors"]


class SweepError(ValueError):
    """A sweep file is invalid; the message names the file, the key and what is expected."""


class _Strict(BaseModel):
    # strict: a string, a boolean or a float where a number, a flag or an integer is expected is an
    # error (lax parsing would read "5" as 5, 1 as true, 2.0 as 2); an integer is a number
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


Scalar = bool | int | float | str


class DistCfg(_Strict):
    """How one field varies: a distribution (monte_carlo), or a list / linspace (grid, or a list to
    draw from). ``relative = true``: the value multiplies the base value."""

    dist: Literal["uniform", "normal", "loguniform"] | None = None
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    std: float | None = None
    num: int | None = None
    values: list[Scalar] | None = None
    relative: bool = False


class ControllerSpec(_Strict):
    """One ``[[controllers]]`` table: a controller of the comparison."""

    name: str
    label: str | None = None
    options: dict[str, bool | float | str] = {}
    gains: dict[str, list[float] | float] | None = None


class BaseCfg(_Strict):
    """The ``[base]`` table: the base run, as a run file without ``[controller]``."""

    robot: str = "miro3"
    scenario: str | dict[str, Any] = "paper"
    duration: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = None
    rate_hz: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = None
    window: Annotated[list[Annotated[float, Field(ge=0)]], Field(min_length=2, max_length=2)] | None = None
    trajectory: dict[str, Any]
    sensors: dict[str, Any] | None = None


class SweepFile(_Strict):
    """A whole sweep file."""

    kind: Literal["monte_carlo", "grid", "budget"]
    samples: int | None = None
    seed: int = 0
    base: BaseCfg
    controllers: Annotated[list[ControllerSpec], Field(min_length=1)]
    vary: dict[str, DistCfg] = {}
    reference: str | dict[str, Any] = "ideal"
    noise_seed: Literal["per_plant", "fixed"] | None = None
    title: str | None = None


_MODELS = {(): SweepFile, ("base",): BaseCfg, ("controllers",): ControllerSpec, ("vary",): DistCfg}


def _valid_keys(loc):
    parent = ("vary",) if loc[:1] == ("vary",) else tuple(p for p in loc[:-1] if isinstance(p, str))[:1]
    m = _MODELS.get(parent)
    return list(m.model_fields) if m else None


def format_sweep_errors(source: str, err: ValidationError) -> str:
    """One line per schema error of a sweep file, naming the key (and the valid keys of its table).

    Parameters
    ----------
    source : str
        The file, named in each line.
    err : pydantic.ValidationError
        What :meth:`SweepFile.model_validate` raised.
    """
    return format_validation_errors(source, err, valid_keys=_valid_keys)
