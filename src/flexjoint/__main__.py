"""``python -m flexjoint`` = the ``flexjoint`` command."""

import sys

try:
    from .cli import main
except KeyboardInterrupt:  # Ctrl-C while the command is still loading
    print("Interrupted while starting; nothing was written.", file=sys.stderr)
    sys.exit(130)

sys.exit(main())
