"""Reading input files: one document reader and one field reader for every file palmgrasp takes.

:func:`read_document` is the one place that reads an input file (robot setups, problems,
the poses of ``palmgrasp check``): it reads at most :data:`MAX_BYTES`, decodes UTF-8,
parses TOML or JSON, bounds the nesting depth and refuses integers too large for a
float, and turns every failure into the caller's typed error naming the file.

:class:`Fields` then reads one key at a time from the parsed document and validates it
(numbers through :mod:`planner.validation`), so that every error names the file and the
full key path, with the valid choices or keys and a "did you mean" where there is one::

    /home/me/carton.toml: box.size_m[1]: must be > 0 m, got -0.4
    /home/me/carton.toml: obstacles[2].positon_m: unknown key (did you mean 'position_m'?); allowed keys here: ...

The error class is the caller's: a subclass of :class:`~planner.exceptions.InputError`
gets ``field = "{file}: {key}"`` and ``message``; any other
:class:`~planner.exceptions.PlannerError` (e.g. :class:`~planner.exceptions.RobotError`)
gets the single message ``"{file}: {key}: {message}"``. Both print the same line.

Example, reading a problem-like file::

    from planner.fields import Fields, read_document

    BOX_KEYS = ("size_m", "position_m", "rpy_rad")
    doc = Fields(read_document(path, what="problem file"), path)
    doc.allowed(("mu", "palm_radius_m", "box", "obstacles", "table_height_m"))
    mu = doc.number("mu", positive=True)                       # required, finite, > 0
    radius = doc.number("palm_radius_m", positive=True, unit="m")
    table = doc.number("table_height_m", None)                 # optional: None when absent
    box = doc.table("box").allowed(BOX_KEYS)
    size = box.vector("size_m", 3, positive=True, unit="m")    # (sx, sy, sz), each > 0
    position = box.vector("position_m", 3)                     # three finite numbers
    rpy = box.vector("rpy_rad", 3, (0.0, 0.0, 0.0))            # optional, default returned as given
    for obstacle in doc.tables("obstacles"):                   # [[obstacles]]: keys obstacles[i]....
        obstacle.allowed(BOX_KEYS)
        obstacle.vector("size_m", 3, positive=True, unit="m")
"""

from __future__ import annotations

import difflib
import json
import os
import re
import tomllib
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, Final

import numpy as np

from .exceptions import InputError, PlannerError
from .validation import as_integer, as_number, clip, describe, short_repr

__all__ = ["MAX_BYTES", "MAX_DEPTH", "REQUIRED", "Fields", "close_matches", "did_you_mean", "is_dir", "is_file",
           "key_path", "make_error", "parse_document", "read_document"]

MAX_BYTES: Final = 1_000_000
"""Largest input file read [bytes] (the built-in files are a few kB)."""
MAX_DEPTH: Final = 32
"""Deepest nesting of tables and arrays accepted (the built-in formats need 6)."""

_FORMATS = {".toml": "TOML", ".json": "JSON"}
_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+\Z")
_KEY_CHARS = 40
_PATH_CHARS = 120


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


REQUIRED: Final = _Required()
"""Default of the :class:`Fields` methods: the key must be present."""


def make_error(error: type[PlannerError], where: str, key: str, message: str) -> PlannerError:
    """The ``error`` for ``key`` (a key path, ``""`` for the whole file) of the file ``where``."""
    if len(key) > _PATH_CHARS:  # e.g. 32 levels of nesting: keep its start and its end
        key = f"{key[:_PATH_CHARS // 2 - 3]}...{key[-_PATH_CHARS // 2:]}"
    where = clip(str(where))  # a path: on one line, at most 200 characters
    field = f"{where}: {key}" if key else where
    if issubclass(error, InputError):
        return error(field, message)
    return error(f"{field}: {message}")


def key_path(prefix: str, key: str | int) -> str:
    """``prefix`` extended by a table key (``a.b``) or an array index (``a[2]``), for messages.

    A key that is not a bare TOML key is quoted (``arms."left arm"``) and a long one cut,
    so a message stays on one short line whatever the file holds.
    """
    if isinstance(key, int):
        return f"{prefix}[{key}]"
    part = key if _BARE_KEY.match(key) else json.dumps(key, ensure_ascii=False)
    if len(part) > _KEY_CHARS:
        part = part[:_KEY_CHARS - 3] + "..."
    return f"{prefix}.{part}" if prefix else part


# --------------------------------------------------------------------------------------
# Documents


def is_file(path: Path) -> bool:
    """``path.is_file()``, False (not an error) for a name the system refuses: too long, a NUL byte."""
    try:
        return path.is_file()
    except (OSError, ValueError):
        return False


def is_dir(path: Path) -> bool:
    """``path.is_dir()``, False (not an error) for a name the system refuses."""
    try:
        return path.is_dir()
    except (OSError, ValueError):
        return False


def read_document(path: str | os.PathLike, *, what: str = "input file",
                  error: type[PlannerError] = InputError) -> dict[str, Any]:
    """Read an input file into a plain dict.

    The format follows the suffix, case-insensitively: ``.toml`` is TOML, ``.json`` is
    JSON; any other suffix is refused (a YAML file read as TOML would only give a
    confusing syntax error). The file is read as bytes, at most :data:`MAX_BYTES`, and
    decoded as UTF-8 (a leading byte-order mark is dropped); then see
    :func:`parse_document`.

    Args:
        path: The file.
        what: What the file is, for the messages (``"robot setup"``, ``"problem file"``).
        error: The error class raised (see the module docstring for the message format).

    Returns:
        The document: dicts, lists, str, int, float, bool and TOML dates and times.

    Raises:
        PlannerError: ``error``, naming the file: the path is not a path, the file is
            missing, a folder, unreadable (permission, I/O error), larger than
            :data:`MAX_BYTES`, has another suffix, is not UTF-8 (with the byte offset), or
            see :func:`parse_document`.
    """
    if not isinstance(path, str | os.PathLike):
        raise make_error(error, repr(path), "", f"expected a file path, got {describe(path)}")
    file = Path(path)
    kind = _FORMATS.get(file.suffix.lower())
    if kind is None:
        raise make_error(error, str(file), "", f"expected a .toml or .json file, got {file.name!r}")
    try:
        with file.open("rb") as f:
            data = f.read(MAX_BYTES + 1)
    except FileNotFoundError as e:
        raise make_error(error, str(file), "", "no such file") from e
    except IsADirectoryError as e:
        raise make_error(error, str(file), "", f"is a folder, not a {what}") from e
    except OSError as e:
        raise make_error(error, str(file), "", f"cannot read: {e.strerror or e}") from e
    except ValueError as e:  # e.g. a NUL character in the path
        raise make_error(error, repr(str(file)), "", f"cannot read: {e}") from e
    if len(data) > MAX_BYTES:
        raise make_error(error, str(file), "", f"larger than {MAX_BYTES:,} bytes, the limit for a {what}")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise make_error(error, str(file), "", f"not valid UTF-8 at byte offset {e.start} ({e.reason})") from e
    return parse_document(text.removeprefix("\ufeff"), str(file), kind=kind, error=error)


def parse_document(text: str, where: str, *, kind: str = "TOML",
                   error: type[PlannerError] = InputError) -> dict[str, Any]:
    """Parse TOML or JSON text into a plain dict, with the checks of :func:`read_document`.

    JSON keys must be unique, as in TOML. The nesting of tables and arrays is bounded by
    :data:`MAX_DEPTH` (deeper input is refused, never a ``RecursionError``), and an
    integer too large for a float is refused with its key, so that later code can walk,
    print and convert the document safely.

    Args:
        text: The document.
        where: The file name (or ``"built-in example"``) used in the messages.
        kind: ``"TOML"`` or ``"JSON"``.
        error: The error class raised.

    Raises:
        PlannerError: ``error``: a syntax error (with the parser's line and column), a
            duplicate JSON key, a JSON document that is not an object, nesting deeper than
            :data:`MAX_DEPTH`, or an integer too large for a float (naming its key).
        ValueError: ``kind`` is neither ``"TOML"`` nor ``"JSON"`` (a programming error).
    """
    if kind not in ("TOML", "JSON"):
        raise ValueError(f"kind must be 'TOML' or 'JSON', got {kind!r}")
    try:
        doc = tomllib.loads(text) if kind == "TOML" else json.loads(text, object_pairs_hook=_unique_keys)
    except RecursionError as e:
        raise make_error(error, where, "", f"not valid {kind}: nested too deeply") from e
    except ValueError as e:  # TOMLDecodeError, JSONDecodeError, a duplicate key, a 5000-digit integer
        raise make_error(error, where, "", f"not valid {kind}: {_one_line(e)}") from e
    if not isinstance(doc, dict):
        raise make_error(error, where, "", f"expected a table/object at the top level, got {type(doc).__name__}")
    _check_tree(doc, where, error)
    return doc


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"duplicate key {short_repr(key)}")
        out[key] = value
    return out


def _one_line(e: Exception) -> str:
    text = " ".join(str(e).split())
    return text if len(text) <= 200 else text[:197] + "..."


def _check_tree(doc: dict[str, Any], where: str, error: type[PlannerError]) -> None:
    """Depth and integer range of every value, iteratively (no recursion on hostile input)."""
    stack: list[tuple[Any, str, str | int | None, int]] = [(doc, "", None, 0)]  # value, parent path, key, depth
    while stack:
        value, parent, key, depth = stack.pop()
        if isinstance(value, dict | list):
            path = parent if key is None else key_path(parent, key)
            if depth >= MAX_DEPTH:
                raise make_error(error, where, path, f"nested deeper than {MAX_DEPTH} levels")
            items = value.items() if isinstance(value, dict) else enumerate(value)
            stack.extend((v, path, k, depth + 1) for k, v in items)
        elif isinstance(value, int) and not isinstance(value, bool):
            try:
                float(value)
            except OverflowError as e:
                raise make_error(error, where, key_path(parent, key),  # type: ignore[arg-type]
                                 f"integer too large for a float, got {describe(value)}") from e


# --------------------------------------------------------------------------------------
# Fields


class Fields:
    """Reads and validates the keys of one table of a document; errors name the file and key.

    Every reading method takes the key, then a ``default``: without one the key is
    required (an absent key is an error ``missing (required)``); with one, an absent key
    returns the default exactly as given (``None`` included) and a present key is
    validated. Values are returned as plain Python values (tuples for lists).

    Args:
        data: The table (a mapping), e.g. from :func:`read_document`.
        where: The file (or ``"built-in example"``), first in every message.
        error: The error class raised (see the module docstring).
        prefix: The key path of this table in the document (``""`` at the top level).

    Raises:
        PlannerError: ``error``: ``data`` is not a mapping.
    """

    def __init__(self, data: Mapping[str, Any], where: str | os.PathLike, *,
                 error: type[PlannerError] = InputError, prefix: str = "") -> None:
        self.where = os.fspath(where) if isinstance(where, os.PathLike) else str(where)
        self.error_class = error
        self.prefix = prefix
        if not isinstance(data, Mapping):
            raise make_error(error, self.where, prefix, f"expected a table, got {describe(data)}")
        self._data = data

    # the table itself ------------------------------------------------------------------

    def __contains__(self, key: object) -> bool:
        return key in self._data

    def __iter__(self) -> Iterator[str]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def path(self, key: str | int | tuple[str | int, ...] | None = None) -> str:
        """The full key path of ``key`` in this table.

        ``key`` is a key, an array index, a tuple of them for a value deeper down
        (``("locked", "head_pan")``, ``("package_dirs", 0)``), or None for the table itself.
        """
        parts = () if key is None else key if isinstance(key, tuple) else (key,)
        path = self.prefix
        for part in parts:
            path = key_path(path, part)
        return path

    def error(self, key: str | int | tuple[str | int, ...] | None, message: str) -> PlannerError:
        """The error for ``key`` (as for :meth:`path`) of this table; the caller raises it."""
        return make_error(self.error_class, self.where, self.path(key), message)

    def allowed(self, keys: Sequence[str]) -> Fields:
        """Check that every key of the table is one of ``keys``; returns ``self``.

        Raises:
            PlannerError: The first unknown key, with a case-insensitive "did you mean"
                and the allowed keys.
        """
        for key in self._data:
            if key not in keys:
                raise self.error(key, f"unknown key{did_you_mean(key, keys)}; allowed keys here: "
                                      f"{', '.join(keys)}")
        return self

    def raw(self, key: str, default: Any = REQUIRED) -> Any:
        """The value of ``key`` as read, unvalidated.

        Raises:
            PlannerError: ``key`` is absent and has no default.
        """
        if key in self._data:
            return self._data[key]
        if default is REQUIRED:
            raise self.error(key, "missing (required)")
        return default

    def validate(self, key: str, check: Callable[..., Any], *args: Any, context: str = "") -> Any:
        """``check(*args, field)`` with its :class:`InputError` raised as this reader's error for ``key``.

        ``check`` is a :mod:`planner.validation`-style function whose last argument is
        the field name, e.g. ``fields.validate("matrix", as_transform, T)``.

        Args:
            key: The key the checked value came from.
            check: The check; its return value is returned.
            *args: Its arguments before the field name.
            context: Put before the check's message (``"not a rigid transform"``).

        Raises:
            PlannerError: ``check`` raised :class:`InputError`.
        """
        try:
            return check(*args, self.path(key))
        except InputError as e:
            raise self.error(key, f"{context}: {e.message}" if context else e.message) from e

    # values ----------------------------------------------------------------------------

    def string(self, key: str, default: Any = REQUIRED, *, allow_empty: bool = False) -> str:
        """A string; blank (empty or only spaces) only with ``allow_empty``."""
        if key not in self._data:
            return self.raw(key, default)
        return self._string(self._data[key], key, allow_empty)

    def boolean(self, key: str, default: Any = REQUIRED) -> bool:
        """``true`` or ``false``."""
        value = self.raw(key, default)
        if key in self._data and not isinstance(value, bool):
            raise self.error(key, f"expected true or false, got {describe(value)}")
        return value

    def integer(self, key: str, default: Any = REQUIRED, *, minimum: int | None = None,
                maximum: int | None = None) -> int:
        """An integer (not a bool, not ``2.0``) in ``[minimum, maximum]``."""
        if key not in self._data:
            return self.raw(key, default)
        return self.validate(key, lambda v, field: as_integer(v, field, minimum=minimum, maximum=maximum),
                             self._data[key])

    def number(self, key: str, default: Any = REQUIRED, *, positive: bool = False, nonnegative: bool = False,
               within: tuple[float, float] | None = None, allow_inf: bool = False, unit: str = "") -> float:
        """A real number as a float: strict (no bool, str, bytes, complex), finite, within the bounds.

        Args:
            key: The key.
            default: Returned as given when ``key`` is absent; required without it.
            positive: Require ``> 0``.
            nonnegative: Require ``>= 0``.
            within: Require ``lower <= value <= upper``.
            allow_inf: Accept ``inf`` and ``-inf`` (never NaN).
            unit: Named in a bound's message (``"must be > 0 m"``).

        The checks are those of :func:`planner.validation.as_number`.
        """
        if key not in self._data:
            return self.raw(key, default)
        bounds = {"positive": positive, "nonnegative": nonnegative, "within": within, "allow_inf": allow_inf,
                  "unit": unit}
        return self._number(self._data[key], key, bounds)

    def vector(self, key: str, length: int | None = None, default: Any = REQUIRED, *, what: str = "",
               positive: bool = False, nonnegative: bool = False, within: tuple[float, float] | None = None,
               allow_inf: bool = False, unit: str = "") -> tuple[float, ...]:
        """A list of numbers, each checked like :meth:`number` and named ``key[i]`` in errors.

        Args:
            key: The key.
            length: The required number of entries (any number for None).
            default: Returned as given when ``key`` is absent; required without it.
            what: Said after the expected length (``" (x, y, z [m])"``).
            positive, nonnegative, within, allow_inf, unit: As for :meth:`number`, for every entry.
        """
        if key not in self._data:
            return self.raw(key, default)
        bounds = {"positive": positive, "nonnegative": nonnegative, "within": within, "allow_inf": allow_inf,
                  "unit": unit}
        return self._vector(self._data[key], key, length, what, bounds)

    def matrix(self, key: str, rows: int, cols: int, default: Any = REQUIRED) -> np.ndarray:
        """A list of ``rows`` lists of ``cols`` finite numbers as a new float array; rows are ``key[i]``."""
        if key not in self._data:
            return self.raw(key, default)
        value = self._data[key]
        if not isinstance(value, list | tuple) or len(value) != rows:
            raise self.error(key, f"expected {rows} rows of {cols} numbers, got {describe(value)}")
        entries = self._child(key)
        return np.array([entries._vector(row, i, cols, "", {}) for i, row in enumerate(value)], dtype=float)

    def choice(self, key: str, choices: Sequence[str], default: Any = REQUIRED) -> str:
        """One of the strings ``choices`` (the error lists them, with a "did you mean")."""
        if key not in self._data:
            return self.raw(key, default)
        return self._choice(self._data[key], key, choices)

    def names(self, key: str, default: Any = REQUIRED, *, non_empty: bool = False, length: int | None = None,
              choices: Sequence[str] | None = None) -> tuple[str, ...]:
        """A list of distinct non-blank strings (names of joints, links, faces, ...).

        Args:
            key: The key.
            default: Returned as given when ``key`` is absent; required without it.
            non_empty: At least one name.
            length: Exactly this many names.
            choices: Each name must be one of these.
        """
        if key not in self._data:
            return self.raw(key, default)
        value = self._data[key]
        if not isinstance(value, list | tuple):
            raise self.error(key, f"expected a list of names, got {describe(value)}")
        if non_empty and not value:
            raise self.error(key, "must list at least one name")
        if length is not None and len(value) != length:
            raise self.error(key, f"expected {length} names, got {len(value)}")
        entries = self._child(key)
        out = tuple(entries._choice(v, i, choices) if choices is not None else entries._string(v, i, False)
                    for i, v in enumerate(value))
        seen: set[str] = set()
        for name in out:
            if name in seen:
                raise self.error(key, f"{short_repr(name)} is listed twice")
            seen.add(name)
        return out

    def table(self, key: str, default: Any = REQUIRED, *, what: str = "") -> Fields:
        """The table at ``key`` as a reader whose keys are prefixed ``key.``.

        Args:
            key: The key.
            default: For an absent key: a mapping is read as the table (``{}`` gives an
                empty reader), anything else (``None``) is returned as given; required
                without it.
            what: Said after "expected a table" (``" joint = value"``).
        """
        if key not in self._data and not isinstance(default, Mapping):
            return self.raw(key, default)
        return self._table(self.raw(key, default), key, what)

    def tables(self, key: str, default: Any = ()) -> tuple[Fields, ...]:
        """An array of tables (``[[key]]`` in TOML) as readers prefixed ``key[i].``; optional (``()``)."""
        value = self.raw(key, default)
        if not isinstance(value, list | tuple):
            raise self.error(key, f"expected an array of tables ([[{self.path(key)}]]), got {describe(value)}")
        entries = self._child(key)
        return tuple(entries._table(v, i, "") for i, v in enumerate(value))

    # shared by the methods above (keys may be array indices) -----------------------------

    def _child(self, key: str | int) -> Fields:
        """An empty reader at ``key``'s path: it names the entries of an array in errors."""
        return Fields({}, self.where, error=self.error_class, prefix=self.path(key))

    def _table(self, value: Any, key: str | int, what: str) -> Fields:
        if not isinstance(value, Mapping):
            raise self.error(key, f"expected a table{what}, got {describe(value)}")
        return Fields(value, self.where, error=self.error_class, prefix=self.path(key))

    def _string(self, value: Any, key: str | int, allow_empty: bool) -> str:
        if not isinstance(value, str):
            raise self.error(key, f"expected a string, got {describe(value)}")
        if not allow_empty and not value.strip():
            raise self.error(key, "must not be empty")
        return value

    def _choice(self, value: Any, key: str | int, choices: Sequence[str]) -> str:
        if isinstance(value, str) and value in choices:
            return value
        got = short_repr(value) if isinstance(value, str) else describe(value)
        hint = did_you_mean(value, choices) if isinstance(value, str) else ""
        raise self.error(key, f"must be one of {', '.join(map(repr, choices))}, got {got}{hint}")

    def _number(self, value: Any, key: str | int, bounds: dict[str, Any]) -> float:
        return self.validate(key, lambda v, field: as_number(v, field, **bounds), value)

    def _vector(self, value: Any, key: str | int, length: int | None, what: str,
                bounds: dict[str, Any]) -> tuple[float, ...]:
        if not isinstance(value, list | tuple):
            raise self.error(key, f"expected a list of numbers, got {describe(value)}")
        if length is not None and len(value) != length:
            raise self.error(key, f"expected {length} values{what}, got {len(value)}")
        entries = self._child(key)
        return tuple(entries._number(v, i, bounds) for i, v in enumerate(value))


def close_matches(word: str, choices: Sequence[str], n: int = 1) -> list[str]:
    """The (at most ``n``) ``choices`` closest to ``word``, ignoring case.

    Close spellings first (``"BAXTER"`` finds ``"baxter"``, ``"baxtr"`` too), then choices
    that contain the word or are contained in it (``"ur5"`` finds ``"dual_ur5"``).
    """
    if not isinstance(word, str) or not word:
        return []
    lowered = {c.lower(): c for c in reversed(choices)}
    key = word.lower()
    close = difflib.get_close_matches(key, list(lowered), n=n)
    close += [c for c in lowered if c not in close and len(key) >= 2 and (key in c or c in key)]
    return [lowered[c] for c in close[:n]]


def did_you_mean(word: str, choices: Sequence[str]) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``choices`` (:func:`close_matches`); ``""`` if none is close."""
    close = close_matches(word, choices)
    return f" (did you mean {close[0]!r}?)" if close else ""
