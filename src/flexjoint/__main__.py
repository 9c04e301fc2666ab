"""``python -m flexjoint`` = the ``flexjoint`` command."""

import sys

from .cli import main

sys.exit(main())
