"""The self-contained ``report.html``: findings, each experiment's figures with their tables beside
them, C3's changes and learned payload, and the setup (scenario, gains, runs, software) folded."""

from __future__ import annotations

import base64
import html
import json
import time
from pathlib import Path

from ..experiments.paper_numbers import NOT_LEGIBLE, PAPER
from ..sim.result import NOT_FINE
from .figure_jobs import safe_call
from .findings import C3_CHANGES, learned_payload, true_payload

__all__ = ["report_html"]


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


def report_html(summary, experiments, figs, runs, scenario, title, robot) -> str:
    """Findings first; then per experiment its figures, each with its table beside it; the long
    tables (further numbers, scenario, gains, runs, software) folded in ``<details>``.

    Parameters
    ----------
    summary : dict
        The summary (``summary.json``'s content).
    experiments : sequence of Experiment
        The experiments, in the report's order.
    figs : dict
        ``{exp id: [figure paths]}``.
    runs : dict
        ``{run_id: run or None}`` (the controllers' descriptions for the gains table).
    scenario : str
        Scenario name.
    title : str
        Title of the page.
    robot : str
        Robot of the runs.
    """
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
        tp = safe_call(true_payload, scenario, robot) if scenario else None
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
