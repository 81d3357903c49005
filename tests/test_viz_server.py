"""Tests of planner.viz.server: the meshcat server process is started, served from and
stopped by its PID on every exit path (Ctrl-C, errors, a killed parent)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
import urllib.request

import pytest
import zmq
from palm_scenes import MU, A, facing_palms, pid_gone

from planner import viz
from planner.exceptions import InputError
from planner.viz.server import ViewerError, ViewerServer, check_port, free_port, serve_until_interrupted


def test_server_serves_the_viewer_itself_and_stops(tmp_path):
    with ViewerServer() as server:
        pid = server.pid
        assert server.running and server.web_url.startswith("http://127.0.0.1:")
        assert server.zmq_url.startswith("tcp://127.0.0.1:")
        page = urllib.request.urlopen(server.web_url, timeout=5).read().decode()
        assert 'src="main.min.js"' in page and "palmgrasp (planner.viz.page)" in page
        js = urllib.request.urlopen(server.web_url + "main.min.js", timeout=5).read()
        assert len(js) > 500_000 and b"MeshCat" in js  # the whole viewer, from the server
        T1, T2 = facing_palms()
        viz.draw_grasp(server.visualizer, T1, T2, A, MU)
        size = viz.save_html(server.visualizer, tmp_path / "page.html")
        text = (tmp_path / "page.html").read_text()
        assert size == len(text.encode()) and "new MeshCat.Viewer" in text and "viewer.connect" not in text
        assert "<script src=" not in text.replace(" ", "")  # everything inline
        assert text.count("palmgrasp (planner.viz.page)") == 1
    assert not server.running
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)  # gone and reaped (a zombie child would still accept signal 0)
    server.stop()  # idempotent
    with pytest.raises(ViewerError, match="not running"):
        _ = server.visualizer


def test_server_chosen_port_and_port_errors():
    port = free_port()
    with ViewerServer(port) as server:
        assert server.web_url == f"http://127.0.0.1:{port}/static/"
        with pytest.raises(InputError, match="in use"):
            ViewerServer(port)
        with pytest.raises(ViewerError, match="already running"):
            server.start()
    for bad in (0, 70000, "80", 1.5, True):
        with pytest.raises(InputError, match="port"):
            check_port(bad)
    assert check_port(None) is None and check_port(8080) == 8080


def test_server_dies_with_its_parent():
    """Even when the owning process is SIGKILLed (no cleanup runs), the server exits."""
    code = ("import os, sys\nfrom planner.viz.server import ViewerServer\n"
            "s = ViewerServer(); print(s.pid, flush=True); sys.stdin.readline(); os._exit(9)\n")
    parent = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                              text=True)
    try:
        pid = int(parent.stdout.readline())
        assert not pid_gone(pid)
        parent.kill()
        parent.wait(5)
        deadline = time.monotonic() + 5.0
        while not pid_gone(pid) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert pid_gone(pid)
    finally:
        parent.kill()
        parent.wait(5)


def test_serve_until_interrupted_stops_the_server_on_ctrl_c_and_on_errors():
    seen = {}

    def ready(server):
        seen["pid"] = server.pid
        raise KeyboardInterrupt  # what Ctrl-C does while serving

    lines = []
    T1, T2 = facing_palms()
    status = serve_until_interrupted(lambda vis: viz.draw_grasp(vis, T1, T2, A, MU), announce=lines.append,
                                     ready=ready)
    assert status == 0 and pid_gone(seen["pid"])
    assert lines[0].startswith("meshcat viewer: http://127.0.0.1:")
    assert lines[1] == f"meshcat server pid: {seen['pid']}"

    def bad_draw(vis):
        seen["vis"] = vis
        raise InputError("mu", "boom")

    with pytest.raises(InputError, match="boom"):
        serve_until_interrupted(bad_draw, announce=lines.append)
    with pytest.raises(zmq.ZMQError):  # its socket was closed with the server
        seen["vis"].window.zmq_socket.send(b"url")
