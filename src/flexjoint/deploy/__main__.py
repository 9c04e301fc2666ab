"""``python -m flexjoint.deploy deploy CONFIG.toml --out DIR`` and ``python -m flexjoint.deploy
robot-sim CONFIG.toml --port P [--duration S] [--out DIR] [--wait S]``: the same as ``flexjoint deploy``
and ``flexjoint robot-sim`` (docs/deploy.md), except that ``robot-sim --out DIR`` here writes the run
only (``flexjoint report DIR`` builds its report). Exit 0 ok; 1 the robot's controller stopped talking;
2 bad input (one line naming what is wrong); 3 no controller within ``--wait``."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path


def main(argv=None) -> int:
    """Command line of :mod:`flexjoint.deploy` (see the module docstring).

    Parameters
    ----------
    argv : list of str, optional
        Arguments (default: ``sys.argv[1:]``).
    """
    ap = argparse.ArgumentParser(prog="python -m flexjoint.deploy", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    d = sub.add_parser("deploy", help="compile CONFIG's controller into a C library in DIR")
    d.add_argument("config", type=Path)
    d.add_argument("--out", type=Path, required=True)
    r = sub.add_parser("robot-sim", help="CONFIG's plant and sensors as a real-time UDP robot on 127.0.0.1")
    r.add_argument("config", type=Path)
    r.add_argument("--port", type=int, required=True)
    r.add_argument("--duration", type=float, default=None)
    r.add_argument("--out", type=Path, default=None)
    r.add_argument("--wait", type=float, default=60.0)
    r.add_argument("--spin-us", type=float, default=0.0)
    a = ap.parse_args(argv)

    def fail(msg):
        print(f"error: {msg}", file=sys.stderr)
        return 2

    from ..experiments.config import ConfigError

    if not a.config.is_file():
        return fail(f"{a.config}: no such configuration file")
    if a.cmd == "deploy":
        from .build import DeployError, deploy

        try:
            dep = deploy(a.config, a.out)
        except (ConfigError, DeployError) as e:
            return fail(str(e))
        print(f"Deployed {dep.controller} on {dep.robot} ({dep.n} joints, {dep.rate_hz:g} Hz) in {dep.build_s:.1f} s: "
              f"{dep.out}/")
        return 0
    if not 0 < a.port < 65536:
        return fail(f"--port: expected 1..65535, got {a.port}")
    if a.duration is not None and (not math.isfinite(a.duration) or a.duration <= 0):
        return fail(f"--duration: expected a positive number of seconds, got {a.duration}")
    if not math.isfinite(a.wait) or a.wait < 30:
        return fail(f"--wait: expected at least 30 seconds, got {a.wait}")
    from .robot_sim import run_robot_sim

    try:
        info = run_robot_sim(a.config, a.port, duration=a.duration, out=a.out, wait_s=a.wait, spin_us=a.spin_us,
                             log=lambda s: print(s, flush=True))
    except ConfigError as e:
        return fail(str(e))
    except TimeoutError as e:
        print(str(e), file=sys.stderr)
        return 3
    except OSError as e:
        return fail(f"--port {a.port}: {e}")
    print(f"robot-sim: {info['status']}, {info['samples']} samples; {info['message']}")
    if a.out is not None:
        print(f"The run is in {info['run_dir']}; `flexjoint report {a.out}` builds its report.")
    return 0 if info["status"] == "ok" else 1


if __name__ == "__main__":
    sys.exit(main())
