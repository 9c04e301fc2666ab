"""README, docs/ and docstrings describe the software as it is: no issue numbers, no session dates,
no change history ("was 9.1", "no longer", "the former default"). History belongs in CHANGELOG.md
and the commit messages.

The patterns are deliberately narrow (phrases that only occur when text tells what changed), so
that ordinary prose ("now run it", "before the kernel", "update (") is not flagged; each pattern is
shown to catch its example and to pass its near miss below.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

_MONTHS = r"(?:Jan|Feb|Mar|Apr|May|Jun|Jul|Aug|Sep|Oct|Nov|Dec)[a-z]*\.?"

#: (pattern, what it means, an example it must flag, a near miss it must not flag)
BANNED = [
    (r"\bissues?\s*#?\d+\b", "an issue number", "see issue 7 part B", "issues with a log"),
    (r"(?<![\w&#/\[`])#\d+\b", "an issue number", "fixed in #12", "colour '#1f77b4', &#8212;"),
    (rf"\b\d{{1,2}}\s+{_MONTHS}\s+20\d\d\b", "a session date", "measured 15 Dec 2026", "Table 15 of the paper"),
    (r"\b20\d\d-\d\d-\d\d\b", "a session date", "on 2026-12-17", "2026 samples"),
    (r"\bwave[- ]?\d\b", "history (development waves)", "measured in wave 1", "a wave of 1 Hz"),
    (r"\(was\b|\bwas \d", "history (an old value)", "5.6 µs (was 9.1)", "it was measured on"),
    (r"\bno longer\b(?! than)", "history", "it no longer uses", "no longer than 3 s"),
    (r"\bformer(?:ly)?\b", "history", "the former default", "the form of"),
    (r"\bpreviously\b", "history", "previously this was", "the previous sample"),
    (r"\b(?:is|are|does|do|has|have) now\b|\bnow (?:is|are|does|has|have|uses|gives|learns|computes|runs|takes|tells)\b",
     "history (what changed)", "C3 now learns the payload", "now run it"),
    (r"\bas before\b|\bbefore the kernels\b|\bbefore (?:this|that|the) (?:change|commit|fix|refactor|split|move|rewrite)\b",
     "history", "0.77 s before the kernels dropped", "the predictor runs before the kernel"),
    (r"\b(?:today|yesterday|this session|the same day)\b", "a session date", "measured today", "the same data"),
    (r"\b(?:old|previous|new|former) default\b", "history (a changed default)", "panda's new default", "the default"),
    (r"Update \(", "history (a journal entry)", "*Update (panda wrist)*", "the next progress update (x)"),
    (r"\bolder versions?\b", "history", "files of older versions still load", "the version"),
]
_RX = [(re.compile(p, re.I if not p.startswith("Update") else 0), what) for p, what, _, _ in BANNED]


def _violations(text: str) -> list[tuple[int, str, str]]:
    out = []
    for i, line in enumerate(text.splitlines(), 1):
        for rx, what in _RX:
            m = rx.search(line)
            if m:
                out.append((i, what, m.group(0)))
    return out


def _docstrings(path: Path):
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            doc = ast.get_docstring(node, clean=False)
            if doc:
                yield getattr(node, "lineno", 1), doc


@pytest.mark.parametrize("pattern, what, bad, good", BANNED, ids=[b[2] for b in BANNED])
def test_each_pattern_flags_its_example_only(pattern, what, bad, good):
    assert _violations(bad), f"{what}: {pattern!r} misses {bad!r}"
    assert not _violations(good), f"{what}: {pattern!r} flags the ordinary {good!r}"


def test_readme_and_docs_have_no_history():
    files = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
    found = [f"{f.relative_to(ROOT)}:{i}: {what}: {hit!r}"
             for f in files for i, what, hit in _violations(f.read_text(encoding="utf-8"))]
    assert not found, "history belongs in CHANGELOG.md:\n" + "\n".join(found)


def test_docstrings_have_no_history():
    found = []
    for f in sorted((ROOT / "src" / "flexjoint").rglob("*.py")):
        for lineno, doc in _docstrings(f):
            for i, what, hit in _violations(doc):
                found.append(f"{f.relative_to(ROOT)}:{lineno + i - 1}: {what}: {hit!r}")
    assert not found, "history belongs in CHANGELOG.md:\n" + "\n".join(found)
