"""Build ``summary.json``, the figures and a self-contained ``report.html`` from saved runs.

Inputs: ``OUT/runs/<run_id>/`` (written by :mod:`flexjoint.experiments.runner`), the experiment
definitions and the run mapping. Nothing here simulates: every number is computed from the
stored signals by :func:`flexjoint.experiments.metrics.run_metrics`, so recomputing it from the
files gives the same value.
"""

from __future__ import annotations

import base64
import html
import json
import platform
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from .. import _timeline as _tl
from ..experiments.metrics import run_metrics
from ..experiments.paper_numbers import NOT_LEGIBLE, PAPER
from ..sim.result import LOAD_LIMIT, NOT_FINE
from ..sim.store import atomic_write_text
from .findings import C3_CHANGES, evaluate_findings, learned_payload, true_estimates, true_payload

__all__ = ["load_runs", "run_state", "summarise", "build_report", "software_versions"]


#: signals the report always loads (metrics and findings); the figures' signals are added
REPORT_SIGNALS = ("e_theta", "e_q", "tau", "u", "J_hat", "Phi0_hat", "Phi1_hat", "Phi2_hat", "payload_mass", "payload_com_x",
                  "payload_com_y", "payload_com_z")


def report_columns(experiments) -> tuple[str, ...]:
    """The signals the report of ``experiments`` reads (the others stay on disk: less memory)."""
    cols = dict.fromkeys(REPORT_SIGNALS)
    for exp in experiments:
        for fs in exp.figures:
            cols.update(dict.fromkeys(p.signal for p in fs.panels))
            if fs.rmse_bars:
                cols[fs.rmse_bars] = None
    return tuple(cols)


def load_runs(runs_dir, run_ids, columns=None, *, load_limit: int | None = None) -> dict:
    """``{run_id: RunResult, StoredRun or None}`` (None: no readable signals, e.g. a run that failed
    to build, was never run, or is incomplete; :func:`run_state` says why). Never raises for a bad
    run. A run of more than ``load_limit`` stored values is returned as a
    :class:`~flexjoint.sim.result.StoredRun`, which the metrics and the figures read chunk-wise.

    Parameters
    ----------
    runs_dir : pathlib.Path
        Directory holding the run directories.
    run_ids : iterable of str
        The runs to load.
    columns : iterable of str, optional
        Only these signals (default all).
    load_limit : int, optional
        Stored values (rows × columns read) above which a run is read chunk-wise (default
        :data:`flexjoint.sim.result.LOAD_LIMIT`).
    """
    from ..sim import RunResult
    from ..sim.result import StoredRun
    from ..sim.store import run_dir_state

    limit = LOAD_LIMIT if load_limit is None else load_limit  # (a module global: tests lower it)
    out = {}
    for rid in dict.fromkeys(run_ids):
        d = Path(runs_dir) / rid
        out[rid] = None
        if run_dir_state(d)[0] == "complete" and (d / "signals.parquet").exists():
            try:
                lazy = StoredRun(d, columns=columns)
                size = lazy.n_samples * (1 + sum(max(1, w) for w in lazy.widths.values()))
                out[rid] = lazy if size > limit else RunResult.load(d, columns=columns)
            except (OSError, ValueError):
                out[rid] = None
    return out


def run_state(runs_dir, rid) -> tuple[str, str]:
    """``(state, reason)`` of a saved run (see :func:`flexjoint.sim.store.run_dir_state`).

    Parameters
    ----------
    runs_dir : pathlib.Path
        Directory holding the run directories.
    rid : str
        Run id.
    """
    from ..sim.store import run_dir_state

    return run_dir_state(Path(runs_dir) / rid)


def _run_status(runs_dir, rid, res):
    if res is not None:
        return res.status, res.message
    state, why = run_state(runs_dir, rid)
    if state == "absent":
        return "missing", f"no saved result in {Path(runs_dir) / rid}"
    if state == "incomplete":
        return "incomplete", why
    meta = Path(runs_dir) / rid / "meta.json"
    try:
        m = json.loads(meta.read_text())
    except (OSError, ValueError):
        return "incomplete", f"{meta} is unreadable"
    return str(m.get("status", "error")), str(m.get("message", ""))


def summarise(experiments, mapping, runs, runs_dir, scenario: str) -> dict:
    """The ``summary.json`` content (without wall time) from loaded runs.

    Parameters
    ----------
    experiments : sequence of Experiment
        The experiments to summarise.
    mapping : dict
        ``{exp id: {run key: run_id}}`` (from ``expand_runs``).
    runs : dict
        ``{run_id: RunResult or None}`` (from :func:`load_runs`).
    runs_dir : pathlib.Path
        Directory of the runs (for the state of missing ones).
    scenario : str
        Scenario name.
    """
    exps = {}
    for exp in experiments:
        ctrls = {}
        for rs in exp.runs:
            rid = mapping[exp.id][rs.key]
            res = runs.get(rid)
            st, msg = _run_status(runs_dir, rid, res)
            entry = {"label": rs.label, "controller": rs.controller, "options": dict(rs.options),
                     "run_id": rid, "status": st, "message": msg}
            if res is not None and res.n_samples:
                entry.update(run_metrics(res, exp.window, exp.extra_metrics))
            else:
                entry.update({k: None for k in ("rmse_e_theta_deg", "rmse_e_q_deg", "max_abs_e_theta_deg",
                                                "final_abs_e_theta_deg")})
            ctrls[rs.key] = entry
        exps[exp.id] = {"title": exp.title, "window_s": list(exp.window), "duration_s": exp.duration,
                        "trajectory": exp.trajectory.name, "controllers": ctrls}
    return {"scenario": scenario, "experiments": exps}


def software_versions() -> dict:
    """Versions of Python and the libraries that produced the results."""
    import importlib.metadata as md

    v = {"python": sys.version.split()[0], "platform": platform.platform()}
    for p in ("flexjoint", "numpy", "scipy", "numba", "pin", "matplotlib", "pyarrow", "pydantic", "typer", "rich"):
        try:
            v[p] = md.version(p)
        except md.PackageNotFoundError:
            v[p] = None
    try:
        import subprocess

        root = Path(__file__).resolve().parents[3]
        r = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True,
                           text=True, timeout=5)
        if r.returncode == 0:
            v["git_commit"] = r.stdout.strip()
    except Exception:  # noqa: BLE001 - no git: no commit id
        pass
    return v


def _draw_one(exp, fs, mapping_e, runs_dir, fig_dir, scenario, runs=None, svg=False):
    from .figures import draw_figure

    name = f"{exp.id}_{fs.name}"
    if runs is None:  # a run worker (follow-up): runs another figure of this worker read are reused
        with _tl.span("figure load", figure=name):
            runs = load_runs_cached(runs_dir, mapping_e.values(), report_columns([exp]))
    rr = [(rs, runs.get(mapping_e[rs.key])) for rs in exp.runs]
    refs = None
    if any(p.signal.startswith("payload_") or p.signal in ("J_hat", "Phi0_hat", "Phi1_hat", "Phi2_hat")
           for p in fs.panels):  # C3's estimates vs the scenario's plant
        refs = _safe_call(true_estimates, scenario, exp.robot)
    absent = {rs.key: _run_status(runs_dir, mapping_e[rs.key], None)[0] for rs, res in rr if res is None}
    with _tl.span("figure draw+save", figure=name):
        return draw_figure(exp, fs, rr, fig_dir, title_suffix=f"scenario {scenario}", svg=svg, references=refs,
                           absent=absent)


#: runs read by this process for its figures: {run dir: (file stamp, columns, RunResult)}, the
#: newest last; a worker drawing several figures of the same runs (fig8 and fig9, both figures
#: of an experiment) reads each run once
_RUN_CACHE: dict = {}
_RUN_CACHE_SIZE = 8


def _stamp(d: Path):
    try:
        return tuple((s.st_mtime_ns, s.st_size, s.st_ino) for s in
                     ((d / "meta.json").stat(), (d / "signals.parquet").stat()))
    except OSError:
        return None


def load_runs_cached(runs_dir, run_ids, columns, cache=None, size=_RUN_CACHE_SIZE) -> dict:
    """:func:`load_runs` through ``cache`` (default :data:`_RUN_CACHE`; at most ``size`` runs,
    None: no limit): a run is read again when its files changed (modification time, size,
    inode) or it lacks a requested column."""
    cache = _RUN_CACHE if cache is None else cache
    out, want = {}, set(columns)
    for rid in dict.fromkeys(run_ids):
        d = Path(runs_dir) / rid
        st = _stamp(d)
        hit = cache.get(str(d))
        if st is not None and hit is not None and hit[0] == st and want <= hit[1]:
            cache[str(d)] = cache.pop(str(d))  # newest last
            out[rid] = hit[2]
            continue
        out[rid] = load_runs(runs_dir, [rid], columns=columns)[rid]
        cache.pop(str(d), None)
        if st is not None and out[rid] is not None and _stamp(d) == st:
            cache[str(d)] = (st, want, out[rid])
            while size is not None and len(cache) > size:
                cache.pop(next(iter(cache)))
    return out


def _safe_call(fn, *args):
    """``fn(*args)``, or None when it cannot be computed (unknown scenario or robot file)."""
    try:
        return fn(*args)
    except Exception:  # noqa: BLE001 - a reference line is optional
        return None


def figure_followups(experiments, mapping, runs_dir, fig_dir, scenario, *, svg: bool = False) -> list:
    """One :class:`~flexjoint.experiments.runner.FollowUp` per figure, for ``run_jobs(after=...)``:
    the run workers draw an experiment's figures as soon as its runs are saved (overlapping the
    other runs); pass the list to :func:`build_report` (``drawn``), which draws what is left."""
    from ..experiments.runner import FollowUp

    tasks = [(exp, fs) for exp in experiments for fs in exp.figures]
    # biggest figures first (most panels x runs), as in draw_figures
    tasks.sort(key=lambda x: -len(x[0].runs) * sum(len(p.joints) for p in x[1].panels) * x[0].duration)
    return [FollowUp(frozenset(mapping[exp.id].values()), _draw_one,
                     (exp, fs, mapping[exp.id], str(runs_dir), str(fig_dir), scenario, None, svg))
            for exp, fs in tasks]


def draw_figures(experiments, mapping, runs, runs_dir, fig_dir, scenario, *, workers: int = 1,
                 svg: bool = False, drawn=()) -> dict:
    """Draw every figure of ``experiments`` (in parallel when ``workers > 1``); ``{exp id: [paths]}``.

    ``drawn``: :func:`figure_followups` already run (by the run workers); those that are done
    are not drawn again."""
    order = {(exp.id, fs.name): i for i, (exp, fs) in enumerate((e, f) for e in experiments for f in e.figures)}
    have = {(fu.args[0].id, fu.args[1].name): fu.result for fu in drawn if fu.done}
    if have:
        rest = [replace(e, figures=tuple(f for f in e.figures if (e.id, f.name) not in have)) for e in experiments]
        figs = draw_figures(rest, mapping, runs, runs_dir, fig_dir, scenario, workers=workers, svg=svg)
        for (eid, _), paths in have.items():
            figs.setdefault(eid, []).extend(Path(p) for p in paths)
        for k in figs:
            figs[k].sort(key=lambda p: (order.get((k, p.stem[len(k) + 1:]), 0), p.suffix))
        return figs
    tasks = [(exp, fs) for exp in experiments for fs in exp.figures]
    figs: dict[str, list[Path]] = {exp.id: [] for exp in experiments}
    if workers <= 1 or len(tasks) < 4:
        for exp, fs in tasks:
            figs[exp.id].extend(_draw_one(exp, fs, mapping[exp.id], runs_dir, fig_dir, scenario, runs, svg))
        return figs
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    # biggest figures first (most panels x runs) for load balance
    tasks.sort(key=lambda x: -len(x[0].runs) * sum(len(p.joints) for p in x[1].panels) * x[0].duration)
    ex = ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"), initializer=_ignore_sigint)
    try:
        futs = [(exp, ex.submit(_draw_one, exp, fs, mapping[exp.id], str(runs_dir), str(fig_dir), scenario, None, svg))
                for exp, fs in tasks]
        for exp, f in futs:
            figs[exp.id].extend(f.result())
        ex.shutdown(wait=True)
    except KeyboardInterrupt:  # stop our own drawing processes, then let the caller report
        procs = list(getattr(ex, "_processes", {}).values())
        ex.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            if p.is_alive():
                p.terminate()
        for p in procs:
            p.join(timeout=2)
        raise
    for k in figs:
        figs[k].sort(key=lambda p: (order.get((k, p.stem[len(k) + 1:]), 0), p.suffix))
    return figs


def _ignore_sigint():
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C


def _embed(path: Path) -> str:
    b = base64.b64encode(path.read_bytes()).decode()
    return f'<img alt="{html.escape(path.stem)}" src="data:image/png;base64,{b}">'


def _e(x) -> str:
    return html.escape(str(x))


def _num(v, fmt="{:.4g}"):
    if v is None:
        return "—"
    if isinstance(v, (list, tuple)):
        return ", ".join(_num(x, fmt) for x in v)
    return fmt.format(v)


def _rmse_table(exp_id, e, sig, paper_col):
    n = None
    for c in e["controllers"].values():
        if c.get(f"rmse_{sig}_deg"):
            n = len(c[f"rmse_{sig}_deg"])
            break
    n = n or 3
    head = "".join(f"<th>joint {j + 1}</th>" for j in range(n))
    rows = []
    for k, c in e["controllers"].items():
        v = c.get(f"rmse_{sig}_deg") or [None] * n
        cells = "".join(f"<td>{_num(x)}</td>" for x in v)
        st = c.get("status")
        stc = "" if st == "ok" else f' class="bad" title="{_e(c.get("message", ""))}"'
        pp = ""
        if paper_col:
            pv = PAPER.get(exp_id, {}).get("rmse_e_theta_deg", {}).get(k, "—") if sig == "e_theta" else "—"
            pp = (f"<td title='{_e(NOT_LEGIBLE)}'>n/l</td>" if pv is None else f"<td>{_e(pv)}</td>")
        rows.append(f"<tr><td>{_e(c['label'])}</td>{cells}{pp}<td{stc}>{_e(st)}</td></tr>")
    ph = "<th>paper</th>" if paper_col else ""
    sym = "e_θ" if sig == "e_theta" else "e_q"
    note = f"<tr><td colspan='{n + 3}'><small>paper n/l: {_e(NOT_LEGIBLE)}</small></td></tr>" if paper_col else ""
    return (f"<table><caption>{exp_id}: RMSE of {sym} [deg] over {e['window_s'][0]:g}–{e['window_s'][1]:g} s</caption>"
            f"<tr><th>run</th>{head}{ph}<th>status</th></tr>{''.join(rows)}{note}</table>")


def _scenario_html(scenario: str, robot: str = "miro3") -> str:
    from .. import load_robot
    from ..sim import get_scenario

    nom = load_robot(robot)
    sc = get_scenario(scenario)
    pl = sc.plant_model(nom)
    rows = [("payload at the tool [kg]", f"{nom.payload:g}", f"{pl.payload:g}"),
            ("J [kg m²]", _num(nom.J.tolist()), _num(pl.J.tolist()))]
    fn, fp = nom.friction.to_dict(), pl.friction.to_dict()
    for k in fn:
        rows.append((f"friction {k}", _num(fn[k]), _num(fp[k])))
    body = "".join(f"<tr><td>{_e(a)}</td><td>{_e(b)}</td><td>{_e(c)}</td></tr>" for a, b, c in rows)
    d = sc.describe()
    return (f"<p><b>{_e(sc.name)}</b>: {_e(sc.description)}</p>"
            f"<table><caption>What the controllers know (nominal model) vs. the simulated plant</caption>"
            f"<tr><th>quantity</th><th>model (controllers)</th><th>plant</th></tr>{body}</table>"
            f"<p>Sensors: <code>{_e(json.dumps(d['sensors']))}</code>; control rate {d['rate_hz']:g} Hz; "
            f"torque limit {'on' if d['torque_limit'] else 'off'}.</p>")


def _gains_html(runs, robot: str = "miro3") -> str:
    from .. import load_robot
    from ..control import gains as G

    seen, parts = set(), []
    for res in runs.values():
        if res is None:
            continue
        c = res.meta.get("controller")
        if not isinstance(c, dict) or c.get("name") in seen:
            continue
        seen.add(c.get("name"))
        g = c.get("gains", {})
        rows = "".join(f"<tr><td>{_e(k)}</td><td>{_e(_num(v) if isinstance(v, list) else v)}</td></tr>"
                       for k, v in g.items() if k not in ("rule", "elastic_poles"))
        rule = f"<pre>{_e(g['rule'])}</pre>" if isinstance(g, dict) and g.get("rule") else ""
        parts.append(f"<h3>{_e(c.get('name'))} ({_e(c.get('class', ''))})</h3><p>source: {_e(c.get('gains_source', ''))}</p>"
                     f"<table><tr><th>gain</th><th>per joint</th></tr>{rows}</table>{rule}")
        if c.get("name") == "cascaded" and all(k in g for k in G.GAIN_FIELDS):
            model = load_robot(robot)
            gr = G.gains_report(model.J, model.K, model.M(model.q_home), G.CascadedGains.from_dict(g),
                                model.joint_names)
            cr = "".join(f"<tr><td>{_e(j['name'])}</td><td>{j['gains']['k_q']:.4g}</td><td>{j['condition25_rhs']:.4g}</td>"
                         f"<td>{j['condition25_margin']:.4g}</td><td>{'yes' if j['condition25_holds'] else '<b>no</b>'}</td>"
                         f"<td>{_e(', '.join(f'{a:.3g}{b:+.3g}j' for a, b in j['single_joint_poles']))}</td></tr>"
                         for j in gr["joints"])
            parts.append("<table><caption>Condition (25): K_q &gt; ¼ K A⁻¹ K_S² (Λ K_P⁻¹ + (K_D + K_S)⁻¹), "
                         "and the single-joint closed-loop poles at q_home [rad/s]</caption>"
                         "<tr><th>joint</th><th>k_q</th><th>rhs</th><th>margin</th><th>holds</th><th>poles</th></tr>"
                         f"{cr}</table><p>Full linearised loop stable: {gr['stable']}; slowest pole "
                         f"{gr['slowest_pole'][0]:.3g}{gr['slowest_pole'][1]:+.3g}j rad/s.</p>")
    return "".join(parts) or "<p>No controller description saved.</p>"


_CSS = """body{font-family:system-ui,sans-serif;max-width:1640px;margin:1em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:.6em 0}td,th{border:1px solid #bbb;padding:2px 8px;font-size:90%}
caption{text-align:left;font-weight:600;padding:3px 0}img{max-width:100%;border:1px solid #eee}
.row{display:flex;flex-wrap:wrap;gap:1.2em;align-items:flex-start;margin:.8em 0}
.row .fig{flex:1 1 900px;margin:0;min-width:0}.row .tab{flex:0 1 420px;min-width:0;overflow-x:auto}
figcaption{font-size:80%;color:#555}details{margin:.5em 0}summary{cursor:pointer;font-weight:600}
table.findings td{vertical-align:top}.toc{font-size:95%}
.bad{color:#b00;font-weight:600}.yes{color:#070;font-weight:600}.no{color:#b00;font-weight:600}
.na{color:#a60;font-weight:600}
pre{white-space:pre-wrap;font-size:80%;background:#f6f6f6;padding:6px}code{font-size:85%}"""


#: CSS class of a finding's result: holds (green), does not hold (red), not evaluated (amber)
_HOLDS_CLASS = {True: "yes", False: "no", None: "na"}


def build_report(out_dir, experiments, mapping, scenario: str, *, wall_time_s: float | None = None,
                 t_start: float | None = None, title: str = "flexjoint — reproduction of the paper's Sec. V",
                 findings: bool = True, robot: str = "miro3", workers: int = 1,
                 total_wall_time_s: float | None = None, runs_dir=None, svg: bool = False, drawn=(),
                 preloaded: dict | None = None) -> dict:
    """Write ``figures/``, ``summary.json`` and ``report.html`` under ``out_dir``.

    Parameters
    ----------
    out_dir : path
        Holds ``runs/``.
    experiments : sequence of Experiment
    mapping : dict
        ``{exp id: {run key: run_id}}`` (from ``expand_runs``).
    scenario : str
    wall_time_s : float, optional
        Time of the simulations [s] (the report adds its own time if ``t_start`` is given).
    t_start : float, optional
        ``time.perf_counter()`` at the start of the whole command.
    findings : bool
        Evaluate the paper's findings (reproduction only).
    workers : int
        Processes drawing the figures (each loads the saved runs it needs).
    runs_dir : path, optional
        Where the runs are (default ``out_dir/runs``).
    svg : bool
        Also write every figure as SVG (default: PNG only).
    drawn : sequence of FollowUp
        Figures already drawn by the run workers (:func:`figure_followups`); the rest are drawn here.
    preloaded : dict, optional
        Runs read while they were simulated (a cache of :func:`load_runs_cached`, e.g.
        :mod:`flexjoint.report.reproduce`'s preloader): used where the files are unchanged.
    title : str
        Title of the report.
    robot : str
        Robot of the runs (for the scenario and gains tables).
    total_wall_time_s : float, optional
        Wall time of the original command, kept when a report is rebuilt [s].

    Returns
    -------
    dict
        The summary written to ``summary.json``.
    """
    out = Path(out_dir)
    runs_dir = Path(runs_dir) if runs_dir is not None else out / "runs"
    fig_dir = out / "figures"
    ids = [rid for m in mapping.values() for rid in m.values()]
    with _tl.span("report load"):
        if preloaded is not None:
            runs = load_runs_cached(runs_dir, ids, report_columns(experiments), cache=dict(preloaded), size=None)
        else:
            runs = load_runs(runs_dir, ids, columns=report_columns(experiments))
    with _tl.span("report summarise"):
        summary = summarise(experiments, mapping, runs, runs_dir, scenario)
    with _tl.span("report figures left"):
        figs = draw_figures(experiments, mapping, runs, runs_dir, fig_dir, scenario, workers=workers, svg=svg,
                            drawn=drawn)
    summary["findings"] = evaluate_findings(summary) if findings else []
    summary["runs"] = {rid: dict(zip(("status", "message"), _run_status(runs_dir, rid, r)),
                                 wall_time_s=(r.meta.get("wall_time_s") if r is not None else None))
                       for rid, r in runs.items()}
    summary["software"] = software_versions()
    summary["simulation_wall_time_s"] = wall_time_s
    summary["wall_time_s"] = (time.perf_counter() - t_start) if t_start is not None else wall_time_s
    if total_wall_time_s is not None:  # a rebuilt report keeps the time of the original command
        summary["wall_time_s"] = total_wall_time_s
        summary["report_rebuilt_from_saved_runs"] = True
    summary["figures"] = {k: [str(p.relative_to(out)) for p in v] for k, v in figs.items()}
    summary["saved_runs"] = sum(1 for r in runs.values() if r is not None)
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2, default=str))
    with _tl.span("report html"):
        atomic_write_text(out / "report.html", _html(summary, experiments, figs, runs, scenario, title, robot))
    # what the report was built from (runs, code, options) and what it wrote: a later command with
    # nothing new to show finds it up to date (report_up_to_date) instead of building it again
    from .._stamp import report_stamp

    summary["report_stamp"] = report_stamp(out, runs_dir, mapping, scenario, svg=svg, title=title, findings=findings,
                                           files=[str(p.relative_to(out)) for v in figs.values() for p in v])
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2, default=str))
    return summary


def _fig_table(exp, e, png: Path) -> str:
    """The table that belongs beside a figure: the RMSE of the signal it plots (e_θ or e_q),
    else the RMSE of e_θ (the experiment's headline number)."""
    name = png.stem[len(exp.id) + 1:]
    fs = next((f for f in exp.figures if f.name == name), None)
    sig = "e_theta"
    if fs is not None:
        sigs = [p.signal for p in fs.panels] + ([fs.rmse_bars] if fs.rmse_bars else [])
        if "e_q" in sigs and "e_theta" not in sigs:
            sig = "e_q"
    return _rmse_table(exp.id, e, sig, exp.id in ("fig8", "fig10") and sig == "e_theta")


def _html(summary, experiments, figs, runs, scenario, title, robot) -> str:
    """Findings first; then per experiment its figures, each with its table beside it; the long
    tables (further numbers, scenario, gains, runs, software) folded in ``<details>``."""
    parts = [f"<!doctype html><html lang='en'><head><meta charset='utf-8'><title>{_e(title)}</title>"
             f"<style>{_CSS}</style></head><body><h1>{_e(title)}</h1>"
             f"<p>Scenario <b>{_e(scenario)}</b>. Wall time {_num(summary.get('wall_time_s'), '{:.1f}')} s "
             f"(simulations {_num(summary.get('simulation_wall_time_s'), '{:.1f}')} s). Generated "
             f"{_e(time.strftime('%Y-%m-%d %H:%M:%S'))}. All numbers are computed from the saved "
             "signals in <code>runs/</code> (stored at the rate given in each run's meta.json), the same data "
             "as the figures. e_θ is the motor-side error the paper plots (for C3 relative to its model-based "
             "θ̂_d); e_q = q_d − q is the link-side error a user of the robot sees.</p>"]
    if summary.get("findings"):
        rows = "".join(
            f"<tr><td>{_e(f['claim'])}</td><td class='{_HOLDS_CLASS[f['holds']]}'>"
            f"{'holds' if f['holds'] else ('does not hold' if f['holds'] is False else 'not evaluated')}</td>"
            f"<td>{_e(f['evidence'])}</td></tr>" for f in summary["findings"])
        parts.append(f"<h2 id='findings'>The paper's findings in simulation</h2><table class='findings'><tr>"
                     f"<th>claim</th><th>result</th><th>evidence</th></tr>{rows}</table>")
    parts.append(_c3_html(summary, scenario, robot))
    for title, sel in (("Runs that completed but are not fine (run health)", NOT_FINE),
                       ("Runs that did not complete", None)):
        bad = {rid: r for rid, r in summary["runs"].items() if r["status"] != "ok"
               and ((r["status"] in sel) if sel else r["status"] not in NOT_FINE)}
        if bad:
            parts.append(f"<h2>{title}</h2><ul>" + "".join(
                f"<li><code>{_e(rid)}</code>: <span class='bad'>{_e(r['status'])}</span> — {_e(r['message'])}</li>"
                for rid, r in bad.items()) + "</ul>")
    if len(experiments) > 1:
        parts.append("<p class='toc'>Experiments: " + " · ".join(
            f"<a href='#{_e(x.id)}'>{_e(x.id)}</a>" for x in experiments) + "</p>")
    for exp in experiments:
        e = summary["experiments"][exp.id]
        parts.append(f"<h2 id='{_e(exp.id)}'>{_e(exp.id)}: {_e(exp.title)}</h2><p>{_e(exp.description)} "
                     f"Trajectory <code>{_e(exp.trajectory.name)}</code>, {exp.duration:g} s, metric window "
                     f"{exp.window[0]:g}–{exp.window[1]:g} s.</p>")
        q = PAPER.get(exp.id, {}).get("quote")
        if q:
            parts.append(f"<blockquote>Paper: “{_e(q)}”</blockquote>")
        for k, p in enumerate(x for x in figs.get(exp.id, []) if x.suffix == ".png"):
            parts.append(f"<div class='row'><figure class='fig'>{_embed(p)}<figcaption>{_e(p.name)}{' (also .svg)' if p.with_suffix('.svg') in figs.get(exp.id, []) else ''}"
                         f"{' — key figure' if k == 0 else ''}</figcaption></figure>"
                         f"<div class='tab'>{_fig_table(exp, e, p)}</div></div>")
        extra = _extras_table(e)
        if extra:
            parts.append(f"<details><summary>{_e(exp.id)}: further numbers (max, final value, per joint; "
                         f"RMSE of e_θ and e_q)</summary>{extra}{_rmse_table(exp.id, e, 'e_theta', False)}"
                         f"{_rmse_table(exp.id, e, 'e_q', False)}</details>")
    parts.append(f"<h2>Setup</h2><details><summary>Scenario: model vs. simulated plant, sensors</summary>"
                 f"{_safe(_scenario_html, scenario, robot)}</details>")
    parts.append(f"<details><summary>Gains and condition (25)</summary>{_safe(_gains_html, runs, robot)}</details>")
    rr = "".join(f"<tr><td><code>{_e(rid)}</code></td><td>{_e(r['status'])}</td><td>{_num(r.get('wall_time_s'), '{:.1f}')}</td>"
                 f"<td>{_e(r['message'])}</td></tr>" for rid, r in summary["runs"].items())
    parts.append(f"<details><summary>Runs ({len(summary['runs'])}, {summary.get('saved_runs', '?')} saved)</summary>"
                 f"<table><tr><th>run</th><th>status</th><th>wall [s]</th><th>message</th></tr>{rr}</table></details>")
    sv = "".join(f"<tr><td>{_e(k)}</td><td>{_e(v)}</td></tr>" for k, v in summary["software"].items())
    parts.append(f"<details><summary>Software</summary><table>{sv}</table></details></body></html>")
    return "\n".join(parts)


def _c3_html(summary, scenario: str | None = None, robot: str = "miro3") -> str:
    """What C3 changes relative to the paper's law, and the payload it learned (fig7) beside
    the scenario's true payload."""
    rows = "".join(f"<tr><td>{_e(a)}</td><td>{_e(b)}</td><td>{_e(c)}</td><td>{_e(d)}</td></tr>"
                   for a, b, c, d in C3_CHANGES)
    out = ("<h2>C3: what changed relative to the paper, and why</h2><p>“C3 adaptive” is flexjoint's "
           "Controller 3; “C3-paper (the paper's law as written)” runs the paper's equations as written beside it. Where C3's "
           "remaining error comes from (one scenario difference at a time) is measured by "
           "<code>studies/c3_variations.py --table budget</code> (studies/README.md, “C3's error budget”): "
           "with the payload learned, mostly the friction mismatch and the Stribeck bump.</p>"
           f"<table><tr><th>topic</th><th>paper</th><th>flexjoint C3</th><th>why</th></tr>{rows}</table>")
    p = learned_payload(summary)
    if p:
        items = "; ".join(f"{k.removeprefix('payload_')}: " + (_num(v) if not isinstance(v, list) else
                                                            "(" + ", ".join(_num(x) for x in v) + ")")
                          for k, v in p.items())
        tp = _safe_call(true_payload, scenario, robot) if scenario else None
        truth = "" if tp is None else (
            f" True (scenario {scenario}): mass {_num(tp['payload_mass'])}, com ("
            + ", ".join(_num(tp[f"payload_com_{a}"]) for a in "xyz") + ").")
        out += (f"<p>Payload learned by C3 on the tool body (fig7 run; γ̂_q − π₀ of that body, mass [kg], "
                f"centre of mass in the tool joint frame [m]): {_e(items)}.{_e(truth)}</p>")
    return out


def _safe(fn, *args) -> str:
    """A report section that cannot be described (unknown scenario or robot file) says so."""
    try:
        return fn(*args)
    except Exception as e:  # noqa: BLE001 - a report section must not abort the report
        return f"<p>Not available: {_e(type(e).__name__)}: {_e(e)}</p>"


def _extras_table(e) -> str:
    keys = []
    skip = {"label", "controller", "options", "run_id", "status", "message", "window_s", "t_end_s"}
    for c in e["controllers"].values():
        for k in c:
            if k not in skip and not k.startswith(("rmse_", "max_abs_", "final_abs_")) and k not in keys:
                keys.append(k)
    base = ["max_abs_e_theta_deg", "final_abs_e_theta_deg", "max_abs_e_q_deg", "final_abs_e_q_deg"]
    cols = base + keys
    head = "".join(f"<th>{_e(k)}</th>" for k in cols)
    rows = "".join(f"<tr><td>{_e(c['label'])}</td>" + "".join(f"<td>{_e(_num(c.get(k)))}</td>" for k in cols) + "</tr>"
                   for c in e["controllers"].values())
    return f"<table><caption>Further numbers (per joint)</caption><tr><th>run</th>{head}</tr>{rows}</table>"


def _np_default(o):  # pragma: no cover
    if isinstance(o, np.generic):
        return o.item()
    return str(o)
