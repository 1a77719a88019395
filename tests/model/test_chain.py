"""The compiled rigid-body kernels (ftpf.model.chain) against Pinocchio: random kinematic
trees of revolute, prismatic and continuous joints, the kit's chains and example-robot-data
arms; and the configuration-space kernels (integrate, difference, neutral)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

pytest.importorskip("numba")

import ftpf
from ftpf.model.chain import (
    CONTINUOUS,
    PRISMATIC,
    REVOLUTE,
    ChainData,
    ChainModel,
    body_torques,
    chain_arrays,
    chain_data,
    difference,
    dynamics,
    integrate,
    lagrangian_gradient,
    mass_and_bias,
    mass_matrix,
    neutral,
    point_jacobian_dot,
    point_kinematics,
    rnea,
    tool_jacobian_dot,
    tool_point,
    unsupported_joint,
)

from ..conftest import random_chain
from ..reference import regressor

# M, the tool point's position, Jacobian and velocity: a few products of O(1) lengths,
# masses and inertias per entry, summed over at most 7 bodies: round-off is ~1e-14.
KINEMATICS_TOL = 1e-12
# RNEA, h = C v + G and J̇ v: the same sums times velocities squared and gravity (up to ~1e3
# on the random trees): round-off ~1e-13.
DYNAMICS_TOL = 1e-11
# integrate / difference / neutral: the same formulas as Pinocchio's, a few operations each.
CONFIG_TOL = 1e-14
STATES = 5  # random states per robot

JOINTS = ("RX", "RY", "RZ", "RevoluteUnaligned", "PX", "PY", "PZ", "PrismaticUnaligned",
          "RUBX", "RUBY", "RUBZ", "RevoluteUnboundedUnaligned")


def _unit(rng):
    a = rng.normal(size=3)
    return a / np.linalg.norm(a)


def _rotation(rng):
    w, x, y, z = rng.normal(size=4)
    return pin.Quaternion(w, x, y, z).normalized().matrix()


def _placement(rng, scale=0.5):
    return pin.SE3(_rotation(rng), rng.uniform(-scale, scale, 3))


def _continuous_unaligned(axis):
    """A RevoluteUnboundedUnaligned joint about ``axis`` (its bindings take no axis: through
    Pinocchio's URDF parser, which makes one for a continuous joint off the frame axes)."""
    urdf = ('<robot name="r"><link name="a"/><link name="b"/><joint name="j" type="continuous">'
            '<parent link="a"/><child link="b"/><axis xyz="{:.17g} {:.17g} {:.17g}"/></joint></robot>').format(*axis)
    jm = pin.buildModelFromXML(urdf).joints[1]
    assert jm.shortname() == "JointModelRevoluteUnboundedUnaligned"
    return jm


def _joint_model(name, rng):
    if name == "RevoluteUnaligned":
        return pin.JointModelRevoluteUnaligned(_unit(rng))
    if name == "PrismaticUnaligned":
        return pin.JointModelPrismaticUnaligned(_unit(rng))
    if name == "RevoluteUnboundedUnaligned":
        return _continuous_unaligned(_unit(rng))
    return getattr(pin, f"JointModel{name}")()


def _inertia(rng):
    """A physically valid spatial inertia: I = m (tr S 1 - S) about the centre of mass, S the
    (positive) second moments of a mass distribution, so I satisfies the triangle inequalities."""
    m = rng.uniform(0.1, 5.0)
    R = _rotation(rng)
    S = R @ np.diag(rng.uniform(1e-3, 0.1, 3)) @ R.T
    return pin.Inertia(m, rng.uniform(-0.3, 0.3, 3), m * (np.trace(S) * np.eye(3) - S))


def random_tree(seed: int, n: int):
    """(model, tool frame id): a random tree of n joints of distinct random kinds, at random
    placements, with one or two random bodies each, random gravity and the tool frame at a
    random placement on a random body. Each joint is the child of the world or of a random
    joint on the path to the last one added: the depth-first order Pinocchio's algorithms
    assume (its CRBA needs every subtree's velocities contiguous; the URDF parser adds joints
    so), with branches wherever the parent is not the last joint."""
    rng = np.random.default_rng(seed)
    model = pin.Model()
    model.gravity = pin.Motion(rng.normal(scale=5.0, size=3), np.zeros(3))
    path = [0]  # the world and the joints from it to the last one added
    for j, name in enumerate(rng.permutation(JOINTS)[:n], start=1):
        depth = int(rng.integers(len(path)))
        parent = path[depth]
        del path[depth + 1:]
        path.append(j)
        jid = model.addJoint(parent, _joint_model(name, rng), _placement(rng), f"j{j}_{name}")
        assert jid == j
        for _ in range(1 + int(rng.integers(2))):
            model.appendBodyToJoint(jid, _inertia(rng), _placement(rng, 0.3))
    body = int(rng.integers(1, n + 1))
    fid = model.addFrame(pin.Frame("tool", body, _placement(rng), pin.FrameType.OP_FRAME))
    return model, fid


TREES = [(seed, n) for n in range(1, 8) for seed in range(5)]


def _random_state(model, rng):
    """q (nq,) = neutral ⊕ dv, v and a (nv,) normal."""
    q = pin.integrate(model, pin.neutral(model), rng.uniform(-3.0, 3.0, model.nv))
    return q, rng.normal(size=model.nv), rng.normal(size=model.nv)


def _check_against_pinocchio(model, frame_id, rng):
    chain = chain_arrays(model, frame_id)
    d = model.createData()
    cd = chain_data(model.nv)  # reused across states: nothing may leak from one call to the next
    for _ in range(STATES):
        q, v, a = _random_state(model, rng)
        M = pin.crba(model, d, q)
        M = np.triu(M) + np.triu(M, 1).T
        tau = pin.rnea(model, d, q, v, a)
        nle = pin.nonLinearEffects(model, d, q, v)
        pin.forwardKinematics(model, d, q, v, np.zeros(model.nv))
        pin.updateFramePlacements(model, d)
        pos = d.oMf[frame_id].translation
        Jt = pin.computeFrameJacobian(model, d, q, frame_id, pin.LOCAL_WORLD_ALIGNED).reshape(6, model.nv)[:3]
        vel = pin.getFrameVelocity(model, d, frame_id, pin.LOCAL_WORLD_ALIGNED).linear
        Jdv = pin.getFrameClassicalAcceleration(model, d, frame_id, pin.LOCAL_WORLD_ALIGNED).linear

        np.testing.assert_allclose(mass_matrix(q, chain), M, rtol=0, atol=KINEMATICS_TOL)
        np.testing.assert_allclose(rnea(q, v, a, chain), tau, rtol=0, atol=DYNAMICS_TOL)
        M2, h = mass_and_bias(q, v, chain)
        np.testing.assert_allclose(M2, M, rtol=0, atol=KINEMATICS_TOL)
        np.testing.assert_allclose(h, nle, rtol=0, atol=DYNAMICS_TOL)
        p_, J_, v_, acc_ = point_kinematics(q, v, chain)
        np.testing.assert_allclose(p_, pos, rtol=0, atol=KINEMATICS_TOL)
        np.testing.assert_allclose(J_, Jt, rtol=0, atol=KINEMATICS_TOL)
        np.testing.assert_allclose(v_, vel, rtol=0, atol=KINEMATICS_TOL)
        np.testing.assert_allclose(acc_, Jdv, rtol=0, atol=DYNAMICS_TOL)

        # the kernels on one work set, as the closed loop calls them
        dynamics(q, v, a, chain, cd, True, False)
        tool_point(v, chain, cd)
        np.testing.assert_allclose(cd.M, M, rtol=0, atol=KINEMATICS_TOL)
        np.testing.assert_allclose(cd.h, tau, rtol=0, atol=DYNAMICS_TOL)
        np.testing.assert_allclose(cd.Jt, Jt, rtol=0, atol=KINEMATICS_TOL)
        np.testing.assert_allclose(cd.pt, [pos, vel, Jdv], rtol=0, atol=DYNAMICS_TOL)

        # the time derivative of the tool point's Jacobian, against Pinocchio's
        pin.computeJointJacobiansTimeVariation(model, d, q, v)
        dJ = pin.getFrameJacobianTimeVariation(model, d, frame_id, pin.LOCAL_WORLD_ALIGNED).reshape(6, model.nv)[:3]
        Jd = np.full((3, model.nv), np.nan)
        tool_jacobian_dot(v, chain, cd, Jd)
        np.testing.assert_allclose(Jd, dJ, rtol=0, atol=DYNAMICS_TOL)
        np.testing.assert_allclose(point_jacobian_dot(q, v, chain), dJ, rtol=0, atol=DYNAMICS_TOL)
        np.testing.assert_allclose(Jd @ v, Jdv, rtol=0, atol=DYNAMICS_TOL)

        # the inverse dynamics by body: Pinocchio's joint-torque regressor times each body's parameters
        body_torques(q, v, a, chain, cd)
        Yb = regressor.body_torques(model, d, q, v, a)
        np.testing.assert_allclose(cd.Yb, Yb, rtol=0, atol=DYNAMICS_TOL)
        np.testing.assert_allclose(Yb.sum(axis=1), tau, rtol=0, atol=DYNAMICS_TOL)
        np.testing.assert_allclose(cd.h, tau, rtol=0, atol=DYNAMICS_TOL)

        # the Lagrangian's gradient C^T v - g from the same pass, against Pinocchio's C and g
        b = np.full(model.nv, np.nan)
        lagrangian_gradient(chain, cd, b)
        b_ref = pin.computeCoriolisMatrix(model, d, q, v).T @ v - pin.computeGeneralizedGravity(model, d, q)
        np.testing.assert_allclose(b, b_ref, rtol=0, atol=DYNAMICS_TOL)


@pytest.mark.parametrize("seed,n", TREES, ids=[f"tree{n}-seed{s}" for s, n in TREES])
def test_random_trees_match_pinocchio(seed, n):
    model, fid = random_tree(seed, n)
    assert unsupported_joint(model, continuous=True) == ""
    _check_against_pinocchio(model, fid, np.random.default_rng(100 + seed))


def test_random_trees_cover_every_joint_and_branch():
    """The trees above hold every joint kind, and many branch: at the world (several roots)
    or at a joint (a body carrying two subtrees)."""
    kinds, at_world, at_joint = set(), 0, 0
    for seed, n in TREES:
        model, _ = random_tree(seed, n)
        kinds |= {model.joints[j].shortname() for j in range(1, model.njoints)}
        children = np.bincount([model.parents[j] for j in range(1, model.njoints)], minlength=model.njoints)
        at_world += int(children[0] > 1)
        at_joint += int(children[1:].max() > 1)
    assert kinds == {f"JointModel{name}" for name in JOINTS}
    assert at_world >= len(TREES) // 2 and at_joint >= 5


def _kit_chains():
    rng = np.random.default_rng(3)
    return [ftpf.assemble(random_chain(rng, n)) for n in (1, 3, 5, 7)]


def _example(name):
    try:
        robot = ftpf.Robot.from_example(name)
    except Exception as exc:  # noqa: BLE001 - whatever example-robot-data raises for a missing robot
        pytest.skip(f"example-robot-data has no '{name}' here ({type(exc).__name__}: {exc})")
    return robot


@pytest.mark.parametrize("robot", _kit_chains(), ids=lambda r: f"{r.name}-{r.nv}")
def test_chain_dynamics_match_pinocchio(robot):
    _check_against_pinocchio(robot.model, robot.tool_frame_id, np.random.default_rng(0))


@pytest.mark.parametrize("name,tool", [("ur5", None), ("panda-reduced", None), ("panda", None),
                                       ("panda", "panda_leftfinger"), ("kinova", None),
                                       ("double_pendulum_continuous", None)])
def test_example_robots_match_pinocchio(name, tool):
    """The arms of the tests, the full panda (two prismatic fingers; with the tool on a finger,
    on its path) and the arms with continuous joints (kinova: nq = 9, nv = 6)."""
    if name == "panda-reduced":
        robot = _example("panda").reduced(["panda_finger_joint1", "panda_finger_joint2"])
    else:
        robot = _example(name)
    model = robot.model
    fid = robot.tool_frame_id if tool is None else model.getFrameId(tool)
    assert fid < len(model.frames)
    _check_against_pinocchio(model, fid, np.random.default_rng(1))


# ---------------------------------------------------------------------------- configuration space
def _config_models():
    out = [random_tree(seed, n)[0] for seed, n in TREES if n >= 3]
    for name in ("kinova", "double_pendulum_continuous", "panda"):
        try:
            out.append(ftpf.Robot.from_example(name).model)
        except Exception:  # noqa: BLE001 - skipped by the robot tests above
            pass
    return out


@pytest.mark.parametrize("model", _config_models(), ids=lambda m: f"{m.name or 'tree'}-nq{m.nq}-nv{m.nv}")
def test_integrate_difference_neutral_match_pinocchio(model):
    chain = chain_arrays(model, 0)
    rng = np.random.default_rng(model.nq * 31 + model.nv)
    out = np.full(model.nq, np.nan)
    neutral(chain, out)
    np.testing.assert_allclose(out, pin.neutral(model), rtol=0, atol=CONFIG_TOL)
    dv_out = np.full(model.nv, np.nan)
    for _ in range(20):
        q0, _, _ = _random_state(model, rng)
        q1, _, _ = _random_state(model, rng)
        for dv in (rng.uniform(-8.0, 8.0, model.nv), rng.normal(scale=1e-3, size=model.nv)):
            integrate(chain, q0, dv, out)
            np.testing.assert_allclose(out, pin.integrate(model, q0, dv), rtol=0, atol=CONFIG_TOL)
            inplace = q0.copy()
            integrate(chain, inplace, dv, inplace)  # out may be q
            np.testing.assert_array_equal(inplace, out)
        for qa, qb in ((q0, q1), (q0, q0), (q0, pin.integrate(model, q0, rng.normal(scale=1e-4, size=model.nv))),
                       (q0, pin.integrate(model, q0, np.full(model.nv, np.pi - 1e-9))),
                       (q0, pin.integrate(model, q0, np.full(model.nv, np.pi)))):
            difference(chain, qa, qb, dv_out)
            np.testing.assert_allclose(dv_out, pin.difference(model, qa, qb), rtol=0, atol=CONFIG_TOL)
        dv = rng.uniform(-3.0, 3.0, model.nv)  # |dv| < pi: difference inverts integrate
        integrate(chain, q0, dv, out)
        difference(chain, q0, out, dv_out)
        np.testing.assert_allclose(dv_out, dv, rtol=0, atol=1e-12)


def test_continuous_difference_branches():
    """Each branch of Pinocchio's SO(2) log (asin near 0, acos, the ±π limits) on one joint."""
    model = pin.Model()
    model.addJoint(0, pin.JointModelRUBZ(), pin.SE3.Identity(), "c")
    chain = chain_arrays(model, 0)
    out = np.zeros(1)
    for angle in (0.0, 1e-8, -0.05, 0.3, -2.0, np.pi - 1e-7, np.pi, -np.pi + 1e-12):
        for q0 in (np.array([1.0, 0.0]), np.array([np.cos(0.7), np.sin(0.7)]), np.array([1.0 + 1e-9, -2e-9])):
            q1 = pin.integrate(model, q0, np.array([angle]))
            difference(chain, q0, q1, out)
            np.testing.assert_allclose(out, pin.difference(model, q0, q1), rtol=0, atol=CONFIG_TOL)
    for q0, q1 in (([1.0, 0.0], [-1.0, 0.0]), ([0.0, 1.0], [0.0, -1.0]), ([1.0, 1e-17], [-1.0, 0.0])):
        difference(chain, np.array(q0), np.array(q1), out)
        np.testing.assert_allclose(out, pin.difference(model, np.array(q0), np.array(q1)), rtol=0, atol=CONFIG_TOL)


# ---------------------------------------------------------------------------- records and refusals
def test_records_keep_the_former_positions():
    """Code that still reads the chain by position (loop.py) sees the same fields."""
    assert ChainModel._fields[:11] == ("parent", "Xp_R", "Xp_p", "axis", "mass", "com", "inertia", "gravity",
                                       "tool_joint", "tool_R", "tool_p")
    assert ChainData._fields[:21] == ("R", "p", "z", "c", "Iw", "Jv", "Iz", "w", "vo", "al", "ao", "Fn", "Ff",
                                      "pz", "M", "h", "Jt", "pt", "s3", "s33", "path")
    robot = _example("kinova")
    chain = chain_arrays(robot.model, robot.tool_frame_id)
    assert isinstance(chain, ChainModel) and chain.nq == 9 and chain[8] == chain.tool_joint
    assert list(chain.kind) == [CONTINUOUS, REVOLUTE, REVOLUTE, CONTINUOUS, REVOLUTE, CONTINUOUS]
    assert list(chain.idx_q) == [robot.model.joints[j].idx_q for j in range(1, robot.model.njoints)]
    cd = chain_data(6)
    assert isinstance(cd, ChainData)
    q, v, a = _random_state(robot.model, np.random.default_rng(0))
    dynamics(q, v, a, chain, cd, True, False)
    assert cd[14] is cd.M and cd[15] is cd.h and cd[16] is cd.Jt


def _model_with(joint, name="odd"):
    model = pin.Model()
    jid = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "first")
    model.appendBodyToJoint(jid, pin.Inertia.FromSphere(1.0, 0.1), pin.SE3.Identity())
    jid = model.addJoint(jid, joint, pin.SE3.Identity(), name)
    model.appendBodyToJoint(jid, pin.Inertia.FromSphere(1.0, 0.1), pin.SE3.Identity())
    return model


@pytest.mark.parametrize("joint", [pin.JointModelSpherical(), pin.JointModelFreeFlyer(), pin.JointModelPlanar(),
                                   pin.JointModelTranslation(), pin.JointModelHZ(0.1), pin.JointModelUniversal(
                                       np.array([1.0, 0, 0]), np.array([0, 1.0, 0]))],
                         ids=lambda j: j.shortname())
def test_multi_dof_joints_are_refused(joint):
    model = _model_with(joint)
    for continuous in (False, True):
        reason = unsupported_joint(model, continuous=continuous)
        assert "'odd'" in reason and joint.shortname() in reason
    with pytest.raises(ValueError, match=joint.shortname()):
        chain_arrays(model, 0)


def test_continuous_joints_are_refused_by_default_only():
    """The default guards the compiled loop (nq == nv); the kernels take them on request."""
    model = _model_with(pin.JointModelRUBY())
    assert "'odd'" in unsupported_joint(model) and "JointModelRUBY" in unsupported_joint(model)
    assert unsupported_joint(model, continuous=True) == ""
    assert unsupported_joint(_model_with(pin.JointModelPrismaticUnaligned(np.array([0.6, 0.0, 0.8])))) == ""
    assert list(chain_arrays(model, 0).kind) == [REVOLUTE, CONTINUOUS]
    assert chain_arrays(_model_with(pin.JointModelPX()), 0).kind[1] == PRISMATIC
