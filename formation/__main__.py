"""``python -m formation``: the ``formation`` command line."""

import sys

from .entry import script

sys.exit(script())
