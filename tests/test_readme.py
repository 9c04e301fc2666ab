"""The README is what a user reads first: its commands, its library example and its links work."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")


def _code_blocks(text: str, lang: str) -> list[str]:
    return re.findall(rf"^```{lang}\n(.*?)^```", text, flags=re.S | re.M)


def test_title_then_the_two_commands():
    lines = README.splitlines()
    assert lines[0] == "# flexjoint"
    first = _code_blocks(README, "sh")[0].splitlines()
    assert README.index("```sh") < README.index("\n## "), "the two commands come before any section"
    assert len(first) == 2
    assert "pip install ." in first[0] and first[0].endswith("flexjoint reproduce --out results")
    assert first[1].endswith("pip install '.[test]' && pytest -q")


def test_ci_runs_the_readme_test_command():
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    command = _code_blocks(README, "sh")[0].splitlines()[1].split("&& pip install ")[1]
    install, test = command.split(" && ")
    assert install.startswith("'.[test") and test == "pytest -q"
    assert re.search(r"^pip install .*'\.\[test[],]", ci, flags=re.M), "CI installs the test extra"
    assert re.search(r"^pytest -q$", ci, flags=re.M), "CI runs the README's test command"


def test_readme_is_short():
    assert len(README.splitlines()) <= 150


def test_relative_links_exist():
    links = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", README)
    local = [link for link in links if "://" not in link]
    assert local, "the README links its docs"
    missing = [link for link in local if not (ROOT / link).exists()]
    assert not missing, f"README links to missing files: {missing}"


def test_library_example_runs():
    (block,) = [b for b in _code_blocks(README, "python") if "simulate(" in b]
    namespace: dict = {}
    exec(compile(block, "README.md", "exec"), namespace)
    res = namespace["res"]
    assert res.status == "ok", res.message
    rmse = res.rmse("e_theta", 5, 10)
    assert rmse.shape == (namespace["model"].n,)
    assert np.all(np.isfinite(rmse)) and np.all(rmse < np.deg2rad(0.1))


def test_docs_home_shows_the_same_example():
    index = (ROOT / "docs" / "index.md").read_text(encoding="utf-8")
    readme_example = [b for b in _code_blocks(README, "python") if "simulate(" in b]
    assert [b for b in _code_blocks(index, "python") if "simulate(" in b] == readme_example
