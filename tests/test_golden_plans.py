"""Plans stay what they were: every built-in problem and the stored benchmark subset, bit for bit.

The stored records (``tests/data/golden_plans.json``, written by ``python tests/golden_plans.py``
from the planner before the problem-object refactor) hold each plan's verdict, reason, faces,
joint vectors and margins as hex floats, and every candidate's outcome. A refactor that changes
any of them changes behaviour.
"""

from __future__ import annotations

import json

import pytest
from golden_plans import GOLDEN, plan_file, problem_files, record

STORED = json.loads(GOLDEN.read_text())
FILES = {f"{p.parent.name}/{p.stem}": p for p in problem_files()}


def test_every_problem_has_a_stored_plan():
    assert sorted(FILES) == sorted(STORED)


@pytest.mark.parametrize("key", sorted(STORED))
def test_plan_is_unchanged(key):
    assert record(plan_file(FILES[key])) == STORED[key]
