"""A compliant surface that retracts and returns (ftpf.plant.contact.surface_offset): its
profile, the penetration the plant integrates against it, both backends alike, and the
settings it is refused with."""

from __future__ import annotations

import numpy as np
import pytest

import ftpf
from ftpf.errors import ScenarioError, SimulationError
from ftpf.plant.config import SimulatorParams
from ftpf.plant.contact import contact_law, surface_offset

from ..compiled.test_compiled import _assert_same, _both

RETRACT = {"environment.contact": "compliant", "environment.stiffness": 1e4, "environment.retract_at": 0.2,
           "environment.retract_depth": 0.01, "environment.retract_ramp": 0.02, "environment.retract_hold": 0.2,
           "environment.retract_back": 0.1}


def test_the_profile_goes_out_holds_and_comes_back():
    law = contact_law("compliant", retract=(1.0, 0.01, 0.5, 0.02, 0.1))
    for t, s, ds in ((0.99, 0.0, 0.0), (1.01, 0.005, 0.5), (1.02 + 0.25, 0.01, 0.0), (1.52 + 0.05, 0.005, -0.1),
                     (1.62 + 1e-9, 0.0, 0.0), (5.0, 0.0, 0.0)):
        got = surface_offset(law, t)
        assert got == pytest.approx((s, ds), abs=1e-9), t
    assert surface_offset(contact_law("compliant"), 1.01) == (0.0, 0.0)  # no depth: it never moves


@pytest.mark.parametrize("name", ["paper-b", "planar-4-wall"])
def test_the_tool_leaves_the_retracting_surface_and_both_backends_agree(name):
    scenario = ftpf.load_scenario(name, {"simulation.duration": 0.8, "faults": [], "controller.mode": "ftc",
                                         **RETRACT})
    python, compiled = _both(scenario)
    _assert_same(python, compiled)
    t, f = compiled.t, compiled.f_c[:, 0]
    assert np.all(f[(t > 0.1) & (t < 0.2)] > 0.5 * compiled.f_d[0, 0])  # pressing before
    assert np.any(f[(t > 0.2) & (t < 0.45)] == 0.0)                     # in flight
    assert f[-1] > 0.5 * compiled.f_d[-1, 0]                            # pressing again
    assert compiled.contact["separations"] >= 1


def test_a_retracting_surface_needs_the_compliant_model_and_the_pinocchio_plant():
    with pytest.raises(ScenarioError, match="a retracting surface needs environment.contact = 'compliant'"):
        ftpf.build(ftpf.load_scenario("paper-b", {"environment.retract_depth": 0.01}))
    with pytest.raises(SimulationError, match="a retracting surface"):
        SimulatorParams(contact="unilateral", retract_depth=0.01)
    with pytest.raises(SimulationError, match="retract_back = 0.0"):
        SimulatorParams(contact="compliant", retract_depth=0.01, retract_back=0.0)
    with pytest.raises(ScenarioError, match="environment.retract_ramp = 0.0 is out of range"):
        ftpf.load_scenario("paper-b", {"environment.retract_ramp": 0.0})
    pytest.importorskip("mujoco")
    with pytest.raises(ScenarioError, match="the mujoco engine's surface does not move"):
        ftpf.simulate(ftpf.load_scenario("paper-b", {**RETRACT, "simulation.engine": "mujoco",
                                                     "simulation.duration": 0.1}))
