"""``python -m formation``: the ``formation`` command line."""

import sys

from .cli import main

sys.exit(main())
