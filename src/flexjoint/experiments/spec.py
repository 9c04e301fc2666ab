"""Experiments as data: what to run (scenario, controllers, trajectory, duration) and what to show.

An :class:`Experiment` is one figure of the paper's Sec. V: a trajectory, a duration, a tuple of
:class:`RunSpec` (one line per controller or variant), the metric window and the figures to draw.
A *run* is identified by its :class:`RunKey` (robot, scenario, trajectory, controller, options);
experiments that need the same run (fig8 and fig9; fig5, fig6 and fig8 for the nominal cascaded
controller; fig7 and fig8 for the adaptive controller) share it, and it is simulated once, for
the longest duration any of them needs (:func:`expand_runs`). Metrics of an experiment are always
computed inside that experiment's window, so a longer shared run gives the same numbers.

Everything here is plain frozen data: no simulation, no plotting.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

__all__ = ["TrajectorySpec", "RunSpec", "Panel", "FigureSpec", "Experiment", "RunKey", "RunJob",
           "expand_runs", "run_id_of"]


def _frozen_items(d: dict[str, Any] | None) -> tuple[tuple[str, Any], ...]:
    def fz(v):
        if isinstance(v, (list, tuple)):
            return tuple(fz(x) for x in v)
        if isinstance(v, dict):
            return tuple(sorted((k, fz(x)) for k, x in v.items()))
        return v
    return tuple(sorted((k, fz(v)) for k, v in (d or {}).items()))


@dataclass(frozen=True)
class TrajectorySpec:
    """A reference trajectory by name: shipped (``periodic``, ``point_to_point``, ``step``) or a
    via-point file (``name="file"``, params ``path`` and ``angle_unit``).

    Parameters
    ----------
    name : str
    params : tuple of (key, value)
        Keyword parameters of the factory (SI units, rad); sorted, hashable.
    """

    name: str
    params: tuple[tuple[str, Any], ...] = ()

    @classmethod
    def of(cls, name: str, **params: Any) -> "TrajectorySpec":
        """Build from keyword parameters.

        Parameters
        ----------
        name : str
            Trajectory name (see :data:`flexjoint.trajectory.TRAJECTORIES`).
        **params
            Its parameters (SI units; ``*_deg`` in degrees).
        """
        return cls(name, _frozen_items(params))

    def kwargs(self) -> dict[str, Any]:
        """Parameters as a dict (tuples become lists where a vector is meant)."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.params}

    def build(self, q_home, q_min=None, q_max=None):
        """The :class:`flexjoint.trajectory.Trajectory` for a robot's home posture.

        Parameters
        ----------
        q_home : (n,) array_like
            The robot's home posture [rad].
        q_min, q_max : (n,) array_like, optional
            The robot's position limits [rad]; they size the defaults of ``periodic`` and
            ``point_to_point`` for n != 3.
        """
        from .. import trajectory as tr

        if self.name == "file":
            kw = self.kwargs()
            path = kw.pop("path")
            return tr.ViaPointSpline.from_file(path, **kw)
        return tr.get_trajectory(self.name, q_home, q_min=q_min, q_max=q_max, **self.kwargs())


@dataclass(frozen=True)
class RunSpec:
    """One line of an experiment: a controller with options, and its legend label.

    Parameters
    ----------
    key : str
        Short name used in ``summary.json`` (e.g. ``"pid"``, ``"tau_d_80"``).
    label : str
        Legend text (e.g. ``"C1 PID"``).
    controller : str
        Registered controller name (``pid``, ``cascaded``, ``adaptive``).
    options : tuple of (key, value)
        Controller options (see ``make_controller``).
    """

    key: str
    label: str
    controller: str
    options: tuple[tuple[str, Any], ...] = ()

    @classmethod
    def of(cls, key: str, label: str, controller: str, **options: Any) -> "RunSpec":
        """Build from keyword options.

        Parameters
        ----------
        key : str
            Short key of the run within its experiment.
        label : str
            Label in legends and tables.
        controller : str
            Controller name (:func:`flexjoint.control.make_controller`).
        **options
            Controller options.
        """
        return cls(key, label, controller, _frozen_items(options))


@dataclass(frozen=True)
class Panel:
    """One column of a figure: a signal of some joints over a time window.

    Parameters
    ----------
    signal : str
        Signal name of the run results (``e_theta``, ``e_q``, ``tau``, ``Phi0_hat``, ...).
    joints : tuple of int
        0-based joint indices, one subplot row each.
    window : (t0, t1) or None
        Time axis range [s]; None = the whole run.
    """

    signal: str
    joints: tuple[int, ...]
    window: tuple[float, float] | None = None


@dataclass(frozen=True)
class FigureSpec:
    """One figure file ``<experiment id>_<name>.png/.svg``.

    Parameters
    ----------
    name : str
        Suffix of the file name.
    panels : tuple of Panel
        Columns of the figure (rows = joints).
    rmse_bars : str or None
        If set, an extra column with the RMSE bar chart of that signal (per joint, per run),
        over the experiment's metric window.
    settling : bool
        Mark each trace's settling time (±2 % of its final value,
        :func:`flexjoint.experiments.metrics.settling_time`) with a vertical line (estimates).
    """

    name: str
    panels: tuple[Panel, ...]
    rmse_bars: str | None = None
    settling: bool = False


@dataclass(frozen=True)
class Experiment:
    """One experiment of the paper's Sec. V (SPEC §10).

    Parameters
    ----------
    id : str
        ``fig3`` … ``fig10``; file names of its figures start with it.
    title : str
    trajectory : TrajectorySpec
    duration : float
        Simulated time [s].
    runs : tuple of RunSpec
    window : (t0, t1)
        Metric window [s] (RMSE, max, final value).
    figures : tuple of FigureSpec
    extra_metrics : tuple of str
        Names of experiment-specific metrics (see :mod:`flexjoint.experiments.metrics`).
    robot : str
        Robot name (``miro3``).
    """

    id: str
    title: str
    trajectory: TrajectorySpec
    duration: float
    runs: tuple[RunSpec, ...]
    window: tuple[float, float]
    figures: tuple[FigureSpec, ...] = ()
    extra_metrics: tuple[str, ...] = ()
    robot: str = "miro3"
    description: str = ""


@dataclass(frozen=True)
class RunKey:
    """What makes a run unique (the duration is not part of it: the longest need wins)."""

    robot: str
    scenario: str
    trajectory: TrajectorySpec
    controller: str
    options: tuple[tuple[str, Any], ...] = ()


@dataclass(frozen=True)
class RunJob:
    """A run to simulate: its key, id, duration and storage settings.

    Parameters
    ----------
    run_id : str
        Directory name under ``OUT/runs/``.
    key : RunKey
    duration : float
        Simulated time [s].
    rate_hz : float or None
        Control rate [Hz]; None = the scenario's.
    gains : tuple or None
        Controller gains (frozen mapping) or None = the controller's defaults.
    sensors : tuple or None
        Overrides of the scenario's :class:`~flexjoint.sim.SensorConfig` fields.
    store_rate_hz : float or None
        Rate of the stored signals (every k-th control sample, k = round(rate/store_rate));
        None = every sample.
    compact : bool
        Store fewer signals as float32 (see :func:`flexjoint.experiments.runner.store_result`).
    keep : tuple of str
        Signals to store although storage normally drops them (e.g. the raw measurements
        ``theta_m tau_m dtheta_m dtau_m`` for ``simulate --log-format identify``).
    plant_robot : str or None
        Robot the scenario's plant is built from, if not the controllers' robot (``key.robot``).
    """

    run_id: str
    key: RunKey
    duration: float
    rate_hz: float | None = None
    gains: tuple | None = None
    sensors: tuple | None = None
    store_rate_hz: float | None = 1000.0
    compact: bool = False
    used_by: tuple[str, ...] = field(default=(), compare=False)
    keep: tuple[str, ...] = ()
    plant_robot: str | None = None


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


#: longest run ID (a directory name that paths, shells and file browsers handle comfortably)
RUN_ID_MAX = 80


def run_id_of(key: RunKey) -> str:
    """A readable, unique directory name, e.g. ``periodic-cascaded-model_scale0.8``.

    At most :data:`RUN_ID_MAX` characters: a longer name (many or long options) keeps its first
    characters and ends in ``-h`` and 10 hex digits of a hash of the whole name (unique as the
    whole name is).

    Parameters
    ----------
    key : RunKey
        The run's full key.
    """
    import hashlib

    parts = [key.trajectory.name, key.controller]
    parts += [f"{k}{_fmt(v)}" for k, v in key.options]
    rid = "-".join(parts).replace("/", "_").replace(" ", "")
    if len(rid) <= RUN_ID_MAX:
        return rid
    h = hashlib.sha1(rid.encode()).hexdigest()[:10]
    return f"{rid[:RUN_ID_MAX - 12].rstrip('-')}-h{h}"


def expand_runs(experiments, scenario: str, *, horizon: float | None = None,
                store_rate_hz: float | None = 1000.0, compact: bool = True) -> tuple[list[RunJob], dict[str, dict[str, str]]]:
    """Unique runs needed by ``experiments``.

    Parameters
    ----------
    experiments : iterable of Experiment
    scenario : str
        Scenario name applied to every run.
    horizon : float, optional
        Cap every run's duration at this many seconds (smoke tests).
    store_rate_hz : float or None
        Stored-signal rate of every run.
    compact : bool
        Store fewer signals as float32 (see :class:`RunJob`).

    Returns
    -------
    jobs : list of RunJob
        Longest first (better load balance over the workers).
    mapping : dict
        ``{experiment id: {run key: run_id}}``.
    """
    durations: dict[RunKey, float] = {}
    users: dict[RunKey, list[str]] = {}
    mapping: dict[str, dict[str, str]] = {}
    for exp in experiments:
        mapping[exp.id] = {}
        for rs in exp.runs:
            k = RunKey(exp.robot, scenario, exp.trajectory, rs.controller, rs.options)
            d = exp.duration if horizon is None else min(exp.duration, horizon)
            durations[k] = max(durations.get(k, 0.0), d)
            users.setdefault(k, []).append(exp.id)
            mapping[exp.id][rs.key] = run_id_of(k)
    ids = [run_id_of(k) for k in durations]
    if len(set(ids)) != len(ids):  # pragma: no cover - guards against a naming collision
        raise ValueError(f"run ids are not unique: {ids}")
    jobs = [RunJob(run_id_of(k), k, d, store_rate_hz=store_rate_hz, compact=compact, used_by=tuple(dict.fromkeys(users[k])))
            for k, d in durations.items()]
    jobs.sort(key=lambda j: (-j.duration, j.run_id))
    return jobs, mapping


def clip_window(window: tuple[float, float] | None, t_end: float) -> tuple[float, float] | None:
    """Window clipped to a run of length ``t_end``; if nothing is left, the whole run."""
    if window is None:
        return None
    t0, t1 = window
    t1 = min(t1, t_end)
    if not (t0 < t1) or math.isclose(t0, t1):
        return (0.0, t_end)
    return (t0, t1)
