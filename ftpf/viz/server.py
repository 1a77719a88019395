"""The live meshcat server and its zmq bridge.

:func:`~ftpf.viz.scene.replay` plays a Result in a running meshcat server (``ftpf view
RESULT.npz``). The server (:func:`start_viewer`) has two sockets, each on a port the system
picks free when it starts: its web port (the page and its websocket) listens on 127.0.0.1 only
unless ``host=`` (``--host``) names another address, and its command socket (zmq, which this
process drives) on 127.0.0.1 whatever ``host`` is (meshcat 0.3's own server binds its web port
on every interface whatever its host, and its command socket on that host, on the first free
ports from 7000 and 6000); ``ftpf view`` prints its address once, waits for a browser
(:func:`wait_for_browser`), replays, and keeps serving until Ctrl-C (exit 130). Neither socket
asks who connects: docs/viewer.md says what another user of the machine can do with them."""

from __future__ import annotations

import atexit
import contextlib
import io
import logging
import os
import subprocess
import sys
import tempfile
import time

from ..errors import VisualizationError
from .base import _meshcat

log = logging.getLogger(__name__)

#: Run by ``python -c`` in the server process: meshcat's own bridge (zmqserver), its web port
#: bound to the one address ``host`` (meshcat 0.3 binds it on every interface and has no option
#: for it) and its command socket (zmq) to 127.0.0.1 whatever ``host`` is, each on a port the
#: system picks free (meshcat's own are the first free ones from 7000 and 6000: ports another
#: user of the machine could guess), with one more request, ``ftpf_browsers`` (how many pages
#: are connected), answered at once: meshcat's own ``wait`` answers from a timer, after which the
#: server never reads the next command. Its ``web_url`` names ``host`` (the loopback address for
#: a wildcard one: 0.0.0.0, ::). The process ends when its parent does.
_SERVER = r"""
import os, sys, threading, time
import tornado.httpserver, tornado.netutil, tornado.web
import zmq
from meshcat.servers import zmqserver

host, parent = sys.argv[1], os.getppid()


def listen(self, port, address=None, **kw):  # on host only, port 0: a free one (every socket the same)
    sockets = tornado.netutil.bind_sockets(port, host)
    server = tornado.httpserver.HTTPServer(self, **kw)
    server.add_sockets(sockets)
    self.ftpf_port = sockets[0].getsockname()[1]
    return server


tornado.web.Application.listen = listen


class Bridge(zmqserver.ZMQWebSocketBridge):
    def handle_zmq(self, frames):
        if frames[0] == b"ftpf_browsers":
            self.zmq_socket.send(str(len(self.websocket_pool)).encode())
        else:
            super().handle_zmq(frames)


def orphaned():
    while os.getppid() == parent:
        time.sleep(1.0)
    os._exit(0)

threading.Thread(target=orphaned, daemon=True).start()
bridge = Bridge(zmq_url="tcp://127.0.0.1:*", port=0)  # the command socket: this machine only
bridge.zmq_url = bridge.zmq_socket.getsockopt_string(zmq.LAST_ENDPOINT)
bridge.fileserver_port = bridge.app.ftpf_port
url_host = {"0.0.0.0": "127.0.0.1", "::": "::1"}.get(host, host)
url_host = "[" + url_host + "]" if ":" in url_host else url_host
bridge.web_url = "http://%s:%d/static/" % (url_host, bridge.fileserver_port)
print("zmq_url=" + bridge.zmq_url, flush=True)
print("web_url=" + bridge.web_url, flush=True)
try:
    bridge.run()
except KeyboardInterrupt:
    pass
"""


def _launch_server(host: str):
    """(process, zmq_url, web_url) of a new meshcat server listening on ``host``."""
    err = tempfile.TemporaryFile()
    env = dict(os.environ)
    proc = subprocess.Popen([sys.executable, "-u", "-c", _SERVER, host], stdout=subprocess.PIPE, stderr=err,
                            stdin=subprocess.DEVNULL, env=env, start_new_session=True)
    urls = {}
    while len(urls) < 2:
        line = proc.stdout.readline().decode("utf-8", "replace").strip()
        if not line and proc.poll() is not None:
            err.seek(0)
            last = err.read().decode("utf-8", "replace").strip().splitlines()
            raise RuntimeError(f"the server exited with code {proc.returncode}"
                               + (f": {last[-1]}" if last else ""))
        key, _, value = line.partition("=")
        if key in ("zmq_url", "web_url"):
            urls[key] = value
    atexit.register(_kill, proc)
    return proc, urls["zmq_url"], urls["web_url"]


def _kill(proc) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:  # pragma: no cover
            proc.kill()
            proc.wait()


def start_viewer(open_browser: bool = False, *, host: str = "127.0.0.1"):
    """A meshcat Visualizer connected to a new server on this machine (its web page at
    ``vis.url()``, listening on ``host`` only: 127.0.0.1, this machine only, by default; its
    command socket, ``vis.window.zmq_url``, always on 127.0.0.1; both on ports the system picks
    free), a VisualizationError if none starts. Nothing is printed: the caller says where the
    viewer is (and warns when ``host`` is not a loopback address: ``ftpf view --host``); both
    addresses are logged at INFO."""
    meshcat = _meshcat()
    proc = None
    try:
        proc, zmq_url, _ = _launch_server(host)
        with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL on connecting
            vis = meshcat.Visualizer(zmq_url=zmq_url)
    except Exception as exc:  # any failure of the server or the connection is "no server"
        if proc is not None:
            _kill(proc)
        raise VisualizationError(f"the meshcat server could not start ({type(exc).__name__}: {exc})",
                                 where="meshcat", hint="use --html OUT.html for a file that needs no server") from None
    vis.window.server_proc = proc
    log.info("meshcat server: its page at %s, its command socket at %s", vis.url(), zmq_url)
    if open_browser:
        vis.open()
    return vis


def stop_viewer(vis) -> None:
    """Stop the server :func:`start_viewer` started for ``vis`` (nothing for other visualizers)."""
    proc = getattr(vis.window, "server_proc", None)
    if proc is not None:
        _kill(proc)


def browsers(vis):
    """How many pages are connected to the server :func:`start_viewer` started for ``vis``;
    None where the server cannot say (another meshcat server, or no server)."""
    sock = getattr(vis.window, "zmq_socket", None)
    if sock is None:
        return None
    sock.send(b"ftpf_browsers")
    reply = sock.recv().decode("utf-8", "replace")
    return int(reply) if reply.isdigit() else None


def wait_for_browser(vis, *, poll: float = 0.2) -> None:
    """Block until a browser has the viewer's page open, asking the server every ``poll`` s
    (Ctrl-C raises KeyboardInterrupt between the questions). Where the server cannot say (see
    :func:`browsers`) it returns at once: meshcat 0.3's own ``Visualizer.wait`` leaves its
    server answering no further command."""
    while True:
        n = browsers(vis)
        if n is None or n > 0:
            return
        time.sleep(poll)


def serve_forever(vis, *, poll: float = 1.0) -> None:
    """Keep the viewer's server up until Ctrl-C (KeyboardInterrupt, raised to the caller); a
    VisualizationError if the server stops by itself."""
    proc = getattr(vis.window, "server_proc", None)
    while True:
        if proc is not None and proc.poll() is not None:
            raise VisualizationError(f"the meshcat server stopped (exit code {proc.returncode})", where="meshcat",
                                     hint="start ftpf view again")
        time.sleep(poll)
