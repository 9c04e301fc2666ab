"""``flexjoint deploy CONFIG.toml --out DIR``: the configuration's controller as a standalone C library."""

from __future__ import annotations

from pathlib import Path

import typer

from .common import console, escape, fail


def deploy(
    config: Path = typer.Argument(..., help="Run configuration (TOML), as for `flexjoint simulate`."),
    out: Path = typer.Option(..., "--out", help="Output directory (libflexjoint_controller.so, header, params, "
                                               "flexjoint-rt, README.md)."),
):
    """Compile the configuration's controller, its measurement processing and its trajectory into a C library.

    DIR gets libflexjoint_controller.so (needs only libc/libm), flexjoint_controller.h, controller.params
    (+ trajectory.f64), the real-time runner flexjoint-rt and a README.md (docs/deploy.md)."""
    from ..deploy import DeployError, deploy as run_deploy
    from ..experiments.config import ConfigError

    if not config.is_file():
        fail(f"{escape(config)}: no such configuration file")
    if out.exists() and not out.is_dir():
        fail(f"--out {escape(out)}: exists and is not a directory")
    console.print(f"Compiling the controller of {escape(config)} (the first build of a controller takes a "
                  "minute; later ones reuse it) ...", highlight=False)
    try:
        d = run_deploy(config, out)
    except (ConfigError, DeployError) as e:
        fail(escape(str(e)))
    console.print(f"Deployed {d.controller} on {d.robot} ({d.n} joints, {d.rate_hz:g} Hz, built-in trajectory "
                  f"{d.trajectory_samples} samples) in {d.build_s:.1f} s: {escape(d.out)}/"
                  f"({d.library.name}, {d.header.name}, {d.params.name}"
                  + (f", {d.runner.name}" if d.runner else "") + ", README.md).", highlight=False)
