"""The compiled closed loop (ftpf.compiled) against Pinocchio and against the Python loop."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("numba")

import ftpf
from ftpf._kernels.linalg import chol_solve, cholesky, eigh
from ftpf.compiled.backend import unsupported
from ftpf.errors import ScenarioError
from ftpf.run.build import build
from ftpf.scenario import with_overrides


@pytest.mark.parametrize("n", [1, 2, 3, 6, 7])
def test_small_linear_algebra(n):
    rng = np.random.default_rng(n)
    A = rng.normal(size=(n, n))
    S = A @ A.T + n * np.eye(n)
    b = rng.normal(size=n)
    assert np.allclose(cholesky(S), np.linalg.cholesky(S))
    assert np.allclose(chol_solve(cholesky(S), b), np.linalg.solve(S, b))
    w, V = eigh(S - 2 * n * np.eye(n))
    assert np.allclose(w, np.linalg.eigvalsh(S - 2 * n * np.eye(n)), atol=1e-10)
    assert np.allclose(V @ np.diag(w) @ V.T, S - 2 * n * np.eye(n), atol=1e-10)


def _both(scenario):
    python = ftpf.simulate(with_overrides(scenario, {"simulation.backend": "python"}))
    compiled = ftpf.simulate(with_overrides(scenario, {"simulation.backend": "compiled"}))
    assert compiled.timing["backend"] == "compiled" and python.timing["backend"] == "python"
    return python, compiled


def _assert_same(python, compiled, rtol=1e-9):
    assert compiled.success == python.success
    assert compiled.message == python.message
    assert len(compiled) == len(python)
    for name in ("t", "q", "v", "q_d", "v_d", "tau", "f_c", "f_d", "fault", "fault_hat", "W_K", "phi"):
        a, b = getattr(compiled, name), getattr(python, name)
        finite = np.abs(b[np.isfinite(b)])
        scale = max(1.0, float(finite.max())) if finite.size else 1.0
        assert np.allclose(a, b, rtol=0, atol=rtol * scale, equal_nan=True), name


FAULTS = [{"kind": "bias", "joint": 0, "value": 1.0, "onset": 0.1, "end": 0.3},
          {"kind": "ramp", "joint": 1, "rate": 4.0, "limit": 0.5, "onset": 0.05},
          {"kind": "sinusoid", "joint": 0, "amplitude": 0.5, "omega": 7.0, "phase": 0.3, "offset": 0.1, "onset": 0.2},
          {"kind": "intermittent", "joint": 1, "value": 0.7, "on_time": 0.05, "off_time": 0.03, "onset": 0.1},
          {"kind": "loss_of_effectiveness", "joint": 0, "kappa": 0.3, "onset": 0.25}]


@pytest.mark.parametrize("name,over", [
    ("paper-a", {}),
    ("paper-b", {"faults": FAULTS}),
    ("paper-b", {"noise.q": 1e-4, "noise.v": 1e-3, "noise.f_c": 0.05, "simulation.seed": 4}),
    ("paper-a", {"simulation.integrator": "euler", "simulation.substeps": 2}),
    ("paper-a", {"controller.switches": {"observer_model": "nn", "g_hat": "projected", "observer_gain": "paper"}}),
    ("paper-a", {"controller.switches": {"force_integral": "joint", "contact_sign": "literal", "fault_ff": True}}),
    ("paper-b", {"controller.mode": "paper"}),           # diverges: same tick, same message
    ("planar-3-wall", {}),
    ("spatial-6-circle", {"controller.model_mass_error": 0.1}),
    ("panda-table-line", {}),
    ("paper-a", {"controller.kind": "baseline"}),
    ("paper-b", {"controller.kind": "baseline", "faults": FAULTS}),
    ("planar-3-wall", {"controller.kind": "baseline"}),
    ("ur5-table-line", {"controller.kind": "baseline", "controller.model_mass_error": 0.1}),
])
def test_compiled_loop_is_the_python_loop(name, over):
    scenario = ftpf.load_scenario(name, overrides={"simulation.duration": 0.4, **over})
    if "faults" not in over and scenario.faults:
        scenario = with_overrides(scenario, {"faults": [{**scenario.faults[0], "onset": 0.2}]})
    python, compiled = _both(scenario)
    _assert_same(python, compiled)


def test_sphere_and_cylinder_environments():
    base = ftpf.load_scenario("spatial-6-circle", overrides={"simulation.duration": 0.3})
    b = build(base)
    import pinocchio as pin_

    d = b.robot.create_data()
    pin_.framesForwardKinematics(b.robot.model, d, np.array(base.reference.q0))
    tool = d.oMf[b.robot.tool_frame_id].translation
    for env in ({"kind": "sphere", "center": (tool - [0, 0, 0.5]).tolist(), "radius": 0.5},
                {"kind": "cylinder", "center": (tool - [0, 0, 0.4]).tolist(), "axis": [1.0, 0, 0], "radius": 0.4,
                 "form": "squared"}):
        s = with_overrides(base, {"environment": {"kind": env.pop("kind"), **env}, "reference.kind": "hold"})
        python, compiled = _both(s)
        _assert_same(python, compiled)


LOCKS = [{"kind": "lock", "joint": 1, "onset": 1.0, "end": 2.0}]


@pytest.mark.parametrize("name,over", [
    # the environment's row and a lock: a two-row stack, held and released
    ("planar-3-wall", {"faults": LOCKS}),
    ("planar-3-wall", {"controller.kind": "baseline", "faults": LOCKS}),
    # two locks, one released while the other holds: up to three rows
    ("planar-4-wall", {"faults": [{"kind": "lock", "joint": 1, "onset": 1.0},
                                  {"kind": "lock", "joint": 3, "onset": 1.5, "end": 2.5}]}),
    # a lock from t = 0 that, with the wall, holds a 2-joint arm still (k = n = 2)
    ("paper-b", {"controller.kind": "baseline", "faults": [{"kind": "lock", "joint": 0, "onset": 0.0}]}),
    # a lock that adds no row (Phi_A holds q2 already): the same note in the message
    ("paper-a", {"faults": [{"kind": "lock", "joint": 1, "onset": 0.5, "end": 1.0},
                            {"kind": "step", "joint": 0, "value": 2.0, "onset": 0.2}]}),
])
def test_locks_run_compiled(name, over):
    """Lock faults as rows of the plant's constraint stack, with the velocity projected at each
    onset, in the compiled loop as in ftpf.plant.simulator."""
    scenario = ftpf.load_scenario(name, overrides={"simulation.duration": 3.0, **over})
    assert unsupported(scenario, build(scenario)) == ""
    python, compiled = _both(scenario)
    _assert_same(python, compiled)
    if name == "paper-a":
        assert "adds no constraint row" in compiled.message


def _on_circle(q, pairs):
    return np.allclose([np.hypot(q[i], q[i + 1]) for i in pairs], 1.0, atol=1e-12)


@pytest.mark.parametrize("kind", ["adp", "baseline"])
def test_continuous_joints_run_compiled(kind):
    """nq != nv: the double pendulum of two continuous joints (nq = 4, nv = 2) on a plane and
    kinova (nq = 9, nv = 6, three continuous joints) on a table, the initial offset applied on
    the manifold so that every (cos, sin) pair starts and stays on the unit circle."""
    import pinocchio as pin

    pendulum = ftpf.Robot.from_example("double_pendulum_continuous")
    q0 = pin.integrate(pendulum.model, pendulum.neutral(), np.array([0.3, 0.5]))
    s = ftpf.load_scenario("planar-3-wall", overrides={
        "simulation.duration": 1.0, "robot": {"example": "double_pendulum_continuous"}, "controller.kind": kind,
        "environment": {"kind": "plane", "normal": [0.0, 1.0, 0.0], "through_tool": True},
        "reference.kind": "hold", "reference.q0": q0.tolist(), "reference.f_d": 1.0,
        "faults": [{"kind": "step", "joint": 0, "value": 0.2, "onset": 0.5}]})
    python, compiled = _both(s)
    _assert_same(python, compiled)
    assert compiled.success and _on_circle(compiled.q[0], (0, 2)) and _on_circle(compiled.q[-1], (0, 2))
    kinova = ftpf.Robot.from_example("kinova")
    q0 = pin.integrate(kinova.model, kinova.neutral(), np.array([0.0, 2.9, 1.3, -2.07, 1.4, 0.0]))
    s = ftpf.load_scenario("ur5-table-line", overrides={
        "simulation.duration": 0.5, "robot": {"example": "kinova"}, "controller.kind": kind,
        "reference.kind": "hold", "reference.q0": q0.tolist(), "noise.q": 1e-4, "filter.q": 50.0,
        "simulation.seed": 3, "faults": [{"kind": "step", "joint": 1, "value": 2.0, "onset": 0.25}]})
    assert unsupported(s, build(s)) == ""
    python, compiled = _both(s)
    _assert_same(python, compiled)


#: s: the duration the scenarios of the next test are built for
SHORT = 0.05


@pytest.mark.slow  # about 30 s: every run of every example campaign is built
def test_every_shipped_scenario_and_example_takes_the_compiled_loop():
    """backend = "auto" picks the compiled loop for every shipped scenario (either controller),
    every fault kind and every run of the example campaigns. What decides it (the robot's
    joints, the controller, the faults' kinds and joints, the environment) does not depend on
    the duration, so each is built for SHORT s (a task-space reference is solved over the
    duration: 60 s of IK per build made this test 70 s long)."""
    from ftpf.plant.faults import FAULT_KINDS
    from ftpf.scenario import shipped_scenarios, with_overrides

    for name in shipped_scenarios():
        for kind in ("adp", "baseline"):
            s = ftpf.load_scenario(name, overrides={"controller.kind": kind, "simulation.duration": SHORT})
            assert unsupported(s, build(s)) == "", name
    for fault in FAULT_KINDS:
        s = ftpf.load_scenario("paper-a", overrides={"faults": [{**_fault_of_kind(fault), "joint": 0}]})
        assert unsupported(s, build(s)) == "", fault
    from pathlib import Path

    from ftpf.campaign.spec import expand, load_campaign, scenario_of

    campaigns = sorted((Path(__file__).parents[2] / "examples" / "campaigns").glob("*.toml"))
    assert campaigns
    for path in campaigns:
        for run in expand(load_campaign(path)):
            s = with_overrides(scenario_of(run, str(path)), {"simulation.duration": SHORT})
            assert unsupported(s, build(s)) == "", (path.name, run)


def _fault_of_kind(kind):
    from ftpf.plant.faults import FAULT_KINDS

    cls = FAULT_KINDS[kind]
    values = {"value": 1.0, "rate": 1.0, "amplitude": 1.0, "omega": 1.0, "on_time": 0.1, "off_time": 0.1,
              "kappa": 0.5}
    from dataclasses import MISSING, fields

    return {"kind": kind, **{f.name: values[f.name] for f in fields(cls)
                             if f.default is MISSING and f.name != "joint"}}


def test_compiled_says_which_feature_is_missing():
    """What the compiled loop cannot take falls back under "auto" and is named under "compiled"."""
    kinova = ftpf.Robot.from_example("kinova")
    import pinocchio as pin

    q0 = pin.integrate(kinova.model, kinova.neutral(), np.array([0.0, 2.9, 1.3, -2.07, 1.4, 0.0]))
    lock = ftpf.load_scenario("ur5-table-line", overrides={
        "simulation.duration": 0.05, "robot": {"example": "kinova"}, "reference.kind": "hold",
        "reference.q0": q0.tolist(), "faults": [{"kind": "lock", "joint": 0, "onset": 0.01}]})
    assert "lock of joint 0, whose nq = 2 != nv = 1" in unsupported(lock, build(lock))
    with pytest.raises(ScenarioError, match="compiled backend cannot run this scenario: a lock of joint 0"):
        ftpf.simulate(with_overrides(lock, {"simulation.backend": "compiled"}))
    with pytest.raises(ScenarioError, match="backend"):
        ftpf.simulate(with_overrides(lock, {"simulation.backend": "gpu"}))
    from ftpf.model.chain import unsupported_joint

    model = pin.Model()
    model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    assert "JointModelSpherical" in unsupported_joint(model)


def test_prismatic_joints_and_filtered_noisy_q_run_compiled():
    """Panda with its finger joints (prismatic, nq = nv = 9) takes the compiled loop and gives
    the Python loop's run; so does a low-pass filter on noisy joint angles."""
    base = ftpf.load_scenario("panda-table-line")
    panda = ftpf.load_scenario("panda-table-line", overrides={
        "simulation.duration": 0.2, "robot.lock": [], "reference.kind": "hold",
        "reference.q0": [*base.reference.q0, 0.02, 0.02]})
    assert unsupported(panda, build(panda)) == ""
    _assert_same(*_both(panda))
    filtered = ftpf.load_scenario("paper-a", overrides={"simulation.duration": 0.3, "filter.q": 50.0,
                                                        "noise.q": 1e-4, "simulation.seed": 1})
    _assert_same(*_both(filtered))


def test_one_loop_signature_for_every_controller_and_plant():
    """numba compiles the loop once: every controller and mode, every contact model, friction,
    delay, noise, filter, stops, locks and robot size is the same argument types (a second
    signature would be a second compile of the whole loop, minutes on a fresh machine)."""
    from ftpf.compiled import loop

    runs = [("paper-a", {"controller.kind": kind, "controller.mode": mode})
            for kind, mode in (("adp", "paper"), ("adp", "corrected"), ("adp", "ftc"), ("baseline", "corrected"))]
    runs += [("paper-b", {"environment.contact": "unilateral", "environment.restitution": 0.5}),
             ("paper-b", {"environment.contact": "compliant", "environment.compliance": "hunt_crossley",
                          "controller.mode": "ftc"}),
             ("planar-3-wall", {"simulation.viscous_friction": 0.1, "simulation.measurement_delay": 2,
                                "noise.q": 1e-5, "filter.v": 100.0, "simulation.joint_stops": True}),
             ("planar-3-wall", {"faults": [{"kind": "lock", "joint": 1, "onset": 0.01}],
                                "controller.kind": "baseline"})]
    for name, over in runs:
        result = ftpf.simulate(ftpf.load_scenario(name, {**over, "simulation.duration": 0.02,
                                                          "simulation.backend": "compiled"}))
        assert result.timing["backend"] == "compiled", (name, over)
    assert len(loop.run.signatures) == 1, loop.run.signatures
