"""``python -m flexjoint`` = the ``flexjoint`` command."""

import sys

from ._ctrlc import caused_by_ctrl_c

try:
    from .cli import main
    from .cli.common import exit_done, exit_interrupted
except (KeyboardInterrupt, ImportError) as e:  # Ctrl-C while the command is still loading
    if not caused_by_ctrl_c(e):
        raise
    from ._ctrlc import flush_and_exit

    print("Interrupted while starting; nothing was written.", file=sys.stderr)
    flush_and_exit(130)  # (sys.exit here can turn into a kill by SIGINT, status -2)

code = main(sys.argv[1:])
if code == 130:
    exit_interrupted()
exit_done(code)  # no interpreter teardown: a Ctrl-C now gives a message and 130, never a kill (-2)
