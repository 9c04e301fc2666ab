r"""One formatter for the pydantic ``ValidationError`` of every validated TOML input (run
configurations, scenarios, sweeps): one line per distinct field,
``source: field: what is wrong and what is expected``.

Rules, in order, for the errors pydantic reports at one field path (union-branch tags such as
``list[...]``, ``constrained-float`` or ``float`` are dropped from the path):

- a field whose only errors are type errors of union branches that do not apply, and under which
  a deeper error exists, is skipped (the deeper error is the real problem);
- a field with only type errors reads ``expected a number or a list of numbers (one per joint),
  got 'long'``;
- otherwise the first non-type error: unknown key (lists the valid keys of that table), missing
  key, ``must be > 0, got -5``, wrong length / ``must not be empty``, or pydantic's own message
  with the value given.
"""

from __future__ import annotations

from typing import Any, Callable, Iterable

from pydantic import ValidationError

__all__ = ["format_validation_errors", "clean_loc", "loc_str"]

#: Error types that only say "this union branch has another type".
TYPE_ERRORS = frozenset({
    "list_type", "float_type", "float_parsing", "int_type", "int_parsing", "int_from_float", "bool_type",
    "bool_parsing", "string_type", "dict_type", "model_type",
})

_EXPECTED = {"list": "a list of numbers (one per joint)", "float": "a number", "int": "an integer",
             "bool": "true/false", "string": "a string", "dict": "a table", "model": "a table"}


def clean_loc(loc: Iterable[Any]) -> tuple:
    """``loc`` without pydantic's union-branch tags (``list[...]``, ``constrained-float``, ``float``)."""
    return tuple(p for p in loc if isinstance(p, int) or not (
        "[" in p or p.startswith(("constrained", "function")) or p in ("float", "int", "bool", "str")))


def _bound(v) -> str:
    """A bound as written in the schema (``0``, not the ``0.0`` strict validation reports)."""
    return f"{v:g}" if isinstance(v, float) else str(v)


def loc_str(loc: Iterable[Any]) -> str:
    """``a.b[2].c`` for a cleaned ``loc``; a key that contains a dot is quoted (``vary."x.y"``).

    List entries are numbered from 1, as joints are everywhere in flexjoint: ``k_P[2]`` is the
    second value of ``k_P`` (joint 2), ``joints[1]`` the first ``[[joints]]`` table.

    Parameters
    ----------
    loc : iterable
        A cleaned pydantic error location (keys and 0-based list indices).

    Returns
    -------
    str
    """
    s = ""
    for p in loc:
        if isinstance(p, int):
            s += f"[{p + 1}]"
        else:
            p = str(p)
            s += ("." if s else "") + (f'"{p}"' if "." in p else p)
    return s


def format_validation_errors(
    source: str,
    err: ValidationError,
    *,
    prefix: str = "",
    valid_keys: Callable[[tuple], Iterable[str] | None] | None = None,
) -> str:
    """Format ``err`` as one ``source: field: message`` line per distinct field.

    Parameters
    ----------
    source : str
        File name (or other origin) that starts every line.
    err : pydantic.ValidationError
    prefix : str, optional
        Prepended to every field path (e.g. ``"scenario."`` for an inline table).
    valid_keys : callable, optional
        ``valid_keys(loc)`` returns the keys accepted in the table that holds the last key of the
        cleaned ``loc`` (for "unknown key" errors), or ``None`` if unknown.

    Returns
    -------
    str
        The lines, joined by newlines.
    """
    groups: dict[tuple, list] = {}
    for e in err.errors():
        groups.setdefault(clean_loc(e["loc"]), []).append(e)
    lines = []
    for loc, es in groups.items():
        deeper = any(o != loc and o[:len(loc)] == loc for o in groups)
        real = [e for e in es if e["type"] not in TYPE_ERRORS]
        if not real and deeper:
            continue  # e.g. the 'number' branch of a list whose element is wrong
        path = loc_str(loc)
        where = prefix + path if path else (prefix.rstrip(".") or "(top level)")
        head = f"{source}: {where}:"
        if not real:
            kinds = sorted({e["type"].split("_")[0] for e in es})
            exp = " or ".join(_EXPECTED.get(k, k) for k in kinds)
            lines.append(f"{head} expected {exp}, got {es[0].get('input')!r}")
            continue
        e = real[0]
        t = e["type"]
        if t == "extra_forbidden":
            keys = valid_keys(loc) if valid_keys is not None else None
            valid = ", ".join(keys) if keys is not None else "see the documentation"
            lines.append(f"{head} unknown key; valid keys here: {valid}")
        elif t == "missing":
            lines.append(f"{head} required key is missing")
        elif t == "greater_than":
            lines.append(f"{head} must be > {_bound(e['ctx']['gt'])}, got {e.get('input')!r}")
        elif t == "greater_than_equal":
            lines.append(f"{head} must be >= {_bound(e['ctx']['ge'])}, got {e.get('input')!r}")
        elif t == "too_short" and e.get("ctx", {}).get("actual_length") == 0:
            lines.append(f"{head} must not be empty")
        elif t in ("too_short", "too_long"):
            lines.append(f"{head} wrong length: {e['msg'].lower()}")
        else:
            lines.append(f"{head} {e['msg']} (got {e.get('input')!r})")
    return "\n".join(lines)
