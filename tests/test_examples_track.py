"""examples/track_moving_box.py runs as a user would run it, without the viewer, and writes its page."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "track_moving_box.py"


def test_track_moving_box_replans_every_step(tmp_path):
    page = tmp_path / "track.html"
    done = subprocess.run([sys.executable, str(EXAMPLE), "--no-view", "--html", str(page)], capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "13/13 steps verified" in done.stdout
    assert page.stat().st_size > 10_000
