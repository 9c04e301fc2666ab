"""Every command's --help, rendered as a user sees it: units and brackets survive, flags read
--x/--no-x, file formats point to the documentation pages."""

from __future__ import annotations

import re

import pytest
import typer
from typer.testing import CliRunner

from flexjoint.cli import app


def _commands():
    """``(argv path, click command)`` of every command and sub-command."""
    root = typer.main.get_command(app)
    out = []

    def walk(cmd, path):
        out.append((path, cmd))
        if getattr(cmd, "commands", None):  # a group (typer's own click: duck typing)
            for name, sub in sorted(cmd.commands.items()):
                walk(sub, path + [name])

    walk(root, [])
    return out


COMMANDS = _commands()


def _help(path):
    r = CliRunner().invoke(app, path + ["--help"], env={"COLUMNS": "220", "TERM": "dumb"}, terminal_width=220)
    assert r.exit_code == 0, r.output
    return r.output


def _source_help(cmd):
    """The help strings as written: the command's and each parameter's."""
    texts = [cmd.help or ""]
    texts += [getattr(p, "help", None) or "" for p in cmd.params]
    return [t.replace("\\[", "[") for t in texts]


def test_every_command_is_covered():
    names = {" ".join(p) for p, _ in COMMANDS}
    for must in ("reproduce", "simulate", "report", "sweep", "export", "robots", "gains", "excite friction",
                 "excite rigid", "identify friction", "identify rigid"):
        assert must in names


@pytest.mark.parametrize("path,cmd", COMMANDS, ids=[" ".join(p) or "flexjoint" for p, _ in COMMANDS])
def test_help_renders_what_the_source_says(path, cmd):
    out = _help(path)
    flat = re.sub(r"\s+", " ", out)
    # every bracketed unit or extra of the source is shown ([s], [samples], [ms], [dask], ...)
    for text in _source_help(cmd):
        for tok in re.findall(r"\[[^\[\]\s]+\]", text):
            assert tok in flat, f"{' '.join(path)}: {tok!r} of {text!r} is not in the rendered help"
    assert "[]" not in flat, "an empty bracket: markup swallowed something"
    assert not re.search(r"\w \.(\s|$)", flat), "a space before a full stop: a unit swallowed"
    assert "<bool>" not in flat
    assert not re.search(r"see (the )?README|the README\b", flat), "help points to the README; formats are in docs/"


@pytest.mark.parametrize("path,cmd", COMMANDS, ids=[" ".join(p) or "flexjoint" for p, _ in COMMANDS])
def test_boolean_options_are_on_off_pairs(path, cmd):
    """Every boolean option has its negation (--x/--no-x), except --help, --version and --kernels."""
    for p in cmd.params:
        if getattr(p, "param_type_name", "") == "option" and p.is_flag and p.is_bool_flag and not p.is_eager:
            assert p.secondary_opts, f"{' '.join(path)} {p.opts[0]}: expected --x/--no-x"
