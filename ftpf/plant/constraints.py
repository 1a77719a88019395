"""Constraint environments Phi(q) = 0: value, Jacobian J_Phi (k x nv) and drift term Jdot v.

Two families:

* **joint-space** functions with analytic derivatives (:class:`JointSpaceConstraint`), among
  them the paper's :func:`paper_constraint_a` (Phi_A = l1 + l2 cos q2 - 1.5, the wheel) and
  :func:`paper_constraint_b` (Phi_B, the wall x = 1; relative angles by default, the literal
  reading as an option: docs/corrections.md#relative-angles);
* **task-space** surfaces touched by a named frame, through Pinocchio frame Jacobians in
  ``LOCAL_WORLD_ALIGNED``: :class:`Plane` (n.p - d), :class:`Sphere`, :class:`Cylinder`. Their
  ``Jdot v`` comes from the frame's classical acceleration at zero joint acceleration.

:class:`ConstraintStack` stacks k >= 1 of them (the plant's own rows, a held lock's and a
joint stop's, are :mod:`ftpf.plant.events`'). Every constraint is constant once built and is evaluated as
``constraint.evaluate(data, q, v) -> ConstraintValue`` on a caller-owned ``pin.Data``.

The sign convention (docs/corrections.md#contact-sign): with the KKT multiplier lambda of
``M a + h = tau + J^T lambda``, the measured contact force is ``f_c = -lambda``, the force the
robot exerts along +grad Phi.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from typing import Callable, NamedTuple

import numpy as np
import pinocchio as pin

from .._kernels.jit import kernel
from .._kernels.linalg import chol_solve_to, cholesky_to, dot, mtv_to, mv_to
from ..errors import ConstraintError
from ..settings.shapes import as_vector

__all__ = ["ConstraintValue", "Constraint", "JointSpaceConstraint", "paper_constraint_a",
           "paper_constraint_b", "Plane", "Sphere", "Cylinder", "ConstraintStack",
           "ConstraintKind", "ConstraintModel", "joint_space_row", "surface_row", "joint_space_jdot_row",
           "surface_jdot_row", "constraint_inertia",
           "project_tangent"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
#: Below this distance from the centre (axis) the gradient of a sphere (cylinder) is undefined.
MIN_RADIAL_DISTANCE = 1e-9


class ConstraintKind(IntEnum):
    """The scalar environments whose equations :func:`joint_space_row` and :func:`surface_row`
    hold."""

    PAPER_A = 0            # Phi_A = l1 + l2 cos q_j - offset
    PAPER_B = 1            # Phi_B = l1 cos q_i + l2 cos(q_i + q_j) - wall
    PAPER_B_LITERAL = 2    # Phi_B with absolute angles: l1 cos q_i + l2 cos q_j - wall
    PLANE = 3              # n . p - offset
    RADIAL_DISTANCE = 4    # |P (p - c)| - r
    RADIAL_SQUARED = 5     # (|P (p - c)|^2 - r^2) / 2


class ConstraintModel(NamedTuple):
    """A scalar environment as the kernels read it; the fields its kind does not use are zeros
    (every scalar a float: an int would make numba compile another specialisation)."""

    kind: int            # a ConstraintKind
    i: int               # paper's constraints: the joints they read
    j: int
    l1: float            # m
    l2: float            # m
    offset: float        # m: Phi_A's offset, the plane's offset, Phi_B's wall
    normal: np.ndarray   # (3,) the plane's unit normal
    center: np.ndarray   # (3,) m: sphere centre, a point on the cylinder axis
    radius: float        # m
    P: np.ndarray        # (3, 3): I (sphere) or I - a a^T (cylinder)


def constraint_model(kind: ConstraintKind, **fields) -> ConstraintModel:
    blank = dict(i=0, j=1, l1=0.0, l2=0.0, offset=0.0, normal=np.zeros(3), center=np.zeros(3), radius=0.0,
                 P=np.eye(3))
    blank.update(fields)
    for name in ("l1", "l2", "offset", "radius"):
        blank[name] = float(blank[name])
    for name in ("i", "j"):
        blank[name] = int(blank[name])
    for name in ("normal", "center", "P"):
        blank[name] = np.ascontiguousarray(blank[name], dtype=float)
    return ConstraintModel(kind=int(kind), **blank)  # an int: numba types an IntEnum member 30x slower


@kernel
def joint_space_row(env, q, v, J):
    """(Phi, Jdot v) of the paper's joint-space constraints at (q, v), the Jacobian row into
    J (nv,)."""
    J[:] = 0.0
    if env.kind == ConstraintKind.PAPER_A:
        j, l2 = env.j, env.l2
        J[j] = -l2 * np.sin(q[j])
        return env.l1 + l2 * np.cos(q[j]) - env.offset, -l2 * np.cos(q[j]) * v[j] ** 2
    i, j, l1, l2 = env.i, env.j, env.l1, env.l2
    rel = env.kind == ConstraintKind.PAPER_B
    a = q[i]
    b = q[i] + q[j] if rel else q[j]
    J[i] = -l1 * np.sin(a) - (l2 * np.sin(b) if rel else 0.0)
    J[j] = -l2 * np.sin(b)
    da = v[i]
    db = v[i] + v[j] if rel else v[j]
    return l1 * np.cos(a) + l2 * np.cos(b) - env.offset, -l1 * np.cos(a) * da ** 2 - l2 * np.cos(b) * db ** 2


@kernel
def surface_row(env, pos, vel, acc, Jl, J, s3):
    """(Phi, Jdot v) of a surface touched by a point of position ``pos``, velocity ``vel``,
    classical acceleration at zero joint acceleration ``acc`` (3,) and translational Jacobian
    ``Jl`` (3, nv), all in world axes; the Jacobian row into J (nv,); s3 (5, 3) is scratch.
    Radial kinds: d = P (p - c), a sphere (P = I) or a cylinder (P = I - a a^T); the distance
    form's J is NaN on the centre (axis), where the normal is undefined."""
    n = J.shape[0]
    if env.kind == ConstraintKind.PLANE:
        nrm = env.normal
        for c in range(n):
            J[c] = nrm[0] * Jl[0, c] + nrm[1] * Jl[1, c] + nrm[2] * Jl[2, c]
        return (nrm[0] * pos[0] + nrm[1] * pos[1] + nrm[2] * pos[2]) - env.offset, \
            nrm[0] * acc[0] + nrm[1] * acc[1] + nrm[2] * acc[2]
    d, dd, Pa, un, uP = s3[0], s3[1], s3[2], s3[3], s3[4]
    cP, ctr, r = env.P, env.center, env.radius
    for k in range(3):
        sd = sv = sa = 0.0
        for m in range(3):
            sd += cP[k, m] * (pos[m] - ctr[m])
            sv += cP[k, m] * vel[m]
            sa += cP[k, m] * acc[m]
        d[k], dd[k], Pa[k] = sd, sv, sa
    if env.kind == ConstraintKind.RADIAL_SQUARED:
        mtv_to(cP, d, uP)
        for c in range(n):
            J[c] = uP[0] * Jl[0, c] + uP[1] * Jl[1, c] + uP[2] * Jl[2, c]
        return 0.5 * (dot(d, d) - r * r), dot(d, Pa) + dot(dd, dd)
    dist = np.sqrt(dot(d, d))
    for k in range(3):
        un[k] = d[k] / dist
    mtv_to(cP, un, uP)
    for c in range(n):
        J[c] = uP[0] * Jl[0, c] + uP[1] * Jl[1, c] + uP[2] * Jl[2, c]
    return dist - r, dot(un, Pa) + (dot(dd, dd) - dot(un, dd) ** 2) / dist


@kernel
def joint_space_jdot_row(env, q, v, Jd):
    """J̇ = dJ/dt along v (nv,) of the paper's joint-space constraints at (q, v), into Jd (the
    time derivative of :func:`joint_space_row`'s J)."""
    Jd[:] = 0.0
    if env.kind == ConstraintKind.PAPER_A:
        j = env.j
        Jd[j] = -env.l2 * np.cos(q[j]) * v[j]
        return
    i, j, l1, l2 = env.i, env.j, env.l1, env.l2
    rel = env.kind == ConstraintKind.PAPER_B
    b = q[i] + q[j] if rel else q[j]
    db = v[i] + v[j] if rel else v[j]
    Jd[i] = -l1 * np.cos(q[i]) * v[i] - (l2 * np.cos(b) * db if rel else 0.0)
    Jd[j] = -l2 * np.cos(b) * db


@kernel
def surface_jdot_row(env, pos, vel, Jl, Jl_dot, Jd, s3):
    """J̇ = dJ/dt along v (nv,) of :func:`surface_row`'s row J = g(p)^T Jl into Jd: ġ^T Jl +
    g^T Jl_dot, with the point's position ``pos`` and velocity ``vel`` (3,), its translational
    Jacobian ``Jl`` and that Jacobian's time derivative ``Jl_dot`` (3, nv), world axes; s3
    (5, 3) is scratch. Plane: g = n, ġ = 0; radial, d = P (p - c): squared form g = P^T d, ġ
    = P^T P ṗ; distance form g = P^T u, u = d / |d|, ġ = P^T (ḋ - u (u . ḋ)) / |d|."""
    n = Jd.shape[0]
    if env.kind == ConstraintKind.PLANE:
        nrm = env.normal
        for c in range(n):
            Jd[c] = nrm[0] * Jl_dot[0, c] + nrm[1] * Jl_dot[1, c] + nrm[2] * Jl_dot[2, c]
        return
    d, dd, un, uP, duP = s3[0], s3[1], s3[2], s3[3], s3[4]
    cP, ctr = env.P, env.center
    for k in range(3):
        sd = sv = 0.0
        for m in range(3):
            sd += cP[k, m] * (pos[m] - ctr[m])
            sv += cP[k, m] * vel[m]
        d[k], dd[k] = sd, sv
    if env.kind == ConstraintKind.RADIAL_SQUARED:
        mtv_to(cP, d, uP)
        mtv_to(cP, dd, duP)
    else:
        dist = np.sqrt(dot(d, d))
        for k in range(3):
            un[k] = d[k] / dist
        mtv_to(cP, un, uP)
        along = dot(un, dd)
        for k in range(3):
            un[k] = (dd[k] - un[k] * along) / dist  # du/dt
        mtv_to(cP, un, duP)
    for c in range(n):
        Jd[c] = duP[0] * Jl[0, c] + duP[1] * Jl[1, c] + duP[2] * Jl[2, c] \
            + uP[0] * Jl_dot[0, c] + uP[1] * Jl_dot[1, c] + uP[2] * Jl_dot[2, c]


@dataclass(frozen=True)
class ConstraintValue:
    """Phi (k,), J = dPhi/dq (k, nv) in the velocity space, and Jdot v (k,)."""

    phi: np.ndarray
    J: np.ndarray
    Jdot_v: np.ndarray


class Constraint:
    """Base of all constraints: ``k`` scalar rows over ``nv`` velocities."""

    k: int
    nq: int
    nv: int
    name: str

    def evaluate(self, data: pin.Data, q: np.ndarray, v: np.ndarray) -> ConstraintValue:
        """Phi, J and Jdot v at (q, v); sizes and finiteness of q, v are checked."""
        q = as_vector(q, self.nq, "q", where=f"constraint '{self.name}'")
        v = as_vector(v, self.nv, "v", where=f"constraint '{self.name}'")
        return self.calc(data, q, v)

    def calc(self, data: pin.Data, q: np.ndarray, v: np.ndarray) -> ConstraintValue:
        """As :meth:`evaluate`, without the input checks (the simulator's hot path)."""
        raise NotImplementedError

    def jacobian_derivative(self, data: pin.Data, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Jdot = dJ/dt along v, shape (k, nv), analytic (used only where the matrix, not
        Jdot v, is needed: the scalar force integral). ``tests/plant/test_constraints.py``
        holds it against a central difference of J on the configuration manifold."""
        raise NotImplementedError

    def phi(self, data: pin.Data, q: np.ndarray) -> np.ndarray:
        """Phi(q) alone."""
        return self.evaluate(data, q, np.zeros(self.nv)).phi

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, k={self.k})"


class JointSpaceConstraint(Constraint):
    """Phi(q) given as functions of q with analytic derivatives (robots with nq == nv).

    Parameters
    ----------
    nv : int
        Number of velocities of the robot.
    phi, jacobian, jdot_v : callable
        ``phi(q) -> (k,)``, ``jacobian(q) -> (k, nv)``, ``jdot_v(q, v) -> (k,)``.
    k : int
        Number of rows.
    jacobian_dot : callable, optional
        ``jacobian_dot(q, v) -> (k, nv)``, dJ/dt along v: needed by a controller with the
        scalar force integral (:meth:`jacobian_derivative`); without it that call raises.
    """

    def __init__(self, nv: int, phi: Callable, jacobian: Callable, jdot_v: Callable, *, k: int = 1,
                 name: str = "joint-space", jacobian_dot: Callable | None = None):
        self.nq = self.nv = int(nv)
        self.k, self.name = int(k), name
        self._phi, self._jac, self._jdv, self._jd = phi, jacobian, jdot_v, jacobian_dot

    def calc(self, data, q, v) -> ConstraintValue:
        return ConstraintValue(np.asarray(self._phi(q), dtype=float).reshape(self.k),
                               np.asarray(self._jac(q), dtype=float).reshape(self.k, self.nv),
                               np.asarray(self._jdv(q, v), dtype=float).reshape(self.k))

    def jacobian_derivative(self, data, q, v) -> np.ndarray:
        if self._jd is None:
            raise ConstraintError(f"the joint-space constraint '{self.name}' has no jacobian_dot",
                                  where="JointSpaceConstraint",
                                  hint="give jacobian_dot(q, v) -> dJ/dt (k, nv): the scalar force integral needs it")
        return np.asarray(self._jd(q, v), dtype=float).reshape(self.k, self.nv)


def _paper_joints(robot, joints):
    if robot.nq != robot.nv:
        raise ConstraintError(f"a joint-space constraint needs nq == nv, robot has nq = {robot.nq}, "
                              f"nv = {robot.nv}", where=f"robot '{robot.name}'",
                              hint="use a task-space surface (Plane, Sphere, Cylinder) instead")
    i, j = joints
    if not (0 <= i < robot.nv and 0 <= j < robot.nv and i != j):
        raise ConstraintError(f"joints {joints} are not two distinct joints of a {robot.nv}-joint robot",
                              where=f"robot '{robot.name}'", hint="give 0-based velocity indices")
    return i, j


class PaperConstraint(Constraint):
    """The paper's joint-space constraints (Phi_A, Phi_B), from their :class:`ConstraintModel`
    by :func:`joint_space_row`, the kernel the compiled plant evaluates too."""

    k = 1

    def __init__(self, robot, record: ConstraintModel, name: str):
        self.nq, self.nv = robot.nq, robot.nv
        self.record, self.name = record, name

    def calc(self, data, q, v) -> ConstraintValue:
        J = np.zeros((1, self.nv))
        phi, jdv = joint_space_row(self.record, np.ascontiguousarray(q, dtype=float),
                                   np.ascontiguousarray(v, dtype=float), J[0])
        return ConstraintValue(np.array([phi]), J, np.array([jdv]))

    def jacobian_derivative(self, data, q, v) -> np.ndarray:
        Jd = np.zeros((1, self.nv))
        joint_space_jdot_row(self.record, np.ascontiguousarray(q, dtype=float), np.ascontiguousarray(v, dtype=float),
                             Jd[0])
        return Jd


def paper_constraint_a(robot, *, l1: float = 1.0, l2: float = 1.0, offset: float = 1.5,
                       joints=(0, 1)) -> PaperConstraint:
    """Configuration A, the wheel: Phi_A = l1 + l2 cos q2 - offset (paper: offset 1.5).

    With relative angles this is (|p|^2 - r^2) / (2 l1 l2) + const for the tip p: a cylinder
    of radius sqrt(l1^2 + l2^2 + 2 l2 (offset - l1)) (sqrt(3) for the paper) about the base.
    """
    i, j = _paper_joints(robot, joints)
    return PaperConstraint(robot, constraint_model(ConstraintKind.PAPER_A, i=i, j=j, l1=l1, l2=l2, offset=offset),
                           "paper_a")


def paper_constraint_b(robot, *, l1: float = 1.0, l2: float = 1.0, wall: float = 1.0,
                       relative: bool = True, joints=(0, 1)) -> PaperConstraint:
    """Configuration B, the wall x = ``wall``.

    ``relative=True`` (docs/corrections.md#relative-angles, the default): Phi_B = l1 cos q1 + l2 cos(q1 + q2) - wall,
    the tip's x with Pinocchio's relative joint angles. ``relative=False``: the paper's literal
    Phi_B = l1 cos q1 + l2 cos q2 - wall (a wall only if q2 were the absolute link angle).
    """
    i, j = _paper_joints(robot, joints)
    kind = ConstraintKind.PAPER_B if relative else ConstraintKind.PAPER_B_LITERAL
    return PaperConstraint(robot, constraint_model(kind, i=i, j=j, l1=l1, l2=l2, offset=wall),
                           "paper_b" if relative else "paper_b_literal")


class _FrameConstraint(Constraint):
    """A scalar surface touched by one frame of the robot, evaluated in LOCAL_WORLD_ALIGNED."""

    k = 1

    def __init__(self, robot, frame: str | None, name: str):
        self.model = robot.model
        self.frame = frame or robot.tool_frame
        try:
            self.frame_id = robot.frame_id(self.frame)
        except ValueError as exc:
            raise ConstraintError(str(exc.what), where=f"{name} constraint on robot '{robot.name}'",
                                  hint=exc.hint) from None
        self.nq, self.nv = robot.nq, robot.nv
        self.name = name
        self._a0 = np.zeros(robot.nv)
        self._s3 = np.zeros((5, 3))

    def _kinematics(self, data, q, v):
        """Frame position p (3,), linear Jacobian (3, nv), velocity pdot and classical
        acceleration at zero joint acceleration, all in LOCAL_WORLD_ALIGNED."""
        pin.forwardKinematics(self.model, data, q, v, self._a0)
        pin.updateFramePlacement(self.model, data, self.frame_id)
        p = data.oMf[self.frame_id].translation.copy()
        # reshape: Pinocchio returns a 6-vector, not 6 x 1, for a one-joint robot
        J = np.ascontiguousarray(pin.computeFrameJacobian(self.model, data, q, self.frame_id, _LWA)
                                 .reshape(6, self.nv)[:3])
        pdot = J @ v
        acc = pin.getFrameClassicalAcceleration(self.model, data, self.frame_id, _LWA).linear
        return p, J, pdot, np.ascontiguousarray(acc)

    def calc(self, data, q, v) -> ConstraintValue:
        p, Jl, pdot, acc = self._kinematics(data, q, v)
        J = np.zeros((1, self.nv))
        phi, jdv = surface_row(self.record, p, pdot, acc, Jl, J[0], self._s3)
        return ConstraintValue(np.array([phi]), J, np.array([jdv]))

    def jacobian_derivative(self, data, q, v) -> np.ndarray:
        """dJ/dt of the row g(p)^T J_p (:func:`surface_jdot_row`), with J_p's time derivative
        from Pinocchio (``computeJointJacobiansTimeVariation``, then
        ``getFrameJacobianTimeVariation`` in LOCAL_WORLD_ALIGNED)."""
        pin.computeJointJacobiansTimeVariation(self.model, data, q, v)
        pin.updateFramePlacement(self.model, data, self.frame_id)
        p = data.oMf[self.frame_id].translation.copy()
        J = np.ascontiguousarray(pin.getFrameJacobian(self.model, data, self.frame_id, _LWA).reshape(6, self.nv)[:3])
        Jd_p = np.ascontiguousarray(pin.getFrameJacobianTimeVariation(self.model, data, self.frame_id, _LWA)
                                    .reshape(6, self.nv)[:3])
        Jd = np.zeros((1, self.nv))
        surface_jdot_row(self.record, p, J @ v, J, Jd_p, Jd[0], self._s3)
        return Jd


def _unit(vec, what: str, where: str) -> np.ndarray:
    vec = np.asarray(vec, dtype=float)
    if vec.shape != (3,) or not np.all(np.isfinite(vec)) or np.linalg.norm(vec) < 1e-12:
        raise ConstraintError(f"{what} {vec.tolist()} must be a finite, non-zero 3-vector",
                              where=where, hint="give a direction such as [1, 0, 0]")
    return vec / np.linalg.norm(vec)


def _point(vec, what: str, where: str) -> np.ndarray:
    vec = np.asarray(vec, dtype=float)
    if vec.shape != (3,) or not np.all(np.isfinite(vec)):
        raise ConstraintError(f"{what} {np.asarray(vec).tolist()} must be a finite 3-vector",
                              where=where, hint="give a point such as [0, 0, 0] (m)")
    return vec


def _positive(x, what: str, where: str) -> float:
    x = float(x)
    if not np.isfinite(x) or x <= 0:
        raise ConstraintError(f"{what} {x} must be finite and > 0", where=where, hint="in metres")
    return x


class Plane(_FrameConstraint):
    """Phi = n . p - d (m): the frame stays on the plane of unit normal n at offset d.
    Phi > 0 on the side n points to; f_c > 0 is the frame pushing along +n."""

    def __init__(self, robot, *, normal, offset: float, frame: str | None = None):
        super().__init__(robot, frame, "plane")
        self.normal = _unit(normal, "plane normal", f"plane constraint on '{robot.name}'")
        self.offset = float(offset)
        if not np.isfinite(self.offset):
            raise ConstraintError(f"plane offset {offset} is not finite", where="plane constraint",
                                  hint="give d in metres")
        self.record = constraint_model(ConstraintKind.PLANE, normal=self.normal, offset=self.offset)


class _RadialConstraint(_FrameConstraint):
    """Shared body of Sphere and Cylinder: a radial distance d = P (p - c) from a centre
    (P = I for a sphere, the projection orthogonal to the axis for a cylinder).

    ``form="distance"``: Phi = |d| - r (m, unit gradient: f_c is the normal force in N);
    ``form="squared"``: Phi = (|d|^2 - r^2) / 2 (m^2, the paper's Phi_A up to l1 l2).
    """

    def __init__(self, robot, frame, name, center, radius, form, projector):
        super().__init__(robot, frame, name)
        where = f"{name} constraint on '{robot.name}'"
        self.center = _point(center, f"{name} centre", where)
        self.radius = _positive(radius, f"{name} radius", where)
        if form not in ("distance", "squared"):
            raise ConstraintError(f"form '{form}' is not 'distance' or 'squared'", where=where,
                                  hint="'distance' gives Phi = |d| - r, 'squared' (|d|^2 - r^2)/2")
        self.form = form
        self._P = projector
        kind = ConstraintKind.RADIAL_SQUARED if form == "squared" else ConstraintKind.RADIAL_DISTANCE
        self.record = constraint_model(kind, center=self.center, radius=self.radius, P=projector)

    def calc(self, data, q, v) -> ConstraintValue:
        value = super().calc(data, q, v)
        if self.form == "distance" and not value.phi[0] + self.radius >= MIN_RADIAL_DISTANCE:
            raise ConstraintError(f"frame '{self.frame}' is on the {self.name}'s "
                                  f"{'centre' if self.name == 'sphere' else 'axis'}, where the "
                                  "normal is undefined", where=f"{self.name} constraint",
                                  hint="start the robot on the surface")
        return value


class Sphere(_RadialConstraint):
    """The frame stays on the sphere of centre c and radius r (see the forms above)."""

    def __init__(self, robot, *, center, radius: float, frame: str | None = None,
                 form: str = "distance"):
        super().__init__(robot, frame, "sphere", center, radius, form, np.eye(3))


class Cylinder(_RadialConstraint):
    """The frame stays on the cylinder of radius r about the line through ``point`` along
    ``axis`` (see the forms above)."""

    def __init__(self, robot, *, point, axis, radius: float, frame: str | None = None,
                 form: str = "distance"):
        a = _unit(axis, "cylinder axis", f"cylinder constraint on '{robot.name}'")
        super().__init__(robot, frame, "cylinder", point, radius, form, np.eye(3) - np.outer(a, a))
        self.axis = a


class ConstraintStack(Constraint):
    """Several constraints as one: rows stacked in order, k = sum of the parts."""

    def __init__(self, parts):
        parts = list(parts)
        if not parts:
            raise ConstraintError("an empty constraint stack", where="ConstraintStack",
                                  hint="give at least one constraint, or none at all")
        nvs = {c.nv for c in parts}
        if len(nvs) != 1:
            raise ConstraintError(f"constraints of different robots (nv = {sorted(nvs)})",
                                  where="ConstraintStack", hint="build every part on the same robot")
        self.parts = tuple(parts)
        self.nq, self.nv = parts[0].nq, nvs.pop()
        self.k = sum(c.k for c in parts)
        self.name = "+".join(c.name for c in parts)

    def calc(self, data, q, v) -> ConstraintValue:
        vals = [c.calc(data, q, v) for c in self.parts]
        return ConstraintValue(np.concatenate([x.phi for x in vals]), np.vstack([x.J for x in vals]),
                               np.concatenate([x.Jdot_v for x in vals]))

    def jacobian_derivative(self, data, q, v) -> np.ndarray:
        return np.vstack([c.jacobian_derivative(data, q, v) for c in self.parts])


# ---------------------------------------------------------------------------- the constraint's inertia
@kernel
def constraint_inertia(M, J, L, MinvJt, A, LA, col, Lam):
    """Lam = (J M^-1 J^T)^-1 (k, k), the inertia the constraint sees, with the Cholesky factor
    L of M (nv, nv) and the rows M^-1 J_r^T into MinvJt (k, nv); A, LA (k, k) and col (k,) are
    scratch. A 1 x 1 A is inverted by one division."""
    n, k = M.shape[0], J.shape[0]
    cholesky_to(M, L)
    for r in range(k):
        chol_solve_to(L, J[r], MinvJt[r])
    for r in range(k):
        for s in range(k):
            a = 0.0
            for c in range(n):
                a += J[r, c] * MinvJt[s, c]
            A[r, s] = a
    if k == 1:
        Lam[0, 0] = 1.0 / A[0, 0]
        return
    cholesky_to(A, LA)
    for j in range(k):
        for i in range(k):
            col[i] = 1.0 if i == j else 0.0
        chol_solve_to(LA, col, col)
        for i in range(k):
            Lam[i, j] = col[i]


@kernel
def project_tangent(J, MinvJt, Lam, tau, y, proj, out):
    """out (nv,) = P_c tau = tau - J^T Lam J M^-1 tau: the part of the torque tau that does not
    change the constraint force (the dynamically consistent projector; MinvJt and Lam from
    :func:`constraint_inertia`). ``proj`` (k,) is left holding Lam J M^-1 tau, the constraint
    force tau alone would meet; y (k,) is scratch."""
    mv_to(MinvJt, tau, y)  # J M^-1 tau
    mv_to(Lam, y, proj)
    for c in range(tau.shape[0]):
        sp = 0.0
        for r in range(J.shape[0]):
            sp += J[r, c] * proj[r]
        out[c] = tau[c] - sp
