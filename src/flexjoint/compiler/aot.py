"""Ahead-of-time compiled kernels: a first run that does not wait for numba's compiler.

numba compiles a kernel the first time it is called with new argument types; for flexjoint's
controller + plant chains that is ~50–80 s of CPU on a cold cache (``benchmarks/bench_coldstart.py``),
most of it numba's own typing and lowering, which no choice of numba options removes. So
``pip install`` compiles the entry points a run calls from Python, for the argument types
flexjoint's own runs give them, into extension modules beside this package (``numba.pycc``,
driven by ``setup.py``'s ``build_ext``):

- ``flexjoint._aot_pid``, ``flexjoint._aot_cascaded``, ``flexjoint._aot_adaptive``: the compiled
  loop of each controller (:func:`flexjoint.compiler.runner.compiled_runner` of its kernel), the
  entry of its ``Controller.step()`` (a Python loop, a user's script), and the small entry points
  around a run (:func:`flexjoint.sim.sensors.sensors_measure`, the static θ_d
  of the logged signals).

:func:`resolve` is how the simulator picks one: given a numba dispatcher and the arguments of a
call it returns the ahead-of-time compiled function for exactly those argument types (``numba.typeof``
of each, compared as text), or the dispatcher itself, which compiles (or loads from numba's cache)
as usual. The compiled code is the same LLVM code at the same optimisation level for the build
machine's CPU (``target_cpu = "host"``), so runs are bit-identical to the JIT's
(``tests/test_aot.py``).

A module is used only if it was built from exactly these sources: its index holds a SHA-256 of
every ``.py`` file of the subpackages that hold kernels (``compiler``, ``control``, ``robot``, ``sim``) and the numba, llvmlite, numpy and Python versions and the host
CPU's name and features; any difference (an edited source in an editable install, another numba,
another machine) and it is ignored — the run falls back to the JIT, never to stale code.
``FLEXJOINT_AOT=0`` switches it off; ``FLEXJOINT_BUILD_KERNELS=0`` skips the build at install.

The build runs its workloads with the JIT first, so numba's cache then holds every kernel of those
runs; :func:`build` ships it in the package too (:mod:`flexjoint.compiler.jit_cache`).

The modules are built from registered workloads (:func:`register_workload`: the runs whose entry
points go in; flexjoint's are the paper runs of :mod:`flexjoint.experiments.aot_build`). Build by
hand (what ``setup.py`` runs): ``python -m flexjoint.experiments.aot_build build --out DIR``.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import time
from pathlib import Path

#: the extension modules (``flexjoint.<name>``) and the controllers whose runs fill each
MODULES = {"_aot_pid": "pid", "_aot_cascaded": "cascaded", "_aot_adaptive": "adaptive"}

_PKG = Path(__file__).resolve().parents[1]
#: the subpackages whose code the modules compile (their every .py file is in the build key)
KERNEL_DIRS = ("compiler", "control", "robot", "sim")
#: files there that hold no compiled code (this module, the JIT's compile sharing)
NOT_COMPILED = ("compiler/aot.py", "compiler/warmup.py", "compiler/jit_cache.py")
_TABLE: dict | None = None  # (dispatcher name, argument types) -> compiled function
_STATUS: dict = {}
_RECORD: list | None = None  # build mode: resolve() notes (dispatcher, argtypes)


def enabled() -> bool:
    return os.environ.get("FLEXJOINT_AOT", "1") != "0"


def source_key() -> str:
    """What a module must have been built from: the package's sources, the toolchain, the CPU."""
    import llvmlite
    import llvmlite.binding as llvm
    import numba
    import numpy

    h = hashlib.sha256()
    for p in sorted(q for d in KERNEL_DIRS for q in (_PKG / d).rglob("*.py")
                    if q.relative_to(_PKG).as_posix() not in NOT_COMPILED):
        h.update(p.relative_to(_PKG).as_posix().encode())
        h.update(b"\0")
        h.update(p.read_bytes())
        h.update(b"\0")
    feats = llvm.get_host_cpu_features().flatten()
    h.update(json.dumps([numba.__version__, llvmlite.__version__, numpy.__version__, sys.version,
                         llvm.get_host_cpu_name(), feats]).encode())
    return h.hexdigest()


def _name(dispatcher) -> str:
    f = dispatcher.py_func
    return f"{f.__module__}.{f.__qualname__}"


def _argtypes(args) -> tuple:
    from numba import typeof

    return tuple(typeof(a) for a in args)


_KEYS: dict = {}  # argument fingerprint -> _argtypes text (numba.typeof costs ~11 µs per array)


def _fingerprint(a):
    """What numba's type of ``a`` depends on (finer, never coarser: both contiguity flags,
    writeable, aligned, the class; an int's range), or ``None`` for what is not fingerprinted."""
    import numpy as np

    t = type(a)
    if t is float or t is bool or isinstance(a, np.generic):
        return t
    if t is int:
        return (int, -2**63 <= a < 2**63)  # int64, else uint64 or an error
    if isinstance(a, np.ndarray):
        f = a.flags
        return (t, a.dtype, a.ndim, f.c_contiguous, f.f_contiguous, f.writeable, f.aligned)
    if isinstance(a, tuple):
        inner = tuple(_fingerprint(x) for x in a)
        return None if None in inner else (t,) + inner
    return None


def _argkey(args) -> str:
    fp = tuple(_fingerprint(a) for a in args)
    if None in fp:  # something not fingerprinted: typed every time
        return repr(_argtypes(args))
    key = _KEYS.get(fp)
    if key is None:
        key = _KEYS[fp] = repr(_argtypes(args))
    return key


def _load() -> dict:
    global _TABLE
    if _TABLE is not None:
        return _TABLE
    import importlib

    table: dict = {}
    key = None
    for mod in MODULES:
        try:
            m = importlib.import_module(f"flexjoint.{mod}")
        except ModuleNotFoundError:
            _STATUS[mod] = "not built"
            continue
        except Exception as e:  # noqa: BLE001 - e.g. built against another numpy's ABI: not used
            _STATUS[mod] = f"not loadable ({type(e).__name__}: {e})"
            continue
        try:
            index = json.loads(m.index())
        except Exception as e:  # noqa: BLE001 - a broken module is not used
            _STATUS[mod] = f"unreadable ({e})"
            continue
        if key is None:
            key = source_key()
        if index.get("key") != key:
            _STATUS[mod] = "stale (built from other sources, numba or CPU): not used"
            continue
        for e in index["exports"]:
            table[(e["dispatcher"], e["args"])] = getattr(m, e["name"])
        _STATUS[mod] = f"{len(index['exports'])} entry points"
    _TABLE = table
    return table


def call(dispatcher, *args):
    """``dispatcher(*args)``, ahead-of-time compiled if built (:func:`resolve`; the lookup costs a
    few µs once the argument types were seen, numba.typeof's ~11 µs per array the first time).

    Parameters
    ----------
    dispatcher : numba dispatcher
        The jitted function.
    *args
        Its arguments.
    """
    return resolve(dispatcher, args)(*args)


def status() -> dict:
    """``{module: what was found}`` (after the first :func:`resolve`), for ``flexjoint --kernels``."""
    if enabled():
        _load()
    return dict(_STATUS) if enabled() else {m: "switched off (FLEXJOINT_AOT=0)" for m in MODULES}


def resolve(dispatcher, args):
    """The ahead-of-time compiled ``dispatcher`` for these ``args`` if built, else ``dispatcher``.

    Parameters
    ----------
    dispatcher : numba dispatcher
        The jitted function.
    args : tuple
        The arguments of the call.
    """
    if _RECORD is not None:  # build: note the call, run it with the JIT
        _RECORD.append((dispatcher, _argtypes(args)))
        return dispatcher
    if not enabled() or not hasattr(dispatcher, "py_func"):
        return dispatcher
    table = _load()
    if not table:
        return dispatcher
    try:
        key = _argkey(args)
    except Exception:  # noqa: BLE001 - numba cannot type an argument: the dispatcher says why
        return dispatcher
    return table.get((_name(dispatcher), key), dispatcher)


# -- build --------------------------------------------------------------------------------------
#: what a module's build runs to find its entry points: controller name -> ``workload()`` (a
#: function that runs that controller's runs, a few samples each), filled by
#: :func:`register_workload` (the paper runs: :mod:`flexjoint.experiments.aot_build`)
WORKLOADS: dict = {}


def register_workload(controller: str, workload) -> None:
    """Register ``workload()``: what the build of ``controller``'s module runs (every entry point
    it calls through :func:`resolve` is compiled into the module, for the argument types it gave).

    Parameters
    ----------
    controller : str
        The controller of a module of :data:`MODULES`.
    workload : callable
        ``workload()``: runs a few samples of that controller's runs.
    """
    WORKLOADS[controller] = workload


def _record(controller: str) -> list:
    """(dispatcher, argtypes) of every entry point the registered workload of ``controller`` calls."""
    global _RECORD
    if controller not in WORKLOADS:
        raise ValueError(f"no ahead-of-time workload registered for {controller!r} "
                         f"(registered: {', '.join(WORKLOADS) or 'none'})")
    _RECORD = []
    try:
        WORKLOADS[controller]()
    finally:
        rec, _RECORD = _RECORD, None
    found: dict = {}
    for d, types in rec:
        found[(_name(d), repr(types))] = (d, types)
    return list(found.values())


def build_one(controller: str, out: str) -> float:
    """Compile the entry points of ``controller``'s runs into the extension module file ``out``.

    Parameters
    ----------
    controller : str
        Controller whose runs' entry points are compiled.
    out : str
        The extension module file to write.
    """
    from numba import types as nbt
    from numba.pycc import CC

    t0 = time.perf_counter()
    entries = _record(controller)
    name = Path(out).name.split(".")[0]
    cc = CC(name)
    cc.output_file = Path(out).name
    cc.target_cpu = "host"
    exports = []
    for i, (d, types) in enumerate(entries):
        ename = f"f{i}"
        cc.export(ename, _signature(d, types))(d.py_func)
        exports.append({"name": ename, "dispatcher": _name(d), "args": repr(types)})
    index = json.dumps({"key": source_key(), "exports": exports})
    cc.export("index", nbt.unicode_type())(_const(index))
    import tempfile

    tmp = tempfile.mkdtemp(prefix="flexjoint-aot-", dir=str(Path(out).parent))
    cc.output_dir = tmp  # then renamed into place: a process using the old file keeps its copy
    try:
        cc.compile()
        os.replace(Path(tmp) / Path(out).name, out)
    finally:
        import shutil

        shutil.rmtree(tmp, ignore_errors=True)
    return time.perf_counter() - t0


def _signature(dispatcher, types):
    """The full numba signature (with the return type) of ``dispatcher`` for ``types``.

    By compiling it with the JIT first (into the build's numba cache): the pycc compile of the
    export then links the compiled callees instead of compiling them again."""
    dispatcher.compile(types)
    return dispatcher.overloads[tuple(types)].signature


def _const(text: str):
    ns: dict = {}
    exec(f"def index():\n    return {text!r}\n", ns)  # noqa: S102 - a literal, written here
    return ns["index"]


def build(out_dir: str, driver: str, workers: int = 2) -> dict:
    """Build every module of :data:`MODULES` into ``out_dir`` (``workers`` processes).

    ``driver``: the module whose ``main(["_one", CONTROLLER, FILE])`` registers the workloads and
    builds one module (:func:`build_one`) in a process of its own. When every module built, numba's
    cache of the builders (their JIT compiles of the workloads) is shipped into ``out_dir``
    (:func:`flexjoint.compiler.jit_cache.ship`).

    Parameters
    ----------
    out_dir : str
        Directory the modules are written into (the package directory).
    driver : str
        Module whose ``main(["_one", CONTROLLER, FILE])`` registers the workloads and builds one
        module (e.g. ``flexjoint.experiments.aot_build``).
    workers : int
        Number of build processes.
    """
    import subprocess
    from concurrent.futures import ThreadPoolExecutor
    import sysconfig

    import tempfile

    suffix = sysconfig.get_config_var("EXT_SUFFIX")
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, FLEXJOINT_IDLE_CORES="0")  # the builders use the cores (no warm-up helper)
    tmp = None
    if "NUMBA_CACHE_DIR" not in env:  # one JIT cache for the builders (compile claims share it)
        tmp = tempfile.TemporaryDirectory(prefix="flexjoint-aot-")
        env["NUMBA_CACHE_DIR"] = tmp.name

    def one(mod):
        out = str(Path(out_dir) / f"{mod}{suffix}")
        t0 = time.perf_counter()
        code = (f"import sys; sys.path.insert(0, {str(_PKG.parent)!r}); from {driver} import main; "
                "sys.exit(main())")  # (a path: pip's build environment drops PYTHONPATH)
        r = subprocess.run([sys.executable, "-c", code, "_one", MODULES[mod], out], capture_output=True, text=True,
                           env=env)
        return mod, r.returncode, time.perf_counter() - t0, r.stderr[-3000:]

    order = ["_aot_adaptive", "_aot_cascaded", "_aot_pid"]  # longest first
    try:
        with ThreadPoolExecutor(max_workers=max(1, workers)) as ex:
            results = list(ex.map(one, order))
        if all(rc == 0 for _m, rc, _dt, _err in results):
            # the JIT compiles of the workloads (numba's cache) go into the package too
            from . import jit_cache

            shipped = jit_cache.ship(env["NUMBA_CACHE_DIR"], str(_PKG), out_dir)
            print(f"numba's cache of the build: {shipped} functions shipped", flush=True)
    finally:
        if tmp is not None:
            tmp.cleanup()
    return {m: {"rc": rc, "wall_s": round(dt, 1), "stderr": err if rc else ""} for m, rc, dt, err in results}
