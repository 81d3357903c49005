"""Sub-commands of the ``palmgrasp`` CLI, one module each (see :mod:`planner.cli`)."""
