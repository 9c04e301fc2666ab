"""numba's cache of the build, shipped in the package (flexjoint.compiler.jit_cache): loaded, not
compiled, by the installed files (new modification times, same content); compiled again when the
function's file is edited."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from flexjoint.compiler import aot, jit_cache

SRC = '''
from numba import njit


@njit(cache=True)
def twice(x):
    return 2.0 * x
'''
# calls the function; prints numba's cache hits and misses (compiles) of it
CALL = ("import sys; sys.path.insert(0, sys.argv[1]); from pkgx.sub.k import twice; twice(1.5); "
        "s = twice.stats; print(sum(s.cache_hits.values()), sum(s.cache_misses.values()))")


def _run(root, env):
    r = subprocess.run([sys.executable, "-c", CALL, str(root)], capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0, r.stderr
    return r.stdout.split()


def _built_and_installed(tmp_path):
    """Build: compile into a NUMBA_CACHE_DIR and ship into the build's copy of the package; then
    'install' that copy with every file written anew (as pip does: new modification times)."""
    src = tmp_path / "src" / "pkgx"
    (src / "sub").mkdir(parents=True)
    for p in (src / "__init__.py", src / "sub" / "__init__.py"):
        p.write_text("")
    (src / "sub" / "k.py").write_text(SRC)
    cache = tmp_path / "cache"
    assert _run(src.parent, dict(os.environ, NUMBA_CACHE_DIR=str(cache))) == ["0", "1"]  # compiled
    build = tmp_path / "build" / "pkgx"
    for p in sorted(src.rglob("*.py")):
        (build / p.relative_to(src)).parent.mkdir(parents=True, exist_ok=True)
        (build / p.relative_to(src)).write_bytes(p.read_bytes())
    assert jit_cache.ship(str(cache), str(src), str(build)) == 1
    assert jit_cache.shipped(str(build)) == ["sub/__pycache__/k.twice-5.py311.nbi"]
    inst = tmp_path / "site" / "pkgx"
    for p in sorted(build.rglob("*")):
        if p.is_file():
            (inst / p.relative_to(build)).parent.mkdir(parents=True, exist_ok=True)
            (inst / p.relative_to(build)).write_bytes(p.read_bytes())
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}  # numba's in-tree cache
    return inst, env


def test_the_shipped_cache_is_loaded_instead_of_compiled(tmp_path):
    inst, env = _built_and_installed(tmp_path)
    assert _run(inst.parent, env) == ["1", "0"]  # a cache hit, no compile


def test_an_edited_file_compiles_again(tmp_path):
    inst, env = _built_and_installed(tmp_path)
    (inst / "sub" / "k.py").write_text(SRC.replace("2.0 * x", "3.0 * x"))
    assert _run(inst.parent, env) == ["0", "1"]


def test_a_stale_index_is_not_shipped(tmp_path):
    src = tmp_path / "src" / "pkgx"
    src.mkdir(parents=True)
    (src / "__init__.py").write_text("")
    (src / "k.py").write_text(SRC)
    cache = tmp_path / "cache"
    code = "import sys; sys.path.insert(0, sys.argv[1]); from pkgx.k import twice; twice(1.5)"
    subprocess.run([sys.executable, "-c", code, str(src.parent)], check=True, env=dict(os.environ, NUMBA_CACHE_DIR=str(cache)))
    (src / "k.py").write_text(SRC + "# edited after the compile\n")
    out = tmp_path / "build" / "pkgx"
    out.mkdir(parents=True)
    (out / "k.py").write_text(SRC + "# edited after the compile\n")
    assert jit_cache.ship(str(cache), str(src), str(out)) == 0


def test_the_install_ships_the_step_entries_it_built():
    """In a `pip install` (FLEXJOINT_REQUIRE_AOT=1 in CI): each controller's step entry, for the
    types Controller.step() gives it, is in numba's cache (the JIT reference of test_aot's step
    test loads instead of compiling)."""
    if not jit_cache.shipped():
        if os.environ.get("FLEXJOINT_REQUIRE_AOT") == "1":
            pytest.fail("FLEXJOINT_REQUIRE_AOT=1 but the install ships no numba cache (_jit_cache.json)")
        pytest.skip("no shipped numba cache here (a source tree or FLEXJOINT_BUILD_KERNELS=0)")
    import numpy as np

    from flexjoint import load_robot
    from flexjoint.compiler.warmup import is_cached
    from flexjoint.control import make_controller
    from flexjoint.control.base import as_measurement_buffer
    from flexjoint.sim import Measurement

    robot = load_robot("miro3")
    m = Measurement.from_arrays(np.asarray(robot.q_home, float), np.zeros(3), np.zeros(3), np.zeros(3), 0.0)
    pkg = Path(jit_cache.__file__).resolve().parents[1]
    assert all((pkg / p).is_file() for p in jit_cache.shipped())
    for name in ("pid", "cascaded", "adaptive"):
        c = make_controller(name, robot)
        args = (c._pk.buf, c._pk.ints, as_measurement_buffer(m, 3), np.zeros((5, 3)))
        assert is_cached(type(c)._entry, aot._argtypes(args)), name
