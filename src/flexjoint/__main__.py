"""``python -m flexjoint`` = the ``flexjoint`` command."""

import sys

try:
    from .cli import _exit_interrupted, main
except KeyboardInterrupt:  # Ctrl-C while the command is still loading
    import os

    print("Interrupted while starting; nothing was written.", file=sys.stderr, flush=True)
    os._exit(130)  # (sys.exit here can turn into a kill by SIGINT, status -2)

code = main(sys.argv[1:])
if code == 130:
    _exit_interrupted()
sys.exit(code)
