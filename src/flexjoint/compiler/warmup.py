"""Cold start: compile an independent numba kernel in a second process while this one compiles the rest.

A first run with an empty numba cache is mostly compilation, and numba compiles on one core. The
compiled loop's runner calls two independent chains: the controller's kernel and the plant's
per-sample advance (:func:`flexjoint.sim.loop._advance`: RK4, ABA, LuGre, sensors). So on a cold
cache :func:`prepare_runner` compiles ``_advance`` for the run's exact argument types in a helper
process (:func:`_main`, writing numba's on-disk cache; before it, a kernel the controller reaches
late, :data:`HELPER_FIRST`) while this process compiles the runner, kernel first; when that
compile reaches ``_advance`` it waits for the helper and loads ``_advance`` from the cache.

:func:`flexjoint.experiments.prefill.prefill` (``python -m flexjoint.experiments.prefill [-j 2]``) compiles
everything ``reproduce`` uses ahead of time (install / image build): a first run afterwards is warm.

Processes share compiles through *claims* (:func:`claim_compiles`, in the caches of flexjoint's
compiled functions): on a cache miss the first process creates a claim file for the
(function, signature) and compiles it; another process (``reproduce``'s other worker, or this
process while the helper works) that misses the same one waits for the owner's ``done`` file and
loads it from the cache instead of compiling the same code again. A claim whose owner died or
whose compile failed is dropped and the waiter compiles it itself (slower, never wrong).

The numba cache index is keyed on the signature, the CPU and the bytecode, not on ``NUMBA_OPT``;
the helper inherits this process's environment, so it compiles with the same options.

The claims are on the caches of flexjoint's own compiled functions only (:func:`claim_compiles`,
applied by the kernel decorators and the runner factory); importing this module changes nothing
of numba.

The helper is started only when a core is idle (:func:`idle_cores`: on a machine busy with other
work a second compiling process only slows the first down, measured). ``FLEXJOINT_PARALLEL_COMPILE=0``
switches helper and claims off (everything compiles in this process).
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


#: start a helper process only when at least this many cores are idle (:func:`idle_cores`)
MIN_IDLE_CORES = 0.5


def idle_cores() -> float:
    """Cores not busy over the last minute (cpu count − 1-min load average, this process excluded
    as far as it is in the average); ``FLEXJOINT_IDLE_CORES`` overrides (tests, benchmarks)."""
    if os.environ.get("FLEXJOINT_IDLE_CORES"):
        return float(os.environ["FLEXJOINT_IDLE_CORES"])
    from .._cores import usable_cores

    n = usable_cores()
    try:
        load = os.getloadavg()[0]
    except OSError:
        return n - 1.0
    return n - max(load, 1.0)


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
    """Whether ``dispatcher`` has ``argtypes`` compiled in this process or in numba's on-disk cache.

    Parameters
    ----------
    dispatcher : numba dispatcher
        The jitted function.
    argtypes : tuple of numba types
        The signature.
    """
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
    """Whether numba's on-disk cache holds any (fresh) overload of ``dispatcher``.

    Parameters
    ----------
    dispatcher : numba dispatcher
        The jitted function.
    """
    cache = _cache_impl(dispatcher)
    if cache is None:
        return False
    try:
        return bool(cache._cache_file._load_index())
    except Exception:  # noqa: BLE001
        return False


def _claim_path(cache, argtypes) -> Path:
    """The claim file of (function of ``cache``, ``argtypes``): keyed on the index file, the source
    stamp, the bytecode and the argument types (so an edit or another cache dir is another key)."""
    cf = cache._cache_file
    py = cache._py_func
    text = f"{cf._index_path}|{cf._source_stamp}|{py.__code__.co_code.hex()}|{tuple(argtypes)}"
    return _claims_dir() / (hashlib.sha1(text.encode()).hexdigest()[:24] + ".claim")


class Pending:
    """A compile claimed by another process; :meth:`wait` until its result is in the cache.

    Parameters
    ----------
    claim : pathlib.Path
        The claim file of the compile.
    proc : subprocess.Popen, optional
        The helper process that owns it, if started here.
    """

    def __init__(self, claim: Path, proc=None):
        self.claim = claim
        self.done_file = claim.with_suffix(".done")
        self.proc = proc if proc is not None else _HELPERS.get(claim)

    def _owner_alive(self) -> bool:
        if self.proc is not None:
            return self.proc.poll() is None
        if not self.claim.exists():
            return False  # released (the owner's compile failed)
        pid = _claim_pid(self.claim)
        if pid <= 0:
            return True  # claimed, helper pid not written yet
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            return True
        try:  # a helper that exited but was not reaped yet by its parent (Linux)
            return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
        except (OSError, IndexError):
            return True

    def wait(self, timeout: float = WAIT_S) -> bool:
        """True when the owner finished (its result is in the cache); False on failure or timeout.

        Parameters
        ----------
        timeout : float
            Longest wait [s].
        """
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end:
            if self.done_file.exists():
                return True
            if not self._owner_alive():
                return self.done_file.exists()
            time.sleep(0.02)
        return False


# -- compile claims: one process compiles a (function, signature), the others wait for its cache --
_OWNED: set = set()  # claim files this process holds (it compiles them)
_HELPER_CMD = "import sys; from flexjoint.compiler.warmup import _main; sys.exit(_main(sys.argv[1]))"
_HELPERS: dict = {}  # claim file -> helper process started here (polled: a dead child is no zombie owner)
_STATE = {"installed": False}


def _ours(cache) -> bool:
    py = getattr(cache, "_py_func", None)
    return (enabled() and py is not None and hasattr(cache, "_cache_file")
            and (py.__module__ or "").startswith("flexjoint"))


def _try_claim(path: Path, pid: int, what: str = "") -> bool:
    try:
        fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        return False
    try:
        os.write(fd, f"{pid}\n{what}\n".encode())
    finally:
        os.close(fd)
    return True


def _claim_pid(path: Path) -> int:
    try:
        return int(path.read_text().split("\n", 1)[0].strip() or 0)
    except (OSError, ValueError):
        return 0


def _release(path: Path) -> None:
    _OWNED.discard(path)
    try:
        path.unlink()
    except OSError:
        pass


def _load_overload(self, sig, target_context, _orig=None):
    res = _orig(self, sig, target_context)
    if res is not None or not _ours(self):
        return res
    try:
        from numba.core import sigutils

        path = _claim_path(self, sigutils.normalize_signature(sig)[0])
        for _ in range(3):
            if path in _OWNED:
                _OWNED.add(path)
                return None  # ours: compile it here
            if _try_claim(path, os.getpid(), f"{self._py_func.__qualname__} {sig}"):
                install()
                _OWNED.add(path)
                return None
            if _claim_pid(path) == os.getpid():  # ours (never wait for oneself)
                _OWNED.add(path)
                return None
            done = path.with_suffix(".done")
            if not done.exists():
                Pending(path).wait()
            res = _orig(self, sig, target_context)
            if res is not None:
                return res
            # done but not in the cache (cache removed, index entry lost) or the owner failed:
            # drop the claim and compile it here
            if done.exists():
                _release(done)
            _release(path)
    except Exception:  # noqa: BLE001 - claims only save time; never in the way of a compile
        return None
    return None


def _save_overload(self, sig, data, _orig=None):
    _orig(self, sig, data)
    if _OWNED and _ours(self):
        try:
            from numba.core import sigutils

            path = _claim_path(self, sigutils.normalize_signature(sig)[0])
            if path in _OWNED:
                path.with_suffix(".done").write_text("ok")
                _OWNED.discard(path)
        except Exception:  # noqa: BLE001
            pass


def _claiming_cache_class():
    """numba's ``FunctionCache`` with the compile claims (built once, on first use)."""
    cls = _STATE.get("cache_class")
    if cls is None:
        from numba.core import caching

        base = caching.FunctionCache

        class ClaimingCache(base):
            """numba's cache of one flexjoint function, with compile claims (:func:`claim_compiles`)."""

            def load_overload(self, sig, target_context):
                return _load_overload(self, sig, target_context, _orig=base.load_overload)

            def save_overload(self, sig, data):
                return _save_overload(self, sig, data, _orig=base.save_overload)

        cls = _STATE["cache_class"] = ClaimingCache
    return cls


def claim_compiles(dispatcher):
    """Give ``dispatcher`` (a flexjoint ``@njit(cache=True)`` function) compile claims; returns it.

    Only this dispatcher's cache changes (its class becomes a subclass of numba's
    ``FunctionCache``): numba itself and every other numba user in the process are untouched. On a
    cache miss a process claims the (function, signature) and compiles it; another process that
    misses the same one while the claim's owner is alive waits for the owner's ``done`` and loads
    it from the cache. A failed compile releases its claim (numba's compile event, :func:`install`).
    The kernel decorators (:mod:`flexjoint.compiler.kernels`) and the compiled-loop runners
    (:mod:`flexjoint.compiler.runner`) call it.

    Parameters
    ----------
    dispatcher : numba dispatcher
        A function compiled with ``cache=True``.
    """
    cache = getattr(dispatcher, "_cache", None)
    try:
        from numba.core import caching

        if type(cache) is caching.FunctionCache:
            cache.__class__ = _claiming_cache_class()
    except Exception:  # noqa: BLE001 - numba internals changed: compile as usual, without claims
        pass
    return dispatcher


def install() -> None:
    """Release the claim of a failed compile (a listener on numba's compile event; idempotent).
    Called before this process first claims a compile."""
    if _STATE["installed"]:
        return
    from numba.core import event

    class _Release(event.Listener):
        def on_start(self, ev):
            pass

        def on_end(self, ev):
            if getattr(ev, "_exc_details", None) is None or not _OWNED:  # (Event.is_failed is inverted)
                return
            d = ev.data["dispatcher"]
            cache = getattr(d, "_cache", None)
            if cache is not None and _ours(cache):
                try:
                    _release(_claim_path(cache, ev.data["args"]))
                except Exception:  # noqa: BLE001
                    pass

    event.register("numba:compile", _Release())
    _STATE["installed"] = True


def compile_elsewhere(*items) -> Pending | None:
    """Have ``(dispatcher, argtypes)`` items compiled, in order, in one helper process
    (:data:`_HELPER_CMD`, :func:`_main`), each claimed for it here; this process's own compile of
    one of them then waits for the helper (:func:`install`). Items with nothing to do (compiled,
    cached, claimed by another process, not cacheable) are skipped; None when none is left or
    when switched off.

    Parameters
    ----------
    *items : (dispatcher, argtypes)
        The compiles to hand to the helper, in order.
    """
    if not enabled():
        return None
    install()
    jobs, claims = [], []
    for dispatcher, argtypes in items:
        argtypes = tuple(argtypes)
        cache = _cache_impl(dispatcher)
        if cache is None or is_cached(dispatcher, argtypes):
            continue
        py = dispatcher.py_func
        claim = _claim_path(cache, argtypes)
        if _try_claim(claim, 0, f"{py.__qualname__} {argtypes}"):
            jobs.append((py.__module__, py.__qualname__, argtypes, str(claim)))
            claims.append(claim)
    if not jobs:
        return None
    job = claims[0].with_suffix(".job")
    job.write_bytes(pickle.dumps(jobs))
    try:
        with open(claims[0].with_suffix(".log"), "wb") as log:
            proc = subprocess.Popen([sys.executable, "-c", _HELPER_CMD, str(job)],
                                    stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT)
    except OSError:
        for claim in claims:
            _release(claim)
        return None
    for claim, (_m, qn, argtypes, _c) in zip(claims, jobs):
        claim.write_text(f"{proc.pid}\n{qn} {argtypes}\n")
        _HELPERS[claim] = proc
    return Pending(claims[-1], proc)


def advance_argtypes(workspace, x, u, u_max, tree, J, K, fp, fkind, fric, T, n_min, noise, sparams, ring, sstate,
                     meas, log):
    """The numba argument types of the plant's advance kernel as the runner calls it (its own
    arguments, k an int64, and the scratch ``workspace(n)`` the runner makes).

    Parameters
    ----------
    workspace : callable
        ``workspace(n)`` makes the plant's scratch.
    x, u, u_max, tree, J, K, fp, fkind, fric, T, n_min, noise, sparams, ring, sstate, meas, log
        The arguments the runner passes to the plant's advance kernel (see
        :func:`flexjoint.compiler.runner.compiled_runner`).
    """
    from numba import typeof
    from numba.core import types

    return (types.int64,) + tuple(typeof(a) for a in (x, u, u_max, tree, J, K, fp, fkind, fric, T, n_min, noise,
                                                      sparams, ring, sstate, meas, log,
                                                      workspace.py_func(J.shape[0])))


#: kernels a controller module's kernel reaches late in its compile (after its own chain), which a
#: helper compiles first: module name -> functions ``item(tree) -> (dispatcher, argtypes)``
#: (registered by that module, :func:`compile_first`)
HELPER_FIRST: dict = {}


def compile_first(module: str, item) -> None:
    """Have the helper of a cold run whose kernel is in ``module`` compile ``item(tree)`` (a
    ``(dispatcher, argtypes)`` pair) before the plant's advance (:func:`prepare_runner`).

    Parameters
    ----------
    module : str
        The module of a controller's step kernel.
    item : callable
        ``item(tree) -> (dispatcher, argtypes)``.
    """
    items = HELPER_FIRST.setdefault(module, [])
    if item not in items:
        items.append(item)


def prepare_runner(run, kernel, advance, workspace, advance_args) -> Pending | None:
    """Before the first call of a compiled-loop runner on a cold cache: start compiling ``advance``
    (for the run's exact argument types; before it, what :data:`HELPER_FIRST` lists for the
    kernel's module) in a helper process; this process then compiles the runner, whose controller
    kernel comes first, and, when its compile reaches ``_advance``, waits for the helper and loads
    that from the cache (:func:`install`). Returns the helper (None when nothing was started:
    runner compiled here or cached, uncached runner, switched off, or another process already
    compiles it).

    Parameters
    ----------
    run : callable
        The runner (:func:`flexjoint.compiler.runner.compiled_runner`).
    kernel : numba dispatcher
        The controller's step kernel.
    advance : numba dispatcher
        The plant's advance kernel.
    workspace : numba dispatcher
        The plant's scratch factory.
    advance_args : tuple
        The arguments the runner will pass to ``advance``.
    """
    if run.overloads or _cache_impl(run) is None or has_cache_entries(run) or not enabled():
        return None
    if idle_cores() < MIN_IDLE_CORES:  # a helper sharing this process's core only slows it down
        return None
    items = [make(advance_args[3]) for make in HELPER_FIRST.get(getattr(kernel, "py_func", kernel).__module__, ())]
    items.append((advance, advance_argtypes(workspace, *advance_args)))
    return compile_elsewhere(*items)


def _main(job_path: str) -> int:
    """The helper process: compile the jobs of ``job_path`` in order (each claimed for this pid)."""
    import importlib

    install()
    jobs = pickle.loads(Path(job_path).read_bytes())
    for module, qualname, argtypes, claim in jobs:
        _OWNED.add(Path(claim))
    for module, qualname, argtypes, claim in jobs:
        obj = importlib.import_module(module)
        for part in qualname.split("."):
            obj = getattr(obj, part)
        obj.compile(argtypes)
        _OWNED.discard(Path(claim))
        Path(claim).with_suffix(".done").write_text("ok")  # (also when it was loaded, not compiled)
    Path(job_path).unlink(missing_ok=True)
    return 0

