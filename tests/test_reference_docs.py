"""docs/reference/*.md are generated from the schemas: every key documented, no page stale."""

from __future__ import annotations

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _gen():
    spec = importlib.util.spec_from_file_location("gen_reference", ROOT / "docs" / "reference" / "generate.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_every_schema_key_is_documented():
    g = _gen()
    assert g.undocumented() == []
    # the check can fail: a key dropped from the descriptions is reported by name
    g.DESCRIPTIONS["robot"].pop("robot.locked_joints")
    assert g.undocumented() == ["robot: robot.locked_joints (in the schema, not documented)"]


def test_reference_pages_are_fresh_and_name_every_key():
    g = _gen()
    assert g.main(["--check"]) == 0, "run: python docs/reference/generate.py"
    for page, (fname, *_rest) in g.PAGES.items():
        text = (ROOT / "docs" / "reference" / fname).read_text()
        for key in g.DESCRIPTIONS[page]:
            assert f"| `{key}` |" in text
    traj = (ROOT / "docs" / "reference" / "trajectories.md").read_text()
    from flexjoint.trajectory import TRAJECTORIES, trajectory_parameters

    for name in TRAJECTORIES:
        for p in trajectory_parameters(name):
            assert f"| `{p}` |" in traj.split(f"## `{name}`")[1].split("## ")[0]


def test_controller_options_page_lists_every_option():
    from flexjoint.control import controller_class, controller_names

    text = (ROOT / "docs" / "reference" / "controller-options.md").read_text()
    for name in controller_names():
        section = text.split(f"## `{name}`")[1].split("\n## ")[0]
        for o in controller_class(name).options_class.names():
            assert f"| `{o}` |" in section, (name, o)
