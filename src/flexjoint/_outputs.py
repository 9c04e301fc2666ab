"""Output targets checked before any work: a directory or file that can be written, with space.

Light (standard library only): the CLI calls these before it imports the simulator, so that a
bad ``--out`` costs nothing and a long computation (an identification fit, a sweep) never
finishes only to find that it cannot save its result.

Each check raises :class:`OutputError` with one line naming the path, what is wrong and what
is expected, e.g. ``--out results/afile: exists and is a file; expected a directory (or a new
name)`` or ``--out rofs/out: cannot write in rofs (Read-only file system)``.
"""

from __future__ import annotations

import errno
import os
import shutil
import tempfile
from pathlib import Path

__all__ = ["OutputError", "check_output_dir", "check_output_file", "fallback_dir", "is_output_error"]


class OutputError(ValueError):
    """An output path cannot be written (the message names it and says why)."""


def _existing_ancestor(path: Path, what: str, start: Path | None = None) -> Path:
    """The deepest existing path of the chain from ``start`` (default ``path``) up; an existing
    non-directory on the way is an error (named against ``path``)."""
    p = path if start is None else start
    while not p.exists() and p != p.parent:
        p = p.parent
    if p.exists() and not p.is_dir():
        if p == path:
            raise OutputError(f"{what} {path}: exists and is a file; expected a directory (or a new name)")
        raise OutputError(f"{what} {path}: {p} is a file, not a directory; expected a path whose parents are "
                          "directories")
    return p


def _probe(d: Path, path: Path, what: str) -> None:
    """Create and remove a file in ``d``: the one test that a write will work (permissions,
    read-only mounts, ACLs; ``os.access`` is wrong for root and for read-only file systems)."""
    try:
        fd, name = tempfile.mkstemp(dir=d, prefix=".flexjoint-write-test-")
    except OSError as e:
        why = e.strerror or type(e).__name__
        raise OutputError(f"{what} {path}: cannot write in {d} ({why}); expected a writable directory") from None
    os.close(fd)
    try:
        os.unlink(name)
    except OSError:  # pragma: no cover - created but not removable: still writable
        pass


def _space(d: Path, path: Path, what: str, need_bytes: float) -> None:
    if need_bytes <= 0:
        return
    free = shutil.disk_usage(d).free
    if need_bytes > free:
        raise OutputError(f"{what} {path}: needs about {need_bytes / 1e9:.3g} GB of disk, but only "
                          f"{free / 1e9:.3g} GB is free under {d}")


def check_output_dir(path, *, what: str = "--out", need_bytes: float = 0) -> Path:
    """Check that ``path`` is (or can be created as) a writable directory with ``need_bytes`` free.

    Nothing is created (a probe file is written and removed in the deepest existing directory).

    Parameters
    ----------
    path : str or pathlib.Path
        The output directory.
    what : str
        How the message names the path (the option, e.g. ``--out``).
    need_bytes : float
        Free disk space needed [bytes] (0: not checked).

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    OutputError
        ``path`` (or a parent) is a file, the directory cannot be written, or too little space.
    """
    path = Path(path)
    d = _existing_ancestor(path, what)
    _probe(d, path, what)
    _space(d, path, what, need_bytes)
    return path


def check_output_file(path, *, what: str = "--out", need_bytes: float = 0) -> Path:
    """Check that the file ``path`` can be written (created or replaced): not a directory, its
    parents directories (or creatable), the directory writable, ``need_bytes`` free.

    Parameters
    ----------
    path : str or pathlib.Path
        The output file.
    what : str
        How the message names the path.
    need_bytes : float
        Free disk space needed [bytes] (0: not checked).

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    OutputError
    """
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{what} {path}: is a directory; expected a file name")
    d = _existing_ancestor(path, what, start=path.parent)
    _probe(d, path, what)
    _space(d, path, what, need_bytes)
    return path


def fallback_dir(kind: str) -> Path:
    """A new directory in the system's temporary directory, for a finished result whose output
    directory failed while it was written.

    Parameters
    ----------
    kind : str
        Part of the name: ``flexjoint-<kind>-*``.

    Returns
    -------
    pathlib.Path
    """
    return Path(tempfile.mkdtemp(prefix=f"flexjoint-{kind}-"))


def is_output_error(e: BaseException) -> bool:
    """Whether ``e`` is an ``OSError`` of writing (read-only, no space, permissions, a file in the way).

    Parameters
    ----------
    e : BaseException

    Returns
    -------
    bool
    """
    return isinstance(e, OSError) and e.errno in (errno.EROFS, errno.ENOSPC, errno.EACCES, errno.EPERM, errno.EEXIST,
                                                  errno.ENOTDIR, errno.EISDIR, errno.EDQUOT)
