"""Optional dependencies: what needs them, and the one line that says so when they are missing.

``pip install palmgrasp`` (or ``pip install .``) brings everything that plans, checks and
shows grasps. The figures (``palmgrasp bench`` and ``examples/paper_figure8.py``) need
the ``plots`` extra (matplotlib); the screenshots need playwright, which the ``test``
extra brings; the physics check (``palmgrasp simulate``, :mod:`planner.sim`) the ``sim``
extra (MuJoCo); the pick (``palmgrasp pick``, :mod:`planner.pick`) the ``motion`` extra
(toppra, OMPL); a Dask scheduler (``palmgrasp map --scheduler``) the ``batch`` extra.
:func:`require` imports such a module, or raises :class:`MissingExtraError`,
a :class:`~planner.exceptions.PlannerError` whose one-line message names the extra to
install (the CLI prints it and exits with status 2).
"""

from __future__ import annotations

import importlib
from types import ModuleType

from .exceptions import PlannerError

__all__ = ["EXTRAS", "MissingExtraError", "require"]

EXTRAS = {"matplotlib": "plots", "playwright": "test", "mujoco": "sim", "toppra": "motion", "ompl": "motion",
          "dask": "batch"}
"""Optional top-level module -> the extra of ``pyproject.toml`` that installs it."""


class MissingExtraError(PlannerError):
    """An optional dependency is not installed.

    Attributes:
        module: The module that could not be imported.
        extra: The extra that installs it (``pip install 'palmgrasp[<extra>]'``).
    """

    def __init__(self, module: str, extra: str, what: str) -> None:
        super().__init__(f"{what} needs {module}, which is not installed: pip install 'palmgrasp[{extra}]' "
                         f"(or pip install {module})")
        self.module = module
        self.extra = extra


def require(module: str, what: str) -> ModuleType:
    """Import the optional ``module`` (its top-level package a key of :data:`EXTRAS`, e.g.
    ``dask.distributed``) for ``what`` needs it.

    Raises:
        MissingExtraError: It cannot be imported; the message says what needs it and how
            to install it.
    """
    try:
        return importlib.import_module(module)
    except ImportError as e:
        top = module.split(".")[0]
        raise MissingExtraError(top, EXTRAS[top], what) from e
