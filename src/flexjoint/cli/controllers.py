"""``flexjoint controllers``: the controllers and their options (from the typed option dataclasses)."""

from __future__ import annotations

import json
import math
from typing import Optional

import typer
from rich.table import Table

from .common import console, escape, fail


def _default_text(v) -> str:
    if isinstance(v, float) and math.isinf(v):
        return "inf"
    return "—" if v is None else str(v)


def controllers(
    name: Optional[str] = typer.Argument(None, help="A controller (pid, cascaded, adaptive); default: all."),
    json_out: bool = typer.Option(False, "--json/--no-json", help="Machine-readable output (the options' schema)."),
):
    """List the controllers and their options: name, type, default, unit, bounds and what each does.

    These are the keys of a run configuration's ``[controller.options]`` and of ``make_controller``."""
    from ..control import controller_class, controller_names

    names = controller_names()
    if name is not None:
        if name not in names:
            fail(f"unknown controller {name!r}; expected one of {', '.join(names)}")
        names = [name]
    out = {}
    for nm in names:
        out[nm] = controller_class(nm).options_class.schema()
    if json_out:
        clean = {nm: {o: {k: ("inf" if isinstance(v, float) and math.isinf(v) else v) for k, v in e.items()}
                      for o, e in schema.items()} for nm, schema in out.items()}
        print(json.dumps({"controllers": clean}, indent=2, default=str))
        return
    for nm, schema in out.items():
        tab = Table(title=f"{nm} options")
        for c in ("option", "type", "default", "unit", "range", "what it does"):
            tab.add_column(c)
        for o, e in schema.items():
            rng = ""
            if "choices" in e:
                rng = " | ".join(map(str, e["choices"]))
            elif "lo" in e or "hi" in e:
                lo = e.get("lo")
                rng = (f"{'(' if e.get('lo_open') else '['}{'' if lo is None else f'{lo:g}'}, "
                       f"{'' if e.get('hi') is None else format(e['hi'], 'g')}{']' if e.get('hi') is not None else ')'}")
            tab.add_row(o, e["type"], _default_text(e["default"]), e["unit"], rng, escape(e["doc"]))
        console.print(tab)
