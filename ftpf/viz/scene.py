"""The scene of a Result, and its replay in a live viewer.

The scene of a Result (:func:`build_scene`) holds

* the robot (``pinocchio.visualize.MeshcatVisualizer``);
* the **environment the run used** (:mod:`ftpf.viz.surface`): the constraint is rebuilt from
  the Result's saved scenario by :func:`ftpf.run.build.build`
  (:func:`~ftpf.viz.surface.environment_constraint`) and drawn as a slab, a ring or a shell;
* the tool point, the desired tool path, the contact-force arrow and a marker on each faulty
  joint while its fault is active;
* a readout of the time, the contact force and the active fault (:mod:`ftpf.viz.readout`).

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
largest distance of a joint or the tool from the camera target over the run. The camera is
placed by :mod:`ftpf.viz.camera`.

:func:`replay` plays a Result in a running meshcat server (:mod:`ftpf.viz.server`, ``ftpf
view RESULT.npz``).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..errors import FtpfError, ModelError, VisualizationError
from ..scenario import from_result
from .base import _ON_TOP, RecordingWindow, _kinds, _meshcat, _translate
from .camera import _camera_distance, _planar_axis, _set_camera, _view_direction
from .readout import READOUT, _Readout
from .surface import (
    Surface,
    _rot_y_to,
    _surface_drawing,
    environment_constraint,
    surface_of,
)

SURFACE_COLOR = 0xD2B48C
TOOL_COLOR = 0xFF00FF
ARROW_COLOR = 0x00C8FF
FAULT_COLOR = 0xFF0000
PATH_COLOR = 0x22AA22
#: Background gradient (RGB in 0-1, top and bottom): light grey, so that no item's colour is near it.
BACKGROUND = ([0.98, 0.98, 0.98], [0.70, 0.71, 0.75])
#: Arrow length at |f_c| = |f_d|, as a fraction of the scene size (capped at twice that).
ARROW_AT_FD = 0.3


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
    # deferred: pinocchio.visualize imports meshcat; the builder loads only when a scene is built
    from pinocchio.visualize import MeshcatVisualizer

    # deferred: rebuilding the run's robot loads the builder only when a scene is made
    from ..run.build import robot_from_spec

    if len(result) == 0:
        raise VisualizationError("the run has no samples", where="scene", hint="run it again")
    scenario = from_result(result)  # its robot as the run had it, from any folder
    try:
        robot = robot_from_spec(scenario.robot)
    except ModelError as exc:  # a mesh the scene would embed is gone since the run
        if not exc.what.startswith("mesh file"):
            raise
        original = _robot_file(result)
        gone = "" if scenario.robot.urdf == original else (
            f"; the run's URDF {original} is gone or changed since the run, so its paths are looked up beside "
            "ftpf's copy of it")
        raise VisualizationError(f"the run's robot cannot be drawn: {exc.what}{gone}", where=original,
                                 hint="a page or a view reads every mesh when it is made (the HTML page embeds "
                                      "them): put the URDF and its meshes back where the run had them") from None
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
    _load_robot(viz, robot, where=_robot_file(result))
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


def _robot_file(result) -> str:
    """The robot file a run names (its URDF or assembly), or its robot's name, for messages."""
    robot = result.scenario.get("robot", {}) if isinstance(result.scenario, dict) else {}
    return str(robot.get("urdf") or robot.get("assembly") or robot.get("example") or "the run's robot")


def _load_robot(viz, robot, *, where: str) -> None:
    """Send the robot's visual geometry to the viewer. Each mesh file (STL, OBJ, Collada and its
    textures) is read now and its contents go in the commands, so that an HTML page holds every
    mesh it draws; a mesh file gone since the robot was loaded, or one that cannot be read, is a
    VisualizationError naming it (pinocchio's visualizer would warn and draw the robot without
    it)."""
    import warnings  # deferred: used only here

    from pinocchio.visualize.meshcat_visualizer import hasMeshFileInfo

    hint = "put the mesh file back where the run's URDF names it (the page embeds the meshes when it is written)"
    for g in robot.visual_model.geometryObjects:
        if hasMeshFileInfo(g) and not os.path.isfile(g.meshPath):
            raise VisualizationError(f"the mesh file {g.meshPath} of the visual '{g.name}' is gone since the robot "
                                     "was loaded", where=where, hint=hint)
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        viz.loadViewerModel(rootNodeName="robot")
    for w in said:
        text = str(w.message)
        if text.startswith("Error while loading geometry object"):
            name, _, why = text.partition(":")[2].partition("\n")
            raise VisualizationError(f"the visual '{name.strip()}' cannot be drawn ({why.replace('Error message:', '').strip()})",
                                     where=where, hint="check its mesh file (and a Collada file's textures)")
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)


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
