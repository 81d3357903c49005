"""Tests of planner.fields: reading input files and their keys, and every error it raises.

Every error must be the caller's typed error, on one line, naming the file and (for a
key) the full key path. The property tests (hypothesis, derandomized, a few hundred
examples) feed random bytes and random nested documents and accept nothing but the
typed error.
"""

from __future__ import annotations

import errno
import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planner.exceptions import InputError, RobotError
from planner.fields import MAX_BYTES, MAX_DEPTH, REQUIRED, Fields, key_path, parse_document, read_document
from planner.transforms import as_transform

PROPERTY = settings(derandomize=True, max_examples=200, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


def write(tmp_path: Path, name: str, content: str | bytes) -> Path:
    path = tmp_path / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content, encoding="utf-8")
    return path


def fails(call, where: str, key: str, fragment: str, error: type = InputError) -> str:
    """``call()`` raises ``error`` on one line, starting ``"{where}: {key}: "``, containing ``fragment``."""
    with pytest.raises(error) as info:
        call()
    message = str(info.value)
    start = f"{where}: {key}: " if key else f"{where}: "
    assert message.startswith(start), (start, message)
    assert fragment in message, (fragment, message)
    assert "\n" not in message
    if isinstance(info.value, InputError):
        assert info.value.field == (f"{where}: {key}" if key else where)
    return message


# --------------------------------------------------------------------------------------
# read_document


def test_toml_and_json_documents_read_alike(tmp_path):
    doc = {"mu": 0.5, "box": {"size_m": [0.3, 0.4, 0.3]}, "obstacles": [{"size_m": [1, 2, 3]}]}
    toml = write(tmp_path, "p.toml", 'mu = 0.5\n[box]\nsize_m = [0.3, 0.4, 0.3]\n[[obstacles]]\nsize_m = [1, 2, 3]\n')
    assert read_document(toml) == doc
    assert read_document(write(tmp_path, "p.JSON", json.dumps(doc))) == doc  # suffix case-insensitive
    assert read_document(write(tmp_path, "bom.toml", b"\xef\xbb\xbfmu = 1\n")) == {"mu": 1}


def test_a_value_that_is_not_a_path():
    fails(lambda: read_document(3), "3", "", "expected a file path, got int 3")  # type: ignore[arg-type]


def test_another_suffix_is_refused(tmp_path):
    path = write(tmp_path, "p.yaml", "mu: 1\n")
    fails(lambda: read_document(path), str(path), "", "expected a .toml or .json file, got 'p.yaml'")


def test_missing_file_and_folder(tmp_path):
    fails(lambda: read_document(tmp_path / "none.toml"), str(tmp_path / "none.toml"), "", "no such file")
    (tmp_path / "dir.toml").mkdir()
    fails(lambda: read_document(tmp_path / "dir.toml", what="problem file"), str(tmp_path / "dir.toml"), "",
          "is a folder, not a problem file")


@pytest.mark.parametrize(("error", "fragment"), [
    (PermissionError(errno.EACCES, "Permission denied"), "cannot read: Permission denied"),
    (OSError(errno.EIO, "Input/output error"), "cannot read: Input/output error"),
])
def test_unreadable_file(tmp_path, monkeypatch, error, fragment):
    path = write(tmp_path, "p.toml", "mu = 1\n")
    real_open = Path.open

    def deny(self, *args, **kwargs):  # chmod does not stop root, so fail the read here
        if self == path:
            raise error
        return real_open(self, *args, **kwargs)

    monkeypatch.setattr(Path, "open", deny)
    fails(lambda: read_document(path, error=RobotError), str(path), "", fragment, RobotError)


def test_a_nul_character_in_the_path():
    fails(lambda: read_document("bad\0name.toml"), "'bad\\x00name.toml'", "", "cannot read: embedded null byte")


def test_a_file_larger_than_the_limit(tmp_path):
    path = write(tmp_path, "big.toml", "# " + "x" * MAX_BYTES + "\n")
    fails(lambda: read_document(path, what="robot setup"), str(path), "",
          "larger than 1,000,000 bytes, the limit for a robot setup")


def test_a_file_that_is_not_utf8(tmp_path):
    path = write(tmp_path, "p.toml", b'mu = 1\nname = "caf\xe9"\n')
    fails(lambda: read_document(path), str(path), "", "not valid UTF-8 at byte offset 18 (invalid continuation")


@pytest.mark.parametrize(("name", "content", "fragment"), [
    ("p.toml", "mu = = 1\n", "not valid TOML: Invalid value (at line 1, column 6)"),
    ("p.toml", "mu = 1\nmu = 2\n", "not valid TOML: Cannot overwrite a value"),
    ("p.toml", "mu = " + "9" * 5000 + "\n", "not valid TOML: Exceeds the limit (4300 digits)"),
    ("p.json", "{\"mu\": }", "not valid JSON: Expecting value: line 1 column 8"),
    ("p.json", '{"mu": 1, "mu": 2}', "not valid JSON: duplicate key 'mu'"),
    ("p.json", "[1, 2]", "expected a table/object at the top level, got list"),
])
def test_syntax_errors_name_the_file(tmp_path, name, content, fragment):
    path = write(tmp_path, name, content)
    fails(lambda: read_document(path), str(path), "", fragment)


@pytest.mark.parametrize(("kind", "text"), [("TOML", "a = " + "[" * 100_000), ("JSON", "[" * 100_000),
                                            ("JSON", '{"a":' * 100_000)])
def test_nesting_past_the_recursion_limit_is_an_error_not_a_recursion_error(kind, text):
    fails(lambda: parse_document(text, "deep", kind=kind), "deep", "", f"not valid {kind}: nested too deeply")


def test_nesting_deeper_than_the_limit_names_the_key():
    ok = "a = " + "[" * (MAX_DEPTH - 1) + "]" * (MAX_DEPTH - 1)
    assert parse_document(ok, "w")  # exactly the limit
    deep = "a = " + "[" * MAX_DEPTH + "]" * MAX_DEPTH
    fails(lambda: parse_document(deep, "w"), "w", "a" + "[0]" * (MAX_DEPTH - 1), f"nested deeper than {MAX_DEPTH}")
    long_keys = '{"key_of_thirty_characters_____": ' * (MAX_DEPTH + 1) + "1" + "}" * (MAX_DEPTH + 1)
    with pytest.raises(InputError, match=r"^w: key_of_thirty.*\.\.\..*_____: nested deeper") as info:
        parse_document(long_keys, "w", kind="JSON")
    assert len(str(info.value)) < 200  # the key path (about 1000 characters) is cut in the middle


def test_an_integer_too_large_for_a_float_names_its_key():
    fails(lambda: parse_document(f"[box]\nsize_m = [1, 2, {10**400}]\n", "p.toml"), "p.toml", "box.size_m[2]",
          "integer too large for a float, got int 1000")
    assert parse_document(f"n = {2**1000}", "p.toml")["n"] == 2**1000  # below the float limit


def test_parse_document_kind_is_checked():
    with pytest.raises(ValueError, match="kind must be 'TOML' or 'JSON', got 'YAML'"):
        parse_document("", "x", kind="YAML")


# --------------------------------------------------------------------------------------
# Fields: key paths, messages, error classes

DOC = {
    "description": "a test", "blank": "  ", "mu": 0.5, "n": 7, "flag": True, "text_number": "0.5",
    "box": {"size_m": [0.3, -0.4, 0.3], "position_m": [0.75, True, 0.1], "Rpy_rad": [0, 0, 0]},
    "obstacles": [{"size_m": [1, 2, 3]}, 5], "faces": ["+y", "+y"], "grasp": "Inside-out",
    "matrix": [[1, 0], [0, "x"]], "left arm\n": 1,
}


def fields(error: type = InputError) -> Fields:
    return Fields(DOC, "p.toml", error=error)


def test_key_paths_are_dotted_indexed_quoted_and_short():
    assert key_path("", "box") == "box" and key_path("box", "size_m") == "box.size_m"
    assert key_path("obstacles", 2) == "obstacles[2]" and key_path("arms", "left-arm") == "arms.left-arm"
    assert key_path("arms", "left arm\n") == 'arms."left arm\\n"'
    assert key_path("", "k" * 100) == "k" * 37 + "..."
    f = fields()
    assert f.table("box").path("size_m") == "box.size_m"
    assert f.path(("arms", "left", "locked", "head_pan")) == "arms.left.locked.head_pan"


def test_input_error_and_robot_error_print_the_same_line():
    a = fails(lambda: fields().number("description"), "p.toml", "description", "expected a number, got str")
    b = fails(lambda: fields(RobotError).number("description"), "p.toml", "description", "expected a number",
              RobotError)
    assert a == b == "p.toml: description: expected a number, got str 'a test'"


def throw(error: Exception):
    raise error


def test_error_for_the_table_itself_and_for_a_deeper_key():
    box = fields().table("box")
    fails(lambda: throw(box.error(None, "not both")), "p.toml", "box", "not both")
    fails(lambda: throw(box.error(("limits", "j", 1), "bad")), "p.toml", "box.limits.j[1]", "bad")
    fails(lambda: throw(Fields(DOC, "p.toml").error(None, "whole file")), "p.toml", "", "whole")


def test_a_reader_of_something_that_is_not_a_table():
    fails(lambda: Fields([1], "p.json", prefix="x"), "p.json", "x", "expected a table, got list [1]")  # type: ignore[arg-type]


def test_iteration_membership_and_raw():
    box = fields().table("box")
    assert list(box) == ["size_m", "position_m", "Rpy_rad"] and len(box) == 3 and "size_m" in box
    assert box.raw("size_m") == [0.3, -0.4, 0.3] and box.raw("colour", None) is None
    fails(lambda: box.raw("colour"), "p.toml", "box.colour", "missing (required)")


def test_unknown_keys_suggest_the_right_one_ignoring_case():
    box = fields().table("box")
    fails(lambda: box.allowed(("size_m", "position_m", "rpy_rad")), "p.toml", "box.Rpy_rad",
          "unknown key (did you mean 'rpy_rad'?); allowed keys here: size_m, position_m, rpy_rad")
    fails(lambda: Fields({"colour": 1}, "p.toml").allowed(("mu", "box")), "p.toml", "colour",
          "unknown key; allowed keys here: mu, box")
    fails(lambda: Fields({"MU": 1}, "p.toml").allowed(("mu",)), "p.toml", "MU", "(did you mean 'mu'?)")
    assert box.allowed(("size_m", "position_m", "Rpy_rad")) is box


def test_missing_required_key_and_defaults_returned_as_given():
    f = fields()
    for read in (f.string, f.boolean, f.integer, f.number, f.table, f.names, f.raw, lambda k: f.vector(k, 3),
                 lambda k: f.matrix(k, 4, 4), lambda k: f.choice(k, ("a",))):
        fails(lambda read=read: read("absent"), "p.toml", "absent", "missing (required)")
    sentinel = object()
    assert f.number("absent", None) is None and f.vector("absent", 3, sentinel) is sentinel
    assert f.string("absent", "") == "" and f.boolean("absent", False) is False and f.integer("absent", 3) == 3
    assert f.choice("absent", ("a",), "a") == "a" and f.names("absent", ()) == ()
    assert f.matrix("absent", 4, 4, None) is None and f.tables("absent") == ()
    assert f.table("absent", None) is None and len(f.table("absent", {})) == 0
    assert f.table("absent", {}).path("x") == "absent.x"
    assert REQUIRED is not None and repr(REQUIRED) == "REQUIRED"


def test_strings():
    f = fields()
    assert f.string("description") == "a test" and f.string("blank", allow_empty=True) == "  "
    fails(lambda: f.string("mu"), "p.toml", "mu", "expected a string, got float 0.5")
    fails(lambda: f.string("blank"), "p.toml", "blank", "must not be empty")


def test_booleans():
    assert fields().boolean("flag") is True
    fails(lambda: fields().boolean("n"), "p.toml", "n", "expected true or false, got int 7")


def test_integers():
    f = fields()
    assert f.integer("n", minimum=1, maximum=7) == 7
    fails(lambda: f.integer("mu"), "p.toml", "mu", "expected an integer, got float 0.5")
    fails(lambda: f.integer("flag"), "p.toml", "flag", "expected an integer, got bool True")
    fails(lambda: f.integer("n", maximum=6), "p.toml", "n", "must be <= 6, got 7")


def test_numbers_are_strict_and_bounded():
    f = fields()
    assert f.number("mu", positive=True) == 0.5 and f.number("n", within=(0, 10)) == 7.0
    fails(lambda: f.number("text_number"), "p.toml", "text_number", "expected a number, got str '0.5'")
    fails(lambda: f.number("flag"), "p.toml", "flag", "expected a number, got bool True")
    fails(lambda: f.number("n", within=(0, 1), unit="m"), "p.toml", "n", "must be in [0, 1] m, got 7.0")
    g = Fields({"a": -0.0, "b": math.inf, "c": math.nan}, "p.toml")
    assert g.number("a", nonnegative=True) == 0.0 and g.number("b", allow_inf=True) == math.inf
    fails(lambda: g.number("a", positive=True, unit="m"), "p.toml", "a", "must be > 0 m, got -0.0")
    fails(lambda: g.number("b"), "p.toml", "b", "must be finite, got inf")
    fails(lambda: g.number("c", allow_inf=True), "p.toml", "c", "must be a number or +-inf, got nan")


def test_vectors_name_the_entry():
    box = fields().table("box")
    assert box.vector("Rpy_rad", 3) == (0.0, 0.0, 0.0) and box.vector("size_m") == (0.3, -0.4, 0.3)
    fails(lambda: box.vector("size_m", 3, positive=True, unit="m"), "p.toml", "box.size_m[1]",
          "must be > 0 m, got -0.4")
    fails(lambda: box.vector("position_m", 3), "p.toml", "box.position_m[1]", "expected a number, got bool True")
    fails(lambda: box.vector("size_m", 2, what=" (x, y [m])"), "p.toml", "box.size_m",
          "expected 2 values (x, y [m]), got 3")
    fails(lambda: fields().vector("mu", 3), "p.toml", "mu", "expected a list of numbers, got float 0.5")


def test_matrices():
    T = Fields({"m": np.eye(4).tolist()}, "p.toml").matrix("m", 4, 4)
    np.testing.assert_array_equal(T, np.eye(4))
    assert T.dtype == float
    fails(lambda: fields().matrix("matrix", 2, 2), "p.toml", "matrix[1][1]", "expected a number, got str 'x'")
    fails(lambda: fields().matrix("matrix", 4, 4), "p.toml", "matrix", "expected 4 rows of 4 numbers, got list")
    fails(lambda: fields().matrix("mu", 4, 4), "p.toml", "mu", "expected 4 rows of 4 numbers, got float 0.5")


def test_validate_reraises_a_validation_error_for_the_key():
    f = Fields({"m": np.diag([2.0, 1.0, 1.0, 1.0]).tolist()}, "s.toml", error=RobotError)
    fails(lambda: f.validate("m", as_transform, f.matrix("m", 4, 4), context="not a rigid transform"), "s.toml", "m",
          "not a rigid transform: rotation part is not orthonormal", RobotError)
    fails(lambda: f.validate("m", as_transform, np.eye(3)), "s.toml", "m", "expected shape (4, 4)", RobotError)
    np.testing.assert_array_equal(f.validate("m", as_transform, np.eye(4)), np.eye(4))


def test_choices_list_the_valid_ones_and_suggest():
    fails(lambda: fields().choice("grasp", ("outside-in", "inside-out")), "p.toml", "grasp",
          "must be one of 'outside-in', 'inside-out', got 'Inside-out' (did you mean 'inside-out'?)")
    fails(lambda: fields().choice("n", ("a", "b")), "p.toml", "n", "must be one of 'a', 'b', got int 7")
    assert Fields({"g": "a"}, "p.toml").choice("g", ("a", "b")) == "a"


def test_names():
    f = Fields({"ok": ["a", "b"], "empty": [], "many": ["a", "b", "c"], "blank": ["a", " "], "num": ["a", 1],
                "faces": ["+y", "-Y"], "twice": ["+y", "+y"], "text": "a"}, "s.toml")
    assert f.names("ok", non_empty=True, length=2, choices=("a", "b")) == ("a", "b")
    fails(lambda: f.names("text"), "s.toml", "text", "expected a list of names, got str 'a'")
    fails(lambda: f.names("empty", non_empty=True), "s.toml", "empty", "must list at least one name")
    fails(lambda: f.names("many", length=2), "s.toml", "many", "expected 2 names, got 3")
    fails(lambda: f.names("blank"), "s.toml", "blank[1]", "must not be empty")
    fails(lambda: f.names("num"), "s.toml", "num[1]", "expected a string, got int 1")
    fails(lambda: f.names("faces", choices=("+y", "-y")), "s.toml", "faces[1]",
          "must be one of '+y', '-y', got '-Y' (did you mean '-y'?)")
    fails(lambda: f.names("twice"), "s.toml", "twice", "'+y' is listed twice")


def test_tables_and_arrays_of_tables():
    f = fields()
    fails(lambda: f.table("mu", what=" joint = value"), "p.toml", "mu", "expected a table joint = value, got float")
    first, = Fields({"obstacles": [{"size_m": [1, 2, 3]}]}, "p.toml").tables("obstacles")
    assert first.vector("size_m", 3) == (1.0, 2.0, 3.0) and first.path("size_m") == "obstacles[0].size_m"
    fails(lambda: f.tables("obstacles"), "p.toml", "obstacles[1]", "expected a table, got int 5")
    fails(lambda: f.tables("mu"), "p.toml", "mu", "expected an array of tables ([[mu]]), got float 0.5")
    fails(lambda: f.table("left arm\n"), "p.toml", '"left arm\\n"', "expected a table, got int 1")
    fails(lambda: f.table("box").table("size_m").number("x"), "p.toml", "box.size_m", "expected a table")


def test_the_module_docstring_example_reads_a_problem_like_file(tmp_path):
    path = write(tmp_path, "p.toml", "mu = 0.5\npalm_radius_m = 0.06\n[box]\nsize_m = [0.3, 0.4, 0.3]\n"
                                     "position_m = [0.75, 0, 0.1]\n[[obstacles]]\nsize_m = [1, 1, 1]\n"
                                     "position_m = [0, 0, 0]\n")
    doc = Fields(read_document(path, what="problem file"), path)
    doc.allowed(("mu", "palm_radius_m", "box", "obstacles", "table_height_m"))
    assert doc.number("mu", positive=True) == 0.5 and doc.number("table_height_m", None) is None
    box = doc.table("box").allowed(("size_m", "position_m", "rpy_rad"))
    assert box.vector("size_m", 3, positive=True, unit="m") == (0.3, 0.4, 0.3)
    assert box.vector("rpy_rad", 3, (0.0, 0.0, 0.0)) == (0.0, 0.0, 0.0)
    assert [o.vector("size_m", 3, positive=True) for o in doc.tables("obstacles")] == [(1.0, 1.0, 1.0)]
    assert doc.where == str(path)


# --------------------------------------------------------------------------------------
# Property tests: nothing but the typed error, whatever the input


@PROPERTY
@given(content=st.binary(max_size=300), suffix=st.sampled_from([".toml", ".json"]))
def test_random_bytes_give_a_dict_or_the_typed_error(tmp_path, content, suffix):
    path = write(tmp_path, "f" + suffix, content)
    try:
        assert isinstance(read_document(path, error=RobotError), dict)
    except RobotError as e:
        assert str(e).startswith(f"{path}: ") and "\n" not in str(e)


TOML_TEXT = st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\x7f"), max_size=8)
SCALARS = (st.booleans() | st.integers(min_value=-(10**320), max_value=10**320)
           | st.floats(allow_nan=False) | TOML_TEXT)
DOCUMENTS = st.dictionaries(TOML_TEXT, st.recursive(
    SCALARS, lambda inner: st.lists(inner, max_size=3) | st.dictionaries(TOML_TEXT, inner, max_size=3),
    max_leaves=40), max_size=4)


def to_toml(value) -> str:
    """A TOML value, tables inline (TOML 1.0 allows mixed arrays and nested inline tables)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, list):
        return "[" + ", ".join(to_toml(v) for v in value) + "]"
    return "{" + ", ".join(f"{to_toml(k)} = {to_toml(v)}" for k, v in value.items()) + "}"


def read_everything(f: Fields) -> None:
    """Call every reading method on every key; each may only return or raise InputError."""
    for key in list(f):
        for read in (f.string, f.boolean, f.integer, f.number, f.names, f.table, f.tables, f.raw,
                     lambda k: f.vector(k, 3, positive=True), lambda k: f.number(k, allow_inf=True),
                     lambda k: f.matrix(k, 2, 2), lambda k: f.choice(k, ("a", "b")),
                     lambda k: f.allowed(("a",))):
            try:
                value = read(key)
            except InputError as e:
                assert e.field.startswith(f"{f.where}: ") and "\n" not in str(e)
                continue
            if isinstance(value, Fields):
                read_everything(value)
            elif isinstance(value, tuple) and value and isinstance(value[0], Fields):
                for table in value:
                    read_everything(table)


@PROPERTY
@given(doc=DOCUMENTS, kind=st.sampled_from(["toml", "json"]))
def test_random_documents_round_trip_or_give_the_typed_error(tmp_path, doc, kind):
    text = "\n".join(f"{to_toml(k)} = {to_toml(v)}" for k, v in doc.items()) if kind == "toml" else json.dumps(doc)
    path = write(tmp_path, f"d.{kind}", text)
    try:
        read = read_document(path)
    except InputError as e:  # only an integer past the float range (or deep nesting) may fail
        assert "integer too large for a float" in str(e) or "nested" in str(e), str(e)
        return
    assert read == doc
    read_everything(Fields(read, path))


@PROPERTY
@given(opening=st.lists(st.sampled_from(["[", "{\"a\":", "[1, "]), min_size=1, max_size=3),
       depth=st.integers(0, 3000))
def test_any_nesting_depth_gives_a_dict_or_the_typed_error(opening, depth):
    text = '{"k": ' + "".join(opening) * depth
    try:
        parse_document(text, "deep.json", kind="JSON")
    except InputError as e:
        assert str(e).startswith("deep.json: ")
