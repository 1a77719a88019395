"""Task-space references by IK (docs/assemblies.md): consistency with the constraint on random
kit robots, the kernel against the plain Pinocchio solve of tests/reference/ik.py (a
continuous-joint arm among them), and clear failures for unreachable or singular paths."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import ftpf
from ftpf.control.references import CirclePath, LinePath, TaskSpaceReference
from ftpf.errors import ScenarioError
from ftpf.plant.constraints import Plane

from ..conftest import random_chain
from ..reference import ik as reference_ik

#: The bound for Phi(q_d), J v_d and J a_d + Jdot v_d; measured ~1e-15 (round-off).
CONSISTENCY_TOL = 1e-8


def _plane_through_tool(robot, q):
    data = robot.create_data()
    pin.framesForwardKinematics(robot.model, data, q)
    p = data.oMf[robot.tool_frame_id].translation.copy()
    J = pin.computeFrameJacobian(robot.model, data, q, robot.tool_frame_id,
                                 pin.ReferenceFrame.LOCAL_WORLD_ALIGNED).reshape(6, robot.nv)[:3]
    # a normal the arm can push along, and a tangent it can move along
    U, _, _ = np.linalg.svd(J)
    return p, U[:, 0], U[:, 1] if J.shape[1] > 1 else None


@pytest.mark.parametrize("n", [3, 4, 5, 6, 7])
def test_ik_reference_is_consistent_on_random_robots(n):
    """(Two-joint random chains are left out: a non-planar 2R arm reaches only a curved 2-D
    patch, which no straight line stays on; the paper's planar arm is tested below.)"""
    rng = np.random.default_rng(40 + n)
    robot = ftpf.assemble(random_chain(rng, n))
    q0 = robot.random_configuration(rng)
    p0, normal, tangent = _plane_through_tool(robot, q0)
    constraint = Plane(robot, normal=normal, offset=float(normal @ p0))
    path = LinePath(p0, tangent, 0.02, 1.5)
    ref = TaskSpaceReference(robot, path, duration=1.0, rate=500.0, q_posture=q0, f_d=5.0)
    data = robot.create_data()
    grid = np.arange(0, 501) / 500.0
    qs = []
    for t in grid:
        s = ref.evaluate(t)
        val = constraint.evaluate(data, s.q_d, s.v_d)
        assert abs(val.phi[0]) < CONSISTENCY_TOL
        assert abs(val.J[0] @ s.v_d) < CONSISTENCY_TOL
        assert abs(val.J[0] @ s.a_d + val.Jdot_v[0]) < CONSISTENCY_TOL
        pin.framesForwardKinematics(robot.model, data, s.q_d)
        np.testing.assert_allclose(data.oMf[robot.tool_frame_id].translation, path(t).p, atol=1e-10)
        qs.append(s.q_d)
    qs = np.array(qs)
    # v_d is the time derivative of q_d (central differences on the grid)
    fd = (qs[2:] - qs[:-2]) * 250.0
    vd = np.array([ref.evaluate(t).v_d for t in grid[1:-1]])
    assert np.max(np.abs(fd - vd)) < 1e-3 * (1 + np.max(np.abs(vd)))


def test_wall_line_on_the_paper_arm(paper_a):
    """Configuration B's wall x = 1 with the tip sliding along y: two joints, one constraint."""
    wall = Plane(paper_a, normal=[1, 0, 0], offset=1.0)
    path = LinePath([1.0, 0.8, 0.0], [0.0, 1.0, 0.0], 0.5, 1.0)
    ref = TaskSpaceReference(paper_a, path, duration=3.0, rate=200.0, q_posture=np.array([0.0, 1.2]), f_d=10.0)
    data = paper_a.create_data()
    for t in np.arange(0, 601) / 200.0:
        s = ref.evaluate(t)
        val = wall.evaluate(data, s.q_d, s.v_d)
        assert abs(val.phi[0]) < CONSISTENCY_TOL and abs(val.J[0] @ s.v_d) < CONSISTENCY_TOL
        assert abs(val.J[0] @ s.a_d + val.Jdot_v[0]) < CONSISTENCY_TOL


def test_circle_on_the_6_joint_arm():
    robot = ftpf.load_assembly("spatial_6")
    q0 = np.array([0.2, -0.5, 1.0, 0.1, 0.8, 0.1])
    data = robot.create_data()
    pin.framesForwardKinematics(robot.model, data, q0)
    p0 = data.oMf[robot.tool_frame_id].translation.copy()
    table = Plane(robot, normal=[0, 0, 1], offset=float(p0[2]))
    ref = TaskSpaceReference(robot, CirclePath(p0 - [0.1, 0, 0], [1, 0, 0], [0, 1, 0], 0.1, 1.0),
                             duration=6.3, rate=100.0, q_posture=q0, f_d=5.0)
    for t in np.arange(0, 631) / 100.0:
        s = ref.evaluate(t)
        assert abs(table.evaluate(data, s.q_d, s.v_d).phi[0]) < CONSISTENCY_TOL


def _kinova_line():
    """A line in the plane the tool can move in at a kinova posture: continuous joints, nq = 9
    != nv = 6."""
    robot = ftpf.Robot.from_example("kinova")
    q0 = pin.integrate(robot.model, pin.neutral(robot.model), np.array([0.1, 2.9, 1.2, -0.3, 0.8, 0.2]))
    p0, _, tangent = _plane_through_tool(robot, q0)
    return robot, q0, LinePath(p0, tangent, 0.01, 1.0)


@pytest.mark.parametrize("n", [2, 5, 7, "kinova"])
def test_the_ik_kernel_is_the_plain_pinocchio_solve(n, paper_a):
    """The kernel (ftpf.control.ik) against tests/reference/ik.py, 4 s at 1 kHz (2 s for the
    kinova): a_d carries the second difference of q_d over h^2 = 1e-6, hence its looser bound.
    The reference keeps q_d, v_d, a_d and nothing else (the preflight counts those)."""
    duration = 4.0
    if n == 2:
        robot, q0 = paper_a, np.array([0.0, 1.2])
        path = LinePath([1.0, 0.8, 0.0], [0.0, 1.0, 0.0], 0.5, 1.0)
    elif n == "kinova":
        robot, q0, path = _kinova_line()
        duration = 2.0
    else:
        rng = np.random.default_rng(40 + n)
        robot = ftpf.assemble(random_chain(rng, n))
        q0 = robot.random_configuration(rng)
        p0, _, tangent = _plane_through_tool(robot, q0)
        path = LinePath(p0, tangent, 0.02, 1.5)
    ref = TaskSpaceReference(robot, path, duration=duration, rate=1000.0, q_posture=q0, f_d=5.0)
    Q, V, A = reference_ik.solve(robot, path, duration=duration, rate=1000.0, q_posture=q0,
                                 frame_id=robot.tool_frame_id)
    q1, v1, a1, _ = ref.grid(np.arange(len(Q)) / 1000.0)
    assert q1.shape == (len(Q), robot.nq) and v1.shape == (len(Q), robot.nv)
    assert np.max(np.abs(Q - q1)) < 1e-12 and np.max(np.abs(V - v1)) < 1e-10 and np.max(np.abs(A - a1)) < 1e-7
    kept = {name: value.nbytes for name, value in vars(ref).items() if isinstance(value, np.ndarray)}
    assert sum(kept.values()) - ref.q_post.nbytes - ref.f_d.nbytes == len(Q) * 8 * (robot.nq + 2 * robot.nv), kept


def test_the_ik_refuses_a_joint_the_chain_does_not_take():
    from types import SimpleNamespace

    model = pin.Model()
    j = model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    model.appendBodyToJoint(j, pin.Inertia.FromBox(1.0, 0.1, 0.1, 0.1), pin.SE3.Identity())
    model.addFrame(pin.Frame("tool", j, 0, pin.SE3(np.eye(3), np.array([0.0, 0.0, 1.0])), pin.FrameType.OP_FRAME))
    robot = SimpleNamespace(model=model, nq=model.nq, nv=model.nv, tool_frame="tool", frame_id=model.getFrameId)
    path = LinePath([0.0, 0.0, 1.0], [0.0, 1.0, 0.0], 0.01, 1.0)
    with pytest.raises(ScenarioError, match=r"IK of a task-space reference cannot solve.*'ball' is a JointModelSpherical"):
        TaskSpaceReference(robot, path, duration=0.1, rate=100.0, q_posture=pin.neutral(model), f_d=5.0)


def test_unreachable_path_fails_before_the_run_saying_where():
    robot = ftpf.load_assembly("planar_3")
    q0 = np.array([0.3, 0.8, 0.6])
    far = LinePath([2.0, 0.0, 0.0], [1.0, 0.0, 0.0], 1.0, 1.0)  # reaches x = 3 > 2.5 m of links
    with pytest.raises(ScenarioError, match=r"at t = 0\.5\d s is not reachable|singular configuration at t = "):
        TaskSpaceReference(robot, far, duration=2.0, rate=100.0, q_posture=q0, f_d=5.0)


def test_singular_path_fails_with_its_time():
    robot = ftpf.load_assembly("planar_3")
    # a line that runs out to the fully stretched arm (|p| = 2.5 m) at t = pi/2
    path = LinePath([1.5, 0.0, 0.0], [1.0, 0.0, 0.0], 1.0, 1.0)
    with pytest.raises(ScenarioError, match=r"t = 1\.\d+ s"):
        TaskSpaceReference(robot, path, duration=2.0, rate=100.0, q_posture=np.array([0.0, 0.6, 0.6]), f_d=5.0)


def test_scenario_with_a_line_on_a_table_runs_the_baseline_at_1khz():
    from ftpf.analysis import metrics
    from ftpf.scenario import (
        BaselineParams,
        ControllerSpec,
        EnvironmentSpec,
        ReferenceSpec,
        RobotSpec,
        Scenario,
        SimulationSpec,
    )

    s = Scenario(name="ur5-table", robot=RobotSpec(assembly="", example="ur5"),
                 environment=EnvironmentSpec(kind="plane", normal=(0, 0, 1.0), through_tool=True),
                 reference=ReferenceSpec(kind="line", q0=(0.0, -1.2, 1.5, -1.9, -1.57, 0.0), path_dir=(0, 1, 0),
                                         path_size=0.1, path_omega=1.0, f_d=5.0),
                 controller=ControllerSpec(kind="baseline", baseline=BaselineParams(gain_scaling="inertia")),
                 simulation=SimulationSpec(duration=1.0))
    result = ftpf.simulate(s)
    assert result.success, result.message
    assert np.max(np.abs(result.phi)) < 1e-6
    assert np.max(metrics.max_joint_error(result, 0.5)) < 5e-3
    assert metrics.max_force_error(result, 0.5)[0] < 0.5
    with pytest.raises(ScenarioError, match="through_tool needs reference.q0"):
        ftpf.simulate(ftpf.with_overrides(s, {"reference.kind": "paper_a", "reference.q0": []}))


def test_a_reference_off_the_surface_is_an_error_before_the_run():
    """A line path across a tilted plane leaves it: the build names the time and the value
    (such a run used to end "ok" with q_d centimetres off the surface)."""
    import ftpf
    from ftpf.errors import ScenarioError

    with pytest.raises(ScenarioError, match=r"leaves the environment .* at t = [0-9.]+ s: \|(Phi\(q_d\)|J_Phi v_d)\| = "):
        ftpf.run.build.build(ftpf.load_scenario("ur5-table-line", overrides={"environment.normal": [0.0, 0.3, -1.0]}))
    ftpf.run.build.build(ftpf.load_scenario("ur5-table-line"))  # the shipped one lies on its table
