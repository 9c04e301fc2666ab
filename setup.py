"""Build step of flexjoint: the ahead-of-time compiled kernels (``flexjoint.compiler.aot``).

Everything else is in ``pyproject.toml``. ``build_ext`` compiles the entry points of flexjoint's
runs with ``numba.pycc`` into ``flexjoint/_aot_*.so`` (about 2 minutes on 2 cores), so that the
first run after ``pip install`` does not wait for numba's compiler (numba's cache of that build goes
into the package too: ``flexjoint.compiler.jit_cache``), and the deployable step of
each controller into ``flexjoint/deploy/prebuilt/*.o`` (about 1-2 minutes), so that the first
``flexjoint deploy`` does not either. It is optional: if it fails (or ``FLEXJOINT_BUILD_KERNELS=0``),
the install goes on and runs and deployments compile on first use, as numba always does.
"""

import os
import shutil
import subprocess
import sys
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

ROOT = Path(__file__).resolve().parent

def _aot_modules():
    """flexjoint.compiler.aot.MODULES, read from the file (importing the package needs its dependencies)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("_flexjoint_aot", ROOT / "src" / "flexjoint" / "compiler" / "aot.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return list(mod.MODULES)


MODULES = _aot_modules()


class BuildKernels(build_ext):
    def run(self):
        if os.environ.get("FLEXJOINT_BUILD_KERNELS", "1") == "0":
            print("flexjoint: FLEXJOINT_BUILD_KERNELS=0, kernels not built (compiled on first use)")
            return
        out = Path(self.get_ext_fullpath(self.extensions[0].name)).parent
        out.mkdir(parents=True, exist_ok=True)
        # (pip's isolated build environment drops PYTHONPATH from sys.path: the path goes in the code)
        code = f"import sys; sys.path.insert(0, {str(ROOT / 'src')!r}); from flexjoint.experiments.aot_build import main; sys.exit(main())"
        print(f"flexjoint: compiling the kernels ahead of time into {out} (about 2 min) ...", flush=True)
        r = subprocess.run([sys.executable, "-c", code, "build", "--out", str(out)], cwd=str(ROOT))
        if r.returncode != 0:
            print("flexjoint: WARNING: the ahead-of-time kernels did not build; runs compile on first use",
                  flush=True)
            for name in MODULES:  # a partial build is not shipped
                Path(self.get_ext_fullpath(f"flexjoint.{name}")).unlink(missing_ok=True)
        # the deployable controller objects (flexjoint.deploy.build.build_shipped): `flexjoint deploy`
        # then links in seconds instead of compiling (about 1-2 min on 2 cores)
        pre = out / "deploy" / "prebuilt"
        code = (f"import sys; sys.path.insert(0, {str(ROOT / 'src')!r}); from flexjoint.deploy.build import build_shipped; "
                "print('\\n'.join(map(str, build_shipped(sys.argv[1]))))")
        print(f"flexjoint: compiling the deployable controllers into {pre} (about 1-2 min) ...", flush=True)
        r = subprocess.run([sys.executable, "-c", code, str(pre)], cwd=str(ROOT))
        if r.returncode != 0:
            print("flexjoint: WARNING: the deployable controllers did not build; `flexjoint deploy` compiles them "
                  "on first use", flush=True)
            shutil.rmtree(pre, ignore_errors=True)

    def get_outputs(self):
        return [p for p in super().get_outputs() if Path(p).exists()]


setup(
    ext_modules=[Extension(f"flexjoint.{name}", sources=[], optional=True) for name in MODULES],
    cmdclass={"build_ext": BuildKernels},
)
