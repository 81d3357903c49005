"""Palm pairs, light plans and a recording meshcat window, shared by the cone and viewer tests.

Nothing here imports meshcat: :class:`RecordingWindow` only stands in for meshcat's
window (the ``rec`` fixture in ``conftest.py`` wraps it in a real ``meshcat.Visualizer``).
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
import time

import numpy as np

from planner.box import Box
from planner.geometry.margin import closure_margin_details
from planner.grasp_plan import GraspPlan, PlanStatus
from planner.problem import GraspProblem
from planner.transforms import make_transform, rot_x
from planner.verification import VerificationReport

A = 0.05  # palm radius [m]
MU = 0.5


def facing_palms(gap: float = 0.4, offset: float = 0.0, tilt: float = 0.0):
    """Palm 1 at y = -gap/2 facing +y, palm 2 at y = +gap/2 facing -y (shifted by offset
    along x, tilted by ``tilt`` about x)."""
    T1 = make_transform(rot_x(-math.pi / 2), [0.0, -gap / 2, 0.5])
    T2 = make_transform(rot_x(math.pi / 2) @ rot_x(tilt), [offset, gap / 2, 0.5])
    return T1, T2


def rim(T, a, k=3600):
    """``k`` points evenly spaced on the rim of the palm of radius ``a`` at pose ``T``."""
    t = np.linspace(0, 2 * math.pi, k, endpoint=False)
    return T[:3, 3] + a * (np.cos(t)[:, None] * T[:3, 0] + np.sin(t)[:, None] * T[:3, 1])


def my_point_margin(p, apex, axis, mu):
    """ERRATA's signed point margin, written out here independently of planner.geometry.margin."""
    d = np.asarray(p) - apex
    dn = d @ axis
    return (mu * dn - np.linalg.norm(d - dn * axis)) / math.sqrt(1 + mu * mu)


# --- what reaches the browser --------------------------------------------------------------
class RecordingWindow:
    """Stands in for meshcat's ViewerWindow: keeps the lowered commands by path."""

    def __init__(self) -> None:
        self.commands: list[dict] = []

    def send(self, command) -> None:
        self.commands.append(command.lower())

    def objects(self) -> dict[str, dict]:
        return {c["path"]: c["object"] for c in self.commands if c["type"] == "set_object"}

    def transforms(self) -> dict[str, np.ndarray]:
        return {c["path"]: np.array(c["matrix"]).reshape(4, 4).T for c in self.commands
                if c["type"] == "set_transform"}

    def normalised(self) -> str:
        """Every command as JSON, with the random uuids replaced by their order of appearance."""
        ids: dict[str, str] = {}
        text = json.dumps(self.commands, sort_keys=True, default=lambda o: o.tolist())
        return _UUID.sub(lambda m: ids.setdefault(m.group(0), f"uuid{len(ids)}"), text)


_UUID = re.compile(r"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}")


def mesh_matrix(obj: dict) -> np.ndarray:
    return np.array(obj["object"]["matrix"]).reshape(4, 4).T


def geometry(obj: dict) -> dict:
    return obj["geometries"][0]


def cone_colour(window, name):
    return window.objects()[f"/meshcat/palmgrasp/cones/{name}"]["materials"][0]["color"]


# --- plans -----------------------------------------------------------------------------------
def make_plan(box: Box, palm_poses: dict, *, success: bool = True, reason: str = "", margin: float | None = None,
              critical_point=None, status: PlanStatus | None = None) -> GraspPlan:
    """A :class:`GraspPlan` of Baxter's arms holding what the viewer draws: the problem (``box``, MU, A),
    the palm poses, the verdict and the recorded margin and critical point (no posture: the tests draw
    no robot)."""
    verification = None if margin is None else VerificationReport(
        checks=(), palm_poses=palm_poses, margin=margin, critical_point=np.asarray(critical_point, dtype=float))
    if status is None:
        status = PlanStatus.VERIFIED if success else (PlanStatus.NOT_VERIFIED if palm_poses else
                                                      PlanStatus.NO_CANDIDATE)
    return GraspPlan(success=success, status=status, reason=reason,
                     problem=GraspProblem(box=box, mu=MU, palm_radius=A), robot="baxter",
                     faces={"left": "-y", "right": "+y"} if palm_poses else {}, margin=margin, margin_bound=None,
                     friction=None, q={}, arm_joints={"left": (), "right": ()}, joint_targets={},
                     palm_poses=palm_poses, palm_mounts={}, solver=None, verification=verification, candidates=(),
                     time_s=0.0)


LIGHT_BOX = Box(size=(0.2, 0.4, 0.2), pose=make_transform(None, [0.0, 0.0, 0.5]))


def light_plan(success=True, reason="", palm_poses=None, **kwargs) -> GraspPlan:
    """Two facing palms about a light box; margin and critical point recorded as the planner's
    verification records them (closure_margin_details of the poses in arm order)."""
    if palm_poses is None:
        T1, T2 = facing_palms()
        palm_poses = {"left": T1, "right": T2}
    details = closure_margin_details(palm_poses["left"], palm_poses["right"], A, MU)
    recorded = {"margin": float(details.margin), "critical_point": details.critical_point} | kwargs
    return make_plan(LIGHT_BOX, palm_poses, success=success, reason=reason, **recorded)


# --- server processes ------------------------------------------------------------------------
def pid_gone(pid: int) -> bool:
    """No process, or only a zombie we are not the parent of (reaped by init later)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] == "Z"
    except FileNotFoundError:
        return True


def start_cli_view(args: list[str], timeout_s: float = 60.0):
    """Run ``python -m planner ARGS`` and read its URL and server-PID lines."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}  # the CLI must flush itself
    proc = subprocess.Popen([sys.executable, "-m", "planner", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    return (proc, *read_url_and_pid(proc.stdout, timeout_s))


def read_url_and_pid(stream, timeout_s: float) -> tuple[str | None, int | None]:
    """The viewer URL and server PID a --view run prints (on ``stream``)."""
    url = pid = None
    deadline = time.monotonic() + timeout_s
    while (url is None or pid is None) and time.monotonic() < deadline:
        line = stream.readline()
        if not line:
            break
        if m := re.search(r"meshcat viewer: (\S+)", line):
            url = m.group(1)
        if m := re.search(r"meshcat server pid: (\d+)", line):
            pid = int(m.group(1))
    return url, pid
