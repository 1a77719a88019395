"""meshcat visualisation of runs: the scene, live replay, and a self-contained HTML animation.

A :class:`Scene` holds a meshcat ``Visualizer`` with the robot (through
``pinocchio.visualize.MeshcatVisualizer``), the constraint surface (plane, cylinder or sphere,
drawn semi-transparent), the desired end-effector path, the contact-force arrow (length
proportional to |f_c|, along the direction the robot pushes) and a red marker on each faulty
joint, shown while its fault is active.

* :func:`replay` plays a Result in a running meshcat server (``ftpf view RESULT.npz``);
* :func:`export_html` writes one HTML file holding the viewer's JavaScript, the scene and the
  animation: it opens in a browser with no server and no network (``--html OUT.html``). The
  scene is recorded by :class:`RecordingWindow`, so no server is started for it.

meshcat is imported inside the functions that need it; without it, or when no server can
start, a :class:`~ftpf.errors.VisualizationError` says so in one line.
"""

from __future__ import annotations

import base64
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from ._io import atomic_write_text
from .errors import VisualizationError

__all__ = ["RecordingWindow", "Scene", "build_scene", "replay", "export_html", "scene_html", "LiveView",
           "start_viewer", "FORCE_SCALE"]

#: Arrow length per unit of contact force, m/N (capped at ARROW_MAX m).
FORCE_SCALE = 0.05
ARROW_MAX = 1.0
SURFACE_COLOR = 0x3399FF
PATH_COLOR = 0x22AA22
ARROW_COLOR = 0xDD2222
FAULT_COLOR = 0xFF0000


def _meshcat():
    try:
        import meshcat
        import meshcat.animation
        import meshcat.geometry
    except ImportError as exc:
        raise VisualizationError("meshcat is not installed", where="ftpf.visualization",
                                 hint="pip install meshcat") from exc
    return meshcat


class RecordingWindow:
    """A stand-in for meshcat's server connection that keeps every command (lowered) instead of
    sending it, so a scene can be built and exported without a server."""

    def __init__(self):
        self.commands: list[dict] = []

    def send(self, command):
        self.commands.append(command.lower())

    def open(self):  # pragma: no cover - nothing to open
        return self

    def close(self):
        pass


def start_viewer(open_browser: bool = False):
    """A meshcat Visualizer connected to a new local server; a VisualizationError if none starts."""
    meshcat = _meshcat()
    try:
        vis = meshcat.Visualizer()
    except Exception as exc:  # the server runs as a subprocess: any failure is "no server"
        raise VisualizationError(f"the meshcat server could not start ({type(exc).__name__}: {exc})",
                                 where="meshcat", hint="use --html OUT.html for a file that needs no server") from None
    if open_browser:
        vis.open()
    return vis


@dataclass
class Scene:
    """A visualizer with a robot, its environment and the overlays of one Result."""

    vis: object
    viz: object  # pinocchio.visualize.MeshcatVisualizer
    robot: object
    normal: object  # p (3,) -> unit surface normal at p (the direction Phi grows)
    tool_id: int
    faulty: list = field(default_factory=list)  # joint (velocity) indices with a fault

    @property
    def robot_paths(self) -> list[str]:
        """meshcat paths of the robot's visual geometries."""
        return [self.viz.getViewerNodeName(g, pin.GeometryType.VISUAL)
                for g in self.robot.visual_model.geometryObjects]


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


def _surface(env: dict, path_points: np.ndarray):
    """(meshcat geometry, 4x4 placement, outward normal function p -> n) of the environment."""
    g = _meshcat().geometry
    kind = env.get("kind", "")
    centre_pts = path_points.mean(axis=0) if len(path_points) else np.zeros(3)
    T = np.eye(4)
    if kind in ("paper_a", "cylinder"):
        if kind == "paper_a":
            l1, l2, off = env["l1"], env["l2"], env["offset"]
            radius = float(np.sqrt(l1**2 + l2**2 + 2 * l1 * (off - l1)))
            point, axis = np.zeros(3), np.array([0.0, 0.0, 1.0])
        else:
            radius, point = float(env["radius"]), np.asarray(env["center"], dtype=float)
            axis = np.asarray(env["axis"], dtype=float) / np.linalg.norm(env["axis"])
        T[:3, :3] = _rot_y_to(axis)
        T[:3, 3] = point + axis * float(axis @ (centre_pts - point))

        def normal(p):
            d = p - point
            d = d - axis * (axis @ d)
            return d / max(np.linalg.norm(d), 1e-12)

        return g.Cylinder(0.4, radius), T, normal
    if kind == "sphere":
        centre = np.asarray(env["center"], dtype=float)
        T[:3, 3] = centre
        return g.Sphere(float(env["radius"])), T, lambda p: (p - centre) / max(np.linalg.norm(p - centre), 1e-12)
    if kind in ("plane", "paper_b", "paper_b_literal"):
        n = np.array([1.0, 0.0, 0.0]) if kind.startswith("paper_b") else \
            np.asarray(env["normal"], dtype=float) / np.linalg.norm(env["normal"])
        d = float(env["wall"] if kind.startswith("paper_b") else env["offset"])
        T[:3, :3] = _rot_y_to(n)
        T[:3, 3] = centre_pts - n * (n @ centre_pts - d)
        return g.Box([1.5, 0.005, 1.5]), T, lambda p: n
    raise VisualizationError(f"no drawing for environment kind '{kind}'", where="scene",
                             hint="plane, cylinder, sphere, paper_a, paper_b")


def _tool_positions(robot, qs: np.ndarray, frame_id: int) -> np.ndarray:
    data = robot.create_data()
    out = np.empty((len(qs), 3))
    for i, q in enumerate(qs):
        pin.framesForwardKinematics(robot.model, data, q)
        out[i] = data.oMf[frame_id].translation
    return out


def build_scene(result, vis=None) -> Scene:
    """Build the scene of ``result`` in ``vis`` (default: a :class:`RecordingWindow` visualizer)."""
    meshcat = _meshcat()
    g = meshcat.geometry
    from pinocchio.visualize import MeshcatVisualizer

    from .scenario import robot_from_spec, scenario_from_dict

    scenario = scenario_from_dict(result.scenario)
    robot = robot_from_spec(scenario.robot)
    if vis is None:
        vis = meshcat.Visualizer(window=RecordingWindow())
    viz = MeshcatVisualizer(robot.model, robot.collision_model, robot.visual_model)
    viz.initViewer(viewer=vis)
    viz.loadViewerModel(rootNodeName="robot")
    tool_id = robot.frame_id(scenario.robot.tool_frame or robot.tool_frame)
    env = result.scenario.get("environment", {})
    stride = max(1, len(result) // 400)
    path_pts = _tool_positions(robot, result.q_d[::stride], tool_id) if len(result) else np.zeros((0, 3))
    geom, T, normal = _surface(env, path_pts)
    vis["environment/surface"].set_object(geom, g.MeshLambertMaterial(color=SURFACE_COLOR, opacity=0.35,
                                                                      transparent=True))
    vis["environment/surface"].set_transform(T)
    if len(path_pts) > 1:
        vis["environment/desired_path"].set_object(
            g.Line(g.PointsGeometry(path_pts.T.astype(np.float32)), g.LineBasicMaterial(color=PATH_COLOR)))
    vis["force/arrow/shaft"].set_object(g.Cylinder(1.0, 0.02), g.MeshLambertMaterial(color=ARROW_COLOR))
    vis["force/arrow/head"].set_object(g.Cylinder(0.08, radiusTop=0.0, radiusBottom=0.03),
                                       g.MeshLambertMaterial(color=ARROW_COLOR))
    faulty = sorted(set(np.flatnonzero(np.any(result.fault != 0.0, axis=0)).tolist())) if len(result) else []
    for j in faulty:
        # opaque: a transparent marker inside the transparent surface would be depth-culled
        vis[f"faults/joint{j + 1}"].set_object(g.Sphere(0.07), g.MeshLambertMaterial(color=FAULT_COLOR))
    scene = Scene(vis=vis, viz=viz, robot=robot, normal=normal, tool_id=tool_id, faulty=faulty)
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
    """(shaft pose, shaft scale, head pose) for a force f at the tool position p; the arrow
    points along the surface normal the robot pushes along (against it when f < 0)."""
    n = scene.normal(p) * (1.0 if f >= 0 else -1.0)
    length = max(min(abs(f) * FORCE_SCALE, ARROW_MAX), 1e-6)
    R = _rot_y_to(n)
    shaft, head = np.eye(4), np.eye(4)
    shaft[:3, :3] = head[:3, :3] = R
    shaft[:3, 3] = p + 0.5 * length * n  # the unit cylinder is centred on its origin
    head[:3, 3] = p + (length + 0.04) * n
    return shaft, (1.0, length, 1.0), head


def _joint_marker(scene: Scene, data, j: int) -> np.ndarray:
    jid = scene.robot.model.getJointId(scene.robot.joint_of_dof(j))
    return data.oMi[jid].homogeneous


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
    shaft, shaft_scale, head = _arrow_poses(scene, p, f)
    _place(vis["force/arrow/shaft"], shaft, shaft_scale, animated)
    vis["force/arrow/head"].set_transform(head)
    for j in scene.faulty:
        # shown while the fault is active, shrunk to nothing otherwise
        size = 1.0 if result.fault[k, j] != 0.0 else 1e-6
        _place(vis[f"faults/joint{j + 1}"], _joint_marker(scene, data, j), (size, size, size), animated)


def _frame_position(scene: Scene, q) -> np.ndarray:
    data = scene.viz.data
    pin.framesForwardKinematics(scene.robot.model, data, q)
    return data.oMf[scene.tool_id].translation.copy()


def _indices(result, fps: float, speed: float, window) -> np.ndarray:
    t0, t1 = window if window else (result.t[0], result.t[-1])
    if not t1 >= t0:
        raise VisualizationError(f"time window [{t0}, {t1}] is empty", where="replay",
                                 hint="give --window T0 T1 with T0 <= T1 inside the run")
    times = np.arange(t0, t1 + 1e-12, speed / fps)
    idx = np.searchsorted(result.t, times).clip(0, len(result) - 1)
    return np.unique(idx)


def replay(result, scene: Scene, *, speed: float = 1.0, window=None, fps: float = 30.0) -> int:
    """Play ``result`` in ``scene``'s (live) viewer at ``speed`` x real time; frames shown."""
    if len(result) == 0:
        return 0
    shown = 0
    start = time.perf_counter()
    for k in _indices(result, fps, speed, window):
        set_state(scene, result, int(k))
        shown += 1
        lag = (result.t[k] - result.t[0]) / speed - (time.perf_counter() - start)
        if lag > 0:
            time.sleep(lag)
    return shown


def _animation(result, scene: Scene, *, fps: float, speed: float, window):
    meshcat = _meshcat()
    anim = meshcat.animation.Animation(default_framerate=fps)
    frames = _indices(result, fps, speed, window)
    for i, k in enumerate(frames):
        with anim.at_frame(scene.vis, i) as frame:
            set_state(scene, result, int(k), target=frame)
    return anim, len(frames)


def _viewer_js() -> str:
    meshcat = _meshcat()
    path = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
    if not path.is_file():
        raise VisualizationError("meshcat's viewer JavaScript (main.min.js) is missing", where=str(path),
                                 hint="reinstall meshcat")
    return path.read_text()


def scene_html(commands: list[dict]) -> str:
    """One HTML page: meshcat's viewer JavaScript and the recorded commands, inlined."""
    import umsgpack

    blobs = "".join(
        'fetch("data:application/octet-binary;base64,{}").then(r => r.arrayBuffer())'
        ".then(b => viewer.handle_command_bytearray(new Uint8Array(b)));\n".format(
            base64.b64encode(umsgpack.packb(c)).decode()) for c in commands)
    return ("<!DOCTYPE html>\n<html><head><meta charset=utf-8><title>ftpf run</title>"
            "<style>body{margin:0} #meshcat-pane{width:100vw;height:100vh;overflow:hidden}</style>"
            "</head><body><div id=\"meshcat-pane\"></div>\n<script>\n" + _viewer_js() + "\n</script>\n"
            "<script>\nvar viewer = new MeshCat.Viewer(document.getElementById(\"meshcat-pane\"));\n"
            + blobs + "</script></body></html>\n")


def export_html(result, path, *, fps: float = 30.0, speed: float = 1.0, window=None) -> Path:
    """Write a self-contained HTML animation of ``result`` (atomically)."""
    meshcat = _meshcat()
    window_rec = RecordingWindow()
    vis = meshcat.Visualizer(window=window_rec)
    scene = build_scene(result, vis)
    anim, _ = _animation(result, scene, fps=fps, speed=speed, window=window)
    vis.set_animation(anim, play=True, repetitions=1)
    return atomic_write_text(Path(path), scene_html(window_rec.commands))


class LiveView:
    """A ``simulate(..., monitor=)`` callback that shows the run in a live meshcat viewer at
    ``rate`` Hz of simulated time, paced to real time."""

    def __init__(self, vis, scenario, *, rate: float = 30.0):
        from .results import Result
        from .scenario import build, scenario_to_dict

        built = build(scenario)
        nv, k = built.robot.nv, built.constraint.k
        r0 = built.reference.evaluate(0.0)
        # a one-sample Result seeds the scene: the desired path is drawn from a sampled reference
        ts = np.linspace(0.0, scenario.simulation.duration, 200)
        q_d = np.array([built.reference.evaluate(float(t)).q_d for t in ts])
        fault = built.faults.profile(ts)
        seed = Result(t=ts, q=q_d, v=np.zeros((len(ts), nv)), q_d=q_d, v_d=np.zeros((len(ts), nv)),
                      tau=np.zeros((len(ts), nv)), f_c=np.tile(r0.f_d, (len(ts), 1)),
                      f_d=np.tile(r0.f_d, (len(ts), 1)), fault=fault, fault_hat=np.zeros((len(ts), nv)),
                      W_K=np.zeros((len(ts), 0)), phi=np.zeros((len(ts), k)), scenario=scenario_to_dict(scenario))
        self.scene = build_scene(seed, vis)
        self.rate = rate
        self._start = None

    def __call__(self, t, q, f_c, fault):
        if self._start is None:
            self._start = time.perf_counter() - t
        one = _OneSample(q, f_c, fault)
        set_state(self.scene, one, 0)
        lag = t - (time.perf_counter() - self._start)
        if lag > 0:
            time.sleep(lag)


@dataclass
class _OneSample:
    """The three arrays :func:`set_state` reads, for one instant."""

    q1: np.ndarray
    f1: np.ndarray
    fault1: np.ndarray

    @property
    def q(self):
        return self.q1[None, :]

    @property
    def f_c(self):
        return np.atleast_1d(self.f1)[None, :]

    @property
    def fault(self):
        return self.fault1[None, :]
