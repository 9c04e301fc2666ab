"""``flexjoint robots``: the shipped robots."""

from __future__ import annotations

import json

import typer
from rich.table import Table

from .common import console


def robots(json_out: bool = typer.Option(False, "--json", help="Machine-readable output.")):
    """List the shipped robots."""
    from .. import load_robot, shipped_robots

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
