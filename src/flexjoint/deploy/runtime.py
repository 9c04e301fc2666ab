"""Build ``flexjoint-rt``, the real-time UDP runner, from its shipped C source (``csrc/flexjoint_rt.c``).

The runner links the deployed library next to it (``-rpath $ORIGIN``); the robot protocol is
``csrc/fj_protocol.h`` (docs/deploy.md). Constants shared with :mod:`flexjoint.deploy.robot_sim`:
"""

from __future__ import annotations

import os
from pathlib import Path

from .build import CSRC, LIBRARY, RUNNER, DeployError, _cc, _run

__all__ = ["build_runner", "max_losses", "LOSS_TIME_S", "MIN_LOSSES"]

#: the runner trips after k consecutive lost STATE packets, k = max(MIN_LOSSES, LOSS_TIME_S / T)
#: (``--max-losses`` overrides): Franka's rule of 20 lost packets at 1 kHz, i.e. 20 ms; 60 at 3 kHz
LOSS_TIME_S = 0.020
MIN_LOSSES = 20


def max_losses(period_s: float) -> int:
    """The runner's default k for a controller period ``period_s``.

    Parameters
    ----------
    period_s : float
        Controller period [s].
    """
    return max(MIN_LOSSES, int(round(LOSS_TIME_S / period_s)))


def build_runner(out) -> Path:
    """Compile ``out/flexjoint-rt`` against ``out/libflexjoint_controller.so``.

    Parameters
    ----------
    out : path
        The deployment directory.

    Returns
    -------
    Path
        The runner.
    """
    out = Path(out)
    if not (out / LIBRARY).exists():
        raise DeployError(f"{out / LIBRARY}: missing (deploy the library first)")
    tmp = out / (RUNNER + ".tmp")
    cmd = [_cc(), "-O2", "-std=c11", "-D_GNU_SOURCE", "-Wall", "-I", str(CSRC), "-o", str(tmp),
           str(CSRC / "flexjoint_rt.c"), "-L", str(out), "-l:" + LIBRARY, "-Wl,-rpath,$ORIGIN", "-lm", "-pthread"]
    _run(cmd, "building flexjoint-rt")
    os.replace(tmp, out / RUNNER)
    return out / RUNNER
