"""``python -m formation_model``: the ``formation`` command line."""

import sys

from .cli import main

sys.exit(main())
