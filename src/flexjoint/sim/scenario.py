"""Scenarios: how the true plant differs from the controllers' nominal model (SPEC.md §8).

A scenario is data, and it lives in a TOML file (the shipped ``ideal`` and ``paper`` are
``flexjoint/scenarios/{ideal,paper}.toml``). ``ideal`` is for verification; ``paper`` is the
default for reproducing Sec. V of the paper and its values are fixed (never tune the plant to
flatter a controller).

The file mirrors :class:`Scenario` (every key optional; defaults = ``ideal`` but with filtered
derivatives)::

    name = "my_plant"
    extends = "paper"            # optional: start from a shipped scenario or another file
    payload_kg = 1.0             # kg, unknown to the controllers
    payload_body = "tool"        # "tool" (default) | joint number 1..n | URDF link name
    payload_point = [0, 0, 0.1]  # m, in that body's frame (default: the tool point / the origin)
    payload_inertia = [[1e-3, 0, 0], [0, 1e-3, 0], [0, 0, 1e-3]]  # kg m² about the payload's COM
    J_scale = [1.1, 1.0, 0.9]    # true J = factor x nominal (one number or one per joint)
    stribeck_ratio = 1.5         # true f_s = ratio x true f_c (absent: no Stribeck bump)
    v_s = 0.02                   # rad/s
    torque_limit = true          # true: the robot's torque limits; false: none; or Nm (number / per joint)
    rate_hz = 3000.0
    [friction]                   # true = factor x nominal; one number or one per joint
    f_c = 1.2; f_l = 1.2; f_v = 0.85; sigma0 = 1.1; sigma1 = 0.9
    [sensors]                    # SensorConfig fields
    encoder_quantum = 6e-7; torque_noise_std = 0.01; torque_quantum = 0.005
    derivatives = "filtered"; dtheta_cutoff_hz = 200.0; dtau_cutoff_hz = 100.0
    delay_samples = 0; seed = 1

Errors (:class:`ScenarioError`, a ``ValueError``) name the file and the key, e.g.
``my_plant.toml: payload_kg: must be >= 0, got -1.0``.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from .._errors import format_validation_errors
from ..robot.model import RobotModel
from ..robot.sensing import SensorConfig, SensorsTable

__all__ = ["Scenario", "FrictionScale", "ScenarioError", "get_scenario", "load_scenario", "SCENARIOS",
           "scenario_names", "SCENARIO_DIR"]

#: folder of the shipped scenario files
SCENARIO_DIR = Path(__file__).resolve().parent.parent / "scenarios"


class ScenarioError(ValueError):
    """A scenario file or table is invalid; the message names the file, the key and what is expected."""


def _tup(v):
    """Hashable form of a scalar / list / array value (lists become tuples, numbers stay numbers)."""
    if v is None or isinstance(v, (bool, str)):
        return v
    if isinstance(v, (list, tuple, np.ndarray)):
        a = [_tup(x) for x in (v.tolist() if isinstance(v, np.ndarray) else v)]
        return tuple(a)
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    return v


def _per_joint(v, n: int, name: str) -> np.ndarray:
    a = np.asarray(v, float)
    if a.ndim == 0:
        return np.full(n, float(a))
    if a.shape != (n,):
        raise ScenarioError(f"scenario {name}: expected one number or {n} values (one per joint), got {a.size}")
    return a


@dataclass(frozen=True)
class FrictionScale:
    """Factors applied to the nominal (identified) friction to get the true plant's.

    Each is one number (all joints) or a tuple with one factor per joint.
    """

    f_c: float | tuple = 1.0  #: Coulomb level factor
    f_l: float | tuple = 1.0  #: load-dependent coefficient factor
    f_v: float | tuple = 1.0  #: viscous coefficient factor
    sigma0: float | tuple = 1.0  #: bristle stiffness factor
    sigma1: float | tuple = 1.0  #: bristle damping factor

    def __post_init__(self):
        for k in ("f_c", "f_l", "f_v", "sigma0", "sigma1"):
            object.__setattr__(self, k, _tup(getattr(self, k)))


@dataclass(frozen=True)
class Scenario:
    """Plant-versus-model differences, sensors, limits and rate of a run.

    Parameters
    ----------
    name : str
    description : str
    payload_kg : float
        Payload mass unknown to the controllers [kg].
    payload_body : None, int or str
        The body carrying it: None / ``"tool"`` = the robot's tool body, an int = joint number
        (1..n), a str = URDF link name.
    payload_point : tuple (3,) or None
        Payload COM in that body's frame [m]; None = the robot's tool point (tool body) or the
        body frame's origin (other bodies).
    payload_inertia : tuple (3, 3) or None
        Rotational inertia of the payload about its COM [kg m²], in that body's frame; None = a
        point mass.
    J_scale : float or tuple (n,)
        True motor inertia = J_scale × nominal.
    friction : FrictionScale
        True friction = factors × nominal (Table I).
    stribeck_ratio : float, tuple or None
        If set, the true friction has a Stribeck bump f_s = stribeck_ratio × (true f_c).
    v_s : float or tuple
        Stribeck velocity [rad/s].
    sensors : SensorConfig
        Sensors and derivative filters (with the noise seed and the delay).
    torque_limit : bool, float or tuple
        True = saturate |u| at the robot's ``tau_max``; False = no limit; a number (or one per
        joint) = that limit [Nm].
    rate_hz : float
        Control rate [Hz].
    delay_declared : bool
        The controllers are told the sensors' delay: in a run (``flexjoint simulate``,
        ``reproduce``, sweeps) a controller whose ``delay_samples`` option is not given gets the
        sensors' ``delay_samples`` (as the option ``"sensors"`` would). Default False: the
        controllers keep their own default (C3: a 3-sample predictor for an unknown delay).
        ``ideal`` sets it: exact sensors, and the controllers run the paper's laws exactly.
    """

    name: str
    description: str = ""
    payload_kg: float = 0.0
    payload_body: int | str | None = None
    payload_point: tuple | None = None
    payload_inertia: tuple | None = None
    J_scale: float | tuple = 1.0
    friction: FrictionScale = field(default_factory=FrictionScale)
    stribeck_ratio: float | tuple | None = None
    v_s: float | tuple = 0.02
    sensors: SensorConfig = field(default_factory=lambda: SensorConfig(derivatives="exact"))
    torque_limit: bool | float | tuple = False
    rate_hz: float = 3000.0
    delay_declared: bool = False

    def __post_init__(self):
        for k in ("payload_point", "payload_inertia", "J_scale", "stribeck_ratio", "v_s", "torque_limit"):
            object.__setattr__(self, k, _tup(getattr(self, k)))
        if self.payload_kg < 0 or not np.isfinite(self.payload_kg):
            raise ScenarioError(f"scenario payload_kg: must be >= 0, got {self.payload_kg}")
        if not (self.rate_hz > 0 and np.isfinite(self.rate_hz)):
            raise ScenarioError(f"scenario rate_hz: must be > 0, got {self.rate_hz}")

    def __str__(self) -> str:
        return self.name

    # -- the true robot ---------------------------------------------------------------------
    def _payload_body(self, nominal: RobotModel):
        """(0-based body index, placement of the given frame in the body's joint frame or None)."""
        b = self.payload_body
        if b is None or b == "tool":
            return nominal.tool_joint, None
        if isinstance(b, int) and not isinstance(b, bool):
            if not 1 <= b <= nominal.n:
                raise ScenarioError(f"scenario payload_body: joint number must be in 1..{nominal.n}, got {b}")
            return b - 1, None
        pm = nominal.pin_model
        if not pm.existFrame(b):
            links = [f.name for f in pm.frames if f.name not in ("universe", "root_joint")]
            raise ScenarioError(f"scenario payload_body: {b!r} is not a link of {nominal.name} "
                                f"(use 'tool', a joint number 1..{nominal.n}, or one of {links})")
        fr = pm.frames[pm.getFrameId(b)]
        parent = int(fr.parentJoint if hasattr(fr, "parentJoint") else fr.parent)
        if parent < 1:
            raise ScenarioError(f"scenario payload_body: link {b!r} is fixed to the base")
        return parent - 1, fr.placement

    def _with_payload(self, m: RobotModel) -> RobotModel:
        import pinocchio as pin

        from ..robot import rbd

        if self.payload_inertia is None and self.payload_body in (None, "tool") and self.payload_point is None:
            return m.with_payload(self.payload_kg)  # the original arithmetic (bit-identical `paper`)
        body, placement = self._payload_body(m)
        if self.payload_point is not None:
            p = np.asarray(self.payload_point, float)
            if p.shape != (3,):
                raise ScenarioError(f"scenario payload_point: expected 3 coordinates [m], got {p.size}")
        else:
            p = np.asarray(m.tool_point, float) if (body == m.tool_joint and placement is None) else np.zeros(3)
        Ic = np.zeros((3, 3))
        if self.payload_inertia is not None:
            Ic = _inertia_matrix(self.payload_inertia)
        inertia = pin.Inertia(float(self.payload_kg), p, Ic)
        if placement is not None:
            inertia = placement.act(inertia)
        pm = pin.Model(m.pin_model)
        jid = body + 1
        pm.inertias[jid] = pm.inertias[jid] + inertia
        if self.payload_inertia is None:
            tree = rbd.tree_with_point_mass(m.tree, body, float(self.payload_kg), np.asarray(inertia.lever))
        else:
            tree = rbd.tree_from_pinocchio(pm)
        return replace(m, pin_model=pm, tree=tree, payload=m.payload + float(self.payload_kg),
                       source=f"{m.source} + payload {self.payload_kg} kg on body {body + 1}")

    def plant_model(self, nominal: RobotModel) -> RobotModel:
        """The true robot of this scenario, derived from the controllers' nominal model.

        Parameters
        ----------
        nominal : RobotModel
            The model the controllers know.
        """
        m = nominal
        n = m.n
        if self.payload_kg or self.payload_inertia is not None:
            m = self._with_payload(m)
        js = self.J_scale if np.ndim(self.J_scale) == 0 else _per_joint(self.J_scale, n, "J_scale")
        if np.any(np.asarray(js) != 1.0):
            m = m.with_J(m.J * js)
        fs = self.friction
        fac = {k: (v if np.ndim(v) == 0 else _per_joint(v, n, f"friction.{k}"))
               for k, v in fs.__dict__.items()}
        fr = m.friction.scaled(**fac)
        if self.stribeck_ratio is not None:
            sr = self.stribeck_ratio if np.ndim(self.stribeck_ratio) == 0 else _per_joint(self.stribeck_ratio, n, "stribeck_ratio")
            vs = np.full(n, self.v_s) if np.ndim(self.v_s) == 0 else _per_joint(self.v_s, n, "v_s")
            fr = replace(fr, f_s=fr.f_c * sr, v_s=vs)
        return m.with_friction(fr)

    def u_max(self, model: RobotModel) -> np.ndarray:
        """Torque limit applied by the simulator [Nm] (inf where none).

        Parameters
        ----------
        model : RobotModel
            The robot (its file's torque limits).
        """
        tl = self.torque_limit
        if tl is True:
            return np.asarray(model.tau_max)
        if tl is False:
            return np.full(model.n, np.inf)
        return _per_joint(tl, model.n, "torque_limit")

    # -- data -------------------------------------------------------------------------------
    def describe(self) -> dict:
        """JSON-able description for reports."""
        return {
            "name": self.name,
            "description": self.description,
            "payload_kg": self.payload_kg,
            "payload_body": self.payload_body,
            "payload_point": self.payload_point,
            "payload_inertia": self.payload_inertia,
            "J_scale": self.J_scale,
            "friction_scale": dict(self.friction.__dict__),
            "stribeck_ratio": self.stribeck_ratio,
            "v_s": self.v_s,
            "sensors": self.sensors.to_dict(),
            "torque_limit": self.torque_limit,
            "rate_hz": self.rate_hz,
            "delay_declared": self.delay_declared,
        }

    def to_dict(self) -> dict:
        """The scenario as a file table (every key; ``Scenario.from_dict(s.to_dict()) == s``)."""
        def lst(v):
            return [lst(x) for x in v] if isinstance(v, tuple) else v

        d = {"name": self.name, "description": self.description, "payload_kg": self.payload_kg}
        for k in ("payload_body", "payload_point", "payload_inertia", "stribeck_ratio"):
            if getattr(self, k) is not None:
                d[k] = lst(getattr(self, k))
        d.update({"J_scale": lst(self.J_scale), "v_s": lst(self.v_s), "torque_limit": lst(self.torque_limit),
                  "rate_hz": self.rate_hz, "friction": {k: lst(v) for k, v in self.friction.__dict__.items()},
                  "sensors": self.sensors.to_dict()})
        if self.delay_declared:
            d["delay_declared"] = True
        return d

    @classmethod
    def from_dict(cls, table: dict, *, source: str = "scenario", prefix: str = "", base_dir=None) -> "Scenario":
        """Validate a scenario table (as in a file, ``extends`` allowed) and build the scenario.

        Parameters
        ----------
        table : dict
        source : str
            Named in error messages (the file).
        prefix : str
            Prepended to key names in messages (e.g. ``"scenario."`` for an inline table).
        base_dir : path, optional
            Where a relative ``extends`` path is looked up.

        Raises
        ------
        ScenarioError
        """
        table = dict(table)
        ext = table.pop("extends", None)
        if ext is not None:
            if not isinstance(ext, str):
                raise ScenarioError(f"{source}: {prefix}extends: expected a scenario name or a path, got {ext!r}")
            try:
                base = get_scenario(ext, base_dir=base_dir)
            except ValueError as e:
                raise ScenarioError(f"{source}: {prefix}extends: {e}") from None
            merged = base.to_dict()
            merged.pop("description", None)
            for k, v in table.items():
                if isinstance(v, dict) and isinstance(merged.get(k), dict):
                    merged[k] = {**merged[k], **v}
                else:
                    merged[k] = v
            table = merged
        try:
            f = ScenarioFile.model_validate(table)
        except ValidationError as e:
            raise ScenarioError(_format(source, prefix, e)) from None
        if f.payload_inertia is not None:
            try:
                _inertia_matrix(f.payload_inertia)
            except ScenarioError as e:
                raise ScenarioError(f"{source}: {prefix}payload_inertia: {e}") from None
        sens = {k: v for k, v in f.sensors.model_dump().items() if v is not None}
        try:
            sensors = SensorConfig(**sens)
        except ValueError as e:
            raise ScenarioError(f"{source}: {prefix}{e}") from None
        return cls(
            name=f.name or (Path(source).stem if source.endswith(".toml") else "custom"),
            description=f.description,
            payload_kg=float(f.payload_kg),
            payload_body=f.payload_body,
            payload_point=f.payload_point,
            payload_inertia=f.payload_inertia,
            J_scale=f.J_scale,
            friction=FrictionScale(**f.friction.model_dump()),
            stribeck_ratio=f.stribeck_ratio,
            v_s=f.v_s,
            sensors=sensors,
            torque_limit=f.torque_limit,
            rate_hz=float(f.rate_hz),
            delay_declared=bool(f.delay_declared),
        )


def _inertia_matrix(v) -> np.ndarray:
    a = np.asarray(v, float)
    if a.shape == (6,):  # Ixx, Iyy, Izz, Ixy, Ixz, Iyz
        xx, yy, zz, xy, xz, yz = a
        a = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    if a.shape != (3, 3):
        raise ScenarioError(f"expected a 3x3 matrix or [Ixx, Iyy, Izz, Ixy, Ixz, Iyz], got shape {a.shape}")
    if not np.allclose(a, a.T) or np.any(np.linalg.eigvalsh(0.5 * (a + a.T)) < -1e-12):
        raise ScenarioError(f"must be symmetric positive semi-definite [kg m²], got {a.tolist()}")
    return a


# -- file schema (pydantic at the boundary) ------------------------------------------------------
_Pos = Annotated[float, Field(gt=0, allow_inf_nan=False)]
_NonNeg = Annotated[float, Field(ge=0, allow_inf_nan=False)]
_PosVec = _Pos | list[_Pos]
_NonNegVec = _NonNeg | list[_NonNeg]


class _Strict(BaseModel):
    # strict: a string, a boolean or a float where a number, a flag or an integer is expected is an
    # error (lax parsing would read "5" as 5, 1 as true, 2.0 as 2); an integer is a number
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class _FrictionFile(_Strict):
    f_c: _PosVec = 1.0
    f_l: _NonNegVec = 1.0
    f_v: _NonNegVec = 1.0
    sigma0: _NonNegVec = 1.0
    sigma1: _NonNegVec = 1.0


class ScenarioFile(_Strict):
    """A scenario file (TOML) as read, before :class:`Scenario` is made from it."""

    name: str | None = None
    description: str = ""
    payload_kg: _NonNeg = 0.0
    payload_body: int | str | None = None
    payload_point: Annotated[list[Annotated[float, Field(allow_inf_nan=False)]], Field(min_length=3, max_length=3)] | None = None
    payload_inertia: list[list[float]] | list[float] | None = None
    J_scale: _PosVec = 1.0
    friction: _FrictionFile = _FrictionFile()
    stribeck_ratio: _PosVec | None = None
    v_s: _PosVec = 0.02
    sensors: SensorsTable = SensorsTable()
    torque_limit: bool | _PosVec = False
    rate_hz: _Pos = 3000.0
    delay_declared: bool = False


_KEYS = {"": list(ScenarioFile.model_fields), "friction": list(_FrictionFile.model_fields),
         "sensors": list(SensorsTable.model_fields)}


def _valid_keys(loc):
    return _KEYS.get(str(loc[0]) if len(loc) > 1 else "")


def _format(source: str, prefix: str, err: ValidationError) -> str:
    return format_validation_errors(source, err, prefix=prefix, valid_keys=_valid_keys)


def load_scenario(path) -> Scenario:
    """Read and validate a scenario TOML file.

    Parameters
    ----------
    path : str or pathlib.Path
        The scenario file.

    Raises
    ------
    ScenarioError
        Missing file, TOML syntax, unknown key, wrong type or value (naming the file and key).
    """
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ScenarioError(f"{path}: scenario file not found") from None
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{path}: TOML syntax error: {e}") from None
    raw.setdefault("name", path.stem)
    return Scenario.from_dict(raw, source=str(path), base_dir=path.parent)


SCENARIOS: dict[str, Scenario] = {p.stem: load_scenario(p) for p in sorted(SCENARIO_DIR.glob("*.toml"))}


def scenario_names() -> list[str]:
    """Names of the built-in scenarios."""
    return sorted(SCENARIOS)


def get_scenario(name: Any, base_dir=None) -> Scenario:
    """A scenario: a shipped one by name (``ideal``, ``paper``), a path to a scenario ``.toml``
    (relative to ``base_dir``), or a :class:`Scenario` (returned as is).

    Parameters
    ----------
    name : str, pathlib.Path or Scenario
        A shipped name, a path to a scenario file, or a scenario.
    base_dir : pathlib.Path, optional
        Directory a relative path is resolved against (default: the working directory).
    """
    if isinstance(name, Scenario):
        return name
    if isinstance(name, str) and name in SCENARIOS:
        return SCENARIOS[name]
    p = Path(str(name))
    if base_dir is not None and not p.is_absolute():
        p = Path(base_dir) / p
    if str(name).endswith(".toml") or p.is_file():
        return load_scenario(p)
    raise ScenarioError(f"unknown scenario {name!r}; known: {', '.join(scenario_names())}, or a path to a "
                        "scenario .toml file")
