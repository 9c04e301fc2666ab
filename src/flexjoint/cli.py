"""Command line: ``flexjoint reproduce | simulate | robots | gains`` (thin: parse, validate, call).

Exit codes: 0 success; 1 a run failed or diverged (``simulate``); 2 bad input (one message naming
the field and what is expected, no traceback); 130 interrupted by Ctrl-C (finished runs kept).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import List, Optional

import typer
from rich.console import Console
from rich.table import Table

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Elastic-joint robots: simulate controllers, reproduce the paper's experiments.")
console = Console(width=None if sys.stdout.isatty() else 120)
err_console = Console(stderr=True, width=None if sys.stderr.isatty() else 120)


def _fail(msg: str, code: int = 2):
    err_console.print(f"[bold red]error:[/] {msg}", highlight=False, markup=True, soft_wrap=True)
    raise typer.Exit(code)


def _escape(s: str) -> str:
    from rich.markup import escape

    return escape(str(s))


def _interrupted(exc):
    done = [i for i in exc.finished]
    err_console.print(f"[yellow]Interrupted.[/] {len(done)} run(s) finished and saved under "
                      f"{_escape(exc.runs_dir)}:")
    for i in done:
        err_console.print(f"  {_escape(i['path'])}  ({i['status']})")
    raise typer.Exit(130)


def _rmse_table(summary, exp_id):
    from .experiments.paper_numbers import NOT_LEGIBLE, PAPER

    e = summary["experiments"].get(exp_id)
    if not e:
        return None
    n = max((len(c["rmse_e_theta_deg"]) for c in e["controllers"].values() if c.get("rmse_e_theta_deg")), default=3)
    tab = Table(title=f"{exp_id}: RMSE over {e['window_s'][0]:g}–{e['window_s'][1]:g} s [deg]")
    tab.add_column("run")
    for j in range(n):
        tab.add_column(f"e_θ{j + 1}", justify="right")
    for j in range(n):
        tab.add_column(f"e_q{j + 1}", justify="right")
    paper = "rmse_e_theta_deg" in PAPER.get(exp_id, {})
    if paper:
        tab.add_column("paper e_θ")
    tab.add_column("status")
    for k, c in e["controllers"].items():
        et = c.get("rmse_e_theta_deg") or [None] * n
        eq = c.get("rmse_e_q_deg") or [None] * n
        row = [c["label"]] + [("—" if v is None else f"{v:.4g}") for v in et + eq]
        if paper:
            pv = PAPER[exp_id]["rmse_e_theta_deg"].get(k, "—")
            row.append("n/l" if pv is None else str(pv))
        row.append(c["status"] if c["status"] == "ok" else f"[red]{c['status']}[/]")
        tab.add_row(*row)
    if paper:
        tab.caption = f"paper: n/l = {NOT_LEGIBLE}"
    return tab


@app.command()
def reproduce(
    out: Path = typer.Option(Path("results"), "--out", help="Output directory."),
    only: Optional[str] = typer.Option(None, "--only", help="Comma-separated experiment ids, e.g. fig8,fig10."),
    scenario: str = typer.Option("paper", "--scenario", help="Scenario: paper (default) or ideal."),
    jobs: int = typer.Option(2, "--jobs", "-j", min=1, help="Parallel simulation processes."),
    horizon: Optional[float] = typer.Option(None, "--horizon", help="Cap every run at this many seconds (smoke test)."),
    quick: bool = typer.Option(False, "--quick", help="Smoke test: same as --horizon 0.3."),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Show progress bars."),
):
    """Reproduce the paper's experiments (fig3, fig5–fig10): runs, figures, report.html, summary.json."""
    from .experiments.paper import get_experiments
    from .experiments.runner import Interrupted
    from .sim import get_scenario

    ids = [s for s in (only or "").split(",") if s.strip()]
    try:
        get_experiments(ids)
    except ValueError as e:
        _fail(f"--only: {e}")
    try:
        get_scenario(scenario)
    except ValueError as e:
        _fail(f"--scenario: {e}")
    if quick and horizon is None:
        horizon = 0.3
    if horizon is not None and horizon <= 0:
        _fail(f"--horizon: must be > 0 seconds, got {horizon}")
    from .experiments.reproduce import reproduce as run

    try:
        summary = run(out, only=ids, scenario=scenario, workers=jobs, horizon=horizon, show_progress=progress,
                      console=console)
    except Interrupted as e:
        _interrupted(e)
    for eid in ("fig8", "fig10"):
        t = _rmse_table(summary, eid)
        if t is not None:
            console.print(t)
    for f in summary.get("findings", []):
        mark = {True: "[green]holds[/]", False: "[red]does not hold[/]", None: "[yellow]not evaluated[/]"}[f["holds"]]
        console.print(f"• {_escape(f['claim'])}: {mark}")
    bad = {k: v for k, v in summary["runs"].items() if v["status"] != "ok"}
    for k, v in bad.items():
        console.print(f"[red]run {k}: {v['status']}[/] — {_escape(v['message'])}")
    console.print(f"Wrote {_escape(out / 'report.html')}, {_escape(out / 'summary.json')}, figures in "
                  f"{_escape(out / 'figures')}, signals in {_escape(out / 'runs')} "
                  f"({summary['wall_time_s']:.1f} s).")


@app.command()
def report(
    out: Path = typer.Argument(..., help="A directory written by `flexjoint reproduce`."),
    jobs: int = typer.Option(2, "--jobs", "-j", min=1, help="Processes drawing the figures."),
):
    """Rebuild figures, summary.json and report.html from the saved runs (no simulation)."""
    from .experiments.paper import get_experiments
    from .report.build import build_report

    plan_file = out / "plan.json"
    if not plan_file.exists():
        _fail(f"{_escape(plan_file)}: not found; give a directory written by `flexjoint reproduce`")
    plan = json.loads(plan_file.read_text())
    prev = {}
    if (out / "summary.json").exists():
        prev = json.loads((out / "summary.json").read_text())
    exps = get_experiments(plan["experiments"])
    s = build_report(out, exps, plan["mapping"], plan["scenario"], wall_time_s=prev.get("simulation_wall_time_s"),
                     workers=jobs, total_wall_time_s=prev.get("wall_time_s"))
    console.print(f"Rebuilt {_escape(out / 'report.html')} and {_escape(out / 'summary.json')} from "
                  f"{len(s['runs'])} saved runs.")


@app.command()
def simulate(
    config: Path = typer.Argument(..., help="Run configuration (TOML), see the README."),
    out: Optional[Path] = typer.Option(None, "--out", help="Output directory (default: runs/<config name>)."),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Show a progress bar."),
):
    """Simulate one run from a TOML configuration; write its signals, figures, summary.json, report.html."""
    from .experiments.config import ConfigError, load_config, resolve_config
    from .experiments.runner import Interrupted, run_jobs
    from .report.build import build_report

    t0 = time.perf_counter()
    try:
        cfg = load_config(config)
        exp, job, mapping, model = resolve_config(cfg, str(config), base_dir=config.resolve().parent)
    except ConfigError as e:
        _fail(_escape(str(e)))
    out = out or Path("runs") / config.stem
    try:
        infos = run_jobs([job], out / "runs", workers=1, show_progress=progress, console=console)
    except Interrupted as e:
        _interrupted(e)
    summary = build_report(out, [exp], mapping, cfg.scenario, wall_time_s=time.perf_counter() - t0, t_start=t0,
                           title=f"flexjoint simulate — {exp.title}", findings=False, robot=exp.robot)
    t = _rmse_table(summary, "run")
    if t is not None:
        console.print(t)
    info = infos[0]
    console.print(f"Wrote {_escape(out)}/(report.html, summary.json, figures/, runs/{job.run_id}/).")
    if info["status"] in ("saturated", "oscillating"):
        # completed, metrics computed, but not fine (flexjoint.sim.health): say so loudly
        err_console.print(f"[yellow]warning: run {info['status']}:[/] {_escape(info['message'])}")
    elif info["status"] != "ok":
        err_console.print(f"[red]run {info['status']}:[/] {_escape(info['message'])}")
        raise typer.Exit(1)


@app.command()
def robots(json_out: bool = typer.Option(False, "--json", help="Machine-readable output.")):
    """List the shipped robots."""
    from . import load_robot, shipped_robots

    rows = []
    for name in shipped_robots():
        m = load_robot(name)
        rows.append({"name": name, "n": m.n, "joints": list(m.joint_names), "description": m.description,
                     "default_gains": m.default_gains is not None})
    if json_out:
        print(json.dumps({"robots": rows}, indent=2))
        return
    tab = Table(title="Shipped robots")
    for c in ("name", "joints", "default gains", "description"):
        tab.add_column(c)
    for r in rows:
        tab.add_row(r["name"], str(r["n"]), "robot file" if r["default_gains"] else "pole placement", r["description"])
    console.print(tab)


def _parse_poles(specs: List[str], n: int):
    poles = []
    for s in specs:
        try:
            p = [complex(x.strip().replace(" ", "").replace("i", "j")) for x in s.split(",") if x.strip()]
        except ValueError:
            _fail(f"--poles: cannot read {s!r}; expected 5 comma-separated numbers in rad/s, "
                  "e.g. '-10,-60,-150,-300+80j,-300-80j'")
        if len(p) != 5:
            _fail(f"--poles: expected 5 poles per joint, got {len(p)} in {s!r}")
        poles.append(p)
    if len(poles) == 1:
        poles = poles * n
    if len(poles) != n:
        _fail(f"--poles: give one set of 5 poles (used for every joint) or one per joint ({n}), got {len(poles)}")
    return poles


@app.command()
def gains(
    robot: str = typer.Option("miro3", "--robot", help="Shipped robot name or robot .toml path."),
    poles: Optional[List[str]] = typer.Option(None, "--poles", help=(
        "5 comma-separated closed-loop poles [rad/s] for pole placement, e.g. '-10,-60,-150,-300+80j,-300-80j'; "
        "once for all joints or repeated once per joint. Default: the robot file's gains (miro3: Table II) or, "
        "without any, the documented pattern w_r*(-0.01, -0.1, -0.3, -1.6±0.32j), w_r = sqrt(K(1/J+1/m)).")),
    relative: bool = typer.Option(False, "--relative", help=(
        "--poles are multiples of each joint's resonance w_r = sqrt(K(1/J+1/m)), m = M_ii(q_home) "
        "(one pattern fits every joint), e.g. '-0.01,-0.1,-0.3,-1.6+0.32j,-1.6-0.32j'.")),
    lam: float = typer.Option(10.0, "--lam", help="Λ [1/s] for --poles."),
    kq: float = typer.Option(5.0, "--kq", help="K_q [Nm s/rad] for --poles."),
    json_out: bool = typer.Option(False, "--json", help="Print JSON."),
    robust: bool = typer.Option(False, "--robust", help=(
        "Sampled-data-aware design (control/robust_gains.py): rho < 1 with a margin for the paper's 200/100 Hz "
        "filters and 0..--delay samples of delay; prints rho per delay.")),
    delay: int = typer.Option(3, "--delay", help="Largest delay [samples] for --robust."),
):
    """Gains of the cascaded controller, condition (25) and the poles of the linearised loop at q_home."""
    import numpy as np

    from . import load_robot
    from .control import default_cascaded_gains
    from .control import gains as G

    try:
        model = load_robot(robot)
    except Exception as e:  # noqa: BLE001 - any load failure is a bad input
        _fail(f"--robot: {_escape(e)}")
    M = model.M(model.q_home)
    if poles:
        if lam <= 0 or kq <= 0:
            _fail(f"--lam and --kq must be > 0, got {lam}, {kq}")
        P = _parse_poles(poles, model.n)
        if relative:
            md = np.diag(M)
            wr = np.sqrt(np.asarray(model.K) * (1.0 / np.asarray(model.J) + 1.0 / md))
            P = [[z * wr[i] for z in P[i]] for i in range(model.n)]
        try:
            g = G.place_poles(model.J, model.K, np.diag(M), P, lam=lam, kq=kq)
        except ValueError as e:
            _fail(f"--poles: {_escape(e)}")
        source = (f"pole placement at q_home with the given poles{' x joint resonance' if relative else ''}, "
                  f"lam = {lam:g}, k_q = {kq:g}")
    elif robust:
        if delay < 0:
            _fail(f"--delay must be an integer >= 0, got {delay}")
        from .control.robust_gains import robust_gains

        rg = robust_gains(model, delay_max=delay,
                          progress=None if json_out else (lambda s: console.print(f"[dim]{_escape(s)}[/]")))
        g, source = rg.gains, rg.text
    else:
        g, source = default_cascaded_gains(model)
    rep = G.gains_report(model.J, model.K, M, g, model.joint_names)
    if robust and not poles:
        rep["robust"] = rg.to_dict()
    rep = {"robot": model.name, "gains_source": source, "posture_deg": np.rad2deg(model.q_home).tolist(), **rep}
    if json_out:
        print(json.dumps(rep, indent=2))
        return
    tab = Table(title=f"{model.name}: cascaded gains")
    for c in ("joint", "k_I", "k_P", "k_D", "k_T/k", "k_S/k", "k_q", "λ", "(25) rhs", "holds"):
        tab.add_column(c)
    for j in rep["joints"]:
        gg = j["gains"]
        tab.add_row(j["name"], f"{gg['k_I']:.5g}", f"{gg['k_P']:.5g}", f"{gg['k_D']:.5g}", f"{gg['k_T_over_k']:.4g}",
                    f"{gg['k_S_over_k']:.4g}", f"{gg['k_q']:.3g}", f"{gg['lam']:.3g}", f"{j['condition25_rhs']:.3g}",
                    "yes" if j["condition25_holds"] else "[red]no[/]")
    console.print(tab)
    console.print(f"Gains: {_escape(source)}")
    for j in rep["joints"]:
        console.print(f"  poles of {j['name']} [rad/s]: "
                      + ", ".join(f"{a:.4g}{b:+.4g}j" if b else f"{a:.4g}" for a, b in j["poles"]))
    console.print(f"Linearised loop stable: {rep['stable']}; slowest pole {rep['slowest_pole'][0]:.3g} rad/s.")
    if "robust" in rep:
        r = rep["robust"]
        console.print(f"Robust design {'feasible' if r['feasible'] else '[red]INFEASIBLE[/]'}; max rho (sampled loop, "
                      "laws " + ", ".join(r["options"]["laws"]) + ") per delay: "
                      + ", ".join(f"d={d}: {v:.6f}" for d, v in r["rho_by_delay"].items())
                      + f"; margin: decay >= {r['options']['min_decay']:g} 1/s, damping >= {r['options']['min_damping']:g}")


def main(argv=None) -> int:
    """Console-script entry point ``flexjoint``."""
    try:
        app(args=argv, standalone_mode=True)
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
        if argv is not None:
            return code
        raise
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
