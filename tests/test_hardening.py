"""Every defect of issue 13 ("Hardening: threads, the network, memory, and every bad input a clear
error"), in the issue's order, each by a test that failed on main before the fix.

Threads (defect 1) are tested in ``tests/test_threads.py``; the property campaign over problems,
files and API values in ``tests/test_properties.py``.
"""

from __future__ import annotations

import dataclasses
import errno
import os
import pathlib
import re
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from palm_scenes import start_cli_view
from setup_files import two_arm_setup, two_arm_urdf, write_setup

from planner import Box, GraspPlanner, GraspProblem, Obstacles, PlannerError, load_problem, load_robot, plan_grasp
from planner.cli import main
from planner.exceptions import InputError, RobotError
from planner.nlp import OBSTACLE_SLOTS, obstacle_layout
from planner.obstacles import MAX_BOXES
from planner.plan import PlannerOptions
from planner.transforms import make_transform
from planner.verification import Tolerances

CARTON = Box((0.3, 0.4, 0.3), make_transform(None, (0.75, 0.0, 0.1)))
PROBLEM = """robot = "baxter"
mu = 0.5
palm_radius_m = 0.06
[box]
size_m = [0.3, 0.4, 0.3]
position_m = [0.75, 0.0, 0.1]
"""


def cli(capsys, *argv) -> tuple[int, str, str]:
    status = main(list(argv))
    out = capsys.readouterr()
    return status, out.out, out.err


def one_line_error(err: str, *fragments: str) -> None:
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for fragment in fragments:
        assert fragment in err, err


def problem_file(tmp_path: Path, text: str, name: str = "p.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# --------------------------------------------------------------------------------------
# 2. The viewer's web port listens on every interface


def listening_addresses(pid: int) -> list[str]:
    """Local addresses ``host:port`` of the TCP sockets process ``pid`` listens on (``ss -ltnp``)."""
    if shutil.which("ss"):
        out = subprocess.run(["ss", "-ltnpH"], capture_output=True, text=True, check=True).stdout
        return [line.split()[3] for line in out.splitlines() if f"pid={pid}," in line]
    inodes = set()  # no ss: the same from /proc
    for fd in os.listdir(f"/proc/{pid}/fd"):
        with_target = os.readlink(f"/proc/{pid}/fd/{fd}")
        if m := re.fullmatch(r"socket:\[(\d+)\]", with_target):
            inodes.add(m.group(1))
    found = []
    for table, width in (("/proc/net/tcp", 8), ("/proc/net/tcp6", 32)):
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            if fields[3] == "0A" and fields[9] in inodes:  # 0A: LISTEN
                host, port = fields[1].split(":")
                raw = bytes.fromhex(host)
                address = ".".join(str(b) for b in raw[::-1]) if width == 8 else raw.hex()
                found.append(f"{address}:{int(port, 16)}")
    return found


def test_plan_view_listens_on_127_0_0_1_only():
    """``ss -ltn`` while ``palmgrasp plan --view`` runs: the web and ZMQ ports, both on 127.0.0.1."""
    proc, url, pid = start_cli_view(["plan", "--view"], timeout_s=120.0)
    try:
        assert url is not None and pid is not None, proc.stderr.read() if proc.poll() is not None else url
        addresses = listening_addresses(pid)
        port = url.rsplit(":", 1)[1].split("/")[0]
        assert f"127.0.0.1:{port}" in addresses and len(addresses) == 2, addresses  # web + ZMQ
        assert all(a.startswith("127.0.0.1:") for a in addresses), addresses
        proc.send_signal(signal.SIGINT)
        assert proc.wait(30) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)


def test_an_explicit_host_is_the_only_address_listened_on():
    from planner.viz.server import ViewerServer, check_host

    with ViewerServer(host="0.0.0.0") as server:
        addresses = listening_addresses(server.pid)
        web = server.web_url.rsplit(":", 1)[1].split("/")[0]
        assert f"0.0.0.0:{web}" in addresses and sum(a.startswith("127.0.0.1:") for a in addresses) == 1
    for bad in ("localhost ", "every", 80, None, "300.1.1.1"):
        with pytest.raises(InputError, match=r"^host: expected an IP address"):
            check_host(bad)


def test_check_rejects_a_bad_host_before_checking(capsys):
    status, out, err = cli(capsys, "check", "--view", "--host", "all")
    assert status == 2 and not out
    one_line_error(err, "host: expected an IP address")


# --------------------------------------------------------------------------------------
# 3. Memory from a problem file


def test_obstacle_boxes_are_bounded_with_a_clear_error(tmp_path, capsys):
    far = Box((0.05, 0.05, 0.05), make_transform(None, (-2.0, 0.0, 0.5)))
    with pytest.raises(InputError, match=rf"^obstacles.boxes: at most {MAX_BOXES} obstacle boxes, got 100"):
        Obstacles(boxes=(far,) * 100)
    boxes = "".join("[[obstacles]]\nsize_m = [0.05, 0.05, 0.05]\nposition_m = [-2.0, 0.0, 0.5]\n"
                    for _ in range(MAX_BOXES + 1))
    path = problem_file(tmp_path, PROBLEM + boxes)
    status, out, err = cli(capsys, "plan", str(path))
    assert status == 2 and not out
    one_line_error(err, f"{path}: obstacles: at most {MAX_BOXES} obstacle boxes, got {MAX_BOXES + 1}")


def test_obstacle_slots_bound_the_nlp_structures():
    far = Box((0.05, 0.05, 0.05), make_transform(None, (-2.0, 0.0, 0.5)))
    layouts = {obstacle_layout(Obstacles(table_height_m=t, boxes=(far,) * n))
               for n in range(MAX_BOXES + 1) for t in (None, 0.0)}
    assert len(layouts) == 2 * len(OBSTACLE_SLOTS) == 14  # one NLP per box count: 66
    assert obstacle_layout(Obstacles(boxes=(far,))) == (False, 1)  # 0 and 1 box: exact NLPs


def test_parked_slots_leave_the_plan_to_the_real_obstacles():
    """The elbow obstacle plus two boxes far away: a 4-slot NLP with one slot parked, and the
    plan still swings the elbow aside, verified against the real obstacles."""
    problem = load_problem("baxter_elbow_obstacle")
    far = [Box((0.05, 0.05, 0.05), make_transform(None, (-2.0, y, 0.5))) for y in (-0.5, 0.5)]
    crowded = dataclasses.replace(problem, obstacles=Obstacles(boxes=(*problem.obstacles.boxes, *far)))
    planner = GraspPlanner("baxter")
    plan = planner.plan(crowded)
    assert plan.success and plan.verification.check("collision_obstacles").passed
    nlp = planner.nlp(crowded.obstacles)
    assert nlp.n_obstacles == 4
    faces = tuple(crowded.box.face(plan.faces[arm]) for arm in planner.robot.arms)
    rows = nlp.clearances(planner.robot.joint_vector(plan.q), crowded, faces)
    assert rows["clear_obstacle_3"] > 1000.0  # the parked slot: 2 km away, never active


# --------------------------------------------------------------------------------------
# 4. Tracebacks instead of exit 2 / a PlannerError


@pytest.mark.parametrize(("name", "content", "fragment"), [
    ("bad.toml", b"mu = 0.5\n\xff\xfe = 1\n", "not valid UTF-8 at byte offset 9"),
    ("big.toml", PROBLEM.replace("mu = 0.5", "mu = " + "9" * 400).encode(), "mu: integer too large for a float"),
    ("deep.toml", b"a = " + b"[" * 3000 + b"]" * 3000, "not valid TOML: nested too deeply"),
    ("deep.json", b'{"a": ' + b"[" * 3000 + b"]" * 3000 + b"}", "nested"),
])
def test_unreadable_documents_are_one_line_errors(tmp_path, capsys, name, content, fragment):
    path = tmp_path / name
    path.write_bytes(content)
    status, out, err = cli(capsys, "plan", str(path))
    assert status == 2 and not out
    one_line_error(err, str(path), fragment)


@pytest.mark.parametrize(("error", "fragment"), [
    (PermissionError(errno.EACCES, "Permission denied"), "cannot read: Permission denied"),
    (OSError(errno.EIO, "Input/output error"), "cannot read: Input/output error"),
])
def test_files_that_cannot_be_read_are_one_line_errors(tmp_path, capsys, monkeypatch, error, fragment):
    path = problem_file(tmp_path, PROBLEM)
    real_open = pathlib.Path.open

    def failing_open(self, *args, **kwargs):
        if self.name == "p.toml":
            raise error
        return real_open(self, *args, **kwargs)

    monkeypatch.setattr(pathlib.Path, "open", failing_open)
    status, out, err = cli(capsys, "plan", str(path))
    assert status == 2 and not out
    one_line_error(err, str(path), fragment)


@pytest.mark.parametrize("name", ["x" * 5000 + ".toml", "/" + "x" * 300 + "/p.toml", "a\0b.toml"])
def test_file_names_the_system_refuses_are_one_line_errors(capsys, name):
    """A name too long for the file system, or with a NUL byte: OSError / ValueError before."""
    for argv in (["plan", name], ["robots", name], ["check", name], ["check", "--html", name[:-5] + ".html"]):
        status, out, err = cli(capsys, *argv)
        assert status == 2 and not out
        one_line_error(err)
        assert len(err) < 400


CHECK_POSES = ["check", "--palm1-xyz", "0", "0", "0", "--palm2-xyz", "0", "0", "0.3"]


@pytest.mark.parametrize(("argv", "fragment"), [
    ([*CHECK_POSES, "--palm-radius", "0.06", "--mu", "1e-300"], "mu: must be in [1e-12, 1e+13], got 1e-300"),
    ([*CHECK_POSES, "--mu", "0.5", "--palm-radius", "1e300"], "palm_radius: must be in [0.0001, 1000] m, got 1e+300"),
    (["check", "--palm1-xyz", "1e300", "0", "0", "--palm2-xyz", "0", "0", "0.3", "--palm-radius", "0.06", "--mu",
      "0.5"], "palm1: translation"),
])
def test_extreme_numbers_on_the_command_line(capsys, argv, fragment):
    status, out, err = cli(capsys, *argv)
    assert status == 2 and not out
    one_line_error(err, fragment)


def test_extreme_numbers_in_a_problem_file(tmp_path, capsys):
    for key, value, fragment in (("mu", "1e80", "mu: must be in [1e-12, 1e+13], got 1e+80"),
                                 ("palm_radius_m", "1e300", "palm_radius_m: must be in [0.0001, 1000] m"),
                                 ("position_m", "[1e200, 0.0, 0.1]", "box.position_m[0]: must be in [-1000, 1000] m")):
        text = re.sub(rf"^{key} = .*$", f"{key} = {value}", PROBLEM, flags=re.M)
        path = problem_file(tmp_path, text)
        status, out, err = cli(capsys, "plan", str(path))
        assert status == 2 and not out, err
        one_line_error(err, f"{path}: {fragment}")


def test_html_into_a_folder_fails_before_planning(tmp_path, capsys):
    status, out, err = cli(capsys, "plan", "--html", str(tmp_path))
    assert status == 2 and not out
    one_line_error(err, f"--html: {tmp_path} is a folder")


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="no /dev/full")
def test_html_to_a_full_disk_is_exit_2(capsys):
    status, _, err = cli(capsys, "check", "--html", "/dev/full")
    assert status == 2
    one_line_error(err, "cannot write /dev/full: No space left on device")


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="no /dev/full")
def test_output_to_a_full_disk_is_exit_2_with_one_line():
    with open("/dev/full", "w") as full:
        done = subprocess.run([sys.executable, "-m", "planner", "check"], stdout=full, stderr=subprocess.PIPE,
                              text=True, timeout=120)
    assert done.returncode == 2
    one_line_error(done.stderr, "palmgrasp check: error: cannot write the output: No space left on device")


@pytest.mark.parametrize(("kwargs", "fragment"), [
    ({"faces": 5}, "faces: expected two faces"),
    ({"faces": ("+y",) * 3}, "faces: expected two faces"),
    ({"faces": {"left": "+y", "right": 5}}, "faces: unknown face 5"),
    ({"obstacles": [CARTON]}, "obstacles: expected planner.Obstacles or None, got list"),
])
def test_api_type_errors_are_input_errors(kwargs, fragment):
    with pytest.raises(InputError, match="^" + re.escape(fragment)):
        plan_grasp(CARTON, "baxter", **kwargs)


def test_faces_as_a_numpy_array_are_an_ordered_pair():
    problem = GraspProblem(box=CARTON, mu=0.5, palm_radius=0.06, faces=np.array(["+y", "-y"]))
    assert problem.faces == ("+y", "-y") and all(type(f) is str for f in problem.faces)
    assert problem.to_json()  # plain strings, not numpy ones


@pytest.mark.parametrize(("q_start", "fragment"), [
    ([0.0] * 14, "q_start: expected a mapping {arm: joint vector} with arms among ['left', 'right'], got list"),
    ("abc", "q_start: expected a mapping {arm: joint vector} with arms among ['left', 'right'], got str"),
    ({"middle": [0.0] * 7}, "q_start: unknown arm(s) ['middle']"),
    ({"left": "abcdefg", "right": [0.0] * 7}, "q_start['left']: expected 7 numbers, got str"),
])
def test_q_start_must_be_a_mapping_of_vectors(q_start, fragment):
    with pytest.raises(InputError, match="^" + re.escape(fragment)):
        plan_grasp(CARTON, "baxter", q_start=q_start)


@pytest.mark.parametrize(("call", "fragment"), [
    (lambda: Obstacles(boxes=None), "obstacles.boxes: expected a list or tuple of planner.Box, got NoneType None"),
    (lambda: Obstacles(boxes=5), "obstacles.boxes: expected a list or tuple of planner.Box, got int 5"),
    (lambda: Obstacles(boxes=CARTON), "obstacles.boxes: expected a list or tuple of planner.Box, got Box"),
    (lambda: GraspPlanner("baxter", {"nlp": None}), "options: expected planner.PlannerOptions or None, got dict"),
    (lambda: plan_grasp(CARTON, "baxter", options={}), "options: expected planner.PlannerOptions or None, got dict"),
    (lambda: PlannerOptions(nlp={}), "nlp: expected planner.NLPOptions, got dict"),
    (lambda: PlannerOptions(ik_iterations=2.5), "ik_iterations: expected an integer, got float 2.5"),
    (lambda: PlannerOptions(aligned_shortcut="no"), "aligned_shortcut: expected True or False, got str 'no'"),
    (lambda: load_problem(5), "problem: expected a built-in problem name or a file path, got int 5"),
])
def test_wrong_types_are_input_errors(call, fragment):
    with pytest.raises(InputError, match="^" + re.escape(fragment)):
        call()


# --------------------------------------------------------------------------------------
# 5. Exit 2 after the plan was already printed


def test_a_taken_view_port_fails_before_planning(capsys):
    import socket

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        status, out, err = cli(capsys, "plan", "--view", "--port", str(port))
    assert status == 2 and out == ""  # nothing planned, nothing printed
    one_line_error(err, f"port: port {port} on 127.0.0.1 is in use")


def test_html_into_a_missing_folder_fails_before_planning(tmp_path, capsys):
    status, out, err = cli(capsys, "plan", "--html", str(tmp_path / "missing" / "plan.html"))
    assert status == 2 and out == ""
    one_line_error(err, f"--html: folder '{tmp_path / 'missing'}' does not exist")


# --------------------------------------------------------------------------------------
# 6. Bad values accepted


def test_faces_as_a_set_are_refused():
    with pytest.raises(InputError, match=r"^faces: .*a set has no order"):
        GraspProblem(box=CARTON, mu=0.5, palm_radius=0.06, faces={"+y", "-y"})


@pytest.mark.parametrize(("call", "fragment"), [
    (lambda: GraspProblem(box=CARTON, mu="0.5", palm_radius=0.06), "mu: expected a number, got str '0.5'"),
    (lambda: GraspProblem(box=CARTON, mu=0.5, palm_radius=b"0.06"), "palm_radius: expected a number, got bytes"),
    (lambda: GraspProblem(box=CARTON, mu=np.True_, palm_radius=0.06), "mu: expected a number, got bool np.True_"),
    (lambda: Box(("0.3", 0.4, 0.3)), "size[0]: expected a number, got str '0.3'"),
    (lambda: Box((0.3, 0.4, 0.3), np.eye(4) + 0j), "pose: expected a 4x4 numeric matrix, got an array of complex128"),
    (lambda: Box((0.3, 0.4, 0.3), (np.eye(4) + 1e-3j).tolist()),
     "pose: expected a 4x4 numeric matrix; [0][0] is complex"),
    (lambda: Tolerances(joint_limit_rad=-1.0), "joint_limit_rad: must be >= 0, got -1.0"),
    (lambda: Tolerances(contact_m="a"), "contact_m: expected a number, got str 'a'"),
    (lambda: Tolerances(normal_rad=np.True_), "normal_rad: expected a number, got bool np.True_"),
])
def test_bad_values_are_refused(call, fragment):
    with pytest.raises(InputError, match="^" + re.escape(fragment)):
        call()


def test_complex_poses_are_refused_by_the_geometry():
    from planner import closure_margin

    T = make_transform(None, (0.0, 0.0, 0.5)).astype(complex)
    with pytest.raises(InputError, match=r"^T1: expected a 4x4 numeric matrix"):
        closure_margin(T, np.eye(4), 0.05, 0.5)


def test_q_start_outside_the_joint_limits_is_refused():
    robot = load_robot("baxter")
    q = {arm: robot.rest[robot.arm_joint_indices[arm]].copy() for arm in robot.arms}
    q["right"][3] = robot.upper[robot.arm_joint_indices["right"][3]] + 0.1
    with pytest.raises(InputError, match=r"^q_start\['right'\]\[3\]: joint 'right_e1' at .* is outside its limits"):
        plan_grasp(CARTON, robot, q_start=q)
    q["right"][3] -= 0.1  # at the limit: fine
    assert plan_grasp(CARTON, robot, q_start=q).success


# --------------------------------------------------------------------------------------
# 7. Messages


def test_cpp_library_output_is_kept_off_stderr(tmp_path, capfd):
    urdf = two_arm_urdf(tmp_path)
    urdf.write_text(urdf.read_text().replace('<child link="a2"/>', '<child link="nowhere"/>'))
    setup = write_setup(tmp_path, two_arm_setup(urdf))
    assert main(["robots", str(setup)]) == 2
    err = capfd.readouterr().err
    one_line_error(err, "pinocchio cannot parse it: Failed to build tree: child link [nowhere] of joint [a_j2] "
                        "not found")  # urdfdom's own message, in the one line


def test_a_urdf_name_with_a_newline_stays_on_one_line(tmp_path):
    """Found by the property campaign: the list of a URDF's joints printed its names as they were."""
    urdf = two_arm_urdf(tmp_path)
    urdf.write_text(urdf.read_text().replace('name="b_j2"', 'name="b_j\nx"'))
    setup = write_setup(tmp_path, two_arm_setup(urdf))
    with pytest.raises(RobotError, match=r"joint 'b_j2' is not in robot\.urdf") as info:
        load_robot(setup)
    assert "\n" not in str(info.value) and "'b_j\\nx'" in str(info.value)


def test_a_huge_array_is_not_echoed(capsys):
    for call in (lambda: plan_grasp(CARTON, "baxter", q_start={"left": list(range(200_000)), "right": [0.0] * 7}),
                 lambda: Box(list(range(200_000))),
                 lambda: GraspProblem(box=CARTON, mu=0.5, palm_radius=0.06, faces=["+y"] * 200_000),
                 lambda: GraspProblem(box=CARTON, mu=[0.5] * 200_000, palm_radius=0.06),
                 lambda: load_robot("x" * 200_000)):
        with pytest.raises(PlannerError) as info:
            call()
        assert len(str(info.value)) < 300 and "\n" not in str(info.value), str(info.value)[:300]


def test_a_bad_robot_in_a_problem_file_names_the_file_and_the_key(tmp_path, capsys):
    path = problem_file(tmp_path, PROBLEM.replace('"baxter"', '"BAXTER"'))
    status, out, err = cli(capsys, "plan", str(path))
    assert status == 2 and not out
    one_line_error(err, f"{path}: robot: unknown robot setup 'BAXTER' (did you mean 'baxter'?)")


@pytest.mark.parametrize(("name", "suggestion"), [("BAXTER", "'baxter'"), ("ur5", "'dual_ur5'"),
                                                  ("Panda", "'dual_panda'"), ("dual-ur5", "'dual_ur5'")])
def test_robot_names_are_suggested_ignoring_case(name, suggestion):
    with pytest.raises(RobotError, match=re.escape(f"(did you mean {suggestion}")):
        load_robot(name)


def test_problem_names_are_suggested(capsys):
    status, _, err = cli(capsys, "plan", "Baxter_Carton")
    assert status == 2
    one_line_error(err, "unknown problem 'Baxter_Carton' (did you mean 'baxter_carton'?)")


def test_a_zero_joint_axis_is_refused_by_robots_as_by_plan(tmp_path, capsys):
    urdf = two_arm_urdf(tmp_path)
    urdf.write_text(urdf.read_text().replace('axis xyz="0.6 0 0.8"', 'axis xyz="0 0 0"', 1))
    setup = write_setup(tmp_path, two_arm_setup(urdf))
    status, out, err = cli(capsys, "robots", str(setup))
    assert status == 2 and not out
    one_line_error(err, f"{setup}: arms.left.joints: joint 'a_j2'", "its axis [0.0, 0.0, 0.0] is not a unit vector")
