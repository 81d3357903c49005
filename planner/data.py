"""Where the built-in robot setups (``robots/``) and problems (``problems/``) live.

In a wheel they are shipped inside the package as ``planner/_data/<kind>`` (see
``pyproject.toml``); in a source checkout they are the top-level folders of the repo.
"""

from __future__ import annotations

from pathlib import Path

_PACKAGE_DIR = Path(__file__).resolve().parent


def data_dir(kind: str) -> Path:
    """Folder of the built-in ``"robots"`` or ``"problems"`` files.

    Raises:
        FileNotFoundError: If neither the installed nor the source-checkout folder exists
            (a broken installation, not a user error).
    """
    if kind not in ("robots", "problems"):
        raise ValueError(f"kind must be 'robots' or 'problems', got {kind!r}")
    for candidate in (_PACKAGE_DIR / "_data" / kind, _PACKAGE_DIR.parent / kind):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(f"palmgrasp's built-in {kind}/ folder is missing from {_PACKAGE_DIR}")
