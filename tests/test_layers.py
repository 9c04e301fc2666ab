"""The package's import rules that import-linter (``lint-imports``, .ci/run) does not check: no
private name (``_x``) of one subpackage is imported by another."""

import ast
from pathlib import Path

import flexjoint

PKG = Path(flexjoint.__file__).resolve().parent


def _module_name(path: Path) -> str:
    rel = path.relative_to(PKG.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _subpackage(module: str) -> str:
    """``flexjoint.<first part>``: the subpackage (or top-level module) a module belongs to."""
    parts = module.split(".")
    return ".".join(parts[:2])


def _imports(path: Path):
    """(line, module imported from, names) of every ``from ... import`` in ``path``."""
    mod = _module_name(path)
    pkg = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")
                base = base[:len(base) - node.level + 1]
                src = ".".join(base + ([node.module] if node.module else []))
            else:
                src = node.module or ""
            if src == "flexjoint" or src.startswith("flexjoint."):
                yield node.lineno, src, [a.name for a in node.names]


def _private(part: str) -> bool:
    return part.startswith("_") and not part.startswith("__")


def private_imports_across_subpackages():
    """``file:line: name`` of every private name imported from another subpackage."""
    bad = []
    for path in sorted(PKG.rglob("*.py")):
        me = _subpackage(_module_name(path))
        for line, src, names in _imports(path):
            for name in names:
                parts = f"{src}.{name}".split(".")[1:]
                if parts and _private(parts[0]) and (PKG / f"{parts[0]}.py").exists():
                    parts = parts[1:]  # flexjoint's top-level helpers (_cores, _ctrlc, ...) serve every subpackage
                if any(_private(p) for p in parts) and _subpackage(f"{src}.{name}") != me:
                    bad.append(f"{path.relative_to(PKG.parent)}:{line}: {src}.{name}")
    return bad


def test_no_private_name_crosses_a_subpackage():
    assert private_imports_across_subpackages() == []


def test_the_check_finds_a_private_import(tmp_path, monkeypatch):
    """The check above can fail: a module importing another subpackage's private name is found."""
    pkg = tmp_path / "flexjoint"
    (pkg / "a").mkdir(parents=True)
    (pkg / "b").mkdir()
    for f in (pkg / "__init__.py", pkg / "a" / "__init__.py", pkg / "b" / "__init__.py"):
        f.write_text("")
    (pkg / "_cores.py").write_text("")
    (pkg / "a" / "x.py").write_text("from ..b.y import _hidden\nfrom .._cores import usable\nfrom ..b import y\n")
    monkeypatch.setitem(globals(), "PKG", pkg)
    assert private_imports_across_subpackages() == ["flexjoint/a/x.py:1: flexjoint.b.y._hidden"]
