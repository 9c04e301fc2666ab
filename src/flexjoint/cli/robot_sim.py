"""``flexjoint robot-sim CONFIG.toml --port P``: the configuration's plant and sensors as a real-time UDP robot."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from .common import console, err_console, escape, fail


def robot_sim(
    config: Path = typer.Argument(..., help="Run configuration (TOML): robot, scenario, trajectory, rate."),
    port: int = typer.Option(..., "--port", help="UDP port on 127.0.0.1."),
    duration: Optional[float] = typer.Option(None, "--duration", help="Run length \\[s] from the controller's "
                                                                     "first packet (default: the config's)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Write the run (runs/<id>/, summary.json, report.html)."),
    wait: float = typer.Option(60.0, "--wait", help="Wait this long for the controller's first packet \\[s] (>= 30)."),
    spin_us: float = typer.Option(0.0, "--spin-us", help="Spin (busy-wait) this long before each period's deadline "
                                                       "\\[µs]: less wake-up jitter, more CPU."),
):
    """Run the robot of CONFIG in real time on udp://127.0.0.1:PORT (flexjoint's robot protocol, docs/deploy.md).

    Exit 0 after a full run; 1 if the controller stopped talking (the robot held, then braked) or the
    plant diverged; 2 bad input; 3 no controller within --wait."""
    import math

    from ..deploy.robot_sim import run_robot_sim
    from ..experiments.config import ConfigError

    if not config.is_file():
        fail(f"{config}: no such configuration file")
    if not 0 < port < 65536:
        fail(f"--port: expected 1..65535, got {port}")
    if duration is not None and (not math.isfinite(duration) or duration <= 0):
        fail(f"--duration: expected a positive number of seconds, got {duration}")
    if not math.isfinite(wait) or wait < 30:
        fail(f"--wait: expected at least 30 seconds, got {wait}")
    try:
        info = run_robot_sim(config, port, duration=duration, out=out, wait_s=wait, spin_us=spin_us,
                             log=lambda s: console.print(escape(s), highlight=False))
    except ConfigError as e:
        fail(e)
    except TimeoutError as e:  # (an OSError: first)
        err_console.print(escape(str(e)), highlight=False)
        raise typer.Exit(3)
    except OSError as e:
        fail(f"--port {port}: {e}")
    console.print(f"robot-sim: {info['status']}, {info['samples']} samples, {info['commands']} commands, "
                  f"{info['malformed']} malformed, {info['duplicate']} duplicate, {info['reordered']} reordered"
                  + (f"; {escape(info['message'])}" if info["message"] else ""), highlight=False)
    if out is not None:
        why = write_report(config, out)
        if why:
            err_console.print(f"robot-sim: the run is in {escape(info['run_dir'])}; no report: {escape(why)}",
                              highlight=False)
        else:
            console.print(f"Wrote {escape(out)}/(runs/, summary.json, report.html).", highlight=False)
    if info["status"] != "ok":
        raise typer.Exit(1)


def write_report(config: Path, out: Path) -> str:
    """Build the report (summary.json, report.html) of a robot-sim run saved in ``out``; "" or why not.

    Parameters
    ----------
    config : Path
        The run configuration robot-sim ran.
    out : Path
        The directory holding its ``runs/<id>/``.
    """
    import time

    from ..experiments.config import load_config, resolve_config
    from ..report.build import build_report

    t0 = time.perf_counter()
    try:
        exp, job, mapping, _model = resolve_config(load_config(config), str(config), base_dir=config.resolve().parent)
        build_report(out, [exp], mapping, job.key.scenario, wall_time_s=0.0, t_start=t0,
                     title=f"flexjoint robot-sim — {exp.title}", findings=False, robot=exp.robot)
    except Exception as e:  # noqa: BLE001 - the run directory is written; say why the report is not
        return f"{type(e).__name__}: {e}"
    return ""
