"""Sweep files: schema, validation and expansion into independent runs (no simulation here).

A sweep file (TOML) names a base run, the controllers to compare and what varies::

    kind = "monte_carlo"          # monte_carlo | grid | budget
    samples = 100                 # monte_carlo: plants drawn; every controller runs on each
    seed = 1
    [base]                        # a run config as for `flexjoint simulate`, without [controller]
    robot = "miro3"
    scenario = "paper"            # a name, a path, or an inline table
    duration = 10.0
    window = [2.0, 10.0]
    trajectory = { name = "periodic" }
    [[controllers]]
    name = "cascaded"             # optional: options = {...}, gains = {...}, label = "..."
    [vary]                        # dotted paths into the run config
    "scenario.payload_kg" = { dist = "uniform", low = 0.0, high = 1.5 }

Everything is checked before anything runs (:func:`load_sweep` raises :class:`SweepError`
with one message naming the file and the key). :meth:`Sweep.tasks` expands the sweep into
:class:`RunTask` s: plain picklable data that a worker turns into one row of ``runs.parquet``.

Randomness: plant ``i`` of a Monte Carlo sweep draws its values from
``numpy.random.default_rng([seed, i])`` (in the order of ``[vary]``), and its sensor-noise seed
from ``SeedSequence([seed, i, 1])`` — independent of the number of samples, of the executor and
of the worker count. Every controller runs on the same plants and the same noise (common random
numbers).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from .._errors import format_validation_errors

__all__ = ["SweepError", "Sweep", "RunTask", "load_sweep", "parse_sweep", "BUDGET_GROUPS", "MAX_RUNS"]

#: more runs than this need ``--yes`` (``confirm=True``)
MAX_RUNS = 10_000

#: the differences a budget switches one at a time: group -> keys of the scenario table
BUDGET_GROUPS: dict[str, tuple[str, ...]] = {
    "payload": ("payload_kg", "payload_body", "payload_point", "payload_inertia"),
    "motor inertia J": ("J_scale",),
    "friction levels": ("friction",),
    "Stribeck bump": ("stribeck_ratio", "v_s"),
    "sensor quantisation": ("sensors.encoder_quantum", "sensors.torque_quantum"),
    "torque noise": ("sensors.torque_noise_std", "sensors.seed"),
    "derivative filters": ("sensors.derivatives", "sensors.dtheta_cutoff_hz", "sensors.dtau_cutoff_hz"),
    "delay": ("sensors.delay_samples",),
    "torque limit": ("torque_limit",),
    "control rate": ("rate_hz",),
}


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
    name: str
    label: str | None = None
    options: dict[str, bool | float | str] = {}
    gains: dict[str, list[float] | float] | None = None


class BaseCfg(_Strict):
    robot: str = "miro3"
    scenario: str | dict[str, Any] = "paper"
    duration: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = None
    rate_hz: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = None
    window: Annotated[list[Annotated[float, Field(ge=0)]], Field(min_length=2, max_length=2)] | None = None
    trajectory: dict[str, Any]
    sensors: dict[str, Any] | None = None


class SweepFile(_Strict):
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


def _format(source: str, err: ValidationError) -> str:
    return format_validation_errors(source, err, valid_keys=_valid_keys)


@dataclass(frozen=True)
class RunTask:
    """One closed-loop run of a sweep (picklable; a worker turns it into one table row).

    Attributes
    ----------
    index : int
        Row number ``run`` (plant-major: ``plant * n_controllers + controller``).
    plant : int
        Index of the sampled plant / grid point / budget case.
    controller : str
        Label (unique in the sweep).
    controller_name : str
    options, gains : tuple
        Frozen controller options / gains (``None`` = defaults).
    scenario : Scenario
        The true plant, sensors, limit and rate of this run.
    values : tuple of (column, value)
        The varied values (columns of the row).
    robot : str
    trajectory : TrajectorySpec
    duration : float
    window : (t0, t1)
    key : str
        Hash of everything that determines the result (resume reuses a row only if it matches).
    """

    index: int
    plant: int
    controller: str
    controller_name: str
    options: tuple
    gains: tuple | None
    scenario: Any
    values: tuple
    robot: str
    trajectory: Any
    duration: float
    window: tuple
    key: str = ""
    signals_dir: str | None = field(default=None, compare=False)


def _index(path: str):
    """The joint number j of a path ending in ``[j]`` (or None)."""
    if path.endswith("]") and "[" in path:
        try:
            return int(path[path.rindex("[") + 1 : -1])
        except ValueError:
            return -1
    return None


def _hash(obj) -> str:
    return hashlib.sha1(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _get(d: dict, path: str):
    cur = d
    for p in path.split("."):
        if not isinstance(cur, dict) or p not in cur:
            return None
        cur = cur[p]
    return cur


def _set(d: dict, path: str, value):
    parts = path.split(".")
    cur = d
    for p in parts[:-1]:
        cur = cur.setdefault(p, {})
    cur[parts[-1]] = value


def _times(base, f):
    if isinstance(base, list):
        return [_times(b, f) for b in base]
    return base * f


@dataclass
class Sweep:
    """A validated sweep: the base run, the controllers and the expanded cases.

    Attributes
    ----------
    kind : str
    source : str
        The file (for messages and the report).
    text : str
        The file's text (for the report).
    file : SweepFile
    base_scenario : Scenario
        The base run's scenario with the run config's ``[sensors]`` and ``rate_hz`` folded in.
    controllers : list of (label, name, options tuple, gains tuple or None)
    cases : list of (values tuple, scenario dict, option overrides, gain overrides, case label)
    """

    kind: str
    source: str
    text: str
    file: SweepFile
    robot: str
    n: int
    trajectory: Any
    duration: float
    window: tuple
    base_scenario: Any
    reference_scenario: Any
    controllers: list
    cases: list
    paths: list
    #: the base run of each controller as a RunJob (for the checks before a sweep starts)
    base_jobs: list = field(default_factory=list)

    @property
    def n_runs(self) -> int:
        """Number of runs (cases × controllers)."""
        return len(self.cases) * len(self.controllers)

    def tasks(self, signals_dir=None) -> list[RunTask]:
        """All runs, plant-major (every controller of case 0, then case 1, ...).

        Parameters
        ----------
        signals_dir : pathlib.Path, optional
            Where each run saves its signals (``--save-signals``); None: no signals saved.
        """
        from ..sim.scenario import Scenario

        out = []
        nc = len(self.controllers)
        for i, (values, scd, opt_over, gain_over, label) in enumerate(self.cases):
            sc = Scenario.from_dict(scd)
            for c, (clabel, name, options, gains) in enumerate(self.controllers):
                opts = dict(options)
                opts.update(opt_over)
                g = None if gains is None else dict(gains)
                if gain_over:
                    g = dict(g or {})
                    g.update(gain_over)
                gt = None if g is None else tuple(sorted((k, tuple(np.broadcast_to(np.asarray(v, float), (self.n,)).tolist()))
                                                         for k, v in g.items()))
                vals = values + ((("case", label),) if label else ())
                key = _hash([scd, clabel, name, sorted(opts.items()), gt, self.robot, repr(self.trajectory),
                             self.duration, list(self.window)])
                out.append(RunTask(index=i * nc + c, plant=i, controller=clabel, controller_name=name,
                                   options=tuple(sorted(opts.items())), gains=gt, scenario=sc, values=vals,
                                   robot=self.robot, trajectory=self.trajectory, duration=self.duration,
                                   window=self.window, key=key, signals_dir=None if signals_dir is None else str(signals_dir)))
        return out


def load_sweep(path, *, confirm: bool = False) -> Sweep:
    """Read and validate a sweep file; expand it (see :func:`parse_sweep`).

    Parameters
    ----------
    path : str or pathlib.Path
        The sweep file (TOML).
    confirm : bool
        Allow more than :data:`MAX_RUNS` runs.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise SweepError(f"{path}: no such file") from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise SweepError(f"{path}: TOML syntax error: {e}") from None
    return parse_sweep(raw, source=str(path), base_dir=path.resolve().parent, confirm=confirm, text=text)


def _fix_msg(msg: str, source: str, i: int | None) -> str:
    """Re-address a run-config error of the base (``base.``) or of controller ``i``."""
    pre = f"{source}: "
    if not msg.startswith(pre):
        return msg
    rest = msg[len(pre):]
    if rest.startswith("controller"):
        return pre + f"controllers[{i + 1}]" + rest[len("controller"):]
    return pre + "base." + rest


def parse_sweep(raw: dict, *, source: str = "sweep", base_dir=None, confirm: bool = False, text: str = "") -> Sweep:
    """Validate a sweep table and expand it into cases.

    Parameters
    ----------
    raw : dict
        The parsed TOML.
    source : str
        Named in messages.
    base_dir : path
        Relative paths (robot, scenario, trajectory file) are relative to it.
    confirm : bool
        Allow more than :data:`MAX_RUNS` runs.
    text : str
        The file's text (shown in the report).

    Raises
    ------
    SweepError
        One message naming the file and the key, before anything runs.
    """
    from dataclasses import replace

    from ..control import controller_class, make_controller
    from ..experiments.config import ConfigError, SimConfig, resolve_config, resolve_scenario
    from ..experiments.paper import CONTROLLER_LABELS
    from ..sim import SensorConfig
    from ..sim.scenario import Scenario, ScenarioFile, get_scenario

    base_dir = Path(base_dir or ".")
    try:
        f = SweepFile.model_validate(raw)
    except ValidationError as e:
        raise SweepError(_format(source, e)) from None

    # -- the base run, once per controller (robot, scenario, trajectory, options, gains) --------
    base_raw = {k: v for k, v in raw["base"].items()}
    controllers, labels, base_jobs = [], set(), []
    model = exp = job = None
    for i, c in enumerate(f.controllers):
        ctrl_raw = raw["controllers"][i]
        cfg_raw = {**base_raw, "controller": {k: v for k, v in ctrl_raw.items() if k != "label"}}
        try:
            cfg = SimConfig.model_validate(cfg_raw)
        except ValidationError as e:
            from ..experiments.config import format_errors

            raise SweepError("\n".join(_fix_msg(m, source, i) for m in format_errors(source, e).splitlines())) from None
        try:
            exp, job, _, model = resolve_config(cfg, source, base_dir=base_dir)
        except ConfigError as e:
            raise SweepError("\n".join(_fix_msg(m, source, i) for m in str(e).splitlines())) from None
        label = c.label or CONTROLLER_LABELS.get(c.name, c.name)
        if label in labels:
            raise SweepError(f"{source}: controllers[{i + 1}].label: {label!r} is used twice; give each controller "
                             "a distinct label")
        labels.add(label)
        controllers.append((label, c.name, tuple(sorted(c.options.items())), job.gains))
        base_jobs.append(job)
    n = model.n
    sc = get_scenario(job.key.scenario)
    if cfg.sensors is not None:  # fold the run config's [sensors] and rate_hz into the scenario
        ov = {k: v for k, v in cfg.sensors.model_dump().items() if v is not None}
        sc = replace(sc, sensors=SensorConfig(**{**sc.sensors.to_dict(), **ov}))
    if cfg.rate_hz is not None:
        sc = replace(sc, rate_hz=float(cfg.rate_hz))
    base_scd = sc.to_dict()
    duration, window = exp.duration, tuple(exp.window)

    # -- what varies ------------------------------------------------------------------------
    sc_keys = {"": set(ScenarioFile.model_fields) - {"name", "description", "friction", "sensors"},
               "friction": {"f_c", "f_l", "f_v", "sigma0", "sigma1", "*"},
               "sensors": set(SensorConfig.__dataclass_fields__)}
    classes = [controller_class(name) for _, name, _, _ in controllers]
    gain_keys = ("k_I", "k_P", "k_D", "k_T", "k_S", "kT_over_k", "kS_over_k", "k_q", "lam")
    paths = list(f.vary)

    def where(p):
        return f'{source}: vary."{p}"'

    per_joint_keys = {"J_scale", "stribeck_ratio", "v_s", "f_c", "f_l", "f_v", "sigma0", "sigma1"}
    for p in paths:
        parts = p.split(".")
        idx = _index(p)
        if idx is not None:
            parts[-1] = parts[-1][: parts[-1].index("[")]
            if parts[0] != "scenario" or parts[-1] not in per_joint_keys:
                raise SweepError(f"{where(p)}: a joint index [j] applies to a per-joint scenario key "
                                 f"({', '.join(sorted(per_joint_keys))})")
            if not 1 <= idx <= n:
                raise SweepError(f"{where(p)}: joint index must be in 1..{n} (joints are numbered from 1), got {idx}")
        ok = False
        if parts[0] == "scenario" and len(parts) == 2:
            ok = parts[1] in sc_keys[""]
        elif parts[0] == "scenario" and len(parts) == 3 and parts[1] in ("friction", "sensors"):
            ok = parts[2] in sc_keys[parts[1]]
        elif parts[0] == "controller" and len(parts) == 3 and parts[1] == "options":
            bad = [controllers[j][0] for j, cls in enumerate(classes) if parts[2] not in cls.OPTIONS or parts[2] == "rate_hz"]
            if bad:
                raise SweepError(f"{where(p)}: option {parts[2]!r} is not an option of {', '.join(bad)} "
                                 f"(vary a controller option only if every controller of the sweep has it)")
            ok = True
        elif parts[0] == "controller" and len(parts) == 3 and parts[1] == "gains":
            ok = parts[2] in gain_keys
        if not ok:
            raise SweepError(
                f"{where(p)}: unknown field path; expected scenario.<key> ({', '.join(sorted(sc_keys['']))}), "
                f"scenario.friction.<f_c|f_l|f_v|sigma0|sigma1|*>, scenario.sensors.<{'|'.join(sorted(sc_keys['sensors']))}>, "
                f"controller.options.<option> or controller.gains.<{'|'.join(gain_keys)}>")

    touched = {}  # (key, joint or None) -> the path that sets it: each field varies once
    for p in paths:
        parts = p.split(".")
        idx = _index(p)
        last = parts[-1] if idx is None else parts[-1][: parts[-1].index("[")]
        keys = ([".".join(parts[:-1] + [k]) for k in ("f_c", "f_l", "f_v", "sigma0", "sigma1")] if last == "*"
                else [".".join(parts[:-1] + [last])])
        for k in keys:
            for other_idx in ((None,) if idx is None else (None, idx)):
                q = touched.get((k, other_idx))
                if q is not None:
                    raise SweepError(f"{where(p)}: sets {k} like \"{q}\"; vary each field once")
            if idx is None:
                q = next((pp for (kk, j), pp in touched.items() if kk == k), None)
                if q is not None:
                    raise SweepError(f"{where(p)}: sets {k} like \"{q}\"; vary each field once")
            touched[(k, idx)] = p

    def check_dist(p, d: DistCfg):
        w = where(p)
        if f.kind == "budget":
            raise SweepError(f"{w}: a budget varies nothing (it switches the differences between base.scenario "
                             "and reference); remove [vary]")
        if d.values is not None:
            if d.dist is not None or d.low is not None or d.high is not None or d.num is not None:
                raise SweepError(f"{w}: give either values = [...] or a distribution / range, not both")
            if not d.values:
                raise SweepError(f"{w}: values must not be empty")
            if d.relative and not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in d.values):
                raise SweepError(f"{w}: relative = true needs numeric values")
            return
        if f.kind == "grid":
            if d.dist is not None:
                raise SweepError(f"{w}: a grid takes values = [...] or low, high, num (a linspace), not dist = {d.dist!r}")
            if d.low is None or d.high is None or d.num is None:
                raise SweepError(f"{w}: a grid needs values = [...] or low, high and num")
            if d.num < 1:
                raise SweepError(f"{w}: num must be >= 1, got {d.num}")
            if d.low > d.high:
                raise SweepError(f"{w}: low > high ({d.low} > {d.high})")
            return
        if d.dist is None:
            raise SweepError(f"{w}: give dist = \"uniform\" | \"normal\" | \"loguniform\" (or values = [...])")
        if d.dist in ("uniform", "loguniform"):
            if d.low is None or d.high is None:
                raise SweepError(f"{w}: dist = {d.dist!r} needs low and high")
            if d.low > d.high:
                raise SweepError(f"{w}: low > high ({d.low} > {d.high})")
            if d.dist == "loguniform" and d.low <= 0:
                raise SweepError(f"{w}: loguniform needs low > 0, got {d.low}")
        else:
            if d.mean is None or d.std is None:
                raise SweepError(f"{w}: dist = \"normal\" needs mean and std (and optionally low, high)")
            if d.std <= 0:
                raise SweepError(f"{w}: std must be > 0, got {d.std}")
            if d.low is not None and d.high is not None and d.low >= d.high:
                raise SweepError(f"{w}: low > high ({d.low} > {d.high})")

    for p, d in f.vary.items():
        check_dist(p, d)

    def base_value(p):
        parts = p.split(".")
        if parts[0] == "scenario":
            if parts[-1] == "*":
                return _get(base_scd, ".".join(parts[1:-1]))
            idx = _index(p)
            if idx is not None:
                b = _get(base_scd, ".".join(parts[1:])[: -len(f"[{idx}]")])
                return b[idx - 1] if isinstance(b, list) else b
            return _get(base_scd, ".".join(parts[1:]))
        vals = []
        for label, name, options, gains in controllers:
            src = dict(options) if parts[1] == "options" else dict(gains or {})
            if parts[2] not in src:
                raise SweepError(f"{where(p)}: relative = true needs a base value, but controller {label!r} "
                                 f"does not set {parts[1]}.{parts[2]}")
            vals.append(src[parts[2]])
        if any(v != vals[0] for v in vals):
            raise SweepError(f"{where(p)}: relative = true needs the same base value in every controller")
        return list(vals[0]) if isinstance(vals[0], tuple) else vals[0]

    for p, d in f.vary.items():
        if d.relative:
            b = base_value(p)
            if b is None or isinstance(b, (bool, str)) or (isinstance(b, dict) and not all(
                    isinstance(v, (int, float, list)) for v in b.values())):
                raise SweepError(f"{where(p)}: relative = true needs a numeric base value, the base has {b!r}")

    # -- the cases ----------------------------------------------------------------------------
    kind = f.kind
    if kind == "monte_carlo":
        if f.samples is None:
            raise SweepError(f"{source}: samples: required for kind = \"monte_carlo\" (number of plants to draw)")
        if f.samples < 1:
            raise SweepError(f"{source}: samples: must be >= 1, got {f.samples}")
        n_cases = f.samples
    elif kind == "grid":
        if f.samples is not None:
            raise SweepError(f"{source}: samples: a grid runs every combination of its values; remove samples")
        if not f.vary:
            raise SweepError(f"{source}: vary: a grid needs at least one varied field")
        sizes = [len(d.values) if d.values is not None else d.num for d in f.vary.values()]
        n_cases = math.prod(sizes)
    else:
        if f.samples is not None:
            raise SweepError(f"{source}: samples: not used by kind = \"budget\"; remove it")
        n_cases = None
    if n_cases is not None and n_cases * len(controllers) > MAX_RUNS and not confirm:
        raise SweepError(f"{source}: this sweep has {n_cases * len(controllers):,} runs ({n_cases:,} cases x "
                         f"{len(controllers)} controllers), more than {MAX_RUNS:,}; pass --yes (confirm=True) "
                         "to run it anyway")

    noise = f.noise_seed or ("per_plant" if kind == "monte_carlo" else "fixed")

    def apply(values):
        """(scenario dict, option overrides, gain overrides) of one case."""
        scd = json.loads(json.dumps(base_scd))
        opt, gains = {}, {}
        for p, v in values:
            d = f.vary[p]
            parts = p.split(".")
            if parts[0] == "scenario":
                sub = ".".join(parts[1:])
                if parts[-1] == "*":
                    tab = ".".join(parts[1:-1])
                    for k in list(_get(scd, tab)):
                        bv = _get(base_scd, f"{tab}.{k}")
                        _set(scd, f"{tab}.{k}", _times(bv, v) if d.relative else v)
                elif _index(p) is not None:
                    idx = _index(p)
                    sub = sub[: -len(f"[{idx}]")]
                    cur = _get(scd, sub)
                    new = list(cur) if isinstance(cur, list) else [cur] * n
                    new[idx - 1] = base_value(p) * v if d.relative else v
                    _set(scd, sub, new)
                else:
                    _set(scd, sub, _times(_get(base_scd, sub), v) if d.relative else v)
            else:
                val = _times(base_value(p), v) if d.relative else v
                (opt if parts[1] == "options" else gains)[parts[2]] = val
        return scd, opt, gains

    def draw(rng, d: DistCfg):
        if d.values is not None:
            return d.values[int(rng.integers(len(d.values)))]
        if d.dist == "uniform":
            return float(d.low + (d.high - d.low) * rng.random())
        if d.dist == "loguniform":
            return float(math.exp(math.log(d.low) + (math.log(d.high) - math.log(d.low)) * rng.random()))
        lo = -math.inf if d.low is None else d.low
        hi = math.inf if d.high is None else d.high
        for _ in range(10_000):
            x = float(d.mean + d.std * rng.standard_normal())
            if lo <= x <= hi:
                return x
        raise SweepError(f"{source}: vary: a normal distribution (mean {d.mean}, std {d.std}) almost never falls "
                         f"in [{lo}, {hi}]")

    cases = []
    if kind == "monte_carlo":
        for i in range(n_cases):
            rng = np.random.default_rng([f.seed, i])
            values = tuple((p, draw(rng, d)) for p, d in f.vary.items())
            scd, opt, gains = apply(values)
            if noise == "per_plant" and "scenario.sensors.seed" not in f.vary:
                seed_i = int(np.random.SeedSequence([f.seed, i, 1]).generate_state(1)[0])
                scd["sensors"]["seed"] = seed_i
                values = values + (("scenario.sensors.seed", seed_i),)
            cases.append((values, scd, opt, gains, None))
    elif kind == "grid":
        lists = [d.values if d.values is not None else np.linspace(d.low, d.high, d.num).tolist() for d in f.vary.values()]
        for combo in itertools.product(*lists):
            values = tuple(zip(paths, combo))
            scd, opt, gains = apply(values)
            cases.append((values, scd, opt, gains, None))
    else:
        try:
            ref = resolve_scenario(f.reference, source, base_dir, model)
        except ConfigError as e:
            raise SweepError(str(e).replace(": scenario:", ": reference:", 1)) from None
        ref = get_scenario(ref)
        cases = _budget_cases(base_scd, ref.to_dict())
        if len(cases) == 2:
            raise SweepError(f"{source}: reference: the base scenario and the reference {ref.name!r} do not differ; "
                             "nothing to attribute")
    ref_sc = None
    if kind == "budget":
        ref_sc = ref

    # every case must give a valid scenario and valid controllers
    seen_opts = set()
    for i, (values, scd, opt, gains, label) in enumerate(cases):
        try:
            s = Scenario.from_dict(scd, source="scenario")
            if i == 0 or any(p.startswith("scenario.payload_body") or isinstance(v, list) for p, v in values):
                s.plant_model(model)
        except ValueError as e:
            vv = ", ".join(f"{p} = {v!r}" for p, v in values) or (label or "")
            raise SweepError(f"{source}: vary: case {i} ({vv}) gives an invalid scenario: {e}") from None
        key = (tuple(sorted(opt.items())), json.dumps(gains, sort_keys=True))
        if (opt or gains) and key not in seen_opts:
            seen_opts.add(key)
            for label_c, name, options, g0 in controllers:
                gg = dict(g0 or {})
                gg.update(gains)
                try:
                    make_controller(name, model, {k: np.asarray(v, float) for k, v in gg.items()} or None,
                                    rate_hz=s.rate_hz, **{**dict(options), **opt})
                except (ValueError, TypeError) as e:
                    vv = ", ".join(f"{p} = {v!r}" for p, v in values)
                    raise SweepError(f"{source}: vary: case {i} ({vv}) is invalid for {label_c}: {e}") from None
    return Sweep(kind=kind, source=source, text=text, file=f, robot=job.key.robot, n=n,
                 trajectory=job.key.trajectory, duration=float(duration), window=window, base_scenario=sc,
                 reference_scenario=ref_sc, controllers=controllers, cases=cases, paths=paths, base_jobs=base_jobs)


def _differs(group: str, a: dict, b: dict) -> bool:
    keys = BUDGET_GROUPS[group]
    if group == "Stribeck bump" and a.get("stribeck_ratio") is None and b.get("stribeck_ratio") is None:
        return False
    if group == "torque noise" and not (_get(a, "sensors.torque_noise_std") or _get(b, "sensors.torque_noise_std")):
        return False
    if (group == "derivative filters" and _get(a, "sensors.derivatives") == "exact"
            and _get(b, "sensors.derivatives") == "exact"):
        return False
    if group == "payload" and not (a.get("payload_kg") or b.get("payload_kg") or a.get("payload_inertia")
                                   or b.get("payload_inertia")):
        return False
    return any(_get(a, k) != _get(b, k) for k in keys)


def _switch(dst: dict, src: dict, group: str) -> dict:
    out = json.loads(json.dumps(dst))
    for k in BUDGET_GROUPS[group]:
        v = _get(src, k)
        parts = k.split(".")
        tab = out
        for p in parts[:-1]:
            tab = tab.setdefault(p, {})
        if v is None:
            tab.pop(parts[-1], None)
        else:
            tab[parts[-1]] = json.loads(json.dumps(v))
    return out


def _budget_cases(base: dict, ref: dict) -> list:
    """Cases of a budget: base, reference, and per difference 'without' (base with that difference
    switched to the reference) and 'only' (reference with only that difference of the base)."""
    groups = [g for g in BUDGET_GROUPS if _differs(g, base, ref)]
    cases = [((("budget_group", ""), ("budget_case", "base")), base, {}, {}, "base"),
             ((("budget_group", ""), ("budget_case", "reference")), ref, {}, {}, "reference")]
    for g in groups:
        cases.append(((("budget_group", g), ("budget_case", "without")), _switch(base, ref, g), {}, {}, f"without {g}"))
        cases.append(((("budget_group", g), ("budget_case", "only")), _switch(ref, base, g), {}, {}, f"only {g}"))
    return cases
