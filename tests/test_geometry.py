"""The geometry layer (planner.geometry) stands on numpy alone."""

from __future__ import annotations

import json
import pkgutil
import subprocess
import sys

import planner.geometry

HEAVY = ("casadi", "pinocchio", "coal", "meshcat")


def test_geometry_imports_no_optimizer_robot_model_or_viewer():
    modules = [f"planner.geometry.{m.name}" for m in pkgutil.iter_modules(planner.geometry.__path__)]
    assert {"planner.geometry.margin", "planner.geometry.cones"} <= set(modules) and len(modules) >= 4
    code = ("import importlib, json, sys\n"
            f"for m in {modules!r}: importlib.import_module(m)\n"
            f"print(json.dumps(sorted(h for h in {HEAVY!r} if h in sys.modules)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout) == []
