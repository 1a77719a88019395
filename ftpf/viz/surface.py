"""The environment the run used, and its drawing.

The constraint is rebuilt from the Result's saved scenario by :func:`ftpf.run.build.build`
(:func:`environment_constraint`), so a plane with ``environment.through_tool = true`` is drawn
where the builder put it (through the tool at ``reference.q0``), not at the raw
``environment.offset`` of the file. A plane is drawn as a slab whose face is the plane and
whose body lies on the side the robot pushes towards (``Phi > 0``); a cylinder (the paper's
configuration A among them) as a ring of that kind; a sphere as a transparent shell.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import VisualizationError
from ..scenario import Scenario, scenario_from_dict
from .base import _meshcat


def environment_constraint(scenario):
    """The constraint a run used, rebuilt from its scenario (a Scenario, or the saved dict) by
    the builder's own :func:`ftpf.run.build.build_environment` (so ``through_tool``
    resolves as it did)."""
    # deferred: the builder and the scenario schema load only when a scene is built
    from ..run.build import build_environment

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
    # deferred, as above
    from ..plant.constraints import (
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

