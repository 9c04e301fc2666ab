"""numba's on-disk cache of the install's own build, shipped with the package.

The ahead-of-time build (:mod:`flexjoint.compiler.aot`) runs its workloads with the JIT, so it
compiles every kernel of those runs, their callees included (the plant's advance, ABA, the
sensors, each controller's step entry), into numba's cache. :func:`ship` copies that cache into
the package being built: each function's index and data files into the ``__pycache__``
directory beside its source file, where numba looks for them, and :data:`MANIFEST` lists them.

numba stamps an index with the SHA-256 of its source file, so the entries are valid for the
installed files as long as their content is the build's (an edited file and numba compiles its
functions again, as usual); an entry is used only for its exact signature, CPU and numba
version. A kernel called from Python with the types the runs give it (a Python-loop run's plant
advance, a script calling a controller's step entry or an ``rbd`` function the runs use) then
loads instead of compiling. A numba whose stamps are modification times gets nothing shipped
(the install's files are written anew).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

__all__ = ["MANIFEST", "ship", "shipped"]

#: the list of the shipped indexes, in the package directory
MANIFEST = "_jit_cache.json"


def ship(cache_dir: str, src_pkg: str, out_pkg: str) -> int:
    """Copy numba's cache of the package's functions from ``cache_dir`` into ``out_pkg``.

    Returns the number of functions shipped. Only indexes stamped with their source file's
    content (fresh for the sources of this build, and the same file as in ``out_pkg``) are
    copied, each with the data files it lists.

    Parameters
    ----------
    cache_dir : str
        ``NUMBA_CACHE_DIR`` of the build (numba's user-provided cache layout).
    src_pkg : str
        The package directory the build imported (``.../flexjoint``).
    out_pkg : str
        The package directory being built (the wheel's ``flexjoint``).
    """
    import pickle
    import shutil

    import numba
    from numba.core.caching import _CacheLocator

    src, out = Path(src_pkg), Path(out_pkg)
    indexes = []
    for d in sorted(p for p in [src, *src.rglob("*")] if p.is_dir() and "__pycache__" not in p.parts):
        cdir = Path(cache_dir) / _CacheLocator.get_suitable_cache_subpath(str(d / "x.py"))
        if not cdir.is_dir():
            continue
        rel = d.relative_to(src)
        for idx in sorted(cdir.glob("*.nbi")):
            py = d / (idx.name.split(".", 1)[0] + ".py")
            built = out / rel / py.name  # the file the package installs
            if not py.is_file() or not built.is_file():
                continue
            code = py.read_bytes()
            try:
                with open(idx, "rb") as f:
                    version = pickle.load(f)
                    stamp, overloads = pickle.loads(f.read())
            except Exception:  # noqa: BLE001 - an unreadable index is not shipped
                continue
            if (version != numba.__version__ or stamp != hashlib.sha256(code).digest() or not overloads
                    or built.read_bytes() != code):
                continue
            data = [cdir / name for name in overloads.values()]
            if not all(p.is_file() for p in data):
                continue
            dest = out / rel / "__pycache__"
            dest.mkdir(parents=True, exist_ok=True)
            for p in [idx, *data]:
                shutil.copyfile(p, dest / p.name)
            indexes.append((rel / "__pycache__" / idx.name).as_posix())
    (out / MANIFEST).write_text(json.dumps({"numba": numba.__version__, "indexes": indexes}, indent=0),
                                encoding="utf-8")
    return len(indexes)


def shipped(pkg_dir: str | None = None) -> list:
    """The shipped indexes (paths relative to the package; empty when nothing was shipped).

    Parameters
    ----------
    pkg_dir : str, optional
        The package directory (default: this package's).
    """
    pkg = Path(pkg_dir) if pkg_dir is not None else Path(__file__).resolve().parents[1]
    try:
        return list(json.loads((pkg / MANIFEST).read_text(encoding="utf-8"))["indexes"])
    except (OSError, ValueError, KeyError):
        return []
