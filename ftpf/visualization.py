"""meshcat visualisation of runs: the scene, live replay, and a self-contained HTML animation.

The scene of a Result (:func:`build_scene`) holds

* the robot (``pinocchio.visualize.MeshcatVisualizer``);
* the **environment the run used**: the constraint is rebuilt from the Result's saved scenario
  by :func:`ftpf.run.build.build` (:func:`environment_constraint`), so a plane with
  ``environment.through_tool = true`` is drawn where the builder put it (through the tool at
  ``reference.q0``), not at the raw ``environment.offset`` of the file. A plane is drawn as a
  slab whose face is the plane and whose body lies on the side the robot pushes towards
  (``Phi > 0``); a cylinder (the paper's configuration A among them) as a ring of that kind; a
  sphere as a transparent shell;
* the tool point, the desired tool path, the contact-force arrow and a marker on each faulty
  joint while its fault is active;
* a readout of the time, the contact force and the active fault (below).

Colours (all distinct; constants of this module):

=====================  ==================  ==============================================
item                   colour              constant
=====================  ==================  ==============================================
surface                tan ``#D2B48C``     ``SURFACE_COLOR``
tool point             magenta ``#FF00FF`` ``TOOL_COLOR`` (drawn on top, never hidden)
contact-force arrow    cyan ``#00C8FF``    ``ARROW_COLOR``
faulty-joint marker    red ``#FF0000``     ``FAULT_COLOR`` (drawn on top while active)
desired tool path      green ``#22AA22``   ``PATH_COLOR``
=====================  ==================  ==============================================

The arrow lies on the robot's side of the surface: it ends at the tool while the tool pushes
(``f_c > 0``) and starts there while it pulls; it is ``ARROW_AT_FD`` times the scene size long
at ``|f_c| = |f_d|`` (at most twice that). Every size is a fraction of the scene size, the
largest distance of a joint or the tool from the camera target over the run.

**Camera.** The view is centred on the tool path (meshcat 0.3 orbits about the origin, so the
scene is shifted to put the tool path's centre there; the grid and axes move with it). An arm
whose joint axes are all parallel (a planar arm; prismatic joints perpendicular to them) is
seen from above along that axis, so the contact with a wall or ring is in plain view; any other
arm is seen from its side of the surface, 25 degrees above its tangent plane, across its reach.
The distance fits every joint and the tool over the run into the 75 degree field of view.

**Readout.** A panel in the top-left corner of the view, drawn as a child of the camera (it
stays put while the view is turned): ``t = ... s``, ``f_c = ... N`` (``|f_c|`` for k > 1
constraint rows) with ``f_d``, and ``fault: <joint names>`` or ``fault: none``. It is made
of PNG images of text (rendered here with the DejaVu Sans Mono font shipped with matplotlib),
one per label and one per digit value of each digit place, shown and hidden per frame: in the
live viewer by ``visible`` properties, in the HTML export by ``.visible`` tracks of the meshcat
animation, which therefore needs no server, no script of its own and no network.

* :func:`replay` plays a Result in a running meshcat server (``ftpf view RESULT.npz``). The
  server (:func:`start_viewer`) has two sockets: its web port (the page and its websocket)
  listens on 127.0.0.1 only unless ``host=`` (``--host``) names another address, and its
  command socket (zmq, which this process drives) on 127.0.0.1 whatever ``host`` is (meshcat
  0.3's own server binds its web port on every interface whatever its host, and its command
  socket on that host); ``ftpf view`` prints its address once, waits for a browser
  (:func:`wait_for_browser`), replays, and keeps serving until Ctrl-C (exit 130).
* :func:`export_html` writes one HTML file holding the viewer's JavaScript, the scene and the
  animation: it opens in a browser with no server and no network (``--html OUT.html``). The
  scene is recorded by :class:`RecordingWindow`, so no server is started for it. The page plays
  the run once; ``OUT.html#t=12.5`` (or ``export_html(..., at=12.5)``, ``--at 12.5``) opens it
  paused at simulated time 12.5 s instead (the frame at or before it).

meshcat is imported inside the functions that need it; without it, or when no server can
start, a :class:`~ftpf.errors.VisualizationError` says so in one line.
"""

from __future__ import annotations

import atexit
import base64
import contextlib
import functools
import io
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from ._io import atomic_write_text
from .errors import FtpfError, VisualizationError

__all__ = ["RecordingWindow", "Scene", "Surface", "build_scene", "replay", "export_html", "scene_html", "LiveView",
           "start_viewer", "stop_viewer", "browsers", "wait_for_browser", "serve_forever", "environment_constraint",
           "decode_html", "surface_of", "SURFACE_COLOR", "TOOL_COLOR", "ARROW_COLOR", "FAULT_COLOR", "PATH_COLOR",
           "ARROW_AT_FD"]

SURFACE_COLOR = 0xD2B48C
TOOL_COLOR = 0xFF00FF
ARROW_COLOR = 0x00C8FF
FAULT_COLOR = 0xFF0000
PATH_COLOR = 0x22AA22
#: Background gradient (RGB in 0-1, top and bottom): light grey, so that no item's colour is near it.
BACKGROUND = ([0.98, 0.98, 0.98], [0.70, 0.71, 0.75])
#: Arrow length at |f_c| = |f_d|, as a fraction of the scene size (capped at twice that).
ARROW_AT_FD = 0.3
#: The view of a non-planar arm: its elevation above the surface's tangent plane, degrees.
ELEVATION_DEG = 25.0
#: meshcat's default camera: vertical field of view, degrees.
FOV_DEG = 75.0

#: The camera node of meshcat's viewer and the readout under it (in camera coordinates).
CAMERA = "/Cameras/default/rotated/<object>"
READOUT = CAMERA + "/ftpf_readout"
_ON_TOP = 900  # renderOrder of the markers drawn over the scene (depthTest off)


def _meshcat():
    try:
        import meshcat
        import meshcat.animation
        import meshcat.geometry
    except ImportError as exc:
        raise VisualizationError("meshcat is not installed", where="ftpf.visualization",
                                 hint="pip install meshcat") from exc
    return meshcat


@functools.lru_cache(maxsize=None)
def _kinds():
    """Two meshcat scene elements meshcat 0.3 lacks: a mesh with a render order (drawn after the
    rest) and three.js's PlaneGeometry (the readout's images)."""
    g = _meshcat().geometry

    class OrderedMesh(g.Mesh):
        def __init__(self, geometry, material, render_order: int):
            super().__init__(geometry, material)
            self.render_order = render_order

        def lower(self):
            data = super().lower()
            data["object"]["renderOrder"] = self.render_order
            return data

        @classmethod
        def line(cls, geometry, material, render_order: int):
            line = cls(geometry, material, render_order)
            line._type = "Line"
            return line

    class PlaneGeometry(g.Geometry):
        def __init__(self, width: float, height: float):
            super().__init__()
            self.width, self.height = float(width), float(height)

        def lower(self, object_data):
            return {"uuid": self.uuid, "type": "PlaneGeometry", "width": self.width, "height": self.height}

    return OrderedMesh, PlaneGeometry


class RecordingWindow:
    """A stand-in for meshcat's server connection that keeps every command (lowered) instead of
    sending it, so a scene can be built and exported without a server."""

    def __init__(self):
        self.commands: list[dict] = []
        self.web_url = None

    def send(self, command):
        self.commands.append(command.lower())

    def open(self):  # pragma: no cover - nothing to open
        return self

    def close(self):
        pass


# ---------------------------------------------------------------------------- the live server
#: Run by ``python -c`` in the server process: meshcat's own bridge (zmqserver), its web port
#: bound to the one address ``host`` (meshcat 0.3 binds it on every interface and has no option
#: for it) and its command socket (zmq) to 127.0.0.1 whatever ``host`` is, with one more request,
#: ``ftpf_browsers`` (how many pages are connected), answered at once: meshcat's own ``wait``
#: answers from a timer, after which the server never reads the next command. Its ``web_url``
#: names ``host`` (the loopback address for a wildcard one: 0.0.0.0, ::). The process ends when
#: its parent does.
_SERVER = r"""
import os, sys, threading, time
import tornado.web
from meshcat.servers import zmqserver

host, parent = sys.argv[1], os.getppid()
_listen = tornado.web.Application.listen
tornado.web.Application.listen = lambda self, port, address=host, **kw: _listen(self, port, address, **kw)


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
bridge = Bridge(host="127.0.0.1")  # the command socket: this machine only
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
    command socket always on 127.0.0.1), a VisualizationError if none starts. Nothing is
    printed: the caller says where the viewer is (and warns when ``host`` is not a loopback
    address: ``ftpf view --host``)."""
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


# ---------------------------------------------------------------------------- the environment
def environment_constraint(scenario):
    """The constraint a run used, rebuilt from its scenario (a Scenario, or the saved dict) by
    the builder's own :func:`ftpf.run.build.build_environment` (so ``through_tool``
    resolves as it did)."""
    from .run.build import build_environment
    from .scenario import Scenario, scenario_from_dict

    return build_environment(scenario if isinstance(scenario, Scenario) else scenario_from_dict(scenario))[1]


@dataclass
class Surface:
    """What is drawn of an environment: ``kind`` plane (``normal . p = offset``), cylinder
    (``point``, ``axis``, ``radius``) or sphere (``point`` its centre, ``radius``). ``normal``
    of a plane is the side the robot pushes towards (Phi > 0); ``exact`` is False where the
    constraint is not this surface in task space (the paper's literal Phi_B)."""

    kind: str
    normal: np.ndarray = None
    offset: float = 0.0
    point: np.ndarray = None
    axis: np.ndarray = None
    radius: float = 0.0
    exact: bool = True

    def normal_at(self, p) -> np.ndarray:
        """Unit normal at (near) p, towards Phi > 0."""
        if self.kind == "plane":
            return self.normal
        d = np.asarray(p, dtype=float) - self.point
        if self.kind == "cylinder":
            d = d - self.axis * (self.axis @ d)
        return d / max(np.linalg.norm(d), 1e-12)


def _joint_axis(robot, q, dof: int):
    """(origin, unit axis) in the world of the joint owning velocity index ``dof``."""
    model, data = robot.model, robot.create_data()
    pin.computeJointJacobians(model, data, q)
    jid = model.getJointId(robot.joint_of_dof(dof))
    w = data.J[3:, dof]
    return data.oMi[jid].translation.copy(), w / max(np.linalg.norm(w), 1e-12)


def surface_of(constraint, robot, q) -> Surface:
    """The :class:`Surface` of a built constraint (``q``: a configuration, for the joint-space
    constraints' base joint)."""
    from .plant.constraints import (
        ConstraintKind,
        Cylinder,
        PaperConstraint,
        Plane,
        Sphere,
    )

    if isinstance(constraint, Plane):
        return Surface("plane", normal=np.asarray(constraint.normal, dtype=float), offset=float(constraint.offset))
    if isinstance(constraint, Sphere):
        return Surface("sphere", point=np.asarray(constraint.center, dtype=float), radius=float(constraint.radius))
    if isinstance(constraint, Cylinder):
        return Surface("cylinder", point=np.asarray(constraint.center, dtype=float),
                       axis=np.asarray(constraint.axis, dtype=float), radius=float(constraint.radius))
    if isinstance(constraint, PaperConstraint):
        r = constraint.record
        if r.kind == ConstraintKind.PAPER_A:
            # Phi_A = 0 fixes cos q_j = (offset - l1) / l2: the tool at this distance from joint i's axis
            radius = float(np.sqrt(r.l1**2 + r.l2**2 + 2 * r.l1 * (r.offset - r.l1)))
            point, axis = _joint_axis(robot, q, r.i)
            return Surface("cylinder", point=point, axis=axis, radius=radius)
        # Phi_B: the tool's x = wall (relative angles); the literal reading is no wall, drawn all the same
        return Surface("plane", normal=np.array([1.0, 0.0, 0.0]), offset=float(r.offset),
                       exact=r.kind == ConstraintKind.PAPER_B)
    name = getattr(constraint, "name", type(constraint).__name__)
    raise VisualizationError(f"no drawing for the constraint '{name}'",
                             where="scene", hint="plane, cylinder, sphere, paper_a, paper_b")


def _ring(r_in: float, r_out: float, height: float, segments: int = 96):
    """Vertices and faces of a ring (annulus extruded by ``height``) about +y, centred on its origin."""
    a = np.linspace(0.0, 2 * np.pi, segments + 1)
    c, s = np.cos(a), np.sin(a)
    h = height / 2
    verts, faces = [], []

    def quad_strip(p0, p1):  # p0, p1: (segments + 1, 3) rows joined by quads
        base = sum(len(v) for v in verts)
        verts.append(np.vstack([p0, p1]))
        n = len(p0)
        for i in range(n - 1):
            faces.append([base + i, base + i + 1, base + n + i + 1])
            faces.append([base + i, base + n + i + 1, base + n + i])

    def ring_at(r, y):
        return np.column_stack([r * c, np.full_like(c, y), r * s])

    quad_strip(ring_at(r_out, -h), ring_at(r_out, h))   # outer wall
    quad_strip(ring_at(r_in, h), ring_at(r_in, -h))     # inner wall
    quad_strip(ring_at(r_in, h), ring_at(r_out, h))     # top
    quad_strip(ring_at(r_out, -h), ring_at(r_in, -h))   # bottom
    return np.vstack(verts), np.array(faces)


def _rot_y_to(direction) -> np.ndarray:
    """A rotation taking +y (meshcat's cylinder axis) to ``direction``."""
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    y = np.array([0.0, 1.0, 0.0])
    v = np.cross(y, d)
    c = float(y @ d)
    if np.linalg.norm(v) < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx * (1.0 / (1.0 + c))


def _surface_drawing(surface: Surface, centre, path_pts, size: float, planar_axis):
    """(meshcat geometry, 4x4 placement, opacity) of ``surface`` around ``centre``: a slab or
    ring of thickness 0.04 x ``size`` on the Phi > 0 side. Seen along a planar arm's axis, it
    is 0.1 x ``size`` high about the plane of motion."""
    g = _meshcat().geometry
    thick = 0.04 * size
    T = np.eye(4)
    if surface.kind == "plane":
        n = surface.normal
        foot = centre - n * (n @ centre - surface.offset)  # the centre's foot on the plane
        tangential = [np.linalg.norm((p - foot) - n * (n @ (p - foot))) for p in path_pts] or [0.0]
        side = 2 * max(tangential) + 0.5 * size
        R = _rot_y_to(n)
        height = side
        if planar_axis is not None and abs(n @ planar_axis) < 1e-6:
            # the box's local z along the planar axis, x along the wall
            x = np.cross(n, planar_axis)
            R = np.column_stack([x, n, planar_axis])
            height = 0.1 * size
        T[:3, :3] = R
        T[:3, 3] = foot + n * (thick / 2)
        return g.Box([side, thick, height]), T, 1.0
    if surface.kind == "cylinder":
        a = surface.axis
        height = 0.1 * size if planar_axis is not None else 0.5 * size
        verts, faces = _ring(surface.radius, surface.radius + thick, height)
        T[:3, :3] = _rot_y_to(a)
        T[:3, 3] = surface.point + a * float(a @ (centre - surface.point))
        return g.TriangularMeshGeometry(verts, faces), T, 1.0
    if surface.kind == "sphere":
        T[:3, 3] = surface.point
        return g.Sphere(surface.radius), T, 0.3
    raise VisualizationError(f"no drawing for surface kind '{surface.kind}'", where="scene")


# ---------------------------------------------------------------------------- the camera
def _planar_axis(robot, q):
    """The common axis (unit, pointing up where it can) of an arm whose revolute joints are all
    parallel and whose prismatic joints are perpendicular to them; None for any other arm."""
    model, data = robot.model, robot.create_data()
    pin.computeJointJacobians(model, data, q)
    lin, ang = data.J[:3], data.J[3:]
    norms = np.linalg.norm(ang, axis=0)
    revolute = norms > 1e-9
    if not revolute.any():
        return None
    a = ang[:, np.argmax(revolute)] / norms[np.argmax(revolute)]
    if any(np.linalg.norm(np.cross(a, ang[:, i] / norms[i])) > 1e-6 for i in np.flatnonzero(revolute)):
        return None
    if any(abs(a @ lin[:, i]) > 1e-6 * max(np.linalg.norm(lin[:, i]), 1.0) for i in np.flatnonzero(~revolute)):
        return None
    if abs(a[2]) > 1e-9:
        return a if a[2] > 0 else -a
    return a if (a @ np.array([1.0, 1.0, 1.0])) >= 0 else -a


def _view_direction(surface: Surface, centre, base, planar_axis) -> np.ndarray:
    """Unit vector from the camera target towards the camera."""
    if planar_axis is not None:
        return planar_axis
    n = surface.normal_at(centre)
    r = centre - base
    r_t = r - n * (n @ r)
    if np.linalg.norm(r_t) < 1e-6:  # the tool straight along the normal from the base
        r_t = np.cross(n, [0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.cross(n, [1.0, 0.0, 0.0])
    side = np.cross(n, r_t)
    side /= np.linalg.norm(side)
    if side[2] < -1e-9:
        side = -side
    e = np.radians(ELEVATION_DEG)
    v = -np.sin(e) * n + np.cos(e) * side
    return v / np.linalg.norm(v)


def _camera_distance(points, centre, view) -> float:
    """The distance along ``view`` from ``centre`` at which every point is inside the vertical
    field of view (with 5 % to spare)."""
    tan_half = np.tan(np.radians(FOV_DEG) / 2)
    d = points - centre
    along = d @ view
    lateral = np.linalg.norm(d - np.outer(along, view), axis=1)
    return 1.05 * float(np.max(along + lateral / tan_half))


def _set_camera(vis, target, eye) -> None:
    """Look from ``eye`` at ``target`` (world). meshcat 0.3's orbit controls turn about the
    world origin, so the scene (robot, surface, grid, axes) is shifted by ``-target`` and the
    camera is put at ``eye - target``, in the three.js frame of the camera node (y up)."""
    shift = np.eye(4)
    shift[:3, 3] = -np.asarray(target, dtype=float)
    for node in ("/meshcat", "/Grid", "/Axes"):
        vis[node].set_transform(shift)
    w = np.asarray(eye, dtype=float) - target
    vis[CAMERA].set_property("position", [float(w[0]), float(w[2]), float(-w[1])])


# ---------------------------------------------------------------------------- the readout
_FONT_PX = 40
_CELL_H = 64  # px, the height of every text image


@functools.lru_cache(maxsize=None)
def _font():
    import matplotlib
    from PIL import ImageFont

    return ImageFont.truetype(str(Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSansMono.ttf"),
                              _FONT_PX)


def _advance() -> float:
    """Width of one character of the readout's monospaced font, px."""
    return float(_font().getlength("0"))


@functools.lru_cache(maxsize=None)
def _text_png(text: str) -> tuple[bytes, int]:
    """A PNG of ``text`` (dark grey on transparent, left-aligned, _CELL_H px high, the width a
    power of two) and its width in px."""
    from PIL import Image, ImageDraw

    font = _font()
    width = 1 << max(3, int(np.ceil(np.log2(max(len(text), 1) * _advance() + 2))))
    img = Image.new("RGBA", (width, _CELL_H), (0, 0, 0, 0))
    ascent, descent = font.getmetrics()
    ImageDraw.Draw(img).text((1, (_CELL_H - ascent - descent) // 2), text, font=font, fill=(20, 20, 28, 255))
    buf = io.BytesIO()
    img.save(buf, format="PNG")
    return buf.getvalue(), width


class _Number:
    """A number shown in fixed digit places: an optional sign, ``whole`` digits (leading zeros
    blank), a static point and ``decimals`` digits; each place holds one image node per digit."""

    def __init__(self, name: str, values, decimals: int = 2):
        finite = np.asarray(values, dtype=float)
        finite = finite[np.isfinite(finite)]
        top = float(np.max(np.abs(finite))) if finite.size else 0.0
        self.name, self.decimals = name, decimals
        self.signed = bool(finite.size and finite.min() < 0)
        self.whole = len(f"{top:.{decimals}f}".split(".")[0]) + 1  # a spare place (a live run can exceed the seed)
        self.places = (1 if self.signed else 0) + self.whole + decimals

    def chars(self, v: float) -> list[str]:
        """The character of each place (" " is blank)."""
        if not np.isfinite(v):
            return [" "] * self.places
        top = 10.0**self.whole - 10.0**-self.decimals
        whole, frac = f"{min(abs(v), top):.{self.decimals}f}".split(".")
        out = ([("-" if v < 0 and float(f"{abs(v):.{self.decimals}f}") > 0 else " ")] if self.signed else [])
        return out + list(whole.rjust(self.whole)) + list(frac)


class _Readout:
    """The text panel of the scene (see the module docstring)."""

    def __init__(self, vis, result, robot, faulty, *, k_rows: int):
        self.line_h = 0.06  # camera units: the panel is drawn 1 unit in front of the camera
        self.px = self.line_h / _CELL_H  # camera units per image px
        self.images: list[tuple[str, str, int, float]] = []  # (node, text, line, column) of every image
        self.dynamic: list[str] = []  # the nodes shown and hidden per frame
        t = np.asarray(result.t, dtype=float)
        f = np.asarray(result.f_c, dtype=float)
        fd = np.asarray(result.f_d, dtype=float)
        self.k = k_rows
        f_shown = f[:, 0] if k_rows == 1 else np.linalg.norm(f, axis=1)
        fd_shown = fd[:, 0] if k_rows == 1 else np.linalg.norm(fd, axis=1)
        label = "f_c" if k_rows == 1 else "|f_c|"
        self.t_num = _Number("t", t)
        self.f_num = _Number("f", f_shown)
        fd_const = fd_shown.size == 0 or np.allclose(fd_shown, fd_shown[0])
        self.fd_num = None if fd_const else _Number("fd", fd_shown)
        col = self._label("t_label", "t =", 0, 0)
        col = self._number(self.t_num, 0, col + 1)
        self._label("t_unit", "s", 0, col + 1)
        col = self._label("f_label", f"{label} =", 1, 0)
        col = self._number(self.f_num, 1, col + 1)
        col = self._label("f_unit", "N", 1, col + 1)
        if self.fd_num is None:
            fd0 = float(fd_shown[0]) if fd_shown.size else 0.0
            col = self._label("fd_label", f"(f_d = {fd0:g} N)", 1, col + 2)
        else:
            col = self._label("fd_label", "(f_d =", 1, col + 2)
            col = self._number(self.fd_num, 1, col + 1)
            col = self._label("fd_unit", "N)", 1, col + 1)
        on = np.asarray(result.fault)[:, faulty] != 0.0
        rows = np.unique(on, axis=0) if on.size else np.zeros((0, len(faulty)), dtype=bool)
        self.fault_sets = sorted({tuple(j for j, a in zip(faulty, row) if a) for row in rows} | {()})
        names = [robot.joint_of_dof(j) for j in range(robot.nv)]
        self.fault_nodes = {}
        width = col
        for i, s in enumerate(self.fault_sets):
            text = "fault: " + (", ".join(names[j] for j in s) if s else "none")
            node = f"fault/{i}"
            self.fault_nodes[s] = node
            self.dynamic.append(node)
            self.images.append((node, text, 2, 0))
            width = max(width, len(text))
        self.width = width
        self._draw(vis)

    def _label(self, node: str, text: str, line: int, column: float) -> float:
        self.images.append((node, text, line, column))
        return column + len(text)

    def _number(self, num: _Number, line: int, column: float) -> float:
        col = column
        for p in range(num.places):
            if p == num.places - num.decimals:
                self._label(f"{num.name}/point", ".", line, col)
                col += 1
            glyphs = "-" if num.signed and p == 0 else "0123456789"
            for ch in glyphs:
                node = f"{num.name}/{p}/{'minus' if ch == '-' else ch}"
                self.dynamic.append(node)
                self.images.append((node, ch, line, col))
            col += 1
        return col

    def _draw(self, vis) -> None:
        g = _meshcat().geometry
        OrderedMesh, PlaneGeometry = _kinds()
        adv = _advance() * self.px
        tan_half = np.tan(np.radians(FOV_DEG) / 2)
        left, top = -0.95 * tan_half, 0.95 * tan_half  # camera units, at distance 1 (aspect >= 1 assumed)
        pad = 0.3 * self.line_h
        panel_w, panel_h = self.width * adv + 2 * pad, 3 * self.line_h + 2 * pad
        T = np.eye(4)
        T[:3, 3] = [left, top, -1.0]
        vis[READOUT].set_transform(T)
        back = g.MeshBasicMaterial(color=0xFFFFFF, opacity=0.75, transparent=True, depthTest=False, depthWrite=False)
        vis[READOUT + "/panel"].set_object(OrderedMesh(PlaneGeometry(panel_w, panel_h), back, _ON_TOP + 10))
        vis[READOUT + "/panel"].set_transform(_translate([panel_w / 2, -panel_h / 2, 0.0]))
        for node, text, line, column in self.images:
            png, width = _text_png(text)
            tex = g.ImageTexture(g.PngImage(png), minFilter=1006, magFilter=1006)  # linear, no mipmaps
            mat = g.MeshBasicMaterial(map=tex, transparent=True, depthTest=False, depthWrite=False)
            w, h = width * self.px, _CELL_H * self.px
            path = f"{READOUT}/{node}"
            vis[path].set_object(OrderedMesh(PlaneGeometry(w, h), mat, _ON_TOP + 20))
            vis[path].set_transform(_translate([pad + column * adv + w / 2, -pad - (line + 0.5) * self.line_h, 0.0]))

    def wanted(self, t: float, f_row, fd_row, active: tuple) -> dict[str, bool]:
        """Visibility of each dynamic node for one instant."""
        out = dict.fromkeys(self.dynamic, False)
        f_row, fd_row = np.atleast_1d(f_row), np.atleast_1d(fd_row)
        f = float(f_row[0]) if self.k == 1 else float(np.linalg.norm(f_row))
        fd = float(fd_row[0]) if self.k == 1 else float(np.linalg.norm(fd_row))
        for num, v in ((self.t_num, t), (self.f_num, f), (self.fd_num, fd)):
            if num is None:
                continue
            for p, ch in enumerate(num.chars(v)):
                if ch != " ":
                    key = f"{num.name}/{p}/{'minus' if ch == '-' else ch}"
                    if key in out:
                        out[key] = True
        node = self.fault_nodes.get(active)
        if node is not None:
            out[node] = True
        return out


# ---------------------------------------------------------------------------- the scene
@dataclass
class Scene:
    """A visualizer with a robot, its environment and the overlays of one Result."""

    vis: object
    viz: object  # pinocchio.visualize.MeshcatVisualizer
    robot: object
    surface: Surface
    tool_id: int
    size: float  # m, the scene size every drawn size is a fraction of
    target: np.ndarray  # the camera target (the tool path's centre), world
    eye: np.ndarray  # the camera position, world
    planar_axis: object = None  # the common joint axis of a planar arm, else None
    f_ref: float = 1.0  # N, the force drawn ARROW_AT_FD x size long
    faulty: list = field(default_factory=list)  # joint (velocity) indices with a fault
    readout: object = None
    shown: dict = field(default_factory=dict)  # visibility last sent, per node (live)
    shown_anim: dict = field(default_factory=dict)  # the same in the animation being recorded

    @property
    def robot_paths(self) -> list[str]:
        """meshcat paths of the robot's visual geometries."""
        return [self.viz.getViewerNodeName(g, pin.GeometryType.VISUAL)
                for g in self.robot.visual_model.geometryObjects]

    def normal(self, p) -> np.ndarray:
        """Unit surface normal at p (the direction Phi grows)."""
        return self.surface.normal_at(p)


def _tool_positions(robot, qs: np.ndarray, frame_id: int) -> np.ndarray:
    data = robot.create_data()
    out = np.empty((len(qs), 3))
    for i, q in enumerate(qs):
        pin.framesForwardKinematics(robot.model, data, q)
        out[i] = data.oMf[frame_id].translation
    return out


def _robot_points(robot, qs: np.ndarray, frame_id: int) -> np.ndarray:
    """Every joint origin and the tool at each configuration of ``qs`` (finite ones only)."""
    data = robot.create_data()
    pts = []
    for q in qs:
        if not np.all(np.isfinite(q)):
            continue
        pin.framesForwardKinematics(robot.model, data, q)
        pts.extend(data.oMi[j].translation.copy() for j in range(robot.model.njoints))
        pts.append(data.oMf[frame_id].translation.copy())
    return np.array(pts) if pts else np.zeros((1, 3))


def build_scene(result, vis=None, *, constraint=None) -> Scene:
    """Build the scene of ``result`` in ``vis`` (default: a :class:`RecordingWindow`
    visualizer). ``constraint``: the run's built constraint, when the caller has it (default:
    rebuilt from ``result.scenario`` by :func:`environment_constraint`)."""
    meshcat = _meshcat()
    g = meshcat.geometry
    OrderedMesh, _ = _kinds()
    from pinocchio.visualize import MeshcatVisualizer

    from .run.build import robot_from_spec

    if len(result) == 0:
        raise VisualizationError("the run has no samples", where="scene", hint="run it again")
    scenario = result.run_scenario()  # its robot as the run had it, from any folder
    robot = robot_from_spec(scenario.robot)
    for name, width in (("q", robot.nq), ("v", robot.nv)):
        if getattr(result, name).shape[1] != width:
            raise FtpfError(f"{name} has {getattr(result, name).shape[1]} columns, the run's robot '{robot.name}' "
                            f"has {name}-size {width}", where="scene",
                            hint="the result and its scenario do not belong together: run it again")
    if constraint is None:
        constraint = environment_constraint(scenario)
    if vis is None:
        vis = meshcat.Visualizer(window=RecordingWindow())
    viz = MeshcatVisualizer(robot.model, robot.collision_model, robot.visual_model)
    viz.initViewer(viewer=vis)
    viz.loadViewerModel(rootNodeName="robot")
    tool_id = robot.frame_id(scenario.robot.tool_frame or robot.tool_frame)
    stride = max(1, len(result) // 200)
    q_first = np.asarray(result.q_d[0], dtype=float)
    path_pts = _tool_positions(robot, result.q_d[::stride], tool_id)
    surface = surface_of(constraint, robot, q_first)
    planar = _planar_axis(robot, q_first)
    centre = 0.5 * (path_pts.min(axis=0) + path_pts.max(axis=0))
    points = _robot_points(robot, np.vstack([result.q_d[::stride], result.q[::stride]]), tool_id)
    size = float(np.max(np.linalg.norm(points - centre, axis=1)))
    size = size if size > 1e-6 else 1.0
    base = _robot_points(robot, q_first[None, :], tool_id)[1]  # the first joint's origin
    view = _view_direction(surface, centre, base, planar)
    eye = centre + view * _camera_distance(points, centre, view)
    if planar is not None and abs(view[2]) > 0.999:  # straight down: a tilt of 1 mrad fixes screen-up = +y
        eye = eye + np.array([0.0, -1e-3, 0.0]) * np.linalg.norm(eye - centre)

    vis["/Background"].set_property("top_color", BACKGROUND[0])
    vis["/Background"].set_property("bottom_color", BACKGROUND[1])
    geom, T, opacity = _surface_drawing(surface, centre, path_pts, size, planar)
    vis["environment/surface"].set_object(geom, g.MeshLambertMaterial(color=SURFACE_COLOR, opacity=opacity,
                                                                      transparent=opacity < 1.0))
    vis["environment/surface"].set_transform(T)
    if len(path_pts) > 1:
        # on top: the path lies in the surface's face, which would hide it
        vis["environment/desired_path"].set_object(
            OrderedMesh.line(g.PointsGeometry(path_pts.T.astype(np.float32)),
                             g.LineBasicMaterial(color=PATH_COLOR, depthTest=False, depthWrite=False), _ON_TOP - 1))
    on_top = dict(depthTest=False, depthWrite=False)
    vis["tool"].set_object(OrderedMesh(g.Sphere(0.025 * size), g.MeshBasicMaterial(color=TOOL_COLOR, **on_top),
                                       _ON_TOP + 1))
    # on top as well: on the robot's side of the surface the arrow often runs along the last link
    vis["force/arrow/shaft"].set_object(OrderedMesh(g.Cylinder(1.0, 0.012 * size),
                                                    g.MeshLambertMaterial(color=ARROW_COLOR, **on_top), _ON_TOP - 2))
    vis["force/arrow/head"].set_object(OrderedMesh(g.Cylinder(0.06 * size, radiusTop=0.0, radiusBottom=0.03 * size),
                                                   g.MeshLambertMaterial(color=ARROW_COLOR, **on_top), _ON_TOP - 2))
    faulty = sorted(set(np.flatnonzero(np.any(result.fault != 0.0, axis=0)).tolist()))
    for j in faulty:
        vis[f"faults/joint{j}"].set_object(OrderedMesh(g.Sphere(0.05 * size),
                                                           g.MeshLambertMaterial(color=FAULT_COLOR, **on_top), _ON_TOP))
    fd = np.abs(np.asarray(result.f_d, dtype=float))
    fc = np.abs(np.asarray(result.f_c, dtype=float))
    f_ref = next((float(np.nanmax(x)) for x in (fd, fc) if x.size and np.nanmax(x) > 0), 1.0)
    readout = _Readout(vis, result, robot, faulty, k_rows=max(1, result.f_c.shape[1]))
    _set_camera(vis, centre, eye)
    scene = Scene(vis=vis, viz=viz, robot=robot, surface=surface, tool_id=tool_id, size=size, target=centre,
                  eye=eye, planar_axis=planar, f_ref=f_ref, faulty=faulty, readout=readout)
    set_state(scene, result, 0)
    return scene


def _translate(p) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


def _place(node, T: np.ndarray, scale, animated: bool) -> None:
    """Put ``node`` at the rigid transform ``T`` with a per-axis ``scale``. meshcat animation
    tracks hold position and quaternion only, so in an animation frame the scale goes on a
    track of its own."""
    if animated:
        node.set_transform(T)
        node.set_property("scale", "vector3", [float(x) for x in scale])
    else:
        node.set_transform(T @ np.diag([*scale, 1.0]))


def _arrow_poses(scene: Scene, p: np.ndarray, f: float):
    """(shaft pose, shaft scale, head pose, head scale) of the arrow of a force f at the tool
    position p, on the robot's side of the surface: it ends at p, pointing along the normal,
    while the tool pushes (f > 0) and starts at p, pointing away, while it pulls."""
    n = scene.normal(p)
    u = n if f >= 0 else -n
    size = scene.size
    length = min(abs(f) / scene.f_ref * ARROW_AT_FD * size, 2 * ARROW_AT_FD * size)
    head = 0.06 * size
    s = max(min(1.0, length / (2 * head)), 1e-6)  # a short arrow shrinks its head
    tip = p if f >= 0 else p - n * length
    shaft_len = max(length - head * s, 1e-6)
    R = _rot_y_to(u)
    shaft_T, head_T = np.eye(4), np.eye(4)
    shaft_T[:3, :3] = head_T[:3, :3] = R
    shaft_T[:3, 3] = tip - u * (head * s + 0.5 * shaft_len)  # the unit cylinder is centred on its origin
    head_T[:3, 3] = tip - u * (0.5 * head * s)
    return shaft_T, (1.0, shaft_len, 1.0), head_T, (s, s, s)


def _joint_marker(scene: Scene, data, j: int) -> np.ndarray:
    jid = scene.robot.model.getJointId(scene.robot.joint_of_dof(j))
    return data.oMi[jid].homogeneous


def _set_visible(scene: Scene, vis, path: str, on: bool, animated: bool) -> None:
    """Show or hide ``path``, sending only changes (per live viewer, per animation)."""
    state = scene.shown_anim if animated else scene.shown
    if state.get(path) == on:
        return
    state[path] = on
    if animated:
        vis[path].set_property("visible", "boolean", bool(on))
    else:
        vis[path].set_property("visible", bool(on))


def set_state(scene: Scene, result, k: int, *, target=None) -> None:
    """Put sample ``k`` of ``result`` in the scene (or in an animation frame ``target``)."""
    vis = scene.vis if target is None else target
    q = result.q[k]
    scene.viz.viewer = vis
    scene.viz.display(q)
    scene.viz.viewer = scene.vis
    data = scene.viz.data
    p = _frame_position(scene, q)
    f = float(result.f_c[k, 0]) if result.f_c.shape[1] else 0.0
    animated = target is not None
    vis["tool"].set_transform(_translate(p))
    shaft, shaft_scale, head, head_scale = _arrow_poses(scene, p, f)
    _place(vis["force/arrow/shaft"], shaft, shaft_scale, animated)
    _place(vis["force/arrow/head"], head, head_scale, animated)
    active = tuple(j for j in scene.faulty if result.fault[k, j] != 0.0)
    for j in scene.faulty:
        path = f"faults/joint{j}"
        vis[path].set_transform(_joint_marker(scene, data, j))
        _set_visible(scene, vis, path, j in active, animated)
    if scene.readout is not None:
        f_row = result.f_c[k] if result.f_c.shape[1] else np.zeros(1)
        fd_row = result.f_d[k] if result.f_d.shape[1] else np.zeros(1)
        for node, on in scene.readout.wanted(float(result.t[k]), f_row, fd_row, active).items():
            _set_visible(scene, vis, f"{READOUT}/{node}", on, animated)


def _frame_position(scene: Scene, q) -> np.ndarray:
    data = scene.viz.data
    pin.framesForwardKinematics(scene.robot.model, data, q)
    return data.oMf[scene.tool_id].translation.copy()


def _indices(result, fps: float, speed: float, window) -> np.ndarray:
    for name, value, flag in (("fps", fps, "--fps"), ("speed", speed, "--speed")):
        if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
            raise VisualizationError(f"{name} = {value!r} must be a positive number", where="replay",
                                     hint=f"e.g. {flag} {30 if name == 'fps' else 1}")
    if not len(result):
        raise VisualizationError("the run has no sample to show", where="replay", hint="run it again")
    t0, t1 = window if window else (result.t[0], result.t[-1])
    if not t1 >= t0:
        raise VisualizationError(f"time window [{t0}, {t1}] is empty", where="replay",
                                 hint="give --window T0 T1 with T0 <= T1 inside the run")
    if t0 > result.t[-1] or t1 < result.t[0]:
        raise VisualizationError(f"time window [{t0:g}, {t1:g}] s is outside the run "
                                 f"[{result.t[0]:g}, {result.t[-1]:g}] s", where="replay",
                                 hint="give --window T0 T1 inside the run")
    times = np.arange(t0, t1 + 1e-12, speed / fps)
    idx = np.searchsorted(result.t, times).clip(0, len(result) - 1)
    return np.unique(idx)


def replay(result, scene: Scene, *, speed: float = 1.0, window=None, fps: float = 30.0) -> int:
    """Play ``result`` in ``scene``'s (live) viewer at ``speed`` x real time; frames shown."""
    if len(result) == 0:
        return 0
    shown = 0
    start = time.perf_counter()
    frames = _indices(result, fps, speed, window)
    for k in frames:
        set_state(scene, result, int(k))
        shown += 1
        lag = (result.t[k] - result.t[frames[0]]) / speed - (time.perf_counter() - start)
        if lag > 0:
            time.sleep(lag)
    return shown


def _animation(result, scene: Scene, *, fps: float, speed: float, window):
    """(meshcat Animation, the sample index of each frame)."""
    meshcat = _meshcat()
    anim = meshcat.animation.Animation(default_framerate=fps)
    frames = _indices(result, fps, speed, window)
    scene.shown_anim = {}
    for i, k in enumerate(frames):
        with anim.at_frame(scene.vis, i) as frame:
            set_state(scene, result, int(k), target=frame)
    # every visibility track ends on the last frame, so that all clips end together
    last = anim.at_frame(scene.vis, len(frames) - 1)
    for path, on in scene.shown_anim.items():
        last[path].set_property("visible", "boolean", bool(on))
    return anim, frames


def _viewer_js() -> str:
    meshcat = _meshcat()
    path = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
    if not path.is_file():
        raise VisualizationError("meshcat's viewer JavaScript (main.min.js) is missing", where=str(path),
                                 hint="reinstall meshcat")
    return path.read_text()


#: The page's script after the commands: open paused at the frame of ``#t=SECONDS`` (or of
#: ``ftpfClock.at``), else play once.
_SEEK_JS = """
function ftpfSeek() {
  var m = /(?:^#|[#&?])t=([-+0-9.eE]+)/.exec(location.hash);
  var t = m ? parseFloat(m[1]) : ftpfClock.at;
  if (t === null || isNaN(t)) return;
  var times = ftpfClock.times, i = 0;
  while (i + 1 < times.length && times[i + 1] <= t + 1e-9) i++;
  viewer.animator.pause();
  // three.js keeps key times in float32: a thousandth of a frame past the key is on or after it
  viewer.animator.seek((i + 1e-3) / ftpfClock.fps);
  viewer.animator.display_progress(i / ftpfClock.fps);
}
ftpfSeek();
window.addEventListener("hashchange", ftpfSeek);
"""


def scene_html(commands: list[dict], *, clock: dict | None = None) -> str:
    """One HTML page: meshcat's viewer JavaScript and the recorded commands, inlined and
    applied in order when the page loads. ``clock``: ``{"fps", "times", "at"}`` of the
    animation (the simulated time of each frame), for ``#t=SECONDS``."""
    import umsgpack

    blobs = ",\n".join('"' + base64.b64encode(umsgpack.packb(c)).decode() + '"' for c in commands)
    clock = clock or {"fps": 30.0, "times": [], "at": None}
    return ("<!DOCTYPE html>\n<html><head><meta charset=utf-8><title>ftpf run</title>"
            "<style>body{margin:0} #meshcat-pane{width:100vw;height:100vh;overflow:hidden}</style>"
            "</head><body><div id=\"meshcat-pane\"></div>\n<script>\n" + _viewer_js() + "\n</script>\n"
            "<script>\nvar viewer = new MeshCat.Viewer(document.getElementById(\"meshcat-pane\"));\n"
            "var ftpfCommands = [\n" + blobs + "];\n"
            "ftpfCommands.forEach(function (b64) {\n"
            "  var s = atob(b64), a = new Uint8Array(s.length);\n"
            "  for (var i = 0; i < s.length; i++) a[i] = s.charCodeAt(i);\n"
            "  viewer.handle_command_bytearray(a);\n"
            "});\n"
            "var ftpfClock = " + json.dumps(clock) + ";\n" + _SEEK_JS + "</script></body></html>\n")


def decode_html(html: str) -> list[dict]:
    """The meshcat commands inlined in a page written by :func:`scene_html` (for tests and tools)."""
    import re

    import umsgpack

    body = html.split("var ftpfCommands = [", 1)[1].split("];", 1)[0]
    return [umsgpack.unpackb(base64.b64decode(b)) for b in re.findall(r'"([A-Za-z0-9+/=]+)"', body)]


def export_html(result, path, *, fps: float = 30.0, speed: float = 1.0, window=None, at: float | None = None) -> Path:
    """Write a self-contained HTML animation of ``result`` (atomically). ``at``: open paused at
    this simulated time, s (``OUT.html#t=SECONDS`` does the same at view time)."""
    if at is not None and not (isinstance(at, (int, float)) and np.isfinite(at)):
        raise VisualizationError(f"at = {at!r} (--at) is not a finite time", where="export",
                                 hint="a time in s inside the run, e.g. --at 12.5")
    meshcat = _meshcat()
    window_rec = RecordingWindow()
    vis = meshcat.Visualizer(window=window_rec)
    scene = build_scene(result, vis)
    anim, frames = _animation(result, scene, fps=fps, speed=speed, window=window)
    vis.set_animation(anim, play=True, repetitions=1)
    clock = {"fps": float(fps), "times": [round(float(result.t[k]), 6) for k in frames],
             "at": None if at is None else float(at)}
    return atomic_write_text(Path(path), scene_html(window_rec.commands, clock=clock))


class LiveView:
    """A ``simulate(..., monitor=)`` callback that shows the run in a live meshcat viewer at
    ``rate`` Hz of simulated time, paced to real time."""

    def __init__(self, vis, scenario, *, rate: float = 30.0):
        from .results import Result
        from .run.build import build
        from .scenario import scenario_to_dict

        built = build(scenario)
        nv, k = built.robot.nv, built.constraint.k
        r0 = built.reference.evaluate(0.0)
        # a Result of the reference seeds the scene: the desired path, the camera and the readout's
        # digit places (room for +-100 |f_d|: f_c is 10 f_d, one sample -10 f_d, plus a spare place)
        ts = np.linspace(0.0, scenario.simulation.duration, 200)
        q_d = np.array([built.reference.evaluate(float(t)).q_d for t in ts])
        fault = built.faults.profile(ts)
        f_d = np.tile(np.atleast_1d(r0.f_d), (len(ts), 1))
        seed = Result(t=ts, q=q_d, v=np.zeros((len(ts), nv)), q_d=q_d, v_d=np.zeros((len(ts), nv)),
                      tau=np.zeros((len(ts), nv)), f_c=f_d * np.where(np.arange(len(ts)) == 1, -10.0, 10.0)[:, None],
                      f_d=f_d, fault=fault,
                      fault_hat=np.zeros((len(ts), nv)), W_K=np.zeros((len(ts), 0)), phi=np.zeros((len(ts), k)),
                      scenario=scenario_to_dict(scenario))
        self.scene = build_scene(seed, vis, constraint=built.constraint)
        self._f_d = np.atleast_1d(r0.f_d)
        self.rate = rate
        self._start = None

    def __call__(self, t, q, f_c, fault):
        if self._start is None:
            self._start = time.perf_counter() - t
        one = _OneSample(float(t), q, f_c, self._f_d, fault)
        set_state(self.scene, one, 0)
        lag = t - (time.perf_counter() - self._start)
        if lag > 0:
            time.sleep(lag)


@dataclass
class _OneSample:
    """The arrays :func:`set_state` reads, for one instant."""

    t1: float
    q1: np.ndarray
    f1: np.ndarray
    fd1: np.ndarray
    fault1: np.ndarray

    @property
    def t(self):
        return np.array([self.t1])

    @property
    def q(self):
        return self.q1[None, :]

    @property
    def f_c(self):
        return np.atleast_1d(self.f1)[None, :]

    @property
    def f_d(self):
        return np.atleast_1d(self.fd1)[None, :]

    @property
    def fault(self):
        return self.fault1[None, :]
