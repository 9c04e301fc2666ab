"""Every public function documents its parameters in a numpydoc ``Parameters`` section.

Public: a function or class in a module's ``__all__`` (or, without ``__all__``, not
underscore-prefixed), in a public module (no underscore-prefixed part in its dotted path), and the
public methods of such classes. A constructor's parameters may be documented in the class
docstring (numpydoc's convention) or in ``__init__``'s. A command-line parameter declared as
``typer.Option(..., help=...)`` / ``typer.Argument(..., help=...)`` is documented by its help
text (``flexjoint COMMAND --help`` shows it). ``self``, ``cls`` and underscore-prefixed
parameters are exempt.

The check reads the source (``ast``), so it sees numba kernels as written, and is shown to fail
on an undocumented function below.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"

_RULE = re.compile(r"\s*-{3,}\s*$")


def documented_parameters(doc: str | None) -> set[str] | None:
    """Names listed in the ``Parameters`` / ``Other Parameters`` sections of a numpydoc docstring.

    Parameters
    ----------
    doc : str or None
        The docstring (as ``ast.get_docstring`` returns it).

    Returns
    -------
    set of str or None
        The names (``*args`` as ``args``), or None without a docstring.
    """
    if not doc:
        return None
    lines = doc.expandtabs().splitlines()
    names: set[str] = set()
    i = 0
    while i < len(lines) - 1:
        if lines[i].strip() in ("Parameters", "Other Parameters") and _RULE.match(lines[i + 1]):
            base = len(lines[i]) - len(lines[i].lstrip())
            j = i + 2
            while j < len(lines):
                line, text = lines[j], lines[j].strip()
                indent = len(line) - len(line.lstrip())
                if text and indent <= base and j + 1 < len(lines) and _RULE.match(lines[j + 1]):
                    break  # the next section
                if text and indent == base:
                    head = text.split(" : ")[0] if " : " in text else text.rstrip(":")
                    names.update(n.strip().lstrip("*") for n in head.split(","))
                j += 1
            i = j
        else:
            i += 1
    return names


def _is_typer_help(default: ast.expr | None) -> bool:
    return (isinstance(default, ast.Call) and isinstance(default.func, ast.Attribute)
            and default.func.attr in ("Option", "Argument")
            and any(k.arg == "help" for k in default.keywords))


def _parameters(fn: ast.FunctionDef) -> list[str]:
    a = fn.args
    positional = a.posonlyargs + a.args
    defaults = [None] * (len(positional) - len(a.defaults)) + list(a.defaults)
    pairs = list(zip(positional, defaults)) + list(zip(a.kwonlyargs, a.kw_defaults))
    names = [arg.arg for arg, default in pairs if not _is_typer_help(default)]
    names += [x.arg for x in (a.vararg, a.kwarg) if x is not None]
    return [n for n in names if n not in ("self", "cls") and not n.startswith("_")]


def _public_module(path: Path) -> bool:
    parts = path.relative_to(SRC).with_suffix("").parts
    return all(p == "__init__" or not p.startswith("_") for p in parts)


def _all_names(tree: ast.Module) -> set[str] | None:
    for node in tree.body:
        if isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            if any(isinstance(t, ast.Name) and t.id == "__all__" for t in targets):
                try:
                    return set(ast.literal_eval(node.value))
                except ValueError:
                    return None
    return None


def undocumented(source: str) -> list[tuple[str, int, list[str]]]:
    """The public functions of one module whose docstrings miss parameters.

    Parameters
    ----------
    source : str
        The module's source code.

    Returns
    -------
    list of (qualname, line, missing parameter names)
    """
    tree = ast.parse(source)
    exported = _all_names(tree)

    def public(name: str) -> bool:
        return name in exported if exported is not None else not name.startswith("_")

    out = []

    def check(fn, qualname, extra_doc=None):
        params = _parameters(fn)
        if not params:
            return
        have = documented_parameters(ast.get_docstring(fn)) or set()
        have |= documented_parameters(extra_doc) or set()
        missing = [p for p in params if p not in have]
        if missing:
            out.append((qualname, fn.lineno, missing))

    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and public(node.name):
            check(node, node.name)
        elif isinstance(node, ast.ClassDef) and public(node.name):
            for m in node.body:
                if not isinstance(m, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    continue
                if m.name == "__init__":
                    check(m, f"{node.name}.__init__", ast.get_docstring(node))
                elif not m.name.startswith("_"):
                    check(m, f"{node.name}.{m.name}")
    return out


def _survey():
    found, total = [], 0
    for path in sorted((SRC / "flexjoint").rglob("*.py")):
        if not _public_module(path):
            continue
        text = path.read_text(encoding="utf-8")
        tree = ast.parse(text)
        total += sum(1 for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)))
        found += [(path.relative_to(ROOT), *v) for v in undocumented(text)]
    return found, total


def test_the_check_fails_on_an_undocumented_function():
    src = '''
__all__ = ["f", "C"]
def f(a, b, *args, c=1, _private=2, **kw):
    """Do.

    Parameters
    ----------
    a, b : float
        Inputs.
    *args
        More.
    """
def _hidden(x):
    pass
class C:
    """A class.

    Parameters
    ----------
    x : int
        The x.
    """
    def __init__(self, x, y):
        pass
    def method(self, z):
        """No parameters section."""
    def _private(self, w):
        pass
'''
    assert undocumented(src) == [("f", 3, ["c", "kw"]), ("C.__init__", 23, ["y"]), ("C.method", 25, ["z"])]


def test_typer_help_counts_as_documentation():
    src = '''
def command(path: str = typer.Argument(..., help="The file."), n: int = typer.Option(1, "--n"),
            m: int = typer.Option(2, "--m", help="How many.")):
    """A command."""
'''
    assert undocumented(src) == [("command", 2, ["n"])]


def test_every_public_function_documents_its_parameters():
    found, _ = _survey()
    lines = [f"{path}:{line}: {qualname}: {', '.join(missing)}" for path, qualname, line, missing in found]
    assert not lines, (f"{len(lines)} public functions do not document every parameter "
                       "(numpydoc 'Parameters' section):\n" + "\n".join(lines))
