"""The TOML configuration of ``flexjoint simulate`` (one user run), validated at the boundary.

Example (every key shown; only ``controller.name`` and the trajectory are required)::

    robot = "miro3"            # shipped name or path to a robot .toml
    plant_robot = "miro3"      # optional: the scenario's plant is built from this robot instead
                               # (e.g. controllers use an identified.toml, the plant stays miro3's)
    scenario = "paper"         # "paper" | "ideal" | a scenario .toml path | an inline [scenario] table
    duration = 20.0            # s; default: the trajectory's duration
    rate_hz = 3000.0           # control rate; default: the scenario's
    store_rate_hz = 1000.0     # rate of the stored signals (0 = every control sample)
    window = [5.0, 20.0]       # metric window [s]; default: the whole run

    [controller]
    name = "cascaded"          # pid | cascaded | adaptive
    options = { model_scale = 1.0 }
    [controller.gains]         # optional; per joint lists (or one number for all joints), > 0
    k_I = [1619.0, 1048.4, 1110.7]
    ...
    # or, instead of the table: gains = "robust" in [controller] (control/robust_gains.py)

    [trajectory]
    name = "periodic"          # periodic | point_to_point | step   (or: file = "via.csv")
    params = { period = 8.0, a_deg = [10, 20, 20] }   # SI/rad; a key ending in _deg is in degrees

    [sensors]                  # optional overrides of the scenario's sensors
    torque_noise_std = 0.02

Errors name the field and what is expected (:class:`ConfigError`), e.g.
``run.toml: controller.gains.k_P[1]: must be > 0, got -5``.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from .._errors import format_validation_errors
from ..robot.sensing import SensorsTable

__all__ = ["ConfigError", "SimConfig", "load_config", "resolve_config", "resolve_scenario", "stacking_warning"]


class ConfigError(ValueError):
    """A configuration is invalid; the message names the file, the field and what is expected."""


Pos = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNeg = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Vec = list[Pos] | Pos


class _Strict(BaseModel):
    # strict: a string, a boolean or a float where a number, a flag or an integer is expected is an
    # error (lax parsing would read "5" as 5, 1 as true, 2.0 as 2); an integer is a number
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class GainsCfg(_Strict):
    """Controller gains: cascaded/adaptive (``k_I … lam``, ``k_T``/``k_S`` absolute or
    ``kT_over_k``/``kS_over_k``) or PID (``k_P, k_I, k_D``). Every value > 0."""

    k_I: Vec | None = None
    k_P: Vec | None = None
    k_D: Vec | None = None
    k_T: Vec | None = None
    k_S: Vec | None = None
    kT_over_k: Vec | None = None
    kS_over_k: Vec | None = None
    k_q: Vec | None = None
    lam: Vec | None = None


class ControllerCfg(_Strict):
    name: str
    options: dict[str, bool | float | str] = {}
    gains: GainsCfg | None = None
    gains_design: Literal["robust"] | None = None  # set by ``gains = "robust"`` (control.robust_gains)

    @model_validator(mode="before")
    @classmethod
    def _named_gains(cls, data):
        if isinstance(data, dict) and isinstance(data.get("gains"), str):
            data = dict(data)
            name = data.pop("gains")
            if name != "robust":
                raise ValueError(f"gains: expected a [controller.gains] table or \"robust\", got {name!r}")
            data["gains_design"] = name
        return data


class TrajectoryCfg(_Strict):
    name: str | None = None
    file: str | None = None
    angle_unit: Literal["rad", "deg"] = "rad"
    params: dict[str, float | int | list[float]] = {}

    @model_validator(mode="after")
    def _one_source(self):
        if (self.name is None) == (self.file is None):
            raise ValueError("give exactly one of 'name' (a shipped trajectory) or 'file' (a via-point CSV)")
        if self.file is not None and self.params:
            raise ValueError("'params' applies to a shipped trajectory ('name'), not to a via-point 'file'")
        return self


#: the ``[sensors]`` table of a run configuration (the one sensor schema, :mod:`flexjoint.robot.sensing`)
SensorsCfg = SensorsTable


class SimConfig(_Strict):
    robot: str = "miro3"
    plant_robot: str | None = None
    scenario: str | dict[str, Any] = "paper"  # name, path, or inline table (validated by sim.scenario)
    duration: Pos | None = None
    rate_hz: Pos | None = None
    store_rate_hz: NonNeg = 1000.0
    window: Annotated[list[NonNeg], Field(min_length=2, max_length=2)] | None = None
    controller: ControllerCfg
    trajectory: TrajectoryCfg
    sensors: SensorsCfg | None = None


def _model_at(loc):
    """The pydantic model class that owns the last key of ``loc`` (for listing valid keys)."""
    m = SimConfig
    for p in loc[:-1]:
        if isinstance(p, int):
            continue
        f = m.model_fields.get(p)
        if f is None:
            return None
        ann = f.annotation
        nxt = None
        for a in getattr(ann, "__args__", (ann,)):
            if isinstance(a, type) and issubclass(a, BaseModel):
                nxt = a
        if nxt is None:
            return None
        m = nxt
    return m


def format_errors(source: str, err: ValidationError) -> str:
    """One line per distinct field: ``source: field: what is wrong and what is expected``.

    For a ``number | list of numbers`` field pydantic reports one error per union branch; the
    type error of the branch that does not apply is dropped in favour of the real problem
    (rules: :func:`flexjoint._errors.format_validation_errors`).
    """
    return format_validation_errors(source, err, valid_keys=_valid_keys)


def _valid_keys(loc):
    m = _model_at(loc)
    return list(m.model_fields) if m is not None else None


def load_config(path) -> SimConfig:
    """Read and validate a TOML run configuration.

    Parameters
    ----------
    path : str or pathlib.Path
        The TOML run configuration.

    Raises
    ------
    ConfigError
        Unreadable file, TOML syntax, unknown key, wrong type or value.
    """
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: TOML syntax error: {e}") from None
    try:
        cfg = SimConfig.model_validate(raw)
    except ValidationError as e:
        raise ConfigError(format_errors(str(path), e)) from None
    return cfg


def _vec(source, where, v, n):
    a = np.atleast_1d(np.asarray(v, float))
    if a.size == 1:
        return np.full(n, float(a[0]))
    if a.shape != (n,):
        raise ConfigError(f"{source}: {where}: expected {n} values (one per joint) or one number, got {a.size}")
    return a


def _traj_params(source, params, n):
    out = {}
    for k, v in params.items():
        if k.endswith("_deg"):
            base = k[: -len("_deg")]
            out[base] = (np.deg2rad(np.asarray(v, float)).tolist() if isinstance(v, list)
                         else math.radians(float(v)))
        else:
            out[k] = v
    return out


def stacking_warning(model, scenario, plant_robot=None) -> str | None:
    """A warning when a scenario changes the plant of an identified robot (``None`` if not).

    A robot file written by ``flexjoint identify`` (``robot.identified_from``) carries the
    identified J and friction; a scenario that adds a payload or scales J or friction builds its
    plant *from these values*, so its changes stack on the identification instead of describing
    the robot that was measured. ``plant_robot`` (the robot the plant is built from) avoids it.

    Parameters
    ----------
    model : RobotModel
        The controllers' robot.
    scenario : str or Scenario
    plant_robot : str, optional
        The run's ``plant_robot``.

    Returns
    -------
    str or None
    """
    from ..sim.scenario import get_scenario

    if not getattr(model, "identified_from", "") or plant_robot is not None:
        return None
    sc = get_scenario(scenario)
    changes = []
    if sc.payload_kg:
        changes.append(f"a {sc.payload_kg:g} kg payload")
    if np.any(np.asarray(sc.J_scale, float) != 1.0):
        changes.append(f"J x {sc.J_scale}")
    fr = {k: getattr(sc.friction, k) for k in ("f_c", "f_l", "f_v", "sigma0", "sigma1")}
    scaled = {k: v for k, v in fr.items() if np.any(np.asarray(v, float) != 1.0)}
    if scaled:
        changes.append("friction " + ", ".join(f"{k} x {v}" for k, v in scaled.items()))
    if sc.stribeck_ratio is not None:
        changes.append(f"f_s = {sc.stribeck_ratio} f_c")
    if not changes:
        return None
    return (f"robot {model.name!r} holds parameters identified on {model.identified_from!r}; scenario {sc.name!r} "
            f"builds its plant from them and stacks {'; '.join(changes)} on the identified values. To simulate the "
            f"measured robot as the plant, set plant_robot = {model.identified_from!r} in the run file")


def resolve_scenario(value, source: str, base_dir: Path | None, model=None):
    """The scenario of a run config: a shipped name (returned as the name), or a
    :class:`~flexjoint.sim.Scenario` from a path (relative to ``base_dir``) or an inline table.

    With ``model``, the scenario is also checked against the robot (per-joint lengths, payload body).

    Parameters
    ----------
    value : str or dict
        The config's ``scenario``: a shipped name, a path to a scenario file, or an inline table.
    source : str
        The config file, named in messages.
    base_dir : pathlib.Path or None
        Directory relative paths are resolved against (the config's).
    model : RobotModel, optional
        The robot the scenario is checked against.

    Raises
    ------
    ConfigError
    """
    from ..sim.scenario import SCENARIOS, Scenario, get_scenario

    try:
        if isinstance(value, dict):
            sc = Scenario.from_dict(value, source=source, prefix="scenario.", base_dir=base_dir)
        elif value in SCENARIOS:
            sc = value
        else:
            try:
                sc = get_scenario(value, base_dir=base_dir)
            except ValueError as e:
                msg = str(e)  # a file's own errors already name the file
                raise ConfigError(f"{source}: scenario: {msg}" if msg.startswith("unknown scenario") else msg) from None
    except ConfigError:
        raise
    except ValueError as e:
        raise ConfigError(str(e)) from None
    if model is not None:
        try:
            get_scenario(sc).plant_model(model)
        except ValueError as e:
            raise ConfigError(f"{source}: scenario: {e}") from None
    return sc


def _adaptive_figures(joints):
    """C3's convergence view in ``simulate``: every estimate against the plant's value with its
    settling time (as fig7), and the learned payload."""
    from .spec import FigureSpec, Panel

    return (FigureSpec("convergence", (Panel("J_hat", joints), Panel("Phi0_hat", joints), Panel("Phi1_hat", joints),
                                       Panel("Phi2_hat", joints)), settling=True),
            FigureSpec("payload", (Panel("payload_mass", (0,)), Panel("payload_com_x", (0,)),
                                   Panel("payload_com_z", (0,))), settling=True))


def resolve_config(cfg: SimConfig, source: str, base_dir: Path | None = None):
    """Check a config against the robot, controller and trajectory it names; build the run.

    Parameters
    ----------
    cfg : SimConfig
        A validated run configuration (:func:`load_config`).
    source : str
        The config file, named in messages.
    base_dir : pathlib.Path, optional
        Directory relative paths are resolved against (the config's).

    Returns
    -------
    (Experiment, RunJob, mapping, robot model)
        A one-run experiment (id ``run``) and its job, ready for the runner and the report.

    Raises
    ------
    ConfigError
        Unknown robot, scenario, controller, option or trajectory; wrong lengths; bad values.
    """
    from .. import load_robot
    from ..control import controller_class
    from ..robot import RobotFileError
    from ..sim import get_scenario
    from ..trajectory import TrajectoryError
    from .paper import CONTROLLER_LABELS
    from .spec import Experiment, FigureSpec, Panel, RunJob, RunKey, RunSpec, TrajectorySpec, _frozen_items, run_id_of

    base_dir = base_dir or Path(".")
    robot = cfg.robot
    if robot.endswith(".toml") and not Path(robot).is_absolute():
        robot = str((base_dir / robot).resolve())
    try:
        model = load_robot(robot)
    except (RobotFileError, ValueError, FileNotFoundError) as e:
        raise ConfigError(f"{source}: robot: {e}") from None
    scenario = resolve_scenario(cfg.scenario, source, base_dir, model)
    plant_robot = cfg.plant_robot
    if plant_robot is not None:
        if plant_robot.endswith(".toml") and not Path(plant_robot).is_absolute():
            plant_robot = str((base_dir / plant_robot).resolve())
        try:
            pm = load_robot(plant_robot)
        except (RobotFileError, ValueError, FileNotFoundError) as e:
            raise ConfigError(f"{source}: plant_robot: {e}") from None
        if pm.n != model.n:
            raise ConfigError(f"{source}: plant_robot: has {pm.n} joints, robot {model.name!r} has {model.n}")
    n = model.n
    c = cfg.controller
    try:
        cls = controller_class(c.name)
    except ValueError as e:
        raise ConfigError(f"{source}: controller.name: {e}") from None
    except ImportError as e:
        raise ConfigError(f"{source}: controller.name: controller {c.name!r} is not available ({e})") from None
    bad = [k for k in c.options if k not in cls.OPTIONS or k == "rate_hz"]
    if bad:
        raise ConfigError(f"{source}: controller.options: unknown option(s) {', '.join(bad)} for {c.name!r}; "
                          f"valid: {', '.join(o for o in cls.OPTIONS if o != 'rate_hz')} (the rate is 'rate_hz' at top level)")
    gains = None
    if c.gains_design == "robust":
        if c.name == "pid":
            raise ConfigError(f"{source}: controller.gains: 'robust' is a cascaded/adaptive gain design, not for pid")
        gains = "robust"
    elif c.gains is not None:
        g = {k: v for k, v in c.gains.model_dump().items() if v is not None}
        gains = {k: _vec(source, f"controller.gains.{k}", v, n).tolist() for k, v in g.items()}
        if c.name == "pid":
            extra = [k for k in gains if k not in ("k_P", "k_I", "k_D")]
            if extra or len(gains) != 3:
                raise ConfigError(f"{source}: controller.gains: the pid controller takes exactly k_P, k_I, k_D; "
                                  f"got {', '.join(gains)}")
    t = cfg.trajectory
    if t.file is not None:
        fpath = Path(t.file)
        if not fpath.is_absolute():
            fpath = (base_dir / fpath).resolve()
        tspec = TrajectorySpec.of("file", path=str(fpath), angle_unit=t.angle_unit)
    else:
        tspec = TrajectorySpec.of(t.name, **_traj_params(source, t.params, n))
    try:
        traj = tspec.build(model.q_home, model.q_min, model.q_max)
    except TrajectoryError as e:
        raise ConfigError(f"{source}: trajectory: {e}") from None
    except (TypeError, ValueError) as e:
        raise ConfigError(f"{source}: trajectory.params: {e}") from None
    if getattr(traj, "n", n) != n:
        raise ConfigError(f"{source}: trajectory: has {traj.n} joints, robot {model.name!r} has {n}")
    duration = cfg.duration
    if duration is None:
        duration = traj.duration
        if duration is None or not math.isfinite(duration):
            raise ConfigError(f"{source}: duration: required (the trajectory has no finite duration)")
    window = tuple(cfg.window) if cfg.window else (0.0, float(duration))
    if not window[0] < window[1]:
        raise ConfigError(f"{source}: window: expected [t0, t1] with t0 < t1, got {list(window)}")
    # try building the controller now, so that a bad gain or option value is a config error
    from ..control import make_controller
    from ..control.delay import resolve_delay_option

    try:
        opts = resolve_delay_option(c.options, 0)  # (the runner resolves "sensors" from the run's sensors)
        make_controller(c.name, model, gains, rate_hz=cfg.rate_hz or get_scenario(scenario).rate_hz, **opts)
    except (ValueError, TypeError) as e:
        raise ConfigError(f"{source}: controller: {e}") from None
    sensors = None
    if cfg.sensors is not None:
        sensors = tuple((k, v) for k, v in cfg.sensors.model_dump().items() if v is not None)
    key = RunKey(robot, scenario, tspec, c.name, _frozen_items(dict(c.options)))
    rid = run_id_of(key)
    label = CONTROLLER_LABELS.get(c.name, c.name)
    rs = RunSpec(c.name, label, c.name, key.options)
    joints = tuple(range(n))
    exp = Experiment(
        id="run", title=f"{c.name} on {model.name}, trajectory {tspec.name}, scenario {scenario}"
                        + (f" (plant built from {cfg.plant_robot})" if cfg.plant_robot else ""),
        trajectory=tspec, duration=float(duration), runs=(rs,), window=window,
        figures=(FigureSpec("e_theta", (Panel("e_theta", joints),), rmse_bars="e_theta"),
                 FigureSpec("e_q", (Panel("e_q", joints),), rmse_bars="e_q"),
                 FigureSpec("tau", (Panel("tau", joints), Panel("u", joints))))
        + (_adaptive_figures(joints) if c.name == "adaptive" else ()),
        extra_metrics=("estimates",) if c.name == "adaptive" else (),
        robot=robot,
    )
    job = RunJob(rid, key, float(duration), rate_hz=cfg.rate_hz,
                 gains=None if gains is None else gains if isinstance(gains, str)
                 else tuple(sorted((k, tuple(v)) for k, v in gains.items())),
                 sensors=sensors, store_rate_hz=cfg.store_rate_hz or None, compact=False, plant_robot=plant_robot)
    return exp, job, {"run": {rs.key: rid}}, model
