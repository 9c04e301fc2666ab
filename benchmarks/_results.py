"""Record a benchmark's result in ``benchmarks/RESULTS.md``, with the date and the machine.

Every benchmark script wraps its ``main()`` in :func:`capture`::

    from _results import capture

    if __name__ == "__main__":
        with capture("bench_sim"):
            main()

Everything the script prints goes to the terminal as usual and, when the script completes (not
on an error or Ctrl-C), replaces the script's own section of ``RESULTS.md``: a heading, the date
(UTC), the machine (CPU model, usable cores, memory, load average before and after), the Python
and library versions, the git commit of the checkout, the command line, and the output. Other
sections are left as they are, so each benchmark keeps its last result.

``FLEXJOINT_BENCH_RECORD=0`` runs a benchmark without recording it; ``FLEXJOINT_BENCH_RESULTS``
names another file (tests, trial runs).
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import io
import os
import platform
import re
import shlex
import subprocess
import sys
from pathlib import Path

__all__ = ["RESULTS", "capture", "machine", "record"]

#: the results file beside this module
RESULTS = Path(__file__).resolve().with_name("RESULTS.md")

_HEADER = """# Benchmark results

Written by the benchmarks themselves (`benchmarks/_results.py`): each script replaces its own
section when it completes, with the date, the machine, the versions, the commit and its output.
Compare numbers only within one section (each benchmark measures its baseline in the same run);
the machine may have been shared with other jobs (see the load average).
"""


def _results_path() -> Path:
    return Path(os.environ.get("FLEXJOINT_BENCH_RESULTS", RESULTS))


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _memory_gb() -> float | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                return int(line.split()[1]) / 1024**2
    except OSError:
        pass
    return None


def _usable_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _load() -> str:
    try:
        return "/".join(f"{x:.1f}" for x in os.getloadavg())
    except OSError:
        return "n/a"


def _versions() -> str:
    out = [f"Python {platform.python_version()}"]
    for mod, label in (("flexjoint", "flexjoint"), ("numpy", "numpy"), ("numba", "numba"),
                       ("pinocchio", "pin")):
        m = sys.modules.get(mod)
        version = getattr(m, "__version__", None) if m is not None else None
        if version is None:
            try:
                from importlib.metadata import version as _v

                version = _v(label if label != "pin" else "pin")
            except Exception:  # noqa: BLE001 - a missing package is reported as such
                version = None
        if version:
            out.append(f"{label} {version}")
    return ", ".join(out)


def _commit() -> str:
    root = Path(__file__).resolve().parents[1]
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown (not a git checkout)"
    return head + (" with uncommitted changes" if dirty else "")


def machine() -> str:
    """One line describing this machine: CPU model, usable cores, memory, OS."""
    mem = _memory_gb()
    mem_s = f", {mem:.0f} GB memory" if mem else ""
    return (f"{_cpu_model()}, {_usable_cores()} usable cores of {os.cpu_count()}{mem_s}, "
            f"{platform.system()} {platform.release()}")


def record(name: str, body: str, *, command: str | None = None, load_before: str | None = None,
           commit: str | None = None, path: Path | None = None) -> Path:
    """Replace the section ``name`` of the results file with ``body`` (Markdown).

    Parameters
    ----------
    name : str
        The section's name, normally the script's file name without ``.py``.
    body : str
        The result, as Markdown (a script's captured output goes in a code block).
    command : str, optional
        The command line that produced it (default: this process's).
    load_before : str, optional
        The load average when the benchmark started (the one at the end is added).
    commit : str, optional
        The checkout's commit when the benchmark started (default: now).
    path : pathlib.Path, optional
        The results file (default ``benchmarks/RESULTS.md`` or ``$FLEXJOINT_BENCH_RESULTS``).

    Returns
    -------
    pathlib.Path
        The file written.
    """
    path = Path(path) if path is not None else _results_path()
    if command is None:
        command = "python " + shlex.join([_relative(sys.argv[0])] + sys.argv[1:])
    now = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    load = f"{load_before} at the start, {_load()} at the end" if load_before else _load()
    section = (f"<!-- begin {name} -->\n## {name}\n\n"
               f"- date: {now}\n- machine: {machine()}\n- load average (1/5/15 min): {load}\n"
               f"- versions: {_versions()}\n- commit: {commit or _commit()}\n- command: `{command}`\n\n"
               f"{body.rstrip()}\n<!-- end {name} -->\n")
    text = path.read_text(encoding="utf-8") if path.exists() else _HEADER
    pattern = re.compile(rf"<!-- begin {re.escape(name)} -->\n.*?<!-- end {re.escape(name)} -->\n",
                         flags=re.S)
    if pattern.search(text):
        text = pattern.sub(lambda _m: section, text, count=1)
    else:
        text = text.rstrip("\n") + "\n\n" + section
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)
    return path


def _relative(script: str) -> str:
    try:
        return str(Path(script).resolve().relative_to(Path(__file__).resolve().parents[1]))
    except ValueError:
        return script


class _Tee(io.TextIOBase):
    def __init__(self, stream):
        self.stream, self.buf = stream, io.StringIO()

    def write(self, s):
        self.buf.write(s)
        return self.stream.write(s)

    def flush(self):
        self.stream.flush()

    def isatty(self):
        return self.stream.isatty()

    @property
    def encoding(self):
        return getattr(self.stream, "encoding", "utf-8")


@contextlib.contextmanager
def capture(name: str):
    """Print as usual and record everything printed as the section ``name`` on success.

    Parameters
    ----------
    name : str
        The section's name, normally the script's file name without ``.py``.
    """
    if os.environ.get("FLEXJOINT_BENCH_RECORD", "1") == "0":
        yield
        return
    load_before, commit = _load(), _commit()
    tee = _Tee(sys.stdout)
    old, sys.stdout = sys.stdout, tee
    try:
        yield
    finally:
        sys.stdout = old
    out = tee.buf.getvalue().strip("\n")
    written = record(name, f"```text\n{out}\n```", load_before=load_before, commit=commit)
    print(f"(recorded in {_relative(str(written))}, section {name})")
