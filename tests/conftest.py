"""Shared test helpers: the ``flexjoint`` command line, in-process (:func:`cli`) or as a subprocess
(:func:`flexjoint_cmd`, :func:`cli_env`)."""

from __future__ import annotations

import os
import sys

import pytest


class CliResult(tuple):
    """``code, text = cli(...)``: exit code, and stdout + stderr with white space folded (rich
    wraps long lines, so a message is searched for in ``text``). The raw streams are ``.out``
    (e.g. ``--json`` output) and ``.err``; the exit code is also ``.code``."""

    def __new__(cls, code: int, out: str, err: str) -> "CliResult":
        self = super().__new__(cls, (code, " ".join((out + err).split())))
        self.code, self.out, self.err = code, out, err
        return self


@pytest.fixture
def cli(capsys):
    """Run ``flexjoint *argv`` in this process: ``code, text = cli("simulate", path, ...)``."""

    def run(*argv) -> CliResult:
        from flexjoint.cli import main

        code = main([str(a) for a in argv])
        cap = capsys.readouterr()
        return CliResult(code, cap.out, cap.err)

    return run


@pytest.fixture
def flexjoint_cmd():
    """``flexjoint_cmd(*argv)``: the argument list that runs ``flexjoint *argv`` as a subprocess."""
    return lambda *argv: [sys.executable, "-m", "flexjoint", *(str(a) for a in argv)]


@pytest.fixture
def cli_env():
    """Environment for a ``flexjoint`` subprocess: this one, output unbuffered (so a test can read it live)."""
    return {**os.environ, "PYTHONUNBUFFERED": "1"}


def _default_sigint():
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.fixture
def interruptible():
    """``Popen`` keywords for a subprocess a test sends SIGINT: the child starts with Ctrl-C's
    default action. A job a shell starts in the background (as CI may run the tests) has SIGINT
    ignored, a child inherits that, and a Python started with SIGINT ignored never installs its
    KeyboardInterrupt handler: it would ignore the test's signal and finish."""
    return {"preexec_fn": _default_sigint}
