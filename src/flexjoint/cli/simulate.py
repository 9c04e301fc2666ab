"""``flexjoint simulate CONFIG.toml``: one run from a configuration file."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Optional

import typer

from .common import (check_out_dir, console, err_console, escape, exit_interrupted_reported, fail, interrupted_late,
                     preflight_or_fail, rmse_table, warn)


def simulate(
    config: Path = typer.Argument(..., help="Run configuration (TOML); its keys: docs/reference/run-file.md."),
    out: Optional[Path] = typer.Option(None, "--out", help="Output directory (default: runs/<config name>)."),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Show a progress bar."),
    log_format: Optional[str] = typer.Option(None, "--log-format", help=(
        "Also write the measured signals as a log for `flexjoint identify`: 'identify' (RUN/identify.parquet) "
        "or 'identify-csv' (RUN/identify.csv).")),
    seed: Optional[int] = typer.Option(None, "--seed", help="Override sensors.seed (the noise seed)."),
    duration: Optional[float] = typer.Option(None, "--duration", help="Override duration [s] (> 0)."),
    scenario: Optional[str] = typer.Option(None, "--scenario", help="Override scenario (a name: paper, ideal, or a scenario .toml path)."),
    svg: bool = typer.Option(False, "--svg/--no-svg", help="Also write every figure as SVG (default: PNG only)."),
    log_measurements: bool = typer.Option(False, "--log-measurements/--no-log-measurements", help=(
        "Also store theta_meas[i], tau_meas[i] (what the controller received at each control sample) and "
        "u_cmd[i] in signals.parquet; with store_rate_hz = 0 every sample (a replay of the deployed "
        "library, docs/deploy.md).")),
    force: bool = typer.Option(False, "--force/--no-force", help=(
        "Run even if the checks before the run fail (the reference past the robot's limits, or the tool's "
        "own gains unstable in the run's sampled loop); the problems are printed as warnings.")),
    json_out: bool = typer.Option(False, "--json/--no-json", help="Print the run's summary (status, message, metrics) "
                                                                  "as JSON instead of the table."),
):
    """Simulate one run from a TOML configuration; write its signals, figures, summary.json, report.html.

    The signals are streamed to disk at store_rate_hz while the run goes (flat memory); a run
    that would not fit in memory or on disk is refused before it starts (exit 2), and so is a run
    whose reference passes the robot's position, velocity or torque limits, or whose gains the tool
    chose itself and the run's sampled loop (rate, filters, delay) would not keep stable (see
    --force)."""
    from ..experiments.config import ConfigError, load_config, resolve_config
    from ..experiments.runner import Interrupted, ResourceError, check_resources, run_jobs, start_offset
    from ..report.build import build_report

    t0 = time.perf_counter()
    check_out_dir(out or Path("runs") / config.stem)  # before any work
    try:
        cfg = load_config(config)
    except ConfigError as e:
        fail(e)
    cfg = _overrides(cfg, seed, duration, scenario)
    try:
        exp, job, mapping, model = resolve_config(cfg, str(config), base_dir=config.resolve().parent)
    except ConfigError as e:
        fail(e)
    out = out or Path("runs") / config.stem
    if log_format not in (None, "identify", "identify-csv"):
        fail(f"--log-format: expected 'identify' or 'identify-csv', got {log_format!r}")
    if log_format:
        from dataclasses import replace as _replace

        job = _replace(job, keep=("theta_m", "tau_m", "dtheta_m", "dtau_m"))
    if log_measurements:
        from dataclasses import replace as _replace

        from ..experiments.runner import MEASUREMENT_SIGNALS

        job = _replace(job, keep=tuple(job.keep) + MEASUREMENT_SIGNALS + ("u_cmd",))
    try:
        check_resources([job], out / "runs")
    except ResourceError as e:
        fail(f"{config}: duration / store_rate_hz: {e}")
    from ..experiments.config import stacking_warning

    stacked = stacking_warning(model, job.key.scenario, cfg.plant_robot)
    if stacked:
        warn(stacked)
    pf = preflight_or_fail(job, config, force)
    if json_out:
        progress = False
    gap, j = start_offset(job)
    if gap > START_GAP_DEG:
        warn(f"the reference starts {gap:.3g}° away from the robot's initial posture at joint {j + 1} (q_d(0) vs "
             "q_home): expect a large, saturated initial transient; start the trajectory at q_home (or ramp into it)")
    try:
        infos = run_jobs([job], out / "runs", workers=1, show_progress=progress, console=console, fresh=True)
    except Interrupted as e:
        kept = f" The samples up to the interrupt are saved in {escape(out / 'runs' / job.run_id)} (status " \
               f"interrupted); view them with: flexjoint report {escape(out)}." if e.partial else ""
        err_console.print(f"[yellow]Interrupted.[/]{kept} Run again with: flexjoint simulate {escape(config)}"
                          + (f" --out {escape(out)}" if out != Path("runs") / config.stem else ""), highlight=False,
                          soft_wrap=True)
        raise exit_interrupted_reported()
    try:
        summary = build_report(out, [exp], mapping, job.key.scenario, wall_time_s=time.perf_counter() - t0,
                               t_start=t0, title=f"flexjoint simulate — {exp.title}", findings=False, robot=exp.robot,
                               svg=svg)
    except KeyboardInterrupt:
        interrupted_late("building the report", f"flexjoint report {out}")
    info = infos[0]
    if json_out:
        import json

        c = next(iter(summary["experiments"]["run"]["controllers"].values()), {})
        typer.echo(json.dumps({**c, "status": info["status"], "message": info["message"], "run_id": job.run_id,
                               "out": str(out), "robot": model.name, "scenario": str(job.key.scenario),
                               "checks": {"gains": None if pf.gains is None else {
                                   "stable": pf.gains.stable, "rho": pf.gains.rho, "source": pf.gains.gains_source},
                                   "limits": [v.message() for v in pf.limits]}}, indent=1))
    else:
        t = rmse_table(summary, "run")
        if t is not None:
            console.print(t)
    if log_format and info["status"] == "ok":
        from ..identify.logs import write_run_log

        lp = write_run_log(out / "runs" / job.run_id, model.K, out, csv=log_format == "identify-csv")
        if not json_out:
            console.print(f"Wrote the identification log {escape(lp)}.")
    if not json_out:
        console.print(f"Wrote {escape(out)}/(report.html, summary.json, figures/, runs/{job.run_id}/).")
    from ..sim.result import NOT_FINE

    if info["status"] in NOT_FINE:
        # completed, metrics computed, but not fine (flexjoint.sim.health): say so loudly
        err_console.print(f"[yellow]warning: run {info['status']}:[/] {escape(info['message'])}")
    elif info["status"] != "ok":
        err_console.print(f"[red]run {info['status']}:[/] {escape(info['message'])}")
        raise typer.Exit(1)


#: warn when the reference starts farther than this from the robot's initial posture [deg]
START_GAP_DEG = 5.0


def _overrides(cfg, seed, duration, scenario):
    """The configuration with the command-line overrides applied (each validated, exit 2)."""
    import math

    upd = {}
    if duration is not None:
        if not math.isfinite(duration) or duration <= 0:
            fail(f"--duration: expected a positive number of seconds, got {duration}")
        upd["duration"] = float(duration)
    if scenario is not None:
        from ..sim import get_scenario

        if scenario.endswith(".toml"):
            scenario = str(Path(scenario).resolve())  # relative to the working directory, not the config
        try:
            get_scenario(scenario)
        except ValueError as e:
            fail(f"--scenario: {e}")
        upd["scenario"] = scenario
    if seed is not None:
        from ..experiments.config import SensorsCfg

        base = cfg.sensors.model_dump() if cfg.sensors is not None else {}
        upd["sensors"] = SensorsCfg(**{**base, "seed": int(seed)})
    return cfg.model_copy(update=upd) if upd else cfg
