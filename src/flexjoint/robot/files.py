"""Robot files: ``<name>.toml`` next to its URDF, validated at load.

A robot file names the URDF (rigid links, joint axes, limits) and adds, per joint, what a URDF
cannot say: the link-side motor inertia J, the joint stiffness K, the motor torque limit and the
friction model. Errors name the file, the field and the expected value, e.g.
``miro3.toml: joints[2].stiffness must be > 0, got -6500``.

Schema (see ``src/flexjoint/robot/data/miro3.toml`` for a commented example)::

    [robot]   name, urdf (a URDF or MJCF file), description?, tool_link?, tool_point? [m],
              q_home_deg | q_home [rad], gravity? [m/s^2], q_min_deg?/q_max_deg? (override the
              file's limits), locked_joints?, locked_positions? [rad or m],
              identified_from? (set by ``flexjoint identify``)
    [[joints]] name, motor_inertia [kg m^2] (optional for an MJCF file with armature),
              stiffness [Nm/rad], torque_limit? [Nm], velocity_limit? [rad/s] (default: the file's),
              friction = {model = "lugre", f_c, f_l, f_v, sigma0, sigma1, f_s?, v_s?}
                       | {model = "coulomb_viscous", f_c, f_v}  (LuGre with tiny bristles)
    [gains]?  k_I, k_P, k_D, kT_over_k, kS_over_k, k_q, lam  (lists, one per joint)
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Annotated, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

__all__ = ["RobotFileError", "RobotFile", "read_robot_file", "format_validation_error"]


class RobotFileError(ValueError):
    """A robot file (or the URDF it names) is invalid; the message names file and field."""


Pos = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNeg = Annotated[float, Field(ge=0, allow_inf_nan=False)]


class _Strict(BaseModel):
    # strict: a string or a boolean where a number is expected is an error (lax parsing would read
    # "6500" as 6500 and true as 1); an integer is a number
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class LuGreSpec(_Strict):
    model: Literal["lugre"] = "lugre"
    f_c: Pos
    f_l: NonNeg = 0.0
    f_v: NonNeg
    sigma0: Pos
    sigma1: NonNeg
    f_s: Pos | None = None
    v_s: Pos | None = None


class CoulombViscousSpec(_Strict):
    model: Literal["coulomb_viscous"]
    f_c: Pos
    f_v: NonNeg
    f_l: NonNeg = 0.0


FrictionSpec = Annotated[Union[LuGreSpec, CoulombViscousSpec], Field(discriminator="model")]


class JointSpec(_Strict):
    name: str
    motor_inertia: Pos | None = None
    stiffness: Pos
    torque_limit: Pos | None = None
    velocity_limit: Pos | None = None
    friction: FrictionSpec


class RobotSection(_Strict):
    name: str
    urdf: str
    description: str = ""
    tool_link: str | None = None
    tool_point: tuple[float, float, float] = (0.0, 0.0, 0.0)
    q_home_deg: list[float] | None = None
    q_home: list[float] | None = None
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    q_min_deg: list[float] | None = None
    q_max_deg: list[float] | None = None
    locked_joints: list[str] = []
    locked_positions: list[float] | None = None
    identified_from: str | None = None

    @field_validator("tool_point", "gravity", mode="before")
    @classmethod
    def _vector3(cls, v):
        # TOML gives arrays as lists; strict mode takes a tuple only (its entries stay strict)
        return tuple(v) if isinstance(v, list) else v


class GainsSection(_Strict):
    k_I: list[Pos]
    k_P: list[Pos]
    k_D: list[Pos]
    kT_over_k: list[Pos]
    kS_over_k: list[Pos]
    k_q: list[Pos]
    lam: list[Pos]


class RobotFile(_Strict):
    robot: RobotSection
    joints: list[JointSpec] = Field(min_length=1)
    gains: GainsSection | None = None

    @field_validator("joints")
    @classmethod
    def _unique_names(cls, v):
        names = [j.name for j in v]
        dup = {x for x in names if names.count(x) > 1}
        if dup:
            raise ValueError(f"joint names must be unique, repeated: {sorted(dup)}")
        return v


def _loc(loc) -> str:
    # list entries numbered from 1, as joints everywhere: joints[1] is the first [[joints]] table
    out = ""
    for p in loc:
        if isinstance(p, int):
            out += f"[{p + 1}]"
        elif p in ("lugre", "coulomb_viscous"):
            continue  # discriminated-union tag: not part of the user's path
        else:
            out += ("." if out else "") + str(p)
    return out


def _num(x):
    return int(x) if float(x).is_integer() else x


def format_validation_error(source: str, err: ValidationError) -> str:
    """Turn a pydantic error into ``file: field message, got value`` lines.

    Parameters
    ----------
    source : str
        The file, named in each line.
    err : pydantic.ValidationError
        The error.
    """
    lines = []
    for e in err.errors():
        where = _loc(e["loc"])
        msg = e["msg"]
        typ = e["type"]
        if typ == "extra_forbidden":
            msg = "is not a known key (check the spelling)"
        elif typ == "missing":
            msg = "is required but missing"
        elif typ == "greater_than":
            msg = f"must be > {_num(e['ctx']['gt'])}"
        elif typ == "greater_than_equal":
            msg = f"must be >= {_num(e['ctx']['ge'])}"
        got = "" if typ == "missing" else f", got {e.get('input')!r}"
        lines.append(f"{source}: {where} {msg}{got}")
    return "\n".join(lines)


def read_robot_file(path: Path) -> RobotFile:
    """Parse and validate a robot TOML file (structure only; URDF checks happen in the loader).

    Parameters
    ----------
    path : pathlib.Path
        The robot ``.toml`` file.
    """
    path = Path(path)
    if not path.is_file():
        raise RobotFileError(f"{path}: robot file not found")
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise RobotFileError(f"{path.name}: not valid TOML: {e}") from None
    try:
        rf = RobotFile.model_validate(raw)
    except ValidationError as e:
        raise RobotFileError(format_validation_error(path.name, e)) from None
    n = len(rf.joints)
    for key in ("q_home_deg", "q_home", "q_min_deg", "q_max_deg"):
        v = getattr(rf.robot, key)
        if v is not None and len(v) != n:
            raise RobotFileError(f"{path.name}: robot.{key} must have {n} entries (one per joint), got {len(v)}")
    if rf.robot.q_home_deg is not None and rf.robot.q_home is not None:
        raise RobotFileError(f"{path.name}: give either robot.q_home_deg or robot.q_home, not both")
    if rf.gains is not None:
        for key in GainsSection.model_fields:
            v = getattr(rf.gains, key)
            if len(v) != n:
                raise RobotFileError(f"{path.name}: gains.{key} must have {n} entries (one per joint), got {len(v)}")
    return rf
