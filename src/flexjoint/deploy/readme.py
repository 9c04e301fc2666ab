"""``DIR/README.md`` of a deployment."""
from __future__ import annotations

from pathlib import Path


def write_readme(out, *, ctrl, model, name) -> Path:
    p = Path(out) / "README.md"
    p.write_text(f"# {name} on {model.name}\n")
    return p
