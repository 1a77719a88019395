"""The constrained plant: KKT solution, Baumgarte drift, energy, faults, errors."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import ftpf
from ftpf.errors import ConstraintError, DimensionError, SimulationError
from ftpf.model.dynamics import (
    coriolis_matrix,
    drift,
    gravity,
    input_matrix,
    kinetic_energy,
    mass_matrix,
    nonlinear_effects,
)
from ftpf.plant.constraints import Plane, Sphere, paper_constraint_a, paper_constraint_b
from ftpf.plant.faults import (
    FaultSet,
    LockFault,
    LossOfEffectivenessFault,
    StepFault,
    paper_fault_a,
)
from ftpf.plant.simulator import Simulator, SimulatorParams

from ..conftest import random_chain

#: KKT residuals hold to round-off of a small dense solve.
KKT_TOL = 1e-9


def _on_surface(robot, rng, kind):
    """A random configuration and a surface of ``kind`` through the tool frame there."""
    q = robot.random_configuration(rng)
    data = robot.create_data()
    pin.framesForwardKinematics(robot.model, data, q)
    p = data.oMf[robot.tool_frame_id].translation
    if kind == "plane":
        n = rng.standard_normal(3)
        n /= np.linalg.norm(n)
        return q, Plane(robot, normal=n, offset=float(n @ p))
    centre = p + rng.standard_normal(3)
    return q, Sphere(robot, center=centre, radius=float(np.linalg.norm(p - centre)))


@pytest.mark.parametrize("n", [1, 2, 4, 7])
@pytest.mark.parametrize("kind", ["plane", "sphere"])
def test_kkt_solution_satisfies_both_equations_and_matches_numpy(n, kind):
    rng = np.random.default_rng(n)
    robot = ftpf.assemble(random_chain(rng, n))
    q, constraint = _on_surface(robot, rng, kind)
    sim = Simulator(robot, constraint=constraint)
    v, u = rng.standard_normal(n), rng.standard_normal(n)
    sim.reset(q, np.zeros(n))
    sim.v = v  # an arbitrary velocity: the KKT system holds for any state
    ev = sim._evaluate(0.0, q, v, u)
    data = robot.create_data()
    M, h = mass_matrix(robot.model, data, q), nonlinear_effects(robot.model, data, q, v)
    val = constraint.calc(data, q, v)  # the KKT rows: the environment's alone (no lock, no stop)
    J = val.J
    p = sim.params
    gamma = val.Jdot_v + 2 * p.baumgarte_alpha * (J @ v) + p.baumgarte_beta**2 * val.phi
    scale = 1 + np.abs(M).max() * np.abs(ev.a).max() + np.abs(h).max() + np.abs(u).max()
    np.testing.assert_allclose(M @ ev.a + h, u + J.T @ ev.lam, atol=KKT_TOL * scale)
    np.testing.assert_allclose(J @ ev.a, -gamma, atol=KKT_TOL * (1 + np.abs(gamma).max()))
    k = J.shape[0]
    K = np.block([[M, -J.T], [J, np.zeros((k, k))]])
    sol = np.linalg.solve(K, np.concatenate([u - h, -gamma]))
    np.testing.assert_allclose(ev.a, sol[:n], rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(ev.lam, sol[n:], rtol=1e-8, atol=1e-9)


def test_dynamics_of_eq2(spatial_6):
    rng = np.random.default_rng(0)
    model, data = spatial_6.model, spatial_6.create_data()
    q, v = spatial_6.random_configuration(rng), rng.standard_normal(6)
    M, C, G = mass_matrix(model, data, q), coriolis_matrix(model, data, q, v), gravity(model, data, q)
    np.testing.assert_allclose(M, M.T)
    np.testing.assert_allclose(nonlinear_effects(model, data, q, v), C @ v + G, atol=1e-10)
    np.testing.assert_allclose(input_matrix(model, data, q) @ M, np.eye(6), atol=1e-8)
    np.testing.assert_allclose(drift(model, data, q, v), -np.linalg.solve(M, C @ v + G), atol=1e-8)
    with pytest.raises(DimensionError, match=r"q has shape \(5,\), expected \(6,\)"):
        mass_matrix(model, data, np.zeros(5))


def _wall_start(robot):
    """Paper B: q1 = 0 and q2 = pi/2 puts the tip on the wall x = 1."""
    return np.array([0.0, np.pi / 2])


def _wall_run(robot, integrator, dt, duration):
    sim = Simulator(robot, constraint=paper_constraint_b(robot),
                    params=SimulatorParams(dt=dt, integrator=integrator))
    sim.reset(_wall_start(robot), np.zeros(2))
    worst = 0.0
    for i in range(round(duration / dt)):
        t = i * dt
        rec = sim.step(np.array([2 * np.sin(t), np.cos(2 * t)]))
        worst = max(worst, abs(rec.phi[0]))
    return rec, worst


def test_baumgarte_keeps_phi_below_1e6_over_10s(paper_a):
    rec, worst = _wall_run(paper_a, "rk4", 1e-3, 10.0)
    assert rec.t == pytest.approx(10.0)
    assert worst < 1e-6
    assert abs(rec.q[0]) > 0.1  # it moved along the wall


def test_semi_implicit_euler_drift_is_first_order(paper_a):
    """Semi-implicit Euler keeps |Phi| bounded but only to O(dt) (2e-3 at 1 ms on this run,
    measured): the 1e-6 bound is RK4's; Euler's error must fall tenfold with dt."""
    _, coarse = _wall_run(paper_a, "euler", 1e-3, 3.0)
    _, fine = _wall_run(paper_a, "euler", 1e-4, 3.0)
    assert coarse < 1e-2
    assert 7 < coarse / fine < 13


def test_baumgarte_on_a_6_joint_sphere(spatial_6):
    rng = np.random.default_rng(5)
    q, sphere = _on_surface(spatial_6, rng, "sphere")
    sim = Simulator(spatial_6, constraint=sphere, params=SimulatorParams(dt=1e-3))
    sim.reset(q, np.zeros(6))
    worst = 0.0
    for i in range(3000):
        # torque in acceleration units (times M), damped, plus gravity: no joint whirls off
        acc = 0.5 * np.sin(np.arange(6) + i * 1e-3) - 2.0 * sim.v
        rec = sim.step(mass_matrix(spatial_6.model, sim.data, sim.q) @ acc
                       + gravity(spatial_6.model, sim.data, sim.q))
        worst = max(worst, abs(rec.phi[0]))
    assert worst < 1e-6


@pytest.mark.parametrize("constrained", [False, True])
def test_rk4_keeps_energy_without_torque_and_gravity(spatial_6, paper_a, constrained):
    if constrained:
        robot, constraint = paper_a, paper_constraint_b(paper_a)
        q0 = _wall_start(paper_a)
        J = constraint.evaluate(paper_a.create_data(), q0, np.zeros(2)).J
        v0 = (np.eye(2) - np.linalg.pinv(J) @ J) @ np.array([1.0, 0.3])  # along the wall
    else:
        robot, constraint = spatial_6, None
        q0, v0 = np.full(6, 0.3), np.linspace(-1, 1, 6)
    sim = Simulator(robot, constraint=constraint, params=SimulatorParams(dt=1e-3, gravity=(0, 0, 0)))
    sim.reset(q0, v0)
    e0 = kinetic_energy(sim.model, sim.data, q0, v0)
    zero = np.zeros(robot.nv)
    for _ in range(10_000):
        rec = sim.step(zero)
    e1 = kinetic_energy(sim.model, sim.data, rec.q, rec.v)
    assert abs(e1 - e0) / e0 < 1e-6


def test_faults_are_subtracted_from_the_commanded_torque(paper_a):
    faults = FaultSet((StepFault(0, value=5.0, onset=0.01), LossOfEffectivenessFault(1, kappa=0.25)), 2)
    sim = Simulator(paper_a, faults=faults, params=SimulatorParams(dt=1e-3))
    sim.reset(np.zeros(2), np.zeros(2))
    u = np.array([1.0, 2.0])
    rec = sim.step(u)
    np.testing.assert_allclose(rec.fault, [0.0, 0.5])
    np.testing.assert_allclose(rec.tau, [1.0, 1.5])
    for _ in range(20):
        rec = sim.step(u)
    np.testing.assert_allclose(rec.fault, [5.0, 0.5])
    np.testing.assert_allclose(rec.tau, u - rec.fault)
    data = paper_a.create_data()
    np.testing.assert_allclose(mass_matrix(paper_a.model, data, rec.q) @ rec.a
                               + nonlinear_effects(paper_a.model, data, rec.q, rec.v), rec.tau, atol=1e-10)


def test_paper_fault_a_in_the_plant(paper_a):
    faults = FaultSet(tuple(paper_fault_a(onset=0.05)), 2)
    sim = Simulator(paper_a, constraint=paper_constraint_a(paper_a), faults=faults)
    sim.reset(np.array([0.2, np.pi / 3]), np.zeros(2))
    for _ in range(100):
        rec = sim.step(np.zeros(2))
    t = rec.t
    np.testing.assert_allclose(rec.fault, [0.0, 3 * np.sin(0.2 * t) + np.cos(t)], atol=1e-12)


def test_lock_fault_holds_the_joint(spatial_6):
    faults = FaultSet((LockFault(2, onset=0.1, end=0.3),), 6)
    sim = Simulator(spatial_6, faults=faults, params=SimulatorParams(dt=1e-3))
    sim.reset(np.zeros(6), np.full(6, 0.5))
    u = gravity(spatial_6.model, sim.data, np.zeros(6)) + np.eye(6)[2]  # joint 2 pushed
    held = None
    for i in range(400):
        rec = sim.step(u)
        if 0.1 + 1e-9 < rec.t < 0.3 - 1e-9:
            held = rec.q[2] if held is None else held
            assert abs(rec.v[2]) < 1e-6 and abs(rec.q[2] - held) < 1e-6
    assert abs(rec.v[2]) > 1e-3  # released after end
    assert rec.lam.shape == (0,)  # locks are not contact forces


def test_rank_loss_raises_simulation_error_with_t_and_q(paper_a):
    """The wall x = 2 touches the fully stretched arm, where J_Phi = 0."""
    wall = paper_constraint_b(paper_a, wall=2.0)
    sim = Simulator(paper_a, constraint=wall)
    with pytest.raises(SimulationError, match=r"t = 0 s, q = \[0. 0.\].*lost rank"):
        sim.reset(np.zeros(2), np.zeros(2))


def test_bad_inputs_give_clear_errors(paper_a):
    sim = Simulator(paper_a, constraint=paper_constraint_b(paper_a))
    with pytest.raises(DimensionError, match=r"q has shape \(3,\), expected \(2,\)"):
        sim.reset(np.zeros(3), np.zeros(2))
    with pytest.raises(DimensionError, match="non-finite"):
        sim.reset(np.array([np.nan, 0.0]), np.zeros(2))
    with pytest.raises(ConstraintError, match="off the constraint"):
        sim.reset(np.zeros(2) + 0.3, np.zeros(2))
    sim.reset(_wall_start(paper_a), np.zeros(2))
    with pytest.raises(DimensionError, match=r"u has shape \(3,\), expected \(2,\)"):
        sim.step(np.zeros(3))
    with pytest.raises(DimensionError, match="non-finite"):
        sim.step(np.array([np.inf, 0.0]))
    with pytest.raises(SimulationError, match="unknown integrator 'rk5'"):
        SimulatorParams(integrator="rk5")
    with pytest.raises(SimulationError, match="dt = -0.001"):
        SimulatorParams(dt=-1e-3)


def test_nan_state_during_a_run_is_a_simulation_error(paper_a):
    sim = Simulator(paper_a)
    sim.reset(np.zeros(2), np.zeros(2))
    sim.v = np.array([np.nan, 0.0])  # corrupted from outside
    with pytest.raises(SimulationError, match="non-finite"):
        sim.step(np.zeros(2))


def test_hold_is_zero_order_hold_of_substeps(paper_a):
    a, b = Simulator(paper_a), Simulator(paper_a)
    for s in (a, b):
        s.reset(np.zeros(2), np.zeros(2))
    u = np.array([1.0, -0.5])
    ra = a.hold(u, 1e-3, 4)
    for _ in range(4):
        rb = b.step(u, 0.25e-3)
    np.testing.assert_array_equal(ra.q, rb.q)
    assert ra.t == pytest.approx(1e-3)


def test_a_lock_the_constraint_already_implies_adds_no_row(paper_a):
    """Phi_A fixes q2: locking joint 1 (0-based) would make the KKT system singular."""
    faults = FaultSet((LockFault(1, onset=0.05, end=0.15), LockFault(0, onset=0.1)), 2)
    sim = Simulator(paper_a, constraint=paper_constraint_a(paper_a), faults=faults)
    sim.reset(np.array([0.2, np.pi / 3]), np.array([0.5, 0.0]))
    u = np.array([1.0, -2.0])
    for _ in range(60):
        rec = sim.step(u)
    assert sim.redundant_locks == {1} and len(sim.notes) == 1 and "joint 1" in sim.notes[0]
    assert abs(rec.q[1] - np.pi / 3) < 1e-9 and rec.lam.shape == (1,)
    for _ in range(45):  # joint 0 locked from 0.1 s: a real row (q1 held, v1 = 0)
        rec = sim.step(u)
    assert sim.redundant_locks == {1} and abs(rec.v[0]) < 1e-9
    for _ in range(100):  # joint 1's lock ends at 0.15 s; joint 0 stays locked
        rec = sim.step(u)
    assert sim.redundant_locks == set() and abs(rec.v[0]) < 1e-9 and np.isfinite(rec.lam).all()


def test_redundant_lock_is_said_in_the_run_message():
    import ftpf

    s = ftpf.load_scenario("paper-a", overrides={"simulation.duration": 0.3,
                                                 "faults": [{"kind": "lock", "joint": 1, "onset": 0.1}]})
    r = ftpf.simulate(s)
    assert r.success and "lock of joint 1 at t = 0.1000 s adds no constraint row" in r.message
