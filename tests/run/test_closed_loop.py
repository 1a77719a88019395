"""The closed loop: ADP corrected and baseline runs, the observer's lock, divergence handling,
save/load, scenario errors. Runs are short but for the two 60 s paper runs at the end
(about 1 s each on the compiled backend)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pinocchio as pin
import pytest

import ftpf
from ftpf.analysis import metrics
from ftpf.closed_loop import simulate
from ftpf.control.references import PaperReferenceB
from ftpf.errors import ScenarioError, SimulationError
from ftpf.results import ARRAY_NAMES, Result
from ftpf.scenario import (
    ADPParams,
    ControllerSpec,
    EnvironmentSpec,
    ReferenceSpec,
    RobotSpec,
    Scenario,
    SimulationSpec,
    paper_scenario,
    scenario_from_dict,
    scenario_to_dict,
    with_overrides,
)

#: The observer's claim: the fault estimate follows within 1 s (docs/corrections.md#observer-gain:
#: with Gamma_F = 56 M M^T the B step is within 10 % after ~0.53 s).
LOCK_TOL = 0.5  # N·m, 10 % of the 5 N·m step


def _fault_at(scenario, onset):
    faults = tuple(dict(f, onset=onset) for f in scenario.faults)
    return dataclasses.replace(scenario, faults=faults)


def test_default_scenario_is_valid():
    result = simulate(with_overrides(Scenario(), {"simulation.duration": 0.2}))
    assert result.success and len(result) == 201


def test_paper_b_reference_is_on_the_wall(paper_a):
    ref = PaperReferenceB()
    c = ftpf.paper_constraint_b(paper_a)
    data = paper_a.create_data()
    for t in np.linspace(0, 6.3, 50):
        r = ref.evaluate(t)
        val = c.evaluate(data, r.q_d, r.v_d)
        assert abs(val.phi[0]) < 1e-12
        assert abs(val.J[0] @ r.v_d) < 1e-10
        assert abs(val.J[0] @ r.a_d + val.Jdot_v[0]) < 1e-8


def test_corrected_observer_recovers_a_constant_fault_within_1s():
    scenario = _fault_at(paper_scenario("b", duration=2.5), onset=0.5)
    result = simulate(scenario)
    assert result.success, result.message
    lock = metrics.fault_lock_time(result, 0, tol=LOCK_TOL)
    assert lock is not None and lock < 1.0, lock


def test_paper_observer_gain_does_not_recover_within_1s():
    """alpha_F = 0.05 is far too slow for 1 kg links (docs/corrections.md#observer-gain)."""
    s = _fault_at(paper_scenario("b", duration=2.5), onset=0.5)
    s = with_overrides(s, {"controller.switches": {"observer_gain": "paper"}})
    result = simulate(s)
    assert result.success
    assert metrics.fault_lock_time(result, 0, tol=LOCK_TOL) is None


@pytest.mark.parametrize("config", ["a", "b"])
def test_corrected_two_joint_runs_5s(config):
    result = simulate(paper_scenario(config, duration=5.0))
    assert result.success, result.message
    assert np.all(np.isfinite(result.tau)) and np.max(np.abs(result.phi)) < 1e-6
    assert np.max(np.abs(metrics.joint_error(result)[result.t > 1.0])) < 0.1


def _hold_scenario(assembly, q0, normal, *, duration):
    robot = ftpf.load_assembly(assembly)
    data = robot.create_data()
    pin.framesForwardKinematics(robot.model, data, np.array(q0))
    offset = float(np.array(normal) @ data.oMf[robot.tool_frame_id].translation)
    return Scenario(
        name=f"{assembly}-hold", robot=RobotSpec(assembly=assembly),
        environment=EnvironmentSpec(kind="plane", normal=normal, offset=offset),
        reference=ReferenceSpec(kind="hold", q0=tuple(q0), f_d=5.0),
        faults=({"kind": "step", "joint": 1, "value": 2.0, "onset": duration / 2},),
        controller=ControllerSpec(kind="adp", mode="corrected", adp=ADPParams(gain_scaling="inertia")),
        # 1 kHz: with the inertia-normalised law (gain_scaling = "inertia") the paper's gains
        # hold any arm; without it, beyond two joints they needed a 0.1 ms loop (docs/corrections.md#inertia-scaling)
        simulation=SimulationSpec(duration=duration, control_rate=1000.0, gravity=(0.0, 0.0, 0.0)))


@pytest.mark.parametrize("assembly,q0,normal", [
    ("planar_3", (0.3, 0.8, 0.6), (1.0, 0.0, 0.0)),
    ("spatial_6", (0.2, -0.5, 1.0, 0.1, 0.8, 0.1), (0.0, 0.0, 1.0)),
])
def test_corrected_n_joint_runs_5s_without_divergence(assembly, q0, normal):
    result = simulate(_hold_scenario(assembly, q0, normal, duration=5.0))
    assert result.success, result.message
    assert result.t[-1] == pytest.approx(5.0)
    assert result.W_K.shape[1] == len(q0) * (len(q0) + 1) // 2


def test_baseline_runs_and_has_no_estimates():
    result = simulate(paper_scenario("a", controller="baseline", duration=2.0))
    assert result.success
    assert np.all(np.isnan(result.fault_hat)) and result.W_K.shape == (len(result), 0)
    assert metrics.max_joint_error(result, 1.0)[0] < 5e-3


def test_baseline_with_inertia_scaling_holds_the_panda_at_1khz():
    """The baseline's torque gains, tuned on the paper's 1 kg arm, are far too stiff for the
    Panda's wrist at 1 kHz; mapped through M_hat / m_ref they hold it (docs/corrections.md#inertia-scaling)."""
    from ftpf.run.build import robot_from_spec
    from ftpf.scenario import BaselineParams

    spec = RobotSpec(assembly="", example="panda", lock=("panda_finger_joint1", "panda_finger_joint2"))
    q0 = (0.0, 0.3, 0.0, -2.0, 0.0, 2.3, 0.8)
    robot = robot_from_spec(spec)
    data = robot.create_data()
    pin.framesForwardKinematics(robot.model, data, np.array(q0))
    z = float(data.oMf[robot.tool_frame_id].translation[2])
    s = Scenario(name="panda-table", robot=spec, environment=EnvironmentSpec(kind="plane", normal=(0, 0, 1.0), offset=z),
                 reference=ReferenceSpec(kind="hold", q0=q0, f_d=5.0),
                 controller=ControllerSpec(kind="baseline", baseline=BaselineParams(gain_scaling="inertia")),
                 simulation=SimulationSpec(duration=1.0))
    result = simulate(s)
    assert result.success, result.message
    assert np.max(metrics.max_joint_error(result, 0.5)) < 5e-3
    assert metrics.max_force_error(result, 0.5)[0] < 0.5


def test_paper_mode_diverges_and_says_when():
    """The printed equations diverge (docs/corrections.md#contact-sign, docs/corrections.md#g-hat,
    docs/corrections.md#critic-band); the run stops and keeps its data."""
    result = simulate(paper_scenario("a", mode="paper", duration=5.0))
    assert not result.success
    assert result.message.startswith("diverged at t = ")
    assert 0 < len(result) < 5001 and np.all(np.isfinite(result.q))
    with pytest.raises(SimulationError, match="diverged at t = "):
        simulate(with_overrides(paper_scenario("a", mode="paper", duration=5.0),
                                {"simulation.raise_on_failure": True}))


@pytest.mark.parametrize("backend", ["python", "compiled"])
def test_nan_injected_stops_and_keeps_the_data(monkeypatch, backend):
    from ftpf.control import references as trajectories

    original = trajectories._q1_a

    def poisoned(t):  # q1d of configuration A, NaN from 0.3 s (scalar or grid of times)
        return tuple(np.where(np.asarray(t) >= 0.3 - 1e-12, np.nan, x) for x in original(t))

    monkeypatch.setattr(trajectories, "_q1_a", poisoned)
    result = simulate(with_overrides(paper_scenario("a", duration=1.0), {"simulation.backend": backend}))
    assert result.timing["backend"] == backend
    assert not result.success and "t = 0.3000 s" in result.message and "non-finite" in result.message
    assert len(result) == 301 and np.all(np.isfinite(result.q)) and result.t[-1] == pytest.approx(0.3)


def test_save_load_round_trip(tmp_path):
    result = simulate(paper_scenario("b", duration=0.3))
    path = result.save(tmp_path / "run.npz")
    assert not list(tmp_path.glob("*.tmp*"))
    back = Result.load(path)
    for name in ARRAY_NAMES:
        np.testing.assert_array_equal(getattr(back, name), getattr(result, name))
    assert back.success == result.success and back.message == result.message
    assert back.scenario == json.loads(json.dumps(scenario_to_dict(paper_scenario("b", duration=0.3))))
    assert scenario_from_dict(back.scenario) == paper_scenario("b", duration=0.3)


def test_scenario_errors():
    with pytest.raises(ScenarioError, match=r"unknown key\(s\) \['duratoin'\].*allowed keys"):
        scenario_from_dict({"simulation": {"duratoin": 5}})
    with pytest.raises(ScenarioError, match="simulation.duration = 'long' must be a number"):
        scenario_from_dict({"simulation": {"duration": "long"}})
    with pytest.raises(ScenarioError, match="unknown key 'gian'"):
        with_overrides(Scenario(), {"controller.adp.gian": 1})
    with pytest.raises(ScenarioError, match="controller.kind = 'pid' is not one of"):
        simulate(with_overrides(Scenario(), {"controller.kind": "pid", "simulation.duration": 0.1}))


@pytest.mark.parametrize("config", ["a", "b"])
def test_paper_60s_corrected_and_baseline(config):
    for controller in ("adp", "baseline"):
        result = simulate(paper_scenario(config, controller=controller))
        assert result.success, result.message


