"""``python -m formation``: the ``formation`` command line."""

import sys

from .entry import main

sys.exit(main())
