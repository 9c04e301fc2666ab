"""Cold start: compile an independent numba kernel in a second process while this one compiles the rest.

A first run with an empty numba cache is mostly compilation, and numba compiles on one core. The
compiled loop's runner calls two independent chains: the controller's kernel and the plant's
per-sample advance (:func:`flexjoint.sim.loop._advance`: RK4, ABA, LuGre, sensors). So on a cold
cache :func:`prepare_runner` compiles ``_advance`` for the run's exact argument types in a helper
process (``python -m flexjoint.sim.warmup``, writing numba's on-disk cache) while this process
compiles the kernel; then it waits for the helper and compiles the runner, which loads
``_advance`` from the cache instead of compiling it.

Several processes (``reproduce``'s workers) share the work through *claims*: the first process
that needs a (function, signature) creates a claim file and starts the helper; the others find the
claim and wait for its ``done`` file instead of compiling the same code again. A claim whose helper
died without finishing is ignored (the waiter then compiles it itself: slower, never wrong).

The numba cache index is keyed on the signature, the CPU and the bytecode, not on ``NUMBA_OPT``;
the helper inherits this process's environment, so it compiles with the same options.

``FLEXJOINT_PARALLEL_COMPILE=0`` switches this off (everything compiles in this process).
"""

from __future__ import annotations

import hashlib
import os
import pickle
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: how long a process waits for another one's compile of a claimed signature [s]
WAIT_S = 300.0


def enabled() -> bool:
    return os.environ.get("FLEXJOINT_PARALLEL_COMPILE", "1") not in ("0", "", "false", "no")


def _claims_dir() -> Path:
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(tempfile.gettempdir(), f"flexjoint-{os.getuid()}")
    d = Path(base) / ".flexjoint-compile-claims"
    d.mkdir(parents=True, exist_ok=True)
    return d


def _cache_impl(dispatcher):
    cache = getattr(dispatcher, "_cache", None)
    return cache if cache is not None and hasattr(cache, "_cache_file") else None


def is_cached(dispatcher, argtypes) -> bool:
    """Whether ``dispatcher`` has ``argtypes`` compiled in this process or in numba's on-disk cache."""
    argtypes = tuple(argtypes)
    if argtypes in dispatcher.overloads:
        return True
    cache = _cache_impl(dispatcher)
    if cache is None:
        return False
    try:
        index = cache._cache_file._load_index()
    except Exception:  # noqa: BLE001 - an unreadable index is a cold cache
        return False
    return any(key[0] == argtypes for key in index) if argtypes else bool(index)


def has_cache_entries(dispatcher) -> bool:
    """Whether numba's on-disk cache holds any (fresh) overload of ``dispatcher``."""
    cache = _cache_impl(dispatcher)
    if cache is None:
        return False
    try:
        return bool(cache._cache_file._load_index())
    except Exception:  # noqa: BLE001
        return False


def _claim_key(dispatcher, argtypes) -> str:
    cache = _cache_impl(dispatcher)
    stamp = cache._cache_file._source_stamp if cache is not None else None
    py = dispatcher.py_func
    text = f"{py.__module__}.{py.__qualname__}|{argtypes}|{stamp}|{py.__code__.co_code.hex()}"
    return hashlib.sha1(text.encode()).hexdigest()[:20]


class Pending:
    """A compile running (or done) in another process; :meth:`wait` until it has reached the cache."""

    def __init__(self, claim: Path, proc=None):
        self.claim = claim
        self.done_file = claim.with_suffix(".done")
        self.proc = proc

    def _owner_alive(self) -> bool:
        if self.proc is not None:
            return self.proc.poll() is None
        try:
            pid = int(self.claim.read_text().strip() or 0)
        except (OSError, ValueError):
            return False
        if pid <= 0:
            return True  # claimed, helper not started yet
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            return True
        return True

    def wait(self, timeout: float = WAIT_S) -> bool:
        """True when the helper finished (its result is in the cache); False on failure or timeout."""
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end:
            if self.done_file.exists():
                if self.proc is not None:
                    self.proc.wait()
                return True
            if not self._owner_alive():
                return self.done_file.exists()
            time.sleep(0.02)
        return False


def compile_elsewhere(dispatcher, argtypes) -> Pending | None:
    """Have ``dispatcher`` compiled for ``argtypes`` in a helper process (or by the process that
    already claimed it). None when there is nothing to do (compiled, cached, not cacheable,
    switched off)."""
    argtypes = tuple(argtypes)
    if not enabled() or _cache_impl(dispatcher) is None or is_cached(dispatcher, argtypes):
        return None
    py = dispatcher.py_func
    claim = _claims_dir() / (_claim_key(dispatcher, argtypes) + ".claim")
    try:
        fd = os.open(claim, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        return Pending(claim)
    try:
        job = claim.with_suffix(".job")
        job.write_bytes(pickle.dumps((py.__module__, py.__qualname__, argtypes, str(claim.with_suffix(".done")))))
        proc = subprocess.Popen([sys.executable, "-m", "flexjoint.sim.warmup", str(job)],
                                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.write(fd, str(proc.pid).encode())
    finally:
        os.close(fd)
    return Pending(claim, proc)


def advance_argtypes(x, u, u_max, tree, J, K, fp, fkind, fric, T, n_min, noise, sparams, ring, sstate, meas, log):
    """The numba argument types of ``_advance`` as the runner calls it (its own arguments, k an int64)."""
    from numba import typeof
    from numba.core import types

    return (types.int64,) + tuple(typeof(a) for a in (x, u, u_max, tree, J, K, fp, fkind, fric, T, n_min, noise,
                                                      sparams, ring, sstate, meas, log))


class _WaitingLoader:
    """Installed as ``dispatcher._cache.load_overload`` while a helper compiles ``argtypes``: when
    this process's compile reaches the dispatcher, it waits for the helper and loads its result
    from the cache (falls back to numba's own loader, i.e. compiling here, if the helper failed)."""

    def __init__(self, dispatcher, argtypes, pending):
        self.cache = dispatcher._cache
        self.orig = self.cache.load_overload
        self.argtypes = tuple(argtypes)
        self.pending = pending
        self.waited = None

    def __call__(self, sig, target_context):
        if self.waited is None:
            from numba.core import sigutils

            try:
                same = tuple(sigutils.normalize_signature(sig)[0]) == self.argtypes
            except Exception:  # noqa: BLE001 - never in the way of numba's own loader
                same = False
            if same:
                self.waited = self.pending.wait()
        return self.orig(sig, target_context)

    def remove(self):
        if self.cache.__dict__.get("load_overload") is self:
            del self.cache.load_overload


def prepare_runner(run, advance_args):
    """Before the first call of a compiled-loop runner on a cold cache: start compiling ``_advance``
    (for the run's exact argument types) in a helper process; this process then compiles the
    runner, whose controller kernel comes first, and, when its compile reaches ``_advance``, waits
    for the helper and loads that from the cache. Returns a loader to :meth:`_WaitingLoader.remove`
    after the first call (None when nothing was started: runner compiled here or cached, uncached
    runner, switched off)."""
    from .loop import _advance

    if run.overloads or _cache_impl(run) is None or has_cache_entries(run) or not enabled():
        return None
    argtypes = advance_argtypes(*advance_args)
    pend = compile_elsewhere(_advance, argtypes)
    if pend is None:
        return None
    loader = _WaitingLoader(_advance, argtypes, pend)
    _advance._cache.load_overload = loader
    return loader


def _main(job_path: str) -> int:
    import importlib

    module, qualname, argtypes, done = pickle.loads(Path(job_path).read_bytes())
    obj = importlib.import_module(module)
    for part in qualname.split("."):
        obj = getattr(obj, part)
    obj.compile(argtypes)
    Path(done).write_text("ok")
    return 0


if __name__ == "__main__":
    raise SystemExit(_main(sys.argv[1]))
