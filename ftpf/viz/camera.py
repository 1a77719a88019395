"""The camera of the scene.

The view is centred on the tool path (meshcat 0.3 orbits about the origin, so the scene is
shifted to put the tool path's centre there; the grid and axes move with it). An arm whose
joint axes are all parallel (a planar arm; prismatic joints perpendicular to them) is seen
from above along that axis, so the contact with a wall or ring is in plain view; any other
arm is seen from its side of the surface, 25 degrees above its tangent plane, across its
reach. The distance fits every joint and the tool over the run into the 75 degree field of
view.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .surface import Surface

#: The view of a non-planar arm: its elevation above the surface's tangent plane, degrees.
ELEVATION_DEG = 25.0
#: meshcat's default camera: vertical field of view, degrees.
FOV_DEG = 75.0

#: The camera node of meshcat's viewer.
CAMERA = "/Cameras/default/rotated/<object>"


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

