"""``python -m planner`` runs the ``palmgrasp`` command line."""

import sys

from .cli import main

sys.exit(main())
