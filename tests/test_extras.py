"""``pip install .`` alone (no extras): every command runs, or says in one line which extra it needs.

The commands run in a subprocess in which matplotlib cannot be imported (a finder at the
front of ``sys.meta_path`` refuses it, as a missing package would), which is what a fresh
environment without the ``plots`` extra looks like to the code; the report of issue 17
documents the real check in a fresh venv.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from planner.extras import EXTRAS, MissingExtraError, require

ROOT = Path(__file__).resolve().parents[1]

WITHOUT = """
import runpy, sys

class Missing:
    '''Refuses the modules named in argv[1] (comma-separated) as a missing package would.'''
    def __init__(self, names):
        self.names = names
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in self.names:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None

sys.meta_path.insert(0, Missing(sys.argv[1].split(',')))
kind, target = sys.argv[2], sys.argv[3]
sys.argv = [target, *sys.argv[4:]]
if kind == 'module':
    runpy.run_module(target, run_name='__main__', alter_sys=True)
else:
    runpy.run_path(target, run_name='__main__')
"""


def run_without(missing: str, kind: str, target: str, *args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    """Run ``python -m TARGET ARGS`` (kind "module") or ``python TARGET ARGS`` (kind "script")
    with the modules ``missing`` unimportable."""
    return subprocess.run([sys.executable, "-c", WITHOUT, missing, kind, target, *args], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT)


def assert_one_line_naming_the_extra(proc: subprocess.CompletedProcess, prefix: str, module: str = "matplotlib",
                                     extra: str = "plots") -> None:
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith(prefix), proc.stderr
    assert f"needs {module}, which is not installed: pip install 'palmgrasp[{extra}]'" in proc.stderr


def test_the_blocker_is_honest(tmp_path):
    """matplotlib (and its submodules) fail to import as if not installed; everything else imports."""
    script = tmp_path / "probe.py"
    script.write_text("import json, numpy\ntry:\n    import matplotlib.pyplot\nexcept ModuleNotFoundError as e:\n"
                      "    print('missing', e.name)\n")
    proc = run_without("matplotlib", "script", str(script), timeout=30)
    assert proc.returncode == 0 and proc.stdout == "missing matplotlib\n", proc.stderr


def test_bench_without_matplotlib_says_so_in_one_line_before_running(tmp_path):
    out = tmp_path / "bench-out"
    proc = run_without("matplotlib", "module", "planner", "bench", "--quick", "--out", str(out))
    assert_one_line_naming_the_extra(proc, "palmgrasp bench: error: palmgrasp bench (its figures) needs matplotlib")
    assert proc.stdout == ""
    assert not (out / "bench.json").exists()  # refused before the run, not after it


def test_paper_figure8_without_matplotlib_says_so_in_one_line(tmp_path):
    proc = run_without("matplotlib", "script", "examples/paper_figure8.py", "--out", str(tmp_path / "f.png"))
    assert_one_line_naming_the_extra(proc, "paper_figure8.py: error: examples/paper_figure8.py needs matplotlib")
    assert not (tmp_path / "f.png").exists()


@pytest.mark.parametrize("argv", [["plan", "--json"], ["check"], ["robots", "dual_ur5"], ["--version"]],
                         ids=["plan", "check", "robots", "version"])
def test_the_other_commands_need_no_extra(argv):
    proc = run_without("matplotlib,playwright,hypothesis,pytest", "module", "planner", *argv)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr


def test_require():
    assert require("matplotlib", "x").__name__ == "matplotlib"
    assert set(EXTRAS) == {"matplotlib", "playwright", "mujoco", "toppra", "ompl", "dask"}
    with pytest.raises(MissingExtraError) as e:
        EXTRAS["palmgrasp_no_such_module"] = "plots"
        try:
            require("palmgrasp_no_such_module", "the test")
        finally:
            del EXTRAS["palmgrasp_no_such_module"]
    assert e.value.extra == "plots" and e.value.module == "palmgrasp_no_such_module"
    assert str(e.value) == ("the test needs palmgrasp_no_such_module, which is not installed: "
                            "pip install 'palmgrasp[plots]' (or pip install palmgrasp_no_such_module)")


@pytest.mark.parametrize("module", ["toppra", "ompl"])
def test_pick_without_the_motion_extra_says_so_in_one_line_before_planning(module):
    proc = run_without(module, "module", "planner", "pick", "--json")
    assert_one_line_naming_the_extra(proc, "palmgrasp pick: error: planning a pick", module, "motion")
    assert proc.stdout == ""


def test_simulate_without_mujoco_says_so_in_one_line():
    proc = run_without("mujoco", "module", "planner", "simulate", "baxter_carton")
    assert_one_line_naming_the_extra(proc, "palmgrasp simulate: error: the physics check", "mujoco", "sim")


def test_map_on_a_scheduler_without_dask_says_so_in_one_line(tmp_path):
    proc = run_without("dask,distributed", "module", "planner", "map", "baxter", "--grid", "2", "--scheduler",
                       "tcp://127.0.0.1:1", "--out", str(tmp_path / "out"))
    assert_one_line_naming_the_extra(proc, "palmgrasp map: error: --scheduler needs dask", "dask", "batch")


def test_the_pick_example_without_the_motion_extra_says_so_in_one_line(tmp_path):
    proc = run_without("toppra", "script", "examples/baxter_pick_and_lift.py", "--out", str(tmp_path / "p.json"))
    assert_one_line_naming_the_extra(proc, "baxter_pick_and_lift.py: error: planning a pick", "toppra", "motion")
    assert not (tmp_path / "p.json").exists()


def test_the_pick_benchmark_without_the_motion_extra_says_so_in_one_line():
    proc = run_without("toppra", "module", "planner.benchmarks.pick", "--problems", "1", "--robots", "baxter")
    assert_one_line_naming_the_extra(proc, "python -m planner.benchmarks.pick: error: planning a pick", "toppra",
                                     "motion")


def test_the_load_benchmark_plot_without_matplotlib_says_so_before_running(tmp_path):
    proc = run_without("matplotlib", "module", "planner.benchmarks.load", "--plot", str(tmp_path / "m.png"))
    assert_one_line_naming_the_extra(
        proc, "python -m planner.benchmarks.load: error: the payload map figure (--plot) needs matplotlib")
    assert proc.stdout == ""  # refused before the table, not after it
