"""``python -m fc``: the same as the ``fc`` command (which bash and zsh shadow with their builtin)."""

import sys

from fc.cli import main

sys.exit(main())
