"""``python -m flexjoint`` = the ``flexjoint`` command."""

import sys

try:
    from .cli import _exit_interrupted, main
except (KeyboardInterrupt, ImportError) as e:  # Ctrl-C while the command is still loading
    c = e
    while c is not None and not isinstance(c, KeyboardInterrupt):  # (an extension's init interrupted)
        c = c.__cause__ or c.__context__
    if c is None:
        raise
    import os

    print("Interrupted while starting; nothing was written.", file=sys.stderr, flush=True)
    os._exit(130)  # (sys.exit here can turn into a kill by SIGINT, status -2)

code = main(sys.argv[1:])
if code == 130:
    _exit_interrupted()
sys.exit(code)
