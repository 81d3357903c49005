"""Ownership of a meshcat server process: start it, connect to it, stop it by its PID.

``meshcat.Visualizer()`` in meshcat 0.3.2 spawns a server that outlives its parent when the
parent is killed, and its ``close()`` raises. palmgrasp therefore runs the server itself:
:class:`ViewerServer` starts meshcat's ZMQ/websocket bridge
(``meshcat.servers.zmqserver.ZMQWebSocketBridge``) as a child process in its own process
group (``start_new_session=True``), bound to ``127.0.0.1`` on a chosen or free web port,
connects a ``meshcat.Visualizer`` to it, and stops it by PID: SIGTERM to the group, then
SIGKILL after a timeout, then reaps it (no zombie). The child also exits on its own when
its parent dies (it polls its parent PID), so even a SIGKILLed parent leaves nothing behind.

The server serves the viewer page and its JavaScript (``/static/``, from the meshcat
package's ``viewer/dist``) itself: a browser needs no network access. The page is
meshcat's ``index.html`` with :data:`planner.viz.page.PAGE_SCRIPT` appended (the camera's
aim and the legend).

This module and :mod:`planner.viz.primitives` are the only ones that import meshcat.
"""

from __future__ import annotations

import contextlib
import io
import ipaddress
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

from ..exceptions import InputError, PlannerError
from ..validation import describe
from .page import PAGE_SCRIPT

HOST = "127.0.0.1"
"""The address the web server binds to unless told otherwise: the loopback interface only
(meshcat 0.3.2's own server listens on every interface; ``_CHILD_CODE`` passes the address).
The ZMQ socket the planner draws through is always on 127.0.0.1."""

START_TIMEOUT_S = 20.0
"""Longest wait [s] for the child to print its URLs."""

STOP_TIMEOUT_S = 5.0
"""Wait [s] after SIGTERM before SIGKILL."""

REPLY_TIMEOUT_MS = 60_000
"""Longest wait [ms] for the server to acknowledge one drawing command (a dead server
raises instead of hanging the caller)."""

# The child process. It runs with ``python -I`` (isolated: neither the working directory nor
# the package directory on sys.path, so nothing shadows the standard library) and imports
# meshcat only, not planner, so it starts fast.
_CHILD_CODE = r"""
import os, sys
parent_pid = int(sys.argv[1]); zmq_port = int(sys.argv[2]); web_port = int(sys.argv[3]); host = sys.argv[5]
from meshcat.servers.zmqserver import ZMQWebSocketBridge
import tornado.ioloop
class Bridge(ZMQWebSocketBridge):
    def make_app(self):  # meshcat 0.3.2 calls app.listen(port): every interface. Bind to `host` only.
        app = super().make_app()
        listen = app.listen
        def listen_on_host(port, address=None, **kwargs):
            return listen(port, address=host, **kwargs)
        app.listen = listen_on_host
        return app
try:
    bridge = Bridge(zmq_url="tcp://127.0.0.1:%d" % zmq_port, host=host, port=web_port)
except Exception as e:
    print("palmgrasp-viewer: cannot bind: %s: %s" % (type(e).__name__, e), file=sys.stderr, flush=True)
    sys.exit(3)
import tornado.web
from meshcat.servers.zmqserver import VIEWER_ROOT
with open(os.path.join(VIEWER_ROOT, "index.html")) as f:
    index = f.read().replace("</body>", sys.argv[4] + "</body>")
class Index(tornado.web.RequestHandler):  # meshcat's page plus palmgrasp's page script
    def get(self):
        self.set_header("Content-Type", "text/html; charset=utf-8")
        self.set_header("Cache-Control", "no-store")
        self.write(index)
bridge.app.add_handlers(r".*", [(r"/static/(?:index\.html)?", Index)])
print("zmq_url=" + bridge.zmq_url, flush=True)
print("web_url=http://%s:%d/static/" % ("[%s]" % host if ":" in host else host, web_port), flush=True)
def check_parent():
    if os.getppid() != parent_pid:
        os._exit(0)
tornado.ioloop.PeriodicCallback(check_parent, 500).start()
bridge.run()
"""


class ViewerError(PlannerError):
    """The meshcat server could not be started or stopped, or stopped answering."""


def _family(host: str) -> socket.AddressFamily:
    return socket.AF_INET6 if ":" in host else socket.AF_INET


def free_port(host: str = HOST) -> int:
    """A TCP port on ``host`` that is free right now (the OS picks it)."""
    with socket.socket(_family(host), socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def _port_is_free(port: int, host: str = HOST) -> bool:
    with socket.socket(_family(host), socket.SOCK_STREAM) as s:
        try:
            s.bind((host, port))
        except OSError:
            return False
    return True


def check_host(host: object) -> str:
    """Validate the address the web server binds to: an IPv4 or IPv6 address (``"0.0.0.0"``:
    every interface, so anyone on the network can open the scene).

    Raises:
        InputError: If ``host`` is not an IP address written as text.
    """
    if isinstance(host, str):
        with contextlib.suppress(ValueError):
            return str(ipaddress.ip_address(host))
    raise InputError("host", f"expected an IP address such as 127.0.0.1 (this machine only) or 0.0.0.0 "
                             f"(every interface), got {describe(host)}")


def check_port_free(port: object, host: str = HOST) -> int | None:
    """:func:`check_port`, and the port free on ``host`` now (the CLI checks before planning).

    Raises:
        InputError: If ``port`` is invalid or in use.
    """
    port = check_port(port)
    host = check_host(host)
    if port is not None and not _port_is_free(port, host):
        raise InputError("port", f"port {port} on {host} is in use; choose another or omit it for a free one")
    return port


def check_port(port: object) -> int | None:
    """Validate a user-given web port: None (pick a free one) or an int in 1..65535.

    Raises:
        InputError: If ``port`` is not an integer in 1..65535.
    """
    if port is None:
        return None
    if isinstance(port, bool) or not isinstance(port, int):
        raise InputError("port", f"expected an integer in 1..65535 or None, got {describe(port)}")
    if not 1 <= port <= 65535:
        raise InputError("port", f"expected an integer in 1..65535, got {port}")
    return port


class ViewerServer:
    """A meshcat server process owned by this process, and a visualizer connected to it.

    Use it as a context manager so the server is stopped on errors and on Ctrl-C::

        with ViewerServer() as server:
            draw_box(server.visualizer, box)  # planner.viz.draw_box
            print(server.web_url)

    Args:
        port: Web port (the page is ``http://127.0.0.1:<port>/static/``); a free one when None.
        host: Address the web server binds to (:func:`check_host`); the loopback interface
            by default, so only this machine can open the page.
        start: Start the process now (otherwise call :meth:`start`).

    Attributes:
        pid: PID of the server process (also its process-group id), None before start.
        web_url: URL of the viewer page, e.g. ``http://127.0.0.1:7000/static/``.
        zmq_url: URL of the server's ZMQ socket, e.g. ``tcp://127.0.0.1:6001``.

    Raises:
        InputError: If ``port`` is not a valid port number or is already in use, or ``host``
            is not an IP address.
        ViewerError: If the server process does not start.
    """

    def __init__(self, port: int | None = None, *, host: str = HOST, start: bool = True) -> None:
        self.port = check_port(port)
        self.host = check_host(host)
        self.pid: int | None = None
        self.web_url: str | None = None
        self.zmq_url: str | None = None
        self._proc: subprocess.Popen | None = None
        self._visualizer: Any = None
        self._stderr: list[str] = []
        if start:
            self.start()

    # -- process -------------------------------------------------------------------------
    def start(self) -> ViewerServer:
        """Start the server process and wait until it prints its URLs.

        Raises:
            InputError: If the chosen port is in use.
            ViewerError: If the process exits or stays silent for :data:`START_TIMEOUT_S`.
        """
        if self._proc is not None:
            raise ViewerError(f"the viewer server is already running (pid {self.pid})")
        check_port_free(self.port, self.host)
        web_port = self.port if self.port is not None else free_port(self.host)
        zmq_port = free_port()
        args = [sys.executable, "-I", "-u", "-c", _CHILD_CODE, str(os.getpid()), str(zmq_port), str(web_port),
                PAGE_SCRIPT, self.host]
        self._proc = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                      stderr=subprocess.PIPE, start_new_session=True, text=True)
        self.pid = self._proc.pid
        urls: dict[str, str] = {}
        ready = threading.Event()

        def read_stdout(stream: io.TextIOBase) -> None:
            for line in stream:
                key, _, value = line.strip().partition("=")
                if key in ("zmq_url", "web_url"):
                    urls[key] = value
                    if len(urls) == 2:
                        ready.set()
            ready.set()  # EOF: the process is gone

        def read_stderr(stream: io.TextIOBase) -> None:
            for line in stream:  # keep the pipe drained; remember the tail for error messages
                self._stderr.append(line.rstrip())
                del self._stderr[:-20]

        threading.Thread(target=read_stdout, args=(self._proc.stdout,), daemon=True).start()
        threading.Thread(target=read_stderr, args=(self._proc.stderr,), daemon=True).start()
        ready.wait(START_TIMEOUT_S)
        if len(urls) != 2:
            self.stop()
            tail = " | ".join(self._stderr[-3:]) or "no output"
            raise ViewerError(f"the meshcat server did not start within {START_TIMEOUT_S:g} s ({tail})")
        self.web_url, self.zmq_url = urls["web_url"], urls["zmq_url"]
        return self

    @property
    def running(self) -> bool:
        """True while the server process is alive."""
        return self._proc is not None and self._proc.poll() is None

    @property
    def visualizer(self):
        """A ``meshcat.Visualizer`` connected to this server (created on first use).

        Raises:
            ViewerError: If the server is not running.
        """
        if not self.running:
            raise ViewerError("the viewer server is not running")
        if self._visualizer is None:
            import meshcat
            import zmq

            with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL; we print our own
                vis = meshcat.Visualizer(zmq_url=self.zmq_url)
            vis.window.zmq_socket.setsockopt(zmq.RCVTIMEO, REPLY_TIMEOUT_MS)
            vis.window.zmq_socket.setsockopt(zmq.LINGER, 0)
            self._visualizer = vis
        return self._visualizer

    def stop(self, timeout_s: float = STOP_TIMEOUT_S) -> None:
        """Stop the server: SIGTERM to its process group, SIGKILL after ``timeout_s``, reap.

        Safe to call more than once.
        """
        if self._visualizer is not None:
            with contextlib.suppress(Exception):
                self._visualizer.window.zmq_socket.close(linger=0)
            self._visualizer = None
        proc, self._proc = self._proc, None
        if proc is None:
            return
        for sig, wait_s in ((signal.SIGTERM, timeout_s), (signal.SIGKILL, timeout_s)):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, sig)
            try:
                proc.wait(wait_s)
                break
            except subprocess.TimeoutExpired:
                continue
        for stream in (proc.stdout, proc.stderr):
            with contextlib.suppress(Exception):
                stream.close()

    def __enter__(self) -> ViewerServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def __del__(self) -> None:  # last resort; the context manager is the normal path
        with contextlib.suppress(Exception):
            self.stop()

    def __repr__(self) -> str:
        return f"ViewerServer(pid={self.pid}, web_url={self.web_url!r}, running={self.running})"


def serve_until_interrupted(draw: Callable[[Any], object], *, port: int | None = None, host: str = HOST,
                            announce: Callable[[str], object] = print,
                            ready: Callable[[ViewerServer], object] | None = None,
                            poll_s: float = 0.2) -> int:
    """Start a server, draw into it, print its URL and serve until Ctrl-C (or SIGTERM).

    The server process is stopped on every exit path: Ctrl-C, SIGTERM, an error in
    ``draw``, or the server dying on its own.

    Args:
        draw: Called with the connected ``meshcat.Visualizer`` to draw the scene.
        port: Web port; a free one when None.
        host: Address the web server binds to (default: 127.0.0.1, this machine only).
        announce: Receives the lines to show the user (URL, server PID, how to stop).
        ready: Called with the server once the scene is drawn (tests use it).
        poll_s: Interval [s] at which the server process is checked while serving.

    Returns:
        0 after Ctrl-C / SIGTERM; 1 if the server process died on its own.

    Raises:
        InputError: If ``port`` is invalid or in use.
        ViewerError: If the server does not start.
    """
    previous = None
    if threading.current_thread() is threading.main_thread():
        def on_sigterm(signum: int, frame: object) -> None:
            raise KeyboardInterrupt

        previous = signal.signal(signal.SIGTERM, on_sigterm)
    try:
        with ViewerServer(port, host=host) as server:
            draw(server.visualizer)
            announce(f"meshcat viewer: {server.web_url}")
            if not ipaddress.ip_address(server.host).is_loopback:
                announce(f"note: the viewer listens on {server.host}: other machines can open the scene")
            announce(f"meshcat server pid: {server.pid}")
            announce("serving until Ctrl-C")
            with contextlib.suppress(Exception):
                sys.stdout.flush()  # the URL must reach a pipe now, not when the buffer fills
            if ready is not None:
                ready(server)
            while server.running:
                time.sleep(poll_s)
            announce("the meshcat server stopped on its own")
            return 1
    except KeyboardInterrupt:  # the with-block has stopped the server by now
        announce("meshcat server stopped")
        return 0
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
