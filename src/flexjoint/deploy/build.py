"""``flexjoint deploy``: a run configuration's controller as a standalone C library.

What is written to ``DIR`` (docs/deploy.md explains the whole path):

- ``libflexjoint_controller.so``: the controller's step compiled from the simulator's kernels
  (:mod:`flexjoint.deploy.kernelobj`) linked with ``csrc/flexjoint_controller.c``;
- ``flexjoint_controller.h``: its C API;
- ``controller.params`` (+ ``trajectory.f64``): gains, model, options, filter settings and the
  built-in trajectory, in the format of :mod:`flexjoint.deploy.params`;
- ``flexjoint-rt``: the real-time UDP runner (``csrc/flexjoint_rt.c``), when it builds;
- ``README.md``: how to call the library.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["DeployError", "Deployment", "deploy", "deploy_controller", "kernel_key", "robot_sha256", "prebuild",
           "build_shipped", "CSRC", "LIBRARY", "HEADER", "PARAMS", "TRAJECTORY", "RUNNER", "PREBUILT",
           "SHIPPED_CONTROLLERS"]

CSRC = Path(__file__).with_name("csrc")
LIBRARY = "libflexjoint_controller.so"
HEADER = "flexjoint_controller.h"
PARAMS = "controller.params"
TRAJECTORY = "trajectory.f64"
RUNNER = "flexjoint-rt"
#: the kernel objects built when flexjoint is installed (``setup.py``, :func:`build_shipped`); a
#: deployment uses one when its name and kernel key match, else the cache (:func:`kernel_object`)
PREBUILT = Path(__file__).with_name("prebuilt")
#: the controllers whose objects ``pip install`` builds
SHIPPED_CONTROLLERS = ("pid", "cascaded", "adaptive")


class DeployError(ValueError):
    """A configuration cannot be deployed, or the C toolchain failed (the message says which)."""


@dataclass(frozen=True)
class Deployment:
    """What :func:`deploy` wrote."""

    out: Path
    library: Path
    header: Path
    params: Path
    runner: Path | None
    controller: str
    robot: str
    n: int
    rate_hz: float
    trajectory_samples: int
    build_s: float


def _package_root() -> Path:
    return Path(__file__).resolve().parent.parent


def kernel_key() -> str:
    """SHA-256 of every source the compiled step depends on, numba/llvmlite versions and the host CPU.

    A params file carries the key of the library it was written for; a library refuses a params
    file of another key (another flexjoint version: the packed layout may differ)."""
    import llvmlite
    import numba
    import llvmlite.binding as llvm

    h = hashlib.sha256()
    root = _package_root()
    files = [root / "deploy" / "kernelobj.py"]
    for sub in ("compiler", "control", "robot", "sim"):
        d = root / sub
        if d.is_dir():
            files += sorted(d.rglob("*.py"))
    for p in files:
        h.update(str(p.relative_to(root)).encode())
        h.update(p.read_bytes())
    h.update(f"{numba.__version__} {llvmlite.__version__} {np.__version__} {sys.version}".encode())
    h.update(llvm.get_host_cpu_name().encode())
    h.update(llvm.get_host_cpu_features().flatten().encode())
    return h.hexdigest()


def robot_sha256(model) -> str:
    """Identity of a nominal robot model: SHA-256 of its name, tree, J, K and friction parameters.

    Parameters
    ----------
    model : RobotModel
        The controller's nominal robot.

    Returns
    -------
    str
        64 hex digits.
    """
    h = hashlib.sha256(model.name.encode())
    t = model.tree
    for f in ("parent", "R0", "p0", "axis", "mass", "com", "Ic", "gravity"):
        h.update(np.ascontiguousarray(getattr(t, f)).tobytes())
    for a in (model.J, model.K, model.friction.packed()):
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    return h.hexdigest()


def _cache_dir() -> Path:
    d = os.environ.get("FLEXJOINT_DEPLOY_CACHE")
    if d:
        p = Path(d)
    else:
        p = Path(tempfile.gettempdir()) / f"flexjoint-{os.getuid()}" / "deploy"
    p.mkdir(parents=True, exist_ok=True)
    return p


def kernel_object(kernel, key: str, out: Path | None = None) -> Path:
    """The object file of ``kernel``'s deployed step: the one built at install time, else the
    cache's (built once per kernel and key).

    Parameters
    ----------
    kernel : numba dispatcher
        ``CompiledStep.kernel`` of a controller.
    key : str
        :func:`kernel_key`.
    out : Path, optional
        Build into this directory instead (what :func:`build_shipped` does).
    """
    if out is None:
        pre = PREBUILT / _object_name(kernel, key)
        if pre.exists():
            return pre
    path = (Path(out) if out is not None else _cache_dir()) / _object_name(kernel, key)
    if path.exists():
        return path
    from .kernelobj import emit_object, make_step

    disp, sig = make_step(kernel)
    tmp = path.with_suffix(f".tmp{os.getpid()}")
    emit_object(disp, sig, tmp)
    os.replace(tmp, path)
    return path


def _object_name(kernel, key: str) -> str:
    py = kernel.py_func
    name = f"{py.__module__}.{py.__name__}".replace(".", "_")
    return f"{name}-{key[:20]}.o"


def _have_object(kernel, key: str, out: Path | None) -> bool:
    if out is not None:
        return (Path(out) / _object_name(kernel, key)).exists()
    return (PREBUILT / _object_name(kernel, key)).exists() or (_cache_dir() / _object_name(kernel, key)).exists()


def _build_by_name(module: str, name: str, key: str, out: str | None) -> str:
    import importlib

    return str(kernel_object(getattr(importlib.import_module(module), name), key, None if out is None else Path(out)))


def prebuild(kernels, jobs: int = 2, out=None) -> list[Path]:
    """Build the objects of several controllers' kernels in parallel processes (fills the cache).

    Parameters
    ----------
    kernels : sequence of numba dispatchers
        ``CompiledStep.kernel`` of each controller (module-level functions).
    jobs : int
        Worker processes.
    out : path, optional
        Build into this directory (default: the cache; objects built at install time are used).

    Returns
    -------
    list of Path
        The object files, in the order given.
    """
    import concurrent.futures as cf
    import importlib
    import multiprocessing as mp

    key = kernel_key()
    out = None if out is None else Path(out)
    todo = []
    for k in kernels:
        py = k.py_func
        mod = importlib.import_module(py.__module__)
        if not _have_object(k, key, out) and getattr(mod, py.__name__, None) is k:
            todo.append((py.__module__, py.__name__))
    if len(todo) > 1 and jobs > 1:
        with cf.ProcessPoolExecutor(min(jobs, len(todo)), mp_context=mp.get_context("spawn")) as ex:
            list(ex.map(_build_by_name, *zip(*todo), [key] * len(todo), [None if out is None else str(out)] * len(todo)))
    return [kernel_object(k, key, out) for k in kernels]


def build_shipped(out=PREBUILT, jobs: int = 2) -> list[Path]:
    """Build the kernel object of every shipped controller (:data:`SHIPPED_CONTROLLERS`) into ``out``.

    What ``pip install`` runs (``setup.py``, into the package's :data:`PREBUILT`), so that a first
    ``flexjoint deploy`` does not wait for the compiler. An object is used only while its kernel
    key (:func:`kernel_key`: the sources, numba/llvmlite versions, the host CPU) matches.

    Parameters
    ----------
    out : path
        The directory to write (created).
    jobs : int
        Worker processes.

    Returns
    -------
    list of Path
        The object files.
    """
    from ..control import make_controller
    from ..robot import load_robot

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    m = load_robot("miro3")  # (the kernel is the controller's; robot, gains and options are data)
    return prebuild([make_controller(c, m).compiled().kernel for c in SHIPPED_CONTROLLERS], jobs=jobs, out=out)


def _cc() -> str:
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if not cc:
        raise DeployError("no C compiler: install gcc (or set CC)")
    return cc


def _run(cmd, what):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise DeployError(f"{what} failed ({' '.join(map(str, cmd))}):\n{r.stderr.strip()}")


def _cstr(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def link_library(obj: Path, out: Path, *, robot: str, robot_sha: str, controller: str, key: str) -> Path:
    """Link the kernel object with the C part into ``out/libflexjoint_controller.so``."""
    lib = out / LIBRARY
    tmp = out / (LIBRARY + ".tmp")
    cmd = [_cc(), "-O2", "-fPIC", "-shared", "-std=c11", "-D_GNU_SOURCE", "-Wall", "-o", str(tmp),
           f"-DFJ_ROBOT={_cstr(robot)}", f"-DFJ_ROBOT_SHA={_cstr(robot_sha)}", f"-DFJ_CONTROLLER={_cstr(controller)}",
           f"-DFJ_KERNEL_KEY={_cstr(key)}", "-I", str(CSRC), str(CSRC / "flexjoint_controller.c"), str(obj),
           "-Wl,--no-undefined", "-Wl,-z,now", "-lm", "-lc"]
    _run(cmd, "linking the controller library")
    os.replace(tmp, lib)
    return lib


def deploy_controller(ctrl, model, out, *, sensors, trajectory=None, duration=None, controller_name=None,
                      config_text: str | None = None) -> Deployment:
    """Deploy a constructed controller (and optionally its trajectory) into ``out``.

    Parameters
    ----------
    ctrl : Controller
        A flexjoint controller with a compiled step (pid, cascaded, adaptive).
    model : RobotModel
        Its nominal model (the robot identity written into the library and the params).
    out : path
        Output directory (created).
    sensors : SensorConfig
        The scenario's sensors: the library applies their *processing* (filtered differences of
        θ and τ with ``dtheta_cutoff_hz`` / ``dtau_cutoff_hz``); ``derivatives="exact"`` is refused.
    trajectory : Trajectory, optional
        The built-in trajectory (``fj_step(..., ref=NULL, ...)``), sampled at the controller's
        period over ``duration``; None: the caller always passes ``ref``.
    duration : float, optional
        Length of the built-in trajectory [s] (default: the trajectory's).
    controller_name : str, optional
        Name written into the library and params (default: ``ctrl.name``).
    config_text : str, optional
        The configuration, copied into the params file as a comment.

    Returns
    -------
    Deployment
    """
    import time

    from . import params as PF

    t0 = time.perf_counter()
    if sensors.derivatives != "filtered":
        raise DeployError(f"sensors.derivatives = {sensors.derivatives!r}: a deployed controller differentiates its "
                          "measurements (filtered differences); use a scenario with derivatives = 'filtered' "
                          "(e.g. paper)")
    if ctrl.model is not model and robot_sha256(ctrl.model) != robot_sha256(model):
        raise DeployError("the controller was built for another robot model")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cstep = ctrl.compiled()
    name = controller_name or getattr(ctrl, "name", type(ctrl).__name__)
    key = kernel_key()
    rsha = robot_sha256(model)
    ctrl.reset(0.0)
    obj = kernel_object(cstep.kernel, key)
    link_library(obj, out, robot=model.name, robot_sha=rsha, controller=name, key=key)
    shutil.copyfile(CSRC / "flexjoint_controller.h", out / HEADER)
    samples = 0
    if trajectory is not None:
        if duration is None:
            duration = trajectory.duration
        if duration is None or not np.isfinite(duration) or duration <= 0:
            raise DeployError("the built-in trajectory needs a finite duration (give duration in the config)")
        samples = int(round(duration * ctrl.rate_hz))
    PF.write_params(out / PARAMS, ctrl, cstep, model=model, robot_sha=rsha, key=key, name=name, sensors=sensors,
                    trajectory=trajectory, samples=samples, config_text=config_text)
    runner = None
    try:
        from .runtime import build_runner

        runner = build_runner(out)
    except (ImportError, DeployError) as e:  # the library stands alone; the runner is optional
        print(f"warning: flexjoint-rt not built: {e}", file=sys.stderr)
    from .readme import write_readme

    write_readme(out, ctrl=ctrl, model=model, name=name)
    return Deployment(out, out / LIBRARY, out / HEADER, out / PARAMS, runner, name, model.name, int(model.n),
                      float(ctrl.rate_hz), samples, time.perf_counter() - t0)


def deploy(config, out) -> Deployment:
    """``flexjoint deploy CONFIG.toml --out DIR``: the configuration's controller, its measurement
    processing and its trajectory as a C library in ``DIR`` (see the module docstring).

    Parameters
    ----------
    config : path
        A run configuration (as for ``flexjoint simulate``).
    out : path
        The output directory (created).

    Returns
    -------
    Deployment

    Raises
    ------
    flexjoint.experiments.config.ConfigError
        Invalid configuration (names the file and field).
    DeployError
        Not deployable (exact derivatives, no finite duration) or the C toolchain failed.
    """
    from ..experiments.config import load_config, resolve_config
    from ..experiments.runner import build_run

    config = Path(config)
    cfg = load_config(config)
    exp, job, mapping, model = resolve_config(cfg, str(config), base_dir=config.resolve().parent)
    plant, ctrl, traj, sc, sensors, rate, u_max = build_run(job)
    return deploy_controller(ctrl, ctrl.model, out, sensors=sensors, trajectory=traj, duration=job.duration,
                             controller_name=job.key.controller, config_text=config.read_text())
