"""Command line: ``flexjoint reproduce | simulate | sweep | report | export | excite | identify | robots | gains``
(thin: parse, validate, call).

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

from ._ctrlc import caused_by_ctrl_c, flush_and_exit

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Elastic-joint robots: simulate controllers, reproduce the paper's experiments.")
console = Console(width=None if sys.stdout.isatty() else 120)
err_console = Console(stderr=True, width=None if sys.stderr.isatty() else 120)


def _version_cb(value: bool):
    if value:
        import importlib.metadata as md

        try:
            v = md.version("flexjoint")
        except md.PackageNotFoundError:  # pragma: no cover - running from a source tree
            from . import __version__ as v
        console.print(f"flexjoint {v}", highlight=False)
        raise typer.Exit(0)


def _kernels_cb(value: bool):
    if value:
        from .sim import aot

        st = aot.status()
        built = [m for m, s in st.items() if s.endswith("entry points")]
        line = ("ahead-of-time compiled (" + ", ".join(aot.MODULES[m] for m in built) + ")" if built else
                "compiled by numba on first use")
        console.print(f"kernels: {line}; " + "; ".join(f"{m}: {s}" for m, s in st.items()), highlight=False)
        raise typer.Exit(0)


@app.callback()
def _main(version: bool = typer.Option(False, "--version", callback=_version_cb, is_eager=True,
                                       help="Print the version and exit."),
          kernels: bool = typer.Option(False, "--kernels", callback=_kernels_cb, is_eager=True,
                                       help="Say whether the kernels are compiled ahead of time (pip install) "
                                            "and in use, and exit.")):
    """Elastic-joint robots: simulate controllers, reproduce the paper's experiments."""


_REPORTED = [False]  # a Ctrl-C message was printed (else main() prints a generic one)


def _exit_interrupted_reported():
    """The exit (130) after a Ctrl-C whose message was printed: ``raise _exit_interrupted_reported()``."""
    _REPORTED[0] = True
    return typer.Exit(130)


def _ctrl_c(fn):
    """Ctrl-C in a phase of a command without its own message: a note and exit 130, no traceback."""
    import functools

    @functools.wraps(fn)
    def wrapper(*a, **kw):
        try:
            from .experiments.runner import install_interrupt_hook  # (heavy: numpy, numba; Ctrl-C may land here)

            install_interrupt_hook()
            return fn(*a, **kw)
        except (KeyboardInterrupt, ImportError) as e:
            if not caused_by_ctrl_c(e):
                raise
            when = "while loading modules" if isinstance(e, ImportError) else "before any run was started"
            err_console.print(f"[yellow]Interrupted[/] {when}; runs saved earlier are kept. "
                              "Run the command again to continue.", highlight=False)
            raise _exit_interrupted_reported() from None

    return wrapper


def _fail(msg: str, code: int = 2):
    err_console.print(f"[bold red]error:[/] {msg}", highlight=False, markup=True, soft_wrap=True)
    raise typer.Exit(code)


def _escape(s: str) -> str:
    from rich.markup import escape

    return escape(str(s))


def _interrupted(exc, resume: str):
    """Ctrl-C during the runs: what is kept and how to continue (exit 130)."""
    done = [i for i in exc.finished]
    err_console.print(f"[yellow]Interrupted.[/] {len(done)} run(s) finished and saved under "
                      f"{_escape(exc.runs_dir)}:", highlight=False)
    for i in done:
        err_console.print(f"  {_escape(i['path'])}  ({i['status']}{', reused' if i.get('reused') else ''})",
                          highlight=False)
    for rid in exc.partial:
        err_console.print(f"  {_escape(rid)}: samples up to the interrupt saved (status interrupted; simulated "
                          "again on resume)", highlight=False)
    if exc.not_started:
        err_console.print(f"Not finished: {len(exc.not_started)} run(s). Continue with: {_escape(resume)} "
                          "(finished runs are reused)", highlight=False)
    raise _exit_interrupted_reported()


def _interrupted_late(what: str, resume: str):
    """Ctrl-C after the runs (while building the report): every run is saved (exit 130)."""
    err_console.print(f"[yellow]Interrupted[/] while {what}. Every run is saved; the report is incomplete. "
                      f"Finish it with: {_escape(resume)}", highlight=False)
    raise _exit_interrupted_reported()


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
@_ctrl_c
def reproduce(
    out: Path = typer.Option(Path("results"), "--out", help="Output directory."),
    only: Optional[str] = typer.Option(None, "--only", help="Comma-separated experiment ids, e.g. fig8,fig10."),
    scenario: str = typer.Option("paper", "--scenario", help="Scenario: paper (default) or ideal."),
    jobs: int = typer.Option(0, "--jobs", "-j", min=0, help="Parallel simulation processes (default 0: one per "
                                                           "usable core, at most one per run)."),
    horizon: Optional[float] = typer.Option(None, "--horizon", help="Cap every run at this many seconds (smoke test)."),
    quick: bool = typer.Option(False, "--quick", help="Smoke test: same as --horizon 0.3."),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Show progress bars."),
    fresh: bool = typer.Option(False, "--fresh", help="Simulate every run again (default: reuse finished runs "
                                                       "saved in OUT with the same settings, i.e. resume)."),
    svg: bool = typer.Option(False, "--svg", help="Also write every figure as SVG (default: PNG only)."),
):
    """Reproduce the paper's experiments (fig3, fig5–fig10): runs, figures, report.html, summary.json.

    Resumes: finished runs already in OUT/runs with the same settings are reused (see --fresh);
    with --only, experiments already in OUT stay in its report."""
    from .experiments.paper import get_experiments
    from .experiments.reproduce import start_workers
    from .experiments.runner import Interrupted

    ids = [s for s in (only or "").split(",") if s.strip()]
    try:
        get_experiments(ids)
    except ValueError as e:
        _fail(f"--only: {e}")
    from ._cores import usable_cores

    jobs = jobs or usable_cores()
    # the workers boot while this process loads the simulator (reproduce uses or shuts them down)
    pool = start_workers(jobs, only=ids, scenario=scenario)
    try:
        from .sim import get_scenario

        try:
            get_scenario(scenario)
        except ValueError as e:
            _fail(f"--scenario: {e}")
        if quick and horizon is None:
            horizon = 0.3
        if horizon is not None and horizon <= 0:
            _fail(f"--horizon: must be > 0 seconds, got {horizon}")
        from .experiments.reproduce import reproduce as run
        from .experiments.runner import ReportInterrupted, ResourceError
    except BaseException:
        if pool is not None:
            pool.shutdown(terminate=True)
        raise

    resume = (f"flexjoint reproduce --out {out}" + (f" --only {','.join(ids)}" if ids else "")
              + (f" --scenario {scenario}" if scenario != "paper" else "")
              + (f" --horizon {horizon:g}" if horizon is not None else ""))
    try:
        summary = run(out, only=ids, scenario=scenario, workers=jobs, horizon=horizon, show_progress=progress,
                      console=console, fresh=fresh, svg=svg, pool=pool)
        _FAST_EXIT[0] = True  # everything is written: the console script may skip the teardown
    except Interrupted as e:
        _interrupted(e, resume)
    except ResourceError as e:
        _fail(_escape(str(e)))
    except ReportInterrupted:
        _interrupted_late("building the report", f"flexjoint report {out}")
    if summary.get("reused_runs"):
        console.print(f"Reused {len(summary['reused_runs'])} finished run(s) saved in {_escape(out / 'runs')} "
                      "(--fresh simulates them again).", highlight=False)
    if summary.get("kept_experiments"):
        console.print(f"Kept the earlier experiment(s) {', '.join(summary['kept_experiments'])} of {_escape(out)} "
                      "in the report.", highlight=False)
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
@_ctrl_c
def report(
    out: Path = typer.Argument(..., help="A directory of saved runs: written by `flexjoint reproduce` or "
                                         "`flexjoint simulate`, or any directory holding run directories."),
    jobs: int = typer.Option(0, "--jobs", "-j", min=0, help="Processes drawing the figures (default 0: one per "
                                                           "usable core)."),
    svg: bool = typer.Option(False, "--svg", help="Also write every figure as SVG (default: PNG only)."),
):
    """Rebuild figures, summary.json and report.html from the saved runs (no simulation).

    Incomplete runs (interrupted while being saved) are skipped and named."""
    from ._cores import usable_cores
    from .report.build import build_report

    jobs = jobs or usable_cores()
    try:
        exps, mapping, scenario, robot, runs_dir, incomplete, prev, findings = _report_plan(out)
    except ValueError as e:
        _fail(_escape(str(e)))
    for rid, why in incomplete:
        err_console.print(f"[yellow]skipped incomplete run[/] {_escape(rid)}: {_escape(why)}", highlight=False)
    try:
        s = build_report(out, exps, mapping, scenario, wall_time_s=prev.get("simulation_wall_time_s"),
                         workers=jobs, total_wall_time_s=prev.get("wall_time_s"), findings=findings, robot=robot,
                         runs_dir=runs_dir, svg=svg)
    except KeyboardInterrupt:
        _interrupted_late("building the report", f"flexjoint report {out}")
    missing = [rid for rid, r in s["runs"].items() if r["status"] in ("missing", "incomplete")]
    console.print(f"Rebuilt {_escape(out / 'report.html')} and {_escape(out / 'summary.json')} from "
                  f"{s['saved_runs']} saved run(s)" + (f"; {len(missing)} missing or incomplete: "
                                                       f"{_escape(', '.join(missing))}" if missing else "") + ".",
                  highlight=False)


def _report_plan(out: Path):
    """What ``report`` shows: the paper experiments of ``plan.json``, else every saved run."""
    from .experiments.saved import experiment_from_runs, find_runs

    runs_dir, complete, incomplete = find_runs(out)
    prev = {}
    try:
        prev = json.loads((out / "summary.json").read_text())
    except (OSError, ValueError):
        prev = {}
    try:
        plan = json.loads((out / "plan.json").read_text())
        if plan.get("kind", "paper") == "paper":
            from .experiments.paper import get_experiments

            exps = get_experiments(plan["experiments"])
            return exps, plan["mapping"], plan["scenario"], "miro3", runs_dir, incomplete, prev, True
    except (OSError, ValueError, KeyError, TypeError):
        pass
    if not complete:
        raise ValueError(f"{out}: no complete saved run (incomplete: {', '.join(r for r, _ in incomplete)}); "
                         "rerun the command that wrote it")
    exp, mapping, scenario, robot = experiment_from_runs(runs_dir, complete)
    return [exp], mapping, scenario, robot, runs_dir, incomplete, prev, False


@app.command()
@_ctrl_c
def simulate(
    config: Path = typer.Argument(..., help="Run configuration (TOML), see the README."),
    out: Optional[Path] = typer.Option(None, "--out", help="Output directory (default: runs/<config name>)."),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Show a progress bar."),
    log_format: Optional[str] = typer.Option(None, "--log-format", help=(
        "Also write the measured signals as a log for `flexjoint identify`: 'identify' (RUN/identify.parquet) "
        "or 'identify-csv' (RUN/identify.csv).")),
    seed: Optional[int] = typer.Option(None, "--seed", help="Override sensors.seed (the noise seed)."),
    duration: Optional[float] = typer.Option(None, "--duration", help="Override duration \\[s] (> 0)."),
    scenario: Optional[str] = typer.Option(None, "--scenario", help="Override scenario (a name: paper, ideal, or a scenario .toml path)."),
    svg: bool = typer.Option(False, "--svg", help="Also write every figure as SVG (default: PNG only)."),
):
    """Simulate one run from a TOML configuration; write its signals, figures, summary.json, report.html.

    The signals are streamed to disk at store_rate_hz while the run goes (flat memory); a run
    that would not fit in memory or on disk is refused before it starts (exit 2)."""
    from .experiments.config import ConfigError, load_config, resolve_config
    from .experiments.runner import Interrupted, ResourceError, check_resources, run_jobs, start_offset
    from .report.build import build_report

    t0 = time.perf_counter()
    try:
        cfg = load_config(config)
    except ConfigError as e:
        _fail(_escape(str(e)))
    cfg = _overrides(cfg, seed, duration, scenario)
    try:
        exp, job, mapping, model = resolve_config(cfg, str(config), base_dir=config.resolve().parent)
    except ConfigError as e:
        _fail(_escape(str(e)))
    out = out or Path("runs") / config.stem
    if log_format not in (None, "identify", "identify-csv"):
        _fail(f"--log-format: expected 'identify' or 'identify-csv', got {log_format!r}")
    if log_format:
        from dataclasses import replace as _replace

        job = _replace(job, keep=("theta_m", "tau_m", "dtheta_m", "dtau_m"))
    try:
        check_resources([job], out / "runs")
    except ResourceError as e:
        _fail(f"{_escape(config)}: duration / store_rate_hz: {_escape(e)}")
    gap, j = start_offset(job)
    if gap > START_GAP_DEG:
        err_console.print(f"[yellow]warning:[/] the reference starts {gap:.3g}° away from the robot's initial "
                          f"posture at joint {j + 1} (q_d(0) vs q_home): expect a large, saturated initial "
                          "transient; start the trajectory at q_home (or ramp into it)", highlight=False)
    try:
        infos = run_jobs([job], out / "runs", workers=1, show_progress=progress, console=console, fresh=True)
    except Interrupted as e:
        kept = f" The samples up to the interrupt are saved in {_escape(out / 'runs' / job.run_id)} (status " \
               f"interrupted); view them with: flexjoint report {_escape(out)}." if e.partial else ""
        err_console.print(f"[yellow]Interrupted.[/]{kept} Run again with: flexjoint simulate {_escape(config)}"
                          + (f" --out {_escape(out)}" if out != Path("runs") / config.stem else ""), highlight=False)
        raise _exit_interrupted_reported()
    try:
        summary = build_report(out, [exp], mapping, job.key.scenario, wall_time_s=time.perf_counter() - t0,
                               t_start=t0, title=f"flexjoint simulate — {exp.title}", findings=False, robot=exp.robot,
                               svg=svg)
    except KeyboardInterrupt:
        _interrupted_late("building the report", f"flexjoint report {out}")
    t = _rmse_table(summary, "run")
    if t is not None:
        console.print(t)
    info = infos[0]
    if log_format and info["status"] == "ok":
        from .identify.logs import write_run_log

        lp = write_run_log(out / "runs" / job.run_id, model.K, out, csv=log_format == "identify-csv")
        console.print(f"Wrote the identification log {_escape(lp)}.")
    console.print(f"Wrote {_escape(out)}/(report.html, summary.json, figures/, runs/{job.run_id}/).")
    from .sim.result import NOT_FINE

    if info["status"] in NOT_FINE:
        # completed, metrics computed, but not fine (flexjoint.sim.health): say so loudly
        err_console.print(f"[yellow]warning: run {info['status']}:[/] {_escape(info['message'])}")
    elif info["status"] != "ok":
        err_console.print(f"[red]run {info['status']}:[/] {_escape(info['message'])}")
        raise typer.Exit(1)


#: warn when the reference starts farther than this from the robot's initial posture [deg]
START_GAP_DEG = 5.0


def _overrides(cfg, seed, duration, scenario):
    """The configuration with the command-line overrides applied (each validated, exit 2)."""
    import math

    upd = {}
    if duration is not None:
        if not math.isfinite(duration) or duration <= 0:
            _fail(f"--duration: expected a positive number of seconds, got {duration}")
        upd["duration"] = float(duration)
    if scenario is not None:
        from .sim import get_scenario

        if scenario.endswith(".toml"):
            scenario = str(Path(scenario).resolve())  # relative to the working directory, not the config
        try:
            get_scenario(scenario)
        except ValueError as e:
            _fail(f"--scenario: {_escape(e)}")
        upd["scenario"] = scenario
    if seed is not None:
        from .experiments.config import SensorsCfg

        base = cfg.sensors.model_dump() if cfg.sensors is not None else {}
        upd["sensors"] = SensorsCfg(**{**base, "seed": int(seed)})
    return cfg.model_copy(update=upd) if upd else cfg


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
        "5 comma-separated closed-loop poles \\[rad/s] for pole placement, e.g. '-10,-60,-150,-300+80j,-300-80j'; "
        "once for all joints or repeated once per joint. Default: the robot file's gains (miro3: Table II) or, "
        "without any, per joint the first pattern w_r*(-0.05b, -b, -cb, -d(1±0.2j)), w_r = sqrt(K(1/J+1/m)), "
        "of a deterministic search over b, d, c giving positive gains and condition (25) with a 1.25 margin "
        "(flexjoint.control.default_cascaded_gains).")),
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
        _warn_gains(rep)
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
    _warn_gains(rep)


def _warn_gains(rep) -> None:
    """Warnings (stderr) for a violated stability condition (25) or an unstable linearised loop."""
    bad = [j for j in rep["joints"] if not j["condition25_holds"]]
    if bad:
        err_console.print(
            f"[yellow]warning:[/] condition (25) K_q > ¼ K A⁻¹ K_S² (Λ K_P⁻¹ + (K_D + K_S)⁻¹) is violated on "
            f"{len(bad)} of {len(rep['joints'])} joints ("
            + ", ".join(f"{j['name']}: k_q = {j['gains']['k_q']:.3g} ≤ {j['condition25_rhs']:.3g}" for j in bad)
            + "); the paper's stability proof does not cover these gains: raise --kq or choose other poles",
            highlight=False)
    if not rep["stable"]:
        err_console.print("[yellow]warning:[/] the linearised closed loop at q_home is unstable with these gains",
                          highlight=False)


@app.command()
def export(
    run_dir: Path = typer.Argument(..., help="A saved run directory, e.g. results/runs/periodic-cascaded."),
    fmt: str = typer.Option("csv", "--format", "-f", help="csv | mat | parquet"),
    out: Optional[Path] = typer.Option(None, "--out", help="Output file (default: RUN_DIR/<run>.<format>)."),
):
    """Export a saved run's signals (t and one column per signal and joint, joints numbered from 1, SI units)
    to CSV, MATLAB .mat or Parquet."""
    from .export import ExportError, export_run

    try:
        p = export_run(run_dir, fmt, out)
    except ExportError as e:
        _fail(_escape(str(e)))
    console.print(f"Wrote {_escape(p)}", highlight=False)


from .sweep.cli import sweep_command  # noqa: E402 - the `sweep` command lives in its own module

app.command(name="sweep")(sweep_command)
from .identify.cli import excite_app, identify_app  # noqa: E402

app.add_typer(excite_app, name="excite")
app.add_typer(identify_app, name="identify")


def main(argv=None) -> int:
    """Console-script entry point ``flexjoint``."""
    _REPORTED[0] = False
    _FAST_EXIT[0] = False
    try:
        try:
            app(args=argv, standalone_mode=True)
        except (KeyboardInterrupt, ImportError) as e:  # while typer builds the command, or inside an
            if not caused_by_ctrl_c(e):                 # extension's import (outside the handlers)
                raise
            raise SystemExit(130) from None
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
        if code == 130 and not _REPORTED[0]:
            # typer turns a Ctrl-C outside our handlers (argument parsing, start-up) into a silent exit 130
            err_console.print("[yellow]Interrupted[/] (Ctrl-C) before the command had started its work; "
                              "run it again.", highlight=False)
        if argv is not None:
            return code
        if code == 130:
            _exit_interrupted()
        if code == 0 and _FAST_EXIT[0]:
            _exit_done()
        raise
    return 0


#: set by a command whose process may leave without the interpreter's teardown (reproduce)
_FAST_EXIT = [False]


def _exit_done():  # pragma: no cover - the console script only (tests call main(argv))
    """Exit 0 after a completed command, running what exit would run (non-daemon threads joined,
    the process pool's exit hooks, every ``atexit`` handler) but not the teardown of the imported
    modules (numba, LLVM, pinocchio, pyarrow: ~0.5 s at the end of ``reproduce``)."""
    import atexit
    import threading

    try:
        threading._shutdown()  # joins threads, runs concurrent.futures' exit hook (its workers exit)
        atexit._run_exitfuncs()
    finally:
        flush_and_exit(0)


def _exit_interrupted():  # pragma: no cover - exercised by the real-SIGINT test in a subprocess
    """Exit with 130 after a Ctrl-C that was handled (message printed, files consistent).
    CPython may otherwise turn the exit into a kill by SIGINT (status -2) when the interrupt
    first surfaced inside a nested interpreter call; everything is already written and
    flushed, so skip the interpreter's shutdown."""
    flush_and_exit(130)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
