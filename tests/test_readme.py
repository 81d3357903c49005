"""The README's "Use it" section runs as written: its Python blocks, in order, in one namespace.

(``input`` returns at once and the working directory is a temporary one; every server the
blocks start is stopped by them.)"""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def use_it_blocks() -> list[str]:
    text = README.read_text()
    section = text[text.index("## Use it"):text.index("### Command line")]
    return re.findall(r"```python\n(.*?)```", section, flags=re.S)


def test_the_use_it_section_runs(tmp_path, monkeypatch, capsys):
    blocks = use_it_blocks()
    assert len(blocks) >= 6
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr("builtins.input", lambda prompt="": "")
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, str(README), "exec"), namespace)  # the README's own code
    plan = namespace["plan"]
    assert plan.success and (tmp_path / "plan.html").is_file()
    assert namespace["available_robots"]() == ("baxter", "dual_panda", "dual_ur5")
    out = capsys.readouterr().out
    assert out.count("http://127.0.0.1:") == 2
