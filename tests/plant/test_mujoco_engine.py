"""The second engine (ftpf.plant.mujoco_engine): the same scenario on MuJoCo and on ftpf's own plant
agrees, and what MuJoCo cannot model is refused before the run. Skipped where the optional
extra is not installed (CI installs it: the README's test command takes ``.[test,mujoco]``)."""

from __future__ import annotations

import numpy as np
import pytest

import ftpf
from ftpf.errors import ScenarioError
from ftpf.scenario import with_overrides

pytest.importorskip("mujoco", reason='the optional extra: pip install "ftpf[mujoco]"')


def _engines(name, **over):
    scenario = ftpf.load_scenario(name, {"environment.contact": "unilateral", "controller.kind": "baseline",
                                         "simulation.duration": 4.0, **over})
    ours = ftpf.simulate(with_overrides(scenario, {"simulation.engine": "pinocchio"}))
    theirs = ftpf.simulate(with_overrides(scenario, {"simulation.engine": "mujoco"}))
    assert ours.success and theirs.success, theirs.message
    assert len(ours) == len(theirs)
    return ours, theirs


def _window_means(x, width):
    n = (len(x) // width) * width
    return x[:n].reshape(-1, width, *x.shape[1:]).mean(axis=1)


def test_a_kit_3_joint_arm_on_a_plane_agrees_with_mujoco():
    """planar-3-wall, the baseline controller, a rigid unilateral contact on ftpf's plant and
    MuJoCo's stiff one, no friction: the joints agree within 5e-6 rad after the first 0.1 s
    (measured 4.0e-6 in [0.1, 1) s, 1.2e-6 after; the start's 3.7e-5 is MuJoCo's penetration
    of its soft contact, 1.5e-5 m, settling), the contact force within 1e-3 N (measured 8e-4,
    then 7e-8 N) and MuJoCo's penetration stays below 1e-6 m after the start."""
    ours, theirs = _engines("planar-3-wall")
    after = ours.t >= 0.1
    assert np.abs(ours.q - theirs.q)[after].max() < 5e-6
    assert np.abs(ours.f_c - theirs.f_c)[after].max() < 1e-3
    assert np.abs(theirs.phi[after]).max() < 1e-6
    assert theirs.contact["separations"] == 0 and theirs.timing["backend"] == "python"


def test_the_paper_b_wall_agrees_with_mujoco():
    """paper-b, the same set-up: the joints agree within 1e-4 rad over 4 s (measured 5.4e-5).
    MuJoCo's contact force chatters on this wall (a sawtooth of about 7 ms between 9 and 14 N
    with short losses of contact: the baseline's force loop against MuJoCo's 2 ms contact time
    constant at a 1 kHz hold), so the force is compared as the impulse over 20 ms windows:
    within 1.5 N (measured 1.07) and, in the median window, 0.3 N (measured 0.17) of f_d = 10 N.
    The baseline's flight handling is off: it answers MuJoCo's short losses of contact, which
    ftpf's rigid plant does not have, and would compare the controller's reactions rather than
    the engines (with it: 2.04 N in the worst window)."""
    ours, theirs = _engines("paper-b", **{"controller.baseline.contact_lost": 0.0})
    assert np.abs(ours.q - theirs.q).max() < 1e-4
    after = _window_means(ours.t, 20) >= 0.1
    gap = np.abs(_window_means(ours.f_c[:, 0], 20) - _window_means(theirs.f_c[:, 0], 20))[after]
    assert gap.max() < 1.5 and np.median(gap) < 0.3
    assert np.all(theirs.f_c >= 0.0)


@pytest.mark.parametrize("name", ["planar-3-wall", "paper-b"])
@pytest.mark.parametrize("stiffness", [1e3, 1e7])
def test_a_compliant_contact_has_ftpfs_stiffness_on_mujoco(name, stiffness):
    """environment.contact = "compliant" (linear, the damping from the physics) on both engines,
    the baseline controller holding f_d for 1 s: MuJoCo's solref is scaled by its contact's
    inverse weight and impedance (compliant_solref), so that at rest its force is k δ with ftpf's k
    within 1 % (measured 0.0–0.2 %; the target is 5 %), and the force follows ftpf's law in motion
    too: within 0.2 N of ftpf's plant from the first touch (measured 0.12 N at 1e3 N/m) and 0.05 N
    after 0.1 s (measured 0.036 N). Without the scaling the force at rest was 2.4 to 32 times k δ
    (planar-3-wall, 1e3 to 1e6 N/m)."""
    scenario = ftpf.load_scenario(name, {"environment.contact": "compliant", "environment.compliance": "linear",
                                         "environment.stiffness": stiffness, "controller.kind": "baseline",
                                         "simulation.duration": 1.0})
    ours = ftpf.simulate(with_overrides(scenario, {"simulation.engine": "pinocchio"}))
    theirs = ftpf.simulate(with_overrides(scenario, {"simulation.engine": "mujoco"}))
    assert ours.success and theirs.success, theirs.message
    rest = theirs.t >= 0.8
    ratio = theirs.f_c[rest, 0] / (stiffness * np.abs(theirs.phi[rest, 0]))
    assert np.abs(ratio - 1.0).max() < 0.01, ratio
    gap = np.abs(ours.f_c[:, 0] - theirs.f_c[:, 0])
    assert gap.max() < 0.2 and gap[ours.t >= 0.1].max() < 0.05


@pytest.mark.parametrize("over,fragment", [
    ({"environment.contact": "compliant", "environment.compliance": "hunt_crossley"},
     "MuJoCo's soft contact is linear"),
    ({"environment.contact": "bilateral"}, "MuJoCo's contacts only push"),
    ({"environment.restitution": 0.5}, "MuJoCo has no Newton impact law"),
    ({"faults": [{"kind": "lock", "joint": 0, "onset": 0.1}]}, "lock faults need equality constraints"),
    ({"simulation.backend": "compiled"}, "the compiled backend runs ftpf's own plant"),
])
def test_what_mujoco_cannot_model_is_refused(over, fragment):
    scenario = ftpf.load_scenario("paper-b", {"environment.contact": "unilateral", "simulation.engine": "mujoco",
                                              "simulation.duration": 0.01, **over})
    with pytest.raises(ScenarioError, match=fragment):
        ftpf.simulate(scenario)


def test_a_surface_that_is_not_a_plane_is_refused():
    scenario = ftpf.load_scenario("paper-a", {"environment.contact": "unilateral", "simulation.engine": "mujoco",
                                              "simulation.duration": 0.01})
    with pytest.raises(ScenarioError, match="a plane surface only"):
        ftpf.simulate(scenario)
