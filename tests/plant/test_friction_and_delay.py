"""Joint friction of the plant (ftpf.plant.friction) and the measurement delay: friction dissipates
energy at the stated rate, a delay shifts the measurements by exactly N ticks, both backends
run each the same, both are off by default, and bad settings name their key."""

from __future__ import annotations

import numpy as np
import pytest

import ftpf
from ftpf.errors import ScenarioError
from ftpf.model.dynamics import kinetic_energy
from ftpf.plant.friction import friction_power, friction_table, friction_torque
from ftpf.scenario import with_overrides

from ..compiled.test_compiled import _assert_same, _both


def test_the_torque_is_viscous_plus_smooth_coulomb():
    table = friction_table([0.5, 0.0, 2.0], [0.3, 1.0, 0.0], 0.01, 3)
    v = np.array([0.2, -0.01, -3.0])
    expected = [0.5 * 0.2 + 0.3 * np.tanh(20.0), 1.0 * np.tanh(-1.0), 2.0 * -3.0]
    np.testing.assert_allclose(friction_torque(v, table, np.empty(3)), expected, rtol=1e-15)
    assert friction_table(0.0, 0.0, 0.01, 3).shape == (0, 3)  # none: the plant is unchanged
    assert np.all(friction_power(np.random.default_rng(0).normal(size=(50, 3)), table) >= 0)


@pytest.mark.parametrize("assembly", ["paper_a", "planar_3"])
def test_friction_takes_energy_out_at_the_stated_rate(assembly):
    """A free arm (no environment, no gravity, no torque) started moving: its kinetic energy
    falls by the integral of v . tau_f(v), the only power acting on it."""
    robot = ftpf.load_assembly(assembly)
    n = robot.nv
    p = ftpf.SimulatorParams(dt=1e-4, viscous_friction=0.4, coulomb_friction=0.2, friction_velocity=0.05,
                             gravity=(0.0, 0.0, 0.0))
    sim = ftpf.Simulator(robot, params=p)
    v0 = np.linspace(1.5, -1.0, n)
    sim.reset(np.zeros(robot.nq), v0)
    data = robot.create_data()
    energy, power = [kinetic_energy(robot.model, data, sim.q, sim.v)], [friction_power(sim.v, sim.friction)[0]]
    for _ in range(10000):  # 1 s
        sim.step(np.zeros(n))
        energy.append(kinetic_energy(robot.model, data, sim.q, sim.v))
        power.append(friction_power(sim.v, sim.friction)[0])
    lost = energy[0] - energy[-1]
    dissipated = np.trapezoid(power, dx=p.dt)
    assert lost > 0.1 * energy[0]  # the friction acts (37 % of the energy on paper A in 1 s, 18 % on planar 3)
    assert abs(lost - dissipated) < 1e-6 * energy[0], (lost, dissipated)  # measured: 7e-9, 6e-9
    assert np.all(np.diff(energy) <= 1e-12)  # never gains energy


@pytest.mark.parametrize("name,over", [
    ("paper-b", {"simulation.viscous_friction": 0.5, "simulation.coulomb_friction": 0.3}),
    ("planar-3-wall", {"simulation.viscous_friction": [0.2, 0.1, 0.05], "simulation.coulomb_friction": 0.1,
                       "simulation.friction_velocity": 0.02}),
])
def test_both_backends_run_friction_alike(name, over):
    scenario = ftpf.load_scenario(name, {"simulation.duration": 0.4, **over})
    python, compiled = _both(scenario)
    _assert_same(python, compiled)
    plain = ftpf.simulate(with_overrides(scenario, {"simulation.viscous_friction": 0.0,
                                                    "simulation.coulomb_friction": 0.0}))
    assert not np.allclose(plain.q, compiled.q, rtol=0, atol=1e-9)  # the friction acts


def test_friction_is_off_by_default_and_checked():
    assert ftpf.Scenario().simulation.viscous_friction == 0.0 == ftpf.Scenario().simulation.coulomb_friction
    with pytest.raises(ScenarioError, match="simulation.viscous_friction = -0.1 is out of range"):
        ftpf.load_scenario("paper-b", {"simulation.viscous_friction": -0.1})
    with pytest.raises(ScenarioError, match="simulation.coulomb_friction has 3 values, the robot has nv = 2"):
        ftpf.run.build.build(ftpf.load_scenario("paper-b", {"simulation.coulomb_friction": [0.1, 0.1, 0.1]}))
    with pytest.raises(ScenarioError, match="simulation.friction_velocity = 0.0 is out of range"):
        ftpf.load_scenario("paper-b", {"simulation.friction_velocity": 0.0})


# --------------------------------------------------------------------------- measurement delay
@pytest.mark.parametrize("delay", [1, 7])
def test_a_delay_shifts_the_measurements_by_exactly_n_ticks(delay, monkeypatch):
    """What the controller receives at tick i is the plant's state at tick i - N (tick 0's
    before): recorded inside the controller's step on the Python backend."""
    from ftpf.control.adp import ADPController

    seen = []
    step = ADPController.step

    def recording(self, data, t, q, v, f_c, r, dt):
        seen.append((q.copy(), v.copy(), f_c.copy()))
        return step(self, data, t, q, v, f_c, r, dt=dt)

    monkeypatch.setattr(ADPController, "step", recording)
    result = ftpf.simulate(ftpf.load_scenario("paper-b", {"simulation.duration": 0.05, "simulation.backend": "python",
                                                          "simulation.measurement_delay": delay}))
    assert len(seen) == len(result)  # (one tick of delay already makes the corrected mode diverge on paper B)
    for i, (q, v, f_c) in enumerate(seen):
        j = max(0, i - delay)
        np.testing.assert_array_equal(q, result.q[j])
        np.testing.assert_array_equal(v, result.v[j])
        np.testing.assert_array_equal(f_c, result.f_c[j])


@pytest.mark.parametrize("name,over", [
    ("paper-b", {"simulation.measurement_delay": 3, "controller.kind": "baseline"}),
    ("paper-b", {"simulation.measurement_delay": 1}),  # the corrected mode diverges at 35 ms: the same tick
    ("planar-3-wall", {"simulation.measurement_delay": 2, "noise.q": 1e-4, "filter.v": 100.0}),
])
def test_both_backends_delay_alike(name, over):
    scenario = ftpf.load_scenario(name, {"simulation.duration": 0.4, **over})
    python, compiled = _both(scenario)
    _assert_same(python, compiled)
    prompt = ftpf.simulate(with_overrides(scenario, {"simulation.measurement_delay": 0}))
    T = min(len(prompt), len(compiled))
    assert not np.allclose(prompt.tau[:T], compiled.tau[:T], rtol=0, atol=1e-9)  # the delay acts
