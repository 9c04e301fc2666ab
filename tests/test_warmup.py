"""Cold start (flexjoint.compiler.warmup): the helper process compiles exactly the ``_advance`` signature
the run then uses, so the run loads it from the cache and compiles it no second time. (With the
ahead-of-time kernels switched off, FLEXJOINT_AOT=0: with them, nothing compiles.)"""

import json
import os
import subprocess
import sys
import time

import pytest

from flexjoint.compiler import warmup

_SCRIPT = r"""
import json
from flexjoint.robot import load_robot
from flexjoint.sim.plant import Plant
from flexjoint.sim.loop import simulate, _advance
from flexjoint.compiler import warmup
from flexjoint.control.simple import ConstantGravityPD
from flexjoint.trajectory import periodic

m = load_robot("miro3")
res = simulate(Plant(m), ConstantGravityPD(m), periodic(m.q_home, duration=0.01), 0.01)
d = warmup._claims_dir()
print(json.dumps({
    "hits": sum(_advance._cache_hits.values()), "misses": sum(_advance._cache_misses.values()),
    "sigs": len(_advance.signatures), "status": res.status,
    "done": sorted(p.name for p in d.iterdir() if p.suffix == ".done"),
    "loader_left": "load_overload" in _advance._cache.__dict__,
}))
"""


def _cold_run(tmp_path, script=_SCRIPT, timeout=600, **env):
    """``script`` in a fresh process on an empty numba cache (JIT only); its last line as JSON."""
    e = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"), FLEXJOINT_IDLE_CORES="1", FLEXJOINT_AOT="0", **env)
    p = subprocess.run([sys.executable, "-c", script], env=e, capture_output=True, text=True, timeout=timeout)
    assert p.returncode == 0, p.stderr[-3000:]
    return json.loads(p.stdout.strip().splitlines()[-1])


def test_helper_compiles_the_advance_the_run_uses(tmp_path):
    r = _cold_run(tmp_path)
    assert r["status"] == "ok"
    assert r["done"]  # claims were taken and finished (the helper's _advance among them)
    # the run found _advance in the cache (the helper's signature is the run's): no compile here
    assert r["hits"] == 1 and r["misses"] == 0 and r["sigs"] == 1
    assert not r["loader_left"]


_SCRIPT_C2 = r"""
import json
from flexjoint.experiments.paper import get_experiments
from flexjoint.experiments.spec import expand_runs
from flexjoint.experiments import prefill
from flexjoint.sim.loop import _advance
from flexjoint.robot.rbd.jets import fused_jet

jobs, _ = expand_runs(get_experiments(), "paper")
prefill._prefill_one(next(j for j in jobs if j.key.controller == "cascaded"), 4)
lit = [s for s in fused_jet.signatures if "True" in str(s[5])]
print(json.dumps({
    "jet_hits": sum(fused_jet._cache_hits.values()), "jet_misses": sum(fused_jet._cache_misses.values()),
    "n_true": len(lit), "adv_hits": sum(_advance._cache_hits.values()),
    "adv_misses": sum(_advance._cache_misses.values()),
}))
"""


@pytest.mark.slow
def test_helper_compiles_c2s_slotine_li_jet(tmp_path):
    """C2 (cascaded): the helper compiles fused_jet's sym=True specialisation and _advance with
    the signatures C2's kernel uses; this process compiles only sym=False (via link_signals)."""
    r = _cold_run(tmp_path, _SCRIPT_C2, timeout=900)
    assert r["n_true"] == 1 and r["jet_hits"] == 1 and r["jet_misses"] == 1
    assert r["adv_hits"] == 1 and r["adv_misses"] == 0


_SCRIPT_C3 = r"""
import json
from flexjoint.experiments.paper import get_experiments
from flexjoint.experiments.spec import expand_runs
from flexjoint.experiments import prefill
from flexjoint.sim.loop import _advance
from flexjoint.robot.rbd import slotine_li_regressor_jet_into as rj

jobs, _ = expand_runs(get_experiments(), "paper")
prefill._prefill_one(next(j for j in jobs if j.key.controller == "adaptive"), 4)
print(json.dumps({
    "hits": sum(rj._cache_hits.values()), "misses": sum(rj._cache_misses.values()), "sigs": len(rj.signatures),
    "adv_hits": sum(_advance._cache_hits.values()), "adv_misses": sum(_advance._cache_misses.values()),
}))
"""


@pytest.mark.slow
def test_helper_compiles_c3s_regressor_jet(tmp_path):
    """C3 (adaptive): the helper compiles the regressor jet and _advance with C3's signatures."""
    r = _cold_run(tmp_path, _SCRIPT_C3, timeout=900)
    assert r["sigs"] == 1 and r["hits"] == 1 and r["misses"] == 0
    assert r["adv_hits"] == 1 and r["adv_misses"] == 0


@pytest.mark.slow
def test_without_helper_the_run_compiles_advance(tmp_path):
    r = _cold_run(tmp_path, FLEXJOINT_PARALLEL_COMPILE="0")
    assert r["status"] == "ok" and r["done"] == []
    assert r["hits"] == 0 and r["misses"] == 1


def test_pending_claims(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    d = warmup._claims_dir()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    c = d / "a.claim"
    c.write_text(str(dead.pid))
    t0 = time.monotonic()
    assert warmup.Pending(c).wait(timeout=30) is False  # owner gone, nothing done: give up at once
    assert time.monotonic() - t0 < 5
    (d / "a.done").write_text("ok")
    assert warmup.Pending(c).wait(timeout=30) is True
    z = subprocess.Popen([sys.executable, "-c", "pass"])  # exited, not reaped (a zombie owner)
    time.sleep(1.0)
    (d / "z.claim").write_text(str(z.pid))
    assert warmup.Pending(d / "z.claim").wait(timeout=30) is False
    z.wait()
    c2 = d / "b.claim"
    c2.write_text(str(os.getpid()))  # alive owner, never done: times out
    assert warmup.Pending(c2).wait(timeout=0.3) is False


def test_no_helper_without_an_idle_core(monkeypatch):
    monkeypatch.setenv("FLEXJOINT_IDLE_CORES", "0")
    from flexjoint.sim.loop import _advance
    from flexjoint.sim.plant import plant_workspace

    class Run:  # a cold, cacheable runner
        overloads = {}
        _cache = _advance._cache

    monkeypatch.setattr(warmup, "has_cache_entries", lambda d: False)
    assert warmup.prepare_runner(Run(), _advance, _advance, plant_workspace, ()) is None


def test_switch_off(monkeypatch):
    monkeypatch.setenv("FLEXJOINT_PARALLEL_COMPILE", "0")
    assert not warmup.enabled()
    from flexjoint.sim.loop import _advance

    assert warmup.compile_elsewhere((_advance, ())) is None


def test_numba_itself_is_not_patched():
    """The compile claims live in the caches of flexjoint's own compiled functions: importing the
    simulator and the controllers changes nothing of numba's classes or of another user's cache."""
    import inspect

    from numba import njit
    from numba.core import caching

    import flexjoint.control.cascaded  # noqa: F401
    from flexjoint.sim.loop import _advance

    for cls in (caching.Cache, caching.FunctionCache):
        for name in ("load_overload", "save_overload"):
            assert inspect.getmodule(getattr(cls, name)).__name__.startswith("numba"), (cls, name)
    assert not getattr(caching.Cache, "_flexjoint_claims", False)

    @njit(cache=True)
    def mine(x):
        return x + 1

    assert type(mine._cache) is caching.FunctionCache  # a user's function: numba's own cache
    assert isinstance(_advance._cache, caching.FunctionCache) and type(_advance._cache) is not caching.FunctionCache
