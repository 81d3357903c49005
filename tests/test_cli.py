"""The top level of the ``palmgrasp`` command line (planner/cli.py): --version, -v/-q and logging."""

from __future__ import annotations

import logging
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import planner
from planner.cli import log_level, main


def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert capsys.readouterr().out == f"palmgrasp {planner.__version__}\n"
    pyproject = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())
    assert planner.__version__ == pyproject["project"]["version"]


def test_log_levels():
    assert log_level(0, 0) == logging.WARNING
    assert log_level(1, 0) == logging.INFO
    assert log_level(2, 0) == logging.DEBUG and log_level(5, 0) == logging.DEBUG
    assert log_level(0, 1) == logging.ERROR


def test_verbose_shows_the_planners_log_and_quiet_hides_it(capsys):
    assert main(["-v", "plan", "dual_ur5_box"]) == 0  # before the command
    err = capsys.readouterr().err
    assert re.search(r"palmgrasp: INFO: planned dual_ur5_box for dual_ur5: verified, margin 0\.\d+ m in", err), err
    assert "DEBUG" not in err
    assert main(["plan", "dual_ur5_box", "-vv"]) == 0  # or after it
    err = capsys.readouterr().err
    assert "palmgrasp: INFO: planned dual_ur5_box" in err
    assert re.search(r"palmgrasp: DEBUG: left on \+y, right on -y from seed \w+: \w+, verified", err), err
    assert main(["-q", "plan", "dual_ur5_box"]) == 0
    assert capsys.readouterr().err == ""


def test_verbose_and_quiet_exclude_each_other(capsys):
    with pytest.raises(SystemExit):
        main(["plan", "-v", "-q"])
    assert "not allowed with argument" in capsys.readouterr().err


def test_the_library_logs_nowhere_unless_asked():
    """`import planner` adds only a NullHandler: a warning reaches no stream by itself."""
    code = ("import logging, planner; log = logging.getLogger('planner.x'); log.warning('hidden');"
            "print(type(logging.getLogger('planner').handlers[0]).__name__)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and done.stdout == "NullHandler\n" and done.stderr == ""
