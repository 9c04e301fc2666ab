"""``flexjoint export RUN_DIR``: a saved run's signals as CSV, MATLAB .mat or Parquet."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from .common import console, escape, fail


def export(
    run_dir: Path = typer.Argument(..., help="A saved run directory, e.g. results/runs/periodic-cascaded."),
    fmt: str = typer.Option("csv", "--format", "-f", help="csv | mat | parquet"),
    out: Optional[Path] = typer.Option(None, "--out", help="Output file (default: RUN_DIR/<run>.<format>)."),
):
    """Export a saved run's signals (t and one column per signal and joint, joints numbered from 1, SI units)
    to CSV, MATLAB .mat or Parquet."""
    from ..sim.export import ExportError, export_run

    try:
        p = export_run(run_dir, fmt, out)
    except ExportError as e:
        fail(escape(str(e)))
    console.print(f"Wrote {escape(p)}", highlight=False)
