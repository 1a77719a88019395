"""Constraint environments: analytic Jacobians and drift terms against finite differences on
random kit robots (1 to 7 joints), and the paper's joint-space constraints against surfaces."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import ftpf
from ftpf.errors import ConstraintError, DimensionError
from ftpf.plant.constraints import (
    ConstraintStack,
    Cylinder,
    Plane,
    Sphere,
    paper_constraint_a,
    paper_constraint_b,
)

from ..conftest import random_chain

#: Central differences with step FD_H: truncation ~h^2 |Phi'''| ~ 1e-12, round-off ~eps/h ~ 1e-10.
FD_H = 1e-6
FD_TOL = 1e-6


def _surfaces(robot, rng):
    """One of each surface, placed near the tool at a random configuration."""
    normal = rng.standard_normal(3)
    axis = rng.standard_normal(3)
    centre = rng.standard_normal(3)
    return [
        Plane(robot, normal=normal, offset=rng.standard_normal()),
        Sphere(robot, center=centre, radius=1.0),
        Sphere(robot, center=centre, radius=1.0, form="squared"),
        Cylinder(robot, point=centre, axis=axis, radius=0.5),
        Cylinder(robot, point=centre, axis=axis, radius=0.5, form="squared"),
    ]


def _fd_check(constraint, robot, q, v):
    model, data = robot.model, robot.create_data()
    val = constraint.evaluate(data, q, v)
    dq = np.random.default_rng(0).standard_normal(robot.nv)
    phi = lambda x: constraint.evaluate(data, x, v).phi  # noqa: E731
    J_fd = (phi(pin.integrate(model, q, FD_H * dq)) - phi(pin.integrate(model, q, -FD_H * dq))) / (2 * FD_H)
    Jv = lambda x: constraint.evaluate(data, x, v).J @ v  # noqa: E731
    jdv_fd = (Jv(pin.integrate(model, q, FD_H * v)) - Jv(pin.integrate(model, q, -FD_H * v))) / (2 * FD_H)
    scale = 1.0 + np.abs(val.J).max() * (1 + np.abs(v).max()) ** 2
    np.testing.assert_allclose(val.J @ dq, J_fd, atol=FD_TOL * scale)
    np.testing.assert_allclose(val.Jdot_v, jdv_fd, atol=FD_TOL * scale)


@pytest.mark.parametrize("n", range(1, 8))
def test_task_space_jacobians_match_finite_differences(n):
    rng = np.random.default_rng(100 + n)
    robot = ftpf.assemble(random_chain(rng, n))
    for constraint in _surfaces(robot, rng):
        for _ in range(3):
            q = robot.random_configuration(rng)
            _fd_check(constraint, robot, q, rng.standard_normal(robot.nv))


def test_jacobians_on_a_robot_with_continuous_joints():
    robot = ftpf.Robot.from_example("kinova")
    rng = np.random.default_rng(3)
    for constraint in _surfaces(robot, rng):
        _fd_check(constraint, robot, robot.random_configuration(rng), rng.standard_normal(robot.nv))


def test_paper_constraints_match_finite_differences(paper_a):
    rng = np.random.default_rng(7)
    for constraint in (paper_constraint_a(paper_a), paper_constraint_b(paper_a),
                       paper_constraint_b(paper_a, relative=False)):
        for _ in range(5):
            _fd_check(constraint, paper_a, rng.uniform(-3, 3, 2), rng.standard_normal(2))


def test_phi_a_is_the_cylinder_of_radius_sqrt3_about_the_base(paper_a):
    """Phi_A = cos q2 - 1/2 = (|p|^2 - 3)/2 for l1 = l2 = 1 with relative angles
    (docs/corrections.md#relative-angles): the same function as the squared-form cylinder, and
    the distance form up to the scale |p| = sqrt(3) on the surface."""
    data = paper_a.create_data()
    A = paper_constraint_a(paper_a)
    sq = Cylinder(paper_a, point=[0, 0, 0], axis=[0, 0, 1], radius=np.sqrt(3), form="squared")
    dist = Cylinder(paper_a, point=[0, 0, 0], axis=[0, 0, 1], radius=np.sqrt(3))
    rng = np.random.default_rng(0)
    for _ in range(10):
        q, v = rng.uniform(-3, 3, 2), rng.standard_normal(2)
        a, c = A.evaluate(data, q, v), sq.evaluate(data, q, v)
        for x, y in ((a.phi, c.phi), (a.J, c.J), (a.Jdot_v, c.Jdot_v)):
            np.testing.assert_allclose(x, y, atol=1e-12)
    on = np.array([0.4, np.pi / 3])
    np.testing.assert_allclose(A.evaluate(data, on, np.zeros(2)).J,
                               np.sqrt(3) * dist.evaluate(data, on, np.zeros(2)).J, atol=1e-12)


def test_phi_b_is_the_wall_x_equals_1(paper_a):
    data = paper_a.create_data()
    B, wall = paper_constraint_b(paper_a), Plane(paper_a, normal=[1, 0, 0], offset=1.0)
    rng = np.random.default_rng(1)
    for _ in range(10):
        q, v = rng.uniform(-3, 3, 2), rng.standard_normal(2)
        b, w = B.evaluate(data, q, v), wall.evaluate(data, q, v)
        for x, y in ((b.phi, w.phi), (b.J, w.J), (b.Jdot_v, w.Jdot_v)):
            np.testing.assert_allclose(x, y, atol=1e-12)
    literal = paper_constraint_b(paper_a, relative=False)
    q = np.array([0.3, 1.2])
    assert not np.isclose(literal.phi(data, q)[0], B.phi(data, q)[0])


def test_stack_of_two_constraints(spatial_6):
    rng = np.random.default_rng(2)
    parts = _surfaces(spatial_6, rng)[:2]
    stack = ConstraintStack(parts)
    assert stack.k == 2
    data = spatial_6.create_data()
    q, v = spatial_6.random_configuration(rng), rng.standard_normal(6)
    val = stack.evaluate(data, q, v)
    assert val.J.shape == (2, 6)
    for row, part in enumerate(parts):
        np.testing.assert_allclose(val.J[row], part.evaluate(data, q, v).J[0])
    _fd_check(stack, spatial_6, q, v)


def test_constraint_errors(paper_a, spatial_6):
    with pytest.raises(ConstraintError, match="unknown frame 'tool_tip'"):
        Plane(paper_a, normal=[1, 0, 0], offset=1.0, frame="tool_tip")
    with pytest.raises(ConstraintError, match="non-zero 3-vector"):
        Plane(paper_a, normal=[0, 0, 0], offset=1.0)
    with pytest.raises(ConstraintError, match="radius -1.0 must be finite and > 0"):
        Sphere(paper_a, center=[0, 0, 0], radius=-1)
    with pytest.raises(ConstraintError, match="form 'cubic'"):
        Sphere(paper_a, center=[0, 0, 0], radius=1, form="cubic")
    with pytest.raises(ConstraintError, match="nq == nv"):
        paper_constraint_a(ftpf.Robot.from_example("kinova"))
    with pytest.raises(DimensionError, match=r"q has shape \(3,\), expected \(2,\)"):
        Plane(paper_a, normal=[1, 0, 0], offset=1).evaluate(paper_a.create_data(), np.zeros(3), np.zeros(2))
    with pytest.raises(ConstraintError, match="different robots"):
        ConstraintStack([Plane(paper_a, normal=[1, 0, 0], offset=1), Plane(spatial_6, normal=[1, 0, 0], offset=1)])


# ---------------------------------------------------------------------------- dJ/dt, analytic
#: The analytic dJ/dt (Constraint.jacobian_derivative) against the central difference of J
#: along v (tests/reference/constraints.py, step 1e-6): its truncation (h^2 |d^3 J|) and round-off
#: (eps |J| / h) are each ~1e-10 on these metre-long arms; measured max error 2e-10 relative to
#: 1 + |J| |v|, so 1e-7 leaves a margin and still catches a wrong term (a missing dg/dt or a
#: sign is O(|J| |v|)).
JDOT_TOL = 1e-7


def _jdot_robots():
    """(id, robot factory, constraints factory) over the robots of every joint kind: the paper's
    2-joint planar arm (its joint-space constraints and a wall), a 7-joint kit assembly, the
    6-joint spatial arm and the kinova (continuous joints, nq != nv), each with every surface
    and a stack of two."""
    def paper(robot, rng):
        return [paper_constraint_a(robot), paper_constraint_b(robot), paper_constraint_b(robot, relative=False),
                Plane(robot, normal=[1, 0, 0], offset=1.0)]

    def surfaces(robot, rng):
        parts = _surfaces(robot, rng)
        return parts + [ConstraintStack(parts[:2])]

    return [("paper_a", lambda: ftpf.load_assembly("paper_a"), paper),
            ("kit7", lambda: ftpf.assemble(random_chain(np.random.default_rng(107), 7)), surfaces),
            ("spatial_6", lambda: ftpf.load_assembly("spatial_6"), surfaces),
            ("kinova", lambda: ftpf.Robot.from_example("kinova"), surfaces)]


@pytest.mark.parametrize("make_robot,make_constraints", [c[1:] for c in _jdot_robots()],
                         ids=[c[0] for c in _jdot_robots()])
def test_the_analytic_jacobian_derivative_is_the_finite_difference(make_robot, make_constraints):
    from ..reference.constraints import jacobian_derivative

    robot = make_robot()
    rng = np.random.default_rng(robot.nv)
    data = robot.create_data()
    worst = 0.0
    for constraint in make_constraints(robot, rng):
        for _ in range(4):
            q = robot.random_configuration(rng) if robot.nq != 2 else rng.uniform(-3, 3, 2)
            v = rng.standard_normal(robot.nv)
            Jd = constraint.jacobian_derivative(data, q, v)
            fd = jacobian_derivative(constraint, data, robot.model, q, v)
            assert Jd.shape == (constraint.k, robot.nv)
            scale = 1.0 + np.abs(constraint.evaluate(data, q, v).J).max() * (1 + np.abs(v).max())
            worst = max(worst, np.abs(Jd - fd).max() / scale)
            np.testing.assert_allclose(Jd, fd, rtol=0, atol=JDOT_TOL * scale)
            # and Jdot v, the drift term the plant uses, is the matrix times v
            np.testing.assert_allclose(Jd @ v, constraint.evaluate(data, q, v).Jdot_v, rtol=0, atol=1e-9 * scale)
    assert worst > 0.0  # the two are computed apart


def test_a_joint_space_constraint_without_its_derivative_says_so(paper_a):
    from ftpf.plant.constraints import JointSpaceConstraint

    c = JointSpaceConstraint(2, lambda q: [q[0]], lambda q: [[1.0, 0.0]], lambda q, v: [0.0])
    with pytest.raises(ConstraintError, match="has no jacobian_dot"):
        c.jacobian_derivative(None, np.zeros(2), np.ones(2))
    c = JointSpaceConstraint(2, lambda q: [np.sin(q[0])], lambda q: [[np.cos(q[0]), 0.0]],
                             lambda q, v: [-np.sin(q[0]) * v[0] ** 2],
                             jacobian_dot=lambda q, v: [[-np.sin(q[0]) * v[0], 0.0]])
    np.testing.assert_allclose(c.jacobian_derivative(None, np.array([0.3, 0.0]), np.array([2.0, 1.0])),
                               [[-np.sin(0.3) * 2.0, 0.0]])
