"""What a sweep varies (its ``[vary]`` table): field paths, distributions and the cases they give.

A path is dotted into the run (``"scenario.payload_kg"``, ``"scenario.friction.*"``,
``"scenario.J_scale[2]"``, ``"controller.options.model_scale"``, ``"controller.gains.k_P"``); each
field varies once. :class:`Variation` checks the paths and the distributions against the base run
and expands them into cases: Monte Carlo plant ``i`` draws its values from
``numpy.random.default_rng([seed, i])`` in the order of ``[vary]``, and its sensor-noise seed from
``SeedSequence([seed, i, 1])``; a grid runs every combination (values or a linspace).
"""

from __future__ import annotations

import itertools
import json
import math

import numpy as np

from .schema import DistCfg, SweepError, SweepFile

__all__ = ["Variation", "index_of", "get_path", "set_path", "GAIN_KEYS", "PER_JOINT_KEYS"]

#: the gains a sweep may vary (``controller.gains.<key>``)
GAIN_KEYS = ("k_I", "k_P", "k_D", "k_T", "k_S", "kT_over_k", "kS_over_k", "k_q", "lam")
#: the scenario keys with one value per joint (``scenario.<key>[j]``)
PER_JOINT_KEYS = {"J_scale", "stribeck_ratio", "v_s", "f_c", "f_l", "f_v", "sigma0", "sigma1"}


def index_of(path: str):
    """The joint number j of a path ending in ``[j]`` (None without one, -1 if j is not a number).

    Parameters
    ----------
    path : str
        A ``[vary]`` path.
    """
    if path.endswith("]") and "[" in path:
        try:
            return int(path[path.rindex("[") + 1 : -1])
        except ValueError:
            return -1
    return None


def get_path(d: dict, path: str):
    """The value at a dotted ``path`` of nested tables (None where a table or the key is missing).

    Parameters
    ----------
    d : dict
        Nested tables (a scenario as a dict).
    path : str
        Dotted keys, e.g. ``"sensors.delay_samples"``.
    """
    cur = d
    for p in path.split("."):
        if not isinstance(cur, dict) or p not in cur:
            return None
        cur = cur[p]
    return cur


def set_path(d: dict, path: str, value):
    """Set the value at a dotted ``path`` (missing tables are made).

    Parameters
    ----------
    d : dict
        Nested tables.
    path : str
        Dotted keys.
    value : object
        The value.
    """
    parts = path.split(".")
    cur = d
    for p in parts[:-1]:
        cur = cur.setdefault(p, {})
    cur[parts[-1]] = value


def _times(base, f):
    if isinstance(base, list):
        return [_times(b, f) for b in base]
    return base * f


class Variation:
    """The ``[vary]`` table of a sweep, checked against its base run, and the cases it gives.

    Parameters
    ----------
    file : SweepFile
        The validated sweep file.
    source : str
        The file, named in messages.
    controllers : list of (label, name, options tuple, gains tuple or None)
        The sweep's controllers (their options and gains are the base of a relative variation).
    base_scenario : dict
        The base run's scenario as a dict (``Scenario.to_dict()``).
    n : int
        Number of joints of the robot.
    """

    def __init__(self, file: SweepFile, source: str, controllers: list, base_scenario: dict, n: int):
        self.file, self.source, self.controllers, self.base_scd, self.n = file, source, controllers, base_scenario, n
        self.paths = list(file.vary)

    def where(self, p: str) -> str:
        """The start of a message about path ``p``.

        Parameters
        ----------
        p : str
            A ``[vary]`` path.
        """
        return f'{self.source}: vary."{p}"'

    def check_paths(self, sc_keys: dict, classes: list):
        """Every path names a field of the run, and each field varies once (else :class:`SweepError`).

        Parameters
        ----------
        sc_keys : dict
            The scenario keys that may vary: ``""`` (top level), ``"friction"``, ``"sensors"`` -> set of keys.
        classes : list
            The controller class of each controller (their ``OPTIONS``).
        """
        where, n, controllers = self.where, self.n, self.controllers
        gain_keys, per_joint_keys = GAIN_KEYS, PER_JOINT_KEYS
        for p in self.paths:
            parts = p.split(".")
            idx = index_of(p)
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
        for p in self.paths:
            parts = p.split(".")
            idx = index_of(p)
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

    def check_dist(self, p: str, d: DistCfg):
        """The distribution or values of path ``p`` fit the sweep's kind (else :class:`SweepError`).

        Parameters
        ----------
        p : str
            A ``[vary]`` path.
        d : DistCfg
            Its table.
        """
        w = self.where(p)
        kind = self.file.kind
        if kind == "budget":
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
        if kind == "grid":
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

    def base_value(self, p: str):
        """The base run's value of path ``p`` (what a relative variation multiplies).

        Parameters
        ----------
        p : str
            A ``[vary]`` path.
        """
        base_scd = self.base_scd
        parts = p.split(".")
        if parts[0] == "scenario":
            if parts[-1] == "*":
                return get_path(base_scd, ".".join(parts[1:-1]))
            idx = index_of(p)
            if idx is not None:
                b = get_path(base_scd, ".".join(parts[1:])[: -len(f"[{idx}]")])
                return b[idx - 1] if isinstance(b, list) else b
            return get_path(base_scd, ".".join(parts[1:]))
        vals = []
        for label, name, options, gains in self.controllers:
            src = dict(options) if parts[1] == "options" else dict(gains or {})
            if parts[2] not in src:
                raise SweepError(f"{self.where(p)}: relative = true needs a base value, but controller {label!r} "
                                 f"does not set {parts[1]}.{parts[2]}")
            vals.append(src[parts[2]])
        if any(v != vals[0] for v in vals):
            raise SweepError(f"{self.where(p)}: relative = true needs the same base value in every controller")
        return list(vals[0]) if isinstance(vals[0], tuple) else vals[0]

    def check(self, sc_keys: dict, classes: list):
        """All checks of the table: the paths, the distributions, the base values of relative ones.

        Parameters
        ----------
        sc_keys : dict
            As :meth:`check_paths`.
        classes : list
            As :meth:`check_paths`.
        """
        self.check_paths(sc_keys, classes)
        for p, d in self.file.vary.items():
            self.check_dist(p, d)
        for p, d in self.file.vary.items():
            if d.relative:
                b = self.base_value(p)
                if b is None or isinstance(b, (bool, str)) or (isinstance(b, dict) and not all(
                        isinstance(v, (int, float, list)) for v in b.values())):
                    raise SweepError(f"{self.where(p)}: relative = true needs a numeric base value, the base has {b!r}")

    def apply(self, values):
        """(scenario dict, option overrides, gain overrides) of one case.

        Parameters
        ----------
        values : tuple of (path, value)
            The case's values, one per ``[vary]`` path.
        """
        base_scd, n = self.base_scd, self.n
        scd = json.loads(json.dumps(base_scd))
        opt, gains = {}, {}
        for p, v in values:
            d = self.file.vary[p]
            parts = p.split(".")
            if parts[0] == "scenario":
                sub = ".".join(parts[1:])
                if parts[-1] == "*":
                    tab = ".".join(parts[1:-1])
                    for k in list(get_path(scd, tab)):
                        bv = get_path(base_scd, f"{tab}.{k}")
                        set_path(scd, f"{tab}.{k}", _times(bv, v) if d.relative else v)
                elif index_of(p) is not None:
                    idx = index_of(p)
                    sub = sub[: -len(f"[{idx}]")]
                    cur = get_path(scd, sub)
                    new = list(cur) if isinstance(cur, list) else [cur] * n
                    new[idx - 1] = self.base_value(p) * v if d.relative else v
                    set_path(scd, sub, new)
                else:
                    set_path(scd, sub, _times(get_path(base_scd, sub), v) if d.relative else v)
            else:
                val = _times(self.base_value(p), v) if d.relative else v
                (opt if parts[1] == "options" else gains)[parts[2]] = val
        return scd, opt, gains

    def draw(self, rng, d: DistCfg):
        """One value of a Monte Carlo draw.

        Parameters
        ----------
        rng : numpy.random.Generator
            The plant's generator.
        d : DistCfg
            The distribution (or values to draw from).
        """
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
        raise SweepError(f"{self.source}: vary: a normal distribution (mean {d.mean}, std {d.std}) almost never falls "
                         f"in [{lo}, {hi}]")

    def n_cases(self) -> int:
        """Number of cases of a monte_carlo (its samples) or grid sweep (the product of the sizes)."""
        f = self.file
        if f.kind == "monte_carlo":
            return f.samples
        return math.prod(len(d.values) if d.values is not None else d.num for d in f.vary.values())

    def cases(self, noise: str) -> list:
        """The cases of a monte_carlo or grid sweep: ``(values, scenario dict, option overrides, gain
        overrides, None)`` each.

        Parameters
        ----------
        noise : {"per_plant", "fixed"}
            ``"per_plant"``: each Monte Carlo plant its own sensor-noise seed (unless the seed varies).
        """
        f = self.file
        cases = []
        if f.kind == "monte_carlo":
            for i in range(f.samples):
                rng = np.random.default_rng([f.seed, i])
                values = tuple((p, self.draw(rng, d)) for p, d in f.vary.items())
                scd, opt, gains = self.apply(values)
                if noise == "per_plant" and "scenario.sensors.seed" not in f.vary:
                    seed_i = int(np.random.SeedSequence([f.seed, i, 1]).generate_state(1)[0])
                    scd["sensors"]["seed"] = seed_i
                    values = values + (("scenario.sensors.seed", seed_i),)
                cases.append((values, scd, opt, gains, None))
        else:
            lists = [d.values if d.values is not None else np.linspace(d.low, d.high, d.num).tolist()
                     for d in f.vary.values()]
            for combo in itertools.product(*lists):
                values = tuple(zip(self.paths, combo))
                scd, opt, gains = self.apply(values)
                cases.append((values, scd, opt, gains, None))
        return cases
