"""The plant's contact models and joint stops (ftpf.plant.contact): a unilateral contact separates
at the instant its multiplier turns tensile and lands by Newton's restitution law with the
energy that law leaves; a compliant contact rests at the penetration f / k; a joint stop
holds its joint within one step of motion, releases it and bounces by the same law; both
backends run each model alike; the bilateral default is the paper's plant (its pins are
test_reproduction's)."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pinocchio as pin
import pytest

import ftpf
from ftpf.errors import ConstraintError, ScenarioError
from ftpf.model.dynamics import kinetic_energy, mass_matrix
from ftpf.plant.contact import BOUNCE_VELOCITY, compliant_force, contact_law
from ftpf.run.build import build
from ftpf.scenario import with_overrides

from ..compiled.test_compiled import _assert_same, _both

ROBOTS = ["paper-b", "planar-3-wall"]  # a joint-space Phi on 2 joints, a plane on 3


def _plant(name, dt=1e-4, **contact):
    """The scenario's robot and environment in a Simulator with the contact model ``contact``."""
    built = build(ftpf.load_scenario(name))
    params = dataclasses.replace(built.sim_params, dt=dt, **contact)
    return built, ftpf.Simulator(built.robot, constraint=built.constraint, params=params)


def _terms(sim, q):
    """(J (nv,), G (nv,)) at q: the environment's gradient and the gravity torque."""
    data = sim.model.createData()
    J = sim.constraint.calc(sim.robot.create_data(), q, np.zeros(sim.nv)).J[0].copy()
    return J, pin.computeGeneralizedGravity(sim.model, data, q).copy()


def test_the_compliant_laws():
    linear = contact_law("compliant", "linear", stiffness=1e4, damping=50.0)
    hc = contact_law("compliant", "hunt_crossley", stiffness=1e4, dissipation=2.0)
    assert compliant_force(linear, 1e-3, 0.1) == pytest.approx(1e4 * 1e-3 + 50.0 * 0.1)
    assert compliant_force(hc, 1e-3, 0.1) == pytest.approx(1e4 * 1e-3 * (1 + 2.0 * 0.1))
    assert compliant_force(linear, -1e-3, -5.0) == 0.0  # no penetration, no force
    assert compliant_force(linear, 1e-3, -1.0) == 0.0   # leaving fast: the spring-damper would pull
    assert compliant_force(hc, 1e-6, 0.3) == pytest.approx(1e4 * 1e-6 * 1.6)  # starts at 0 on impact


@pytest.mark.parametrize("name", ROBOTS)
def test_a_pressed_tool_separates_at_the_tensile_instant(name):
    """Held at rest by u = G + J^T f(t) with f falling through 0 at t* = 0.1 s: while in
    contact the arm stays at rest and the surface measures f_c = f; the contact separates at
    the first plant step that starts with f < 0, and the tool then leaves the surface."""
    built, sim = _plant(name, contact="unilateral")
    q0 = built.q0
    sim.reset(q0, np.zeros(sim.nv))
    J, G = _terms(sim, q0)
    f0, rate, h = 5.0, 50.0, sim.params.dt
    separated_at = None
    for _ in range(1500):
        t = sim.t
        f = f0 - rate * t
        rec = sim.step(G + J * f)
        if sim.contact_events and separated_at is None:
            separated_at = sim.contact_events[0][0]
        if separated_at is None:
            assert rec.f_c[0] == pytest.approx(f, abs=1e-9)
            assert np.max(np.abs(rec.q - q0)) < 1e-9
    assert [e[1] for e in sim.contact_events] == ["separation"]
    t_star = f0 / rate
    assert t_star < separated_at <= t_star + h + 1e-12
    assert rec.f_c[0] == 0.0 and rec.phi[0] < -1e-6  # in flight, away from the surface


@pytest.mark.parametrize("name", ROBOTS)
@pytest.mark.parametrize("e", [0.0, 0.5, 1.0])
def test_a_tool_lands_with_the_chosen_restitution(name, e):
    """Pulled off the surface, then pushed back: at the impact J v+ = -e J v- (v-: the free
    flight's velocity over the same step), the kinetic energy drops by exactly
    (1 - e^2) (J v-)^2 / (2 J M^-1 J^T), the logged impulse is (1 + e) J v- / J M^-1 J^T, and a
    plastic impact ends in contact."""
    built, sim = _plant(name, contact="unilateral", restitution=e)
    free = ftpf.Simulator(built.robot, params=dataclasses.replace(sim.params, contact="bilateral"))
    q0 = built.q0
    sim.reset(q0, np.zeros(sim.nv))
    J0, G = _terms(sim, q0)
    data = sim.model.createData()
    impact = None
    for i in range(4000):
        u = G + J0 * (-5.0 if i < 300 else 5.0)
        if sim.contact_events and sim.contact_events[-1][1] == "separation":  # in flight: the free twin
            free.reset(sim.q, sim.v, t=sim.t)
            free.step(u)
        n_events = len(sim.contact_events)
        sim.step(u)
        if len(sim.contact_events) > n_events and sim.contact_events[-1][1] == "impact":
            impact = sim.contact_events[-1]
            break
    assert impact is not None, "the tool never came back"
    np.testing.assert_array_equal(sim.q, free.q)  # the impact changes the velocity only
    v_minus, v_plus = free.v, sim.v
    J, _ = _terms(sim, sim.q)
    M = mass_matrix(sim.model, data, sim.q)
    JMJ = float(J @ np.linalg.solve(M, J))
    approach = float(J @ v_minus)
    assert approach > BOUNCE_VELOCITY  # the law's restitution applies (m/s, 0.08-0.2 here)
    assert float(J @ v_plus) == pytest.approx(-e * approach, abs=1e-12)
    lost = kinetic_energy(sim.model, data, sim.q, v_minus) - kinetic_energy(sim.model, data, sim.q, v_plus)
    assert lost == pytest.approx((1 - e * e) * approach**2 / (2 * JMJ), rel=1e-9, abs=1e-15)
    assert impact[2] == pytest.approx((1 + e) * approach / JMJ, rel=1e-9)
    rec = sim.step(G + J0 * 5.0)
    if e == 0.0:
        assert rec.f_c[0] > 0.0  # landed: in contact, pressed
    else:
        assert rec.f_c[0] == 0.0 and float(J @ sim.v) < 0.0  # bounced: flying off


@pytest.mark.parametrize("name", ROBOTS)
@pytest.mark.parametrize("law,k", [("linear", 1e4), ("hunt_crossley", 1e5)])
def test_a_compliant_surface_rests_at_the_penetration_f_over_k(name, law, k):
    """Pressed with u = G + J^T f - K_d v until at rest: f_c = f and Phi = f / k (at rest the
    damping does not act, and J^T (f - f_c) = 0 with J of full row rank)."""
    built, sim = _plant(name, dt=5e-4, contact="compliant", compliance=law, stiffness=k, damping=40.0,
                        dissipation=1.0)
    sim.reset(built.q0, np.zeros(sim.nv))
    f = 8.0
    for _ in range(8000):  # 4 s
        J, G = _terms(sim, sim.q)
        rec = sim.step(G + J * f - 2.0 * sim.v)
    assert np.max(np.abs(sim.v)) < 1e-6
    assert rec.f_c[0] == pytest.approx(f, rel=1e-6)
    assert rec.phi[0] == pytest.approx(f / k, rel=1e-6)
    assert sim.contact_events == []  # pressed from the start: never separated


CONTACTS = [
    {"environment.contact": "unilateral"},
    {"environment.contact": "unilateral", "environment.restitution": 0.5},
    {"environment.contact": "compliant", "environment.stiffness": 1e4, "environment.damping": 30.0},
    {"environment.contact": "compliant", "environment.compliance": "hunt_crossley", "environment.stiffness": 1e5},
]


@pytest.mark.parametrize("name", ROBOTS)
@pytest.mark.parametrize("over", CONTACTS, ids=["plastic", "restitution", "linear", "hunt-crossley"])
def test_both_backends_run_each_contact_model_alike(name, over):
    scenario = ftpf.load_scenario(name, {"simulation.duration": 0.4, **over})
    python, compiled = _both(scenario)
    _assert_same(python, compiled)
    a, b = python.contact, compiled.contact
    assert a["model"] == b["model"] == over["environment.contact"]
    assert (a["separations"], a["impacts"]) == (b["separations"], b["impacts"])
    assert [e[:2] for e in a["events"]] == [e[:2] for e in b["events"]]
    np.testing.assert_allclose([e[2] for e in a["events"]], [e[2] for e in b["events"]], rtol=1e-8, atol=1e-12)
    assert a["impulse"] == pytest.approx(b["impulse"], rel=1e-8, abs=1e-12)
    assert np.all(compiled.f_c >= 0.0)  # the surface never pulls
    rigid = ftpf.simulate(with_overrides(scenario, {"environment.contact": "bilateral"}))
    assert not np.allclose(rigid.f_c, compiled.f_c, rtol=0, atol=1e-6)  # the model acts
    assert rigid.contact == {} and "contact:" not in rigid.message


def test_the_contact_summary_is_said_and_saved(tmp_path):
    result = ftpf.simulate(ftpf.load_scenario("paper-b", {"simulation.duration": 0.3,
                                                          "environment.contact": "unilateral"}))
    c = result.contact
    assert c["separations"] >= 1 and c["impacts"] >= 1  # the ADP start pulls on the wall, then lands
    assert f"unilateral contact: {c['separations']} separation" in result.message
    assert c["impulse"] == pytest.approx(sum(e[2] for e in c["events"]))
    again = ftpf.Result.load(result.save(tmp_path / "run.npz"))
    assert again.contact == c


def test_bad_contact_settings_name_their_key():
    with pytest.raises(ScenarioError, match=r"environment.restitution = 1.5 is out of range: it must be >= 0, <= 1"):
        ftpf.load_scenario("paper-b", {"environment.restitution": 1.5})
    with pytest.raises(ScenarioError, match=r"environment.contact = 'elastic' is not one of"):
        ftpf.load_scenario("paper-b", {"environment.contact": "elastic"})
    with pytest.raises(ScenarioError, match=r"environment.stiffness = 0.0 is out of range: it must be > 0"):
        ftpf.load_scenario("paper-b", {"environment.stiffness": 0.0})
    robot = ftpf.load_assembly("paper_a")
    with pytest.raises(ConstraintError, match="unilateral contact model needs a scalar environment"):
        ftpf.Simulator(robot, params=ftpf.SimulatorParams(contact="unilateral"))


# --------------------------------------------------------------------------- joint stops
def _limited(robot, joint, lower, upper):
    """``robot`` with joint ``joint``'s position limits set to [lower, upper] (in place)."""
    iq = robot.model.joints[robot.model.getJointId(robot.joint_of_dof(joint))].idx_q
    lo, hi = robot.model.lowerPositionLimit.copy(), robot.model.upperPositionLimit.copy()
    lo[iq], hi[iq] = lower, upper
    robot.model.lowerPositionLimit, robot.model.upperPositionLimit = lo, hi
    return robot


def _free_arm(assembly, **params):
    robot = _limited(ftpf.load_assembly(assembly), 0, -0.4, 0.3)
    p = ftpf.SimulatorParams(dt=1e-4, joint_stops=True, gravity=(0.0, 0.0, 0.0), **params)
    return robot, ftpf.Simulator(robot, params=p)


@pytest.mark.parametrize("assembly", ["paper_a", "planar_3"])
def test_a_joint_stop_holds_its_joint_and_releases_it(assembly):
    """Driven into its upper stop (0.3 rad) by a constant torque: one plastic impact, the joint
    never beyond the stop by more than one plant step of its motion (h max |v|), then held on
    it (Baumgarte: 1e-6 rad within 0.5 s); the torque reversed, the stop releases the joint in
    the first step and the joint leaves it."""
    robot, sim = _free_arm(assembly)
    sim.reset(np.zeros(robot.nq), np.zeros(robot.nv))
    u = np.zeros(robot.nv)
    u[0] = 2.0
    q, v = [], []
    for _ in range(10000):  # 1 s
        sim.step(u)
        q.append(sim.q[0])
        v.append(sim.v[0])
    stops = [e for e in sim.contact_events if e[1] == "stop"]
    assert len(stops) == 1 and stops[0][3] == 0 and stops[0][2] > 0.0
    overshoot = max(q) - 0.3
    assert 0.0 <= overshoot <= sim.params.dt * max(np.abs(v)) + 1e-12, overshoot
    assert abs(sim.q[0] - 0.3) < 1e-6 and abs(sim.v[0]) < 1e-6  # resting on the stop
    u[0] = -2.0
    sim.step(u)
    assert sim.contact_events[-1][1:] == ("release", 0.0, 0)
    for _ in range(2000):
        sim.step(u)
    assert sim.q[0] < 0.3 - 1e-3 and sim.q[0] >= -0.4 - 1e-12


@pytest.mark.parametrize("assembly", ["paper_a", "planar_3"])
@pytest.mark.parametrize("e", [0.0, 0.5])
def test_a_joint_bounces_off_its_stop_by_the_restitution_law(assembly, e):
    """At the stop impact v_j+ = -e v_j- (v-: the free arm's velocity over the same step) and
    the kinetic energy drops by (1 - e^2) v_j-^2 / (2 (M^-1)_jj)."""
    robot, sim = _free_arm(assembly, stop_restitution=e)
    free = ftpf.Simulator(robot, params=dataclasses.replace(sim.params, joint_stops=False))
    sim.reset(np.zeros(robot.nq), np.zeros(robot.nv))
    u = np.zeros(robot.nv)
    u[0] = 2.0
    data = sim.model.createData()
    for _ in range(10000):
        free.reset(sim.q, sim.v, t=sim.t)
        free.step(u)
        sim.step(u)
        if any(ev[1] == "stop" for ev in sim.contact_events):
            break
    np.testing.assert_array_equal(sim.q, free.q)
    v_minus, v_plus = free.v, sim.v
    assert v_minus[0] > BOUNCE_VELOCITY
    assert v_plus[0] == pytest.approx(-e * v_minus[0], abs=1e-12)
    Minv = np.linalg.inv(mass_matrix(sim.model, data, sim.q))
    lost = kinetic_energy(sim.model, data, sim.q, v_minus) - kinetic_energy(sim.model, data, sim.q, v_plus)
    assert lost == pytest.approx((1 - e * e) * v_minus[0] ** 2 / (2 * Minv[0, 0]), rel=1e-9)


def _tight_scenario(tmp_path, name, joint, upper, **over):
    """The shipped scenario on its robot's URDF with joint ``joint``'s upper limit at ``upper``
    (inside the run's motion), joint stops on."""
    robot = build(ftpf.load_scenario(name)).robot
    text = robot.to_urdf()
    start = text.index(f'<joint name="{robot.joint_of_dof(joint)}"')
    end = text.index("</joint>", start)
    path = tmp_path / f"{name}.urdf"
    path.write_text(text[:start] + re.sub(r'upper="[^"]*"', f'upper="{upper}"', text[start:end]) + text[end:])
    # 0.45 s: the stop holds paper B's joint 0 from 0.12 s, fully constraining the arm with the
    # wall, and the ADP law fighting it amplifies the backends' roundoff (measured: their
    # torques 1e-12 apart at 0.36 s, 1e-6 at 0.5 s, with the same events)
    return ftpf.load_scenario(name, {"robot.urdf": str(path), "simulation.duration": 0.45,
                                     "simulation.joint_stops": True, **over})


@pytest.mark.parametrize("name,joint,upper", [("paper-b", 0, 1.15), ("planar-3-wall", 0, 0.33)])
@pytest.mark.parametrize("e", [0.0, 0.5])
def test_both_backends_run_joint_stops_alike(tmp_path, name, joint, upper, e):
    scenario = _tight_scenario(tmp_path, name, joint, upper, **{"simulation.stop_restitution": e})
    python, compiled = _both(scenario)
    _assert_same(python, compiled)
    a, b = python.contact, compiled.contact
    assert a["stop_impacts"] == b["stop_impacts"] >= 1
    assert [ev[:2] + ev[3:] for ev in a["events"]] == [ev[:2] + ev[3:] for ev in b["events"]]
    np.testing.assert_allclose([ev[2] for ev in a["events"]], [ev[2] for ev in b["events"]], rtol=1e-8, atol=1e-12)
    h = 1.0 / scenario.simulation.control_rate / compiled.timing["substeps"]
    overshoot = compiled.q[:, joint].max() - upper
    assert overshoot <= h * np.abs(compiled.v[:, joint]).max() + 1e-12, overshoot  # one plant step of motion at most
    assert "joint stops:" in compiled.message


def test_joint_stops_are_off_by_default_and_checked(tmp_path):
    assert ftpf.Scenario().simulation.joint_stops is False
    with pytest.raises(ScenarioError, match=r"simulation.stop_restitution = -0.5 is out of range"):
        ftpf.load_scenario("paper-b", {"simulation.stop_restitution": -0.5})
    robot = _limited(ftpf.load_assembly("paper_a"), 0, -0.4, 0.3)
    sim = ftpf.Simulator(robot, params=ftpf.SimulatorParams(joint_stops=True))
    with pytest.raises(ftpf.errors.SimulationError, match="joint 0 starts at q = 0.5, outside its stops"):
        sim.reset(np.array([0.5, 0.0]), np.zeros(2))


@pytest.mark.parametrize("name", ROBOTS)
def test_the_plant_steps_are_chosen_from_the_surface(name):
    """simulation.substeps = 0 takes the fewest plant steps with omega h <= STABLE_STEP /
    STEP_MARGIN, omega = sqrt(k / m) from the arm's effective mass at the contact m = 1 /
    (J M^-1 J^T) (computed here from Pinocchio's M and the environment's J), and the run records
    the number; a rigid contact takes one; a number set by hand past RK4's limit is refused,
    naming the number needed. The saved scenario keeps 0 (a re-run chooses the same)."""
    from ftpf.run.build import STABLE_STEP, STEP_MARGIN

    k, Tc = 1e7, 1e-3
    over = {"simulation.duration": 0.05, "simulation.substeps": 0, "environment.contact": "compliant",
            "environment.stiffness": k, "environment.damping": 0.0}
    built = build(ftpf.load_scenario(name, over))
    data = built.robot.create_data()
    J = built.constraint.calc(data, built.q0, np.zeros(built.robot.nv)).J[:1]
    omega = np.sqrt(k * float((J @ np.linalg.solve(mass_matrix(built.robot.model, data, built.q0), J.T))[0, 0]))
    h_max = STABLE_STEP["rk4"] / STEP_MARGIN / omega
    assert built.substeps > 1 and Tc / built.substeps <= h_max < Tc / (built.substeps - 1)
    assert built.sim_params.dt == pytest.approx(Tc / built.substeps)
    result = ftpf.simulate(ftpf.load_scenario(name, over))
    assert result.timing["substeps"] == built.substeps and result.scenario["simulation"]["substeps"] == 0
    assert result.success
    assert build(ftpf.load_scenario(name, {"simulation.substeps": 0})).substeps == 1  # bilateral
    with pytest.raises(ScenarioError, match=r"simulation.substeps = 1 gives a plant step of 0.001 s, .* past "
                                            r"rk4's stability limit 2.78.*Hint: simulation.substeps >= \d+"):
        build(ftpf.load_scenario(name, {**over, "environment.stiffness": 1e8, "simulation.substeps": 1}))
    with pytest.raises(ScenarioError, match=r"needs \d+ plant steps per control tick \(more than 1000\)"):
        build(ftpf.load_scenario(name, {**over, "environment.stiffness": 1e14}))


@pytest.mark.parametrize("name", ROBOTS)
def test_the_surface_damping_is_chosen_from_a_damping_ratio(name):
    """environment.damping and dissipation left at -1: d = 2 zeta sqrt(k m) with m = 1 / (J M^-1
    J^T) at the start (computed here), and Hunt-Crossley's c = d / f_d(0) (its damping k c delta
    at the rest penetration f / k); a number given is used as it is; another negative one is
    refused. The run says what it used; its saved scenario keeps -1."""
    k = 1e5
    over = {"simulation.duration": 0.05, "environment.contact": "compliant", "environment.stiffness": k}
    built = build(ftpf.load_scenario(name, over))
    data = built.robot.create_data()
    J = built.constraint.calc(data, built.q0, np.zeros(built.robot.nv)).J[:1]
    m = 1.0 / float((J @ np.linalg.solve(mass_matrix(built.robot.model, data, built.q0), J.T))[0, 0])
    f0 = abs(float(built.reference.evaluate(0.0).f_d[0]))
    assert built.sim_params.damping == pytest.approx(2.0 * np.sqrt(k * m), rel=1e-12)
    assert built.sim_params.dissipation == pytest.approx(2.0 * np.sqrt(k * m) / max(f0, 1.0), rel=1e-12)
    half = build(ftpf.load_scenario(name, {**over, "environment.damping_ratio": 0.5}))
    assert half.sim_params.damping == pytest.approx(0.5 * built.sim_params.damping, rel=1e-12)
    given = build(ftpf.load_scenario(name, {**over, "environment.damping": 30.0, "environment.dissipation": 2.0}))
    assert (given.sim_params.damping, given.sim_params.dissipation) == (30.0, 2.0)
    result = ftpf.simulate(ftpf.load_scenario(name, over))
    assert result.timing["damping"] == built.sim_params.damping and result.scenario["environment"]["damping"] == -1
    with pytest.raises(ScenarioError, match=r"environment.damping = -0.5 is negative.*Hint: a damping >= 0, or -1"):
        build(ftpf.load_scenario(name, {**over, "environment.damping": -0.5}))
    with pytest.raises(ScenarioError, match=r"environment.dissipation = -3.0 is out of range: it must be >= -1"):
        build(ftpf.load_scenario(name, {**over, "environment.dissipation": -3.0}))
