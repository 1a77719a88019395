"""ftpf.rt.Plant: the scenario's plant stepped one period at a time with the caller's torque, on
the compiled loop's own plant step. Fed the torques a run logged, it gives the run's states."""

from __future__ import annotations

import numpy as np
import pytest

import ftpf
from ftpf import rt
from ftpf.errors import DimensionError, ScenarioError

DURATION = 0.4  # s, 400 periods, the faults within


@pytest.mark.parametrize("name, faults", [
    ("paper-b", [{"kind": "step", "joint": 0, "value": 2.0, "onset": 0.1}]),
    ("planar-4-wall", [{"kind": "lock", "joint": 2, "onset": 0.15}]),
    ("panda-table-line", [{"kind": "loss_of_effectiveness", "joint": 3, "kappa": 0.5, "onset": 0.1}]),
])
def test_the_logged_torques_give_the_runs_states(name, faults):
    """The plant fed a compiled run's commanded torques reproduces its q, v and f_c to 1e-12 on
    2, 4 and 7 joints: the saturation, the fault (a lock's events included) and the contact are
    the plant's, as in the closed loop."""
    s = ftpf.load_scenario(name, {"simulation.duration": DURATION, "simulation.backend": "compiled", "faults": faults})
    run = ftpf.simulate(s)
    assert run.success and len(run) == 401
    plant = rt.Plant.from_scenario(s)
    np.testing.assert_array_equal(plant.q, run.q[0])
    tau = np.zeros(plant.nv)
    q, v, f = [plant.q.copy()], [plant.v.copy()], [plant.f_c.copy()]
    for i in range(len(run) - 1):
        tau[:] = run.tau[i]
        assert plant.step(tau) == rt.PlantStatus.OK
        q.append(plant.q.copy()), v.append(plant.v.copy()), f.append(plant.f_c.copy())
    assert plant.t == pytest.approx(DURATION)
    np.testing.assert_allclose(np.array(q), run.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.array(v), run.v, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.array(f), run.f_c, rtol=0, atol=1e-12)
    plant.reset()
    assert plant.t == 0.0 and np.array_equal(plant.q, run.q[0])


def test_bad_torques_and_scenarios_are_clear():
    s = ftpf.load_scenario("paper-a", {"simulation.duration": DURATION})
    plant = rt.Plant.from_scenario(s)
    with pytest.raises(DimensionError, match=r"shape \(2,\)"):
        plant.step(np.zeros(3))
    with pytest.raises(DimensionError, match="float64"):
        plant.step([0.0, 0.0])
    assert plant.step(np.array([np.nan, 0.0])) == rt.PlantStatus.NONFINITE_TORQUE
    assert plant.t == 0.0  # a refused step does not advance
    with pytest.raises(ScenarioError, match="not a scenario"):
        rt.Plant.from_scenario("paper-a")
    with pytest.raises(ValueError):
        plant.q[0] = 1.0  # the state is read-only
