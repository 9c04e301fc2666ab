"""Sweep files: validation and expansion into independent runs (no simulation here).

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
with one message naming the file and the key): the schema (:mod:`.schema`), what varies and how
(:mod:`.vary`), the cases of an error budget (:mod:`.budget`), and that every case gives a valid
scenario and valid controllers. :meth:`Sweep.tasks` expands the sweep into :class:`RunTask` s:
plain picklable data that a worker turns into one row of ``runs.parquet``.

Randomness: plant ``i`` of a Monte Carlo sweep draws its values from
``numpy.random.default_rng([seed, i])`` (in the order of ``[vary]``), and its sensor-noise seed
from ``SeedSequence([seed, i, 1])`` — independent of the number of samples, of the executor and
of the worker count. Every controller runs on the same plants and the same noise (common random
numbers).
"""

from __future__ import annotations

import hashlib
import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from .budget import budget_cases
from .schema import SweepError, SweepFile, format_sweep_errors
from .vary import Variation

__all__ = ["Sweep", "RunTask", "load_sweep", "parse_sweep", "MAX_RUNS"]

#: more runs than this need ``--yes`` (``confirm=True``)
MAX_RUNS = 10_000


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


def _hash(obj) -> str:
    return hashlib.sha1(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:16]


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
        raise SweepError(format_sweep_errors(source, e)) from None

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
    paths = list(f.vary)
    variation = Variation(f, source, controllers, base_scd, n)
    variation.check(sc_keys, classes)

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
        n_cases = variation.n_cases()
    else:
        if f.samples is not None:
            raise SweepError(f"{source}: samples: not used by kind = \"budget\"; remove it")
        n_cases = None
    if n_cases is not None and n_cases * len(controllers) > MAX_RUNS and not confirm:
        raise SweepError(f"{source}: this sweep has {n_cases * len(controllers):,} runs ({n_cases:,} cases x "
                         f"{len(controllers)} controllers), more than {MAX_RUNS:,}; pass --yes (confirm=True) "
                         "to run it anyway")

    noise = f.noise_seed or ("per_plant" if kind == "monte_carlo" else "fixed")

    if kind in ("monte_carlo", "grid"):
        cases = variation.cases(noise)
    else:
        try:
            ref = resolve_scenario(f.reference, source, base_dir, model)
        except ConfigError as e:
            raise SweepError(str(e).replace(": scenario:", ": reference:", 1)) from None
        ref = get_scenario(ref)
        cases = budget_cases(base_scd, ref.to_dict())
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
