"""Is a report up to date? File stamps of what it was built from and of what it wrote.

Light (standard library only): ``flexjoint reproduce`` asks it before it imports the simulator or
starts a worker, so that a reproduction with nothing to redo returns at once. The stamp lives in
``summary.json`` (``report_stamp``): the code (a hash of the package's source files: name,
modification time, size), the options (scenario, SVG, title, findings), the run mapping, the
stamps (modification time, size) of every run's ``meta.json`` and ``signals.parquet``, and of
every file the report wrote.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

__all__ = ["file_stamp", "code_stamp", "report_stamp", "report_up_to_date"]

#: the title :func:`flexjoint.report.build.build_report` gives a reproduction
REPRODUCTION_TITLE = "flexjoint — reproduction of the paper's Sec. V"


def file_stamp(p):
    """``[modification time ns, size]`` of a file, or None if it is not there.

    Parameters
    ----------
    p : pathlib.Path

    Returns
    -------
    list or None
    """
    try:
        st = Path(p).stat()
        return [st.st_mtime_ns, st.st_size]
    except OSError:
        return None


def code_stamp() -> str:
    """A hash of the package's source files (name, modification time, size): a report built by
    other code (another version, or an edited checkout) is not up to date.

    Returns
    -------
    str
    """
    root = Path(__file__).resolve().parent
    h = hashlib.sha1()
    for f in sorted(root.rglob("*.py")):
        h.update(f"{f.relative_to(root)}:{file_stamp(f)}".encode())
    return h.hexdigest()


def report_stamp(out, runs_dir, mapping, scenario, *, svg: bool, title: str, findings: bool, files=()) -> dict:
    """The stamp of a report (see the module docstring).

    Parameters
    ----------
    out : pathlib.Path
        The output directory.
    runs_dir : pathlib.Path
        Where the runs are.
    mapping : dict
        ``{exp id: {run key: run_id}}``.
    scenario : str
    svg : bool
    title : str
    findings : bool
    files : iterable of str
        The files the report wrote besides ``report.html`` (relative to ``out``).

    Returns
    -------
    dict
        JSON-able.
    """
    out, runs_dir = Path(out), Path(runs_dir)
    mapping = json.loads(json.dumps(mapping))
    ids = [rid for m in mapping.values() for rid in m.values()]
    return {"code": code_stamp(), "svg": bool(svg), "title": title, "findings": bool(findings),
            "scenario": str(scenario), "mapping": mapping,
            "runs": {rid: [file_stamp(runs_dir / rid / "meta.json"), file_stamp(runs_dir / rid / "signals.parquet")]
                     for rid in dict.fromkeys(ids)},
            "files": {f: file_stamp(out / f) for f in ["report.html", *files]}}


def report_up_to_date(out_dir, mapping, scenario: str, *, svg: bool = False, runs_dir=None,
                      title: str = REPRODUCTION_TITLE, findings: bool = True):
    """The summary of ``out_dir/summary.json`` if the report there is up to date, else None.

    Up to date: built from the runs of ``mapping`` with their files unchanged since, by this
    code, with the same options, and its files (report.html, figures) untouched. Reads file
    times only (no run, no figure).

    Parameters
    ----------
    out_dir : pathlib.Path
        The output directory (``summary.json``, ``report.html``, ``figures/``).
    mapping : dict
        ``{exp id: {run key: run_id}}`` of the report wanted.
    scenario : str
        The scenario of the report wanted.
    svg : bool
        Whether SVG figures are wanted.
    runs_dir : pathlib.Path, optional
        Where the runs are (default ``out_dir/runs``).
    title : str
        The report's title.
    findings : bool
        Whether the paper's findings are evaluated.

    Returns
    -------
    dict or None
        The saved summary, or None when the report must be built.
    """
    out = Path(out_dir)
    runs_dir = Path(runs_dir) if runs_dir is not None else out / "runs"
    try:
        summary = json.loads((out / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    old = summary.get("report_stamp")
    if not isinstance(old, dict) or "report.html" not in old.get("files", {}):
        return None
    files = [f for f in old["files"] if f != "report.html"]
    now = report_stamp(out, runs_dir, mapping, scenario, svg=svg, title=title, findings=findings, files=files)
    if now != old or any(v is None for v in now["files"].values()) or any(
            v[0] is None for v in now["runs"].values()):
        return None
    return summary
