"""The compiled closed loop (ftpf.compiled) against Pinocchio and against the Python loop."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("numba")

import ftpf
from ftpf.compiled.backend import unsupported
from ftpf.compiled.linalg import chol_solve, cholesky, eigh
from ftpf.errors import ScenarioError
from ftpf.scenario import build, with_overrides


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
    ("spatial-6-circle", {"controller.adp.model_mass_error": 0.1}),
    ("panda-table-line", {}),
    ("paper-a", {"controller.kind": "baseline"}),
    ("paper-b", {"controller.kind": "baseline", "faults": FAULTS}),
    ("planar-3-wall", {"controller.kind": "baseline"}),
    ("ur5-table-line", {"controller.kind": "baseline", "controller.baseline.mass_error": 0.1}),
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


def test_auto_falls_back_and_compiled_says_why():
    lock = ftpf.load_scenario("paper-a", overrides={"simulation.duration": 0.05,
                                                    "faults": [{"kind": "lock", "joint": 0, "onset": 0.01}]})
    assert "lock" in unsupported(lock, build(lock))
    assert ftpf.simulate(lock).timing["backend"] == "python"
    with pytest.raises(ScenarioError, match="compiled backend cannot run this scenario"):
        ftpf.simulate(with_overrides(lock, {"simulation.backend": "compiled"}))
    with pytest.raises(ScenarioError, match="backend"):
        ftpf.simulate(with_overrides(lock, {"simulation.backend": "gpu"}))
    from ftpf.compiled.chain import unsupported_joint

    assert "JointModelRUBZ" in unsupported_joint(ftpf.Robot.from_example("kinova").model)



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
