"""``flexjoint deploy CONFIG.toml --out DIR``: the configuration's controller as a standalone C library."""

from __future__ import annotations

from pathlib import Path

import typer

from .common import console, escape, fail, preflight_or_fail


def deploy(
    config: Path = typer.Argument(..., help="Run configuration (TOML), as for `flexjoint simulate`."),
    out: Path = typer.Option(..., "--out", help="Output directory (libflexjoint_controller.so, header, params, "
                                               "flexjoint-rt, README.md)."),
    force: bool = typer.Option(False, "--force/--no-force", help=(
        "Deploy even if the checks before a run fail (the tool's own gains unstable in the configuration's sampled "
        "loop, or the built-in trajectory past the robot's limits); the problems are printed as warnings.")),
):
    """Compile the configuration's controller, its measurement processing and its trajectory into a C library.

    DIR gets libflexjoint_controller.so (needs only libc/libm), flexjoint_controller.h, controller.params
    (+ trajectory.f64), the real-time runner flexjoint-rt and a README.md (docs/deploy.md).
    Refused (exit 2) like `flexjoint simulate` when the tool chose the gains and the configuration's
    sampled loop would be unstable, or when the trajectory passes the robot's limits (see --force)."""
    from ..deploy import DeployError, deploy as run_deploy
    from ..experiments.config import ConfigError

    if not config.is_file():
        fail(f"{config}: no such configuration file")
    if out.exists() and not out.is_dir():
        fail(f"--out {out}: exists and is not a directory")
    _preflight(config, force)
    console.print(f"Compiling the controller of {escape(config)} (the first build of a controller takes a "
                  "minute; later ones reuse it) ...", highlight=False)
    try:
        d = run_deploy(config, out)
    except (ConfigError, DeployError) as e:
        fail(e)
    console.print(f"Deployed {d.controller} on {d.robot} ({d.n} joints, {d.rate_hz:g} Hz, built-in trajectory "
                  f"{d.trajectory_samples} samples) in {d.build_s:.1f} s: {escape(d.out)}/"
                  f"({d.library.name}, {d.header.name}, {d.params.name}"
                  + (f", {d.runner.name}" if d.runner else "") + ", README.md).", highlight=False)


def _preflight(config: Path, force: bool) -> None:
    """The checks `simulate` makes before a run (experiments/preflight.py), on the configuration's run."""
    from ..experiments.config import ConfigError, load_config, resolve_config

    try:
        cfg = load_config(config)
        _, job, _, _ = resolve_config(cfg, str(config), base_dir=config.resolve().parent)
    except ConfigError as e:
        fail(e)
    preflight_or_fail(job, config, force)
