"""Every setting with a range rejects a value outside it, naming its dotted key (a test over
the whole schema, not a hand-picked few); the settings that join several fields are checked
before anything is built; a legal but surprising setting is said."""

from __future__ import annotations

import dataclasses
import logging
import re

import pytest

import ftpf
from ftpf.errors import ScenarioError
from ftpf.run.build import build
from ftpf.scenario import Scenario, with_overrides
from ftpf.settings.fields import is_internal


def _ranged(cls=Scenario, prefix=""):
    """(dotted key, field) of every field of the tree with a range (internal fields, set by
    ftpf, are not keys: ADPParams.regressor is Checked itself, but not a scenario table)."""
    defaults = cls()
    for f in dataclasses.fields(cls):
        if is_internal(f):
            continue
        value = getattr(defaults, f.name)
        key = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(value):
            yield from _ranged(type(value), key + ".")
        elif f.metadata.get("gt") is not None or f.metadata.get("ge") is not None:
            yield key, f


RANGED = dict(_ranged())


def test_the_schema_declares_ranges_where_they_matter():
    for key in ("simulation.duration", "simulation.control_rate", "controller.adp.R", "controller.adp.Q",
                "controller.ftc.R", "controller.baseline.Lambda", "noise.q", "filter.v", "simulation.max_torque"):
        assert key in RANGED
    assert len(RANGED) >= 50


@pytest.mark.parametrize("key", sorted(RANGED))
def test_a_value_out_of_range_names_its_key(key):
    f = RANGED[key]
    bound = f.metadata["gt"] if f.metadata.get("gt") is not None else f.metadata["ge"]
    bad = bound if f.metadata.get("gt") is not None else bound - 1
    if f.type in ("int", int):
        bad = int(bad)
    with pytest.raises(ScenarioError, match="^scenario: " + re.escape(key) + " = .* is out of range"):
        with_overrides(Scenario(), {key: bad})
    if f.metadata.get("vector"):
        with pytest.raises(ScenarioError, match="is out of range"):
            with_overrides(Scenario(), {key: [bound + 1.0, bad]})


def test_python_construction_is_checked_too():
    from ftpf.scenario import ADPParams

    with pytest.raises(ScenarioError, match=r"ADPParams\.R = 0.0 is out of range"):
        ADPParams(R=0)


@pytest.mark.parametrize("overrides,message", [
    ({"simulation.duration": 0.0015}, "is 1.5 control ticks: a run needs at least 2"),
    ({"simulation.control_rate": 0.01, "simulation.duration": 60.0}, "is 0.6 control ticks"),
    ({"filter.v": 500.0}, "filter.v = 500.0 Hz is not below the Nyquist frequency 500 Hz"),
    ({"filter.q": [1.0, 900.0]}, "filter.q = (1.0, 900.0) Hz is not below the Nyquist"),
    ({"controller.adp.p_min": 300.0}, "controller.adp.p_min = 300 is not below controller.adp.p_max = 200"),
    ({"controller.adp.g_min": 20.0}, "controller.adp.g_min = 20 is not below controller.adp.g_max = 10"),
    ({"name": "../elsewhere"}, "name = '../elsewhere' cannot name a folder"),
    ({"name": ""}, "name = '' cannot name a folder"),
    ({"simulation.duration": 1e12}, "the run would need about"),
])
def test_settings_that_join_fields_are_checked_first(overrides, message):
    scenario = ftpf.load_scenario("paper-a", overrides)
    with pytest.raises(ScenarioError, match=message.replace("(", r"\(").replace(")", r"\)")):
        build(scenario)


def test_a_fault_after_the_end_is_said_when_run(caplog):
    caplog.set_level(logging.WARNING, logger="ftpf.scenario")
    scenario = ftpf.load_scenario("paper-b", {"simulation.duration": 0.05})
    build(scenario)
    assert "never fire" not in caplog.text  # a build alone (a campaign's check) says nothing
    ftpf.simulate(scenario)
    assert "faults[0] (onset 30 s) never fires: the run ends at 0.05 s" in caplog.text
    caplog.clear()
    ftpf.simulate(ftpf.with_overrides(scenario, {"faults": [{"kind": "step", "joint": 0, "value": 1.0,
                                                             "onset": 0.01}]}))
    assert "never fire" not in caplog.text


def test_q0_is_one_angle_per_joint_or_a_unit_configuration():
    """On a robot with a continuous joint (nq = 3, nv = 2) q0 is taken as two angles or as the
    configuration, whose (cos, sin) pair must be unit length."""
    import numpy as np

    from ftpf.run.build import posture_configuration

    from ..model.test_validation import urdf

    robot = ftpf.Robot.from_urdf_string(urdf().replace('name="j2" type="revolute"', 'name="j2" type="continuous"'))
    assert (robot.nq, robot.nv) == (3, 2)
    np.testing.assert_allclose(posture_configuration(robot, [0.3, 0.5]), [0.3, np.cos(0.5), np.sin(0.5)])
    np.testing.assert_allclose(posture_configuration(robot, [0.3, 0.6, 0.8]), [0.3, 0.6, 0.8])
    with pytest.raises(ScenarioError, match=r"reference.q0\[1:3\] = .* of joint 'j2' has norm 1.2, not 1"):
        posture_configuration(robot, [0.3, 1.2, 0.0])
    with pytest.raises(ScenarioError, match="reference.q0 has 4 values, the robot has nv = 2 joints \\(nq = 3\\)"):
        posture_configuration(robot, [0.0] * 4)


def test_a_negative_desired_force_is_said_when_run(caplog):
    caplog.set_level(logging.WARNING, logger="ftpf.scenario")
    ftpf.simulate(ftpf.load_scenario("paper-b", {"simulation.duration": 0.02, "reference.f_d": -2.0}))
    assert "reference.f_d = -2 < 0 asks the tool to pull on the surface" in caplog.text


@pytest.mark.parametrize("key,value,message", [
    ("simulation.gravity", ["a", "b", "c"], "simulation.gravity[0] = 'a' must be a number"),
    ("environment.normal", [1.0, None, 0.0], "environment.normal[1] = None must be a number"),
    ("reference.q0", [0.1, float("nan")], "reference.q0[1] = nan must be a finite number"),
    ("controller.adp.W0", "big", "controller.adp.W0 = 'big' must be a list"),
])
def test_number_lists_are_numbers(key, value, message):
    with pytest.raises(ScenarioError, match=re.escape(message)):
        with_overrides(Scenario(), {key: value})


def test_one_robot_source():
    """Two sources in one scenario are an error; an override of one source replaces the
    robot (the file's other source is cleared); no source is the paper's arm."""
    from ftpf.run.build import robot_from_spec
    from ftpf.scenario import scenario_from_dict

    both = scenario_from_dict({"robot": {"assembly": "planar_3", "example": "ur5"}})
    with pytest.raises(ScenarioError, match=re.escape("robot.assembly = 'planar_3' and robot.example = 'ur5' "
                                                      "are both set")):
        build(both)
    moved = with_overrides(ftpf.load_scenario("paper-a"), {"robot.example": "ur5"})
    assert (moved.robot.assembly, moved.robot.example) == ("", "ur5")
    kept = with_overrides(ftpf.load_scenario("paper-a"), {"robot.example": "ur5", "robot.assembly": "planar_3"})
    with pytest.raises(ScenarioError, match="are both set"):
        build(kept)
    assert robot_from_spec(Scenario().robot).nv == 2 and Scenario().robot.assembly == ""


def _leaves(cls=Scenario, prefix=""):
    """(dotted key, field, default) of every scenario key (internal fields are no keys)."""
    from ftpf.settings.fields import is_internal

    defaults = cls()
    for f in dataclasses.fields(cls):
        if is_internal(f):
            continue
        value = getattr(defaults, f.name)
        if dataclasses.is_dataclass(value):
            yield from _leaves(type(value), f"{prefix}{f.name}.")
        else:
            yield f"{prefix}{f.name}", f, value


LEAVES = {key: (f, default) for key, f, default in _leaves()}


def _wrong_type(f, default):
    if f.metadata.get("joint"):
        return 1.5
    if isinstance(default, bool):
        return "yes"
    if isinstance(default, (int, float)):
        return "x"
    if isinstance(default, str):
        return 3
    return "x"  # a tuple field given a string


@pytest.mark.parametrize("key", sorted(LEAVES))
def test_every_key_refuses_a_value_of_the_wrong_type_naming_it(key):
    f, default = LEAVES[key]
    bad = _wrong_type(f, default)
    with pytest.raises(ScenarioError, match="^scenario: " + re.escape(key) + r"(\[0\])? = "):
        with_overrides(Scenario(), {key: bad})


CHOICES = {key: f.metadata["choices"] for key, (f, _) in LEAVES.items() if f.metadata.get("choices")}


def test_the_named_settings_declare_their_choices():
    assert {"environment.kind", "reference.kind", "controller.kind", "controller.mode", "controller.model",
            "controller.adp.gain_scaling", "controller.baseline.gain_scaling", "simulation.integrator",
            "simulation.backend", "simulation.effort_limits"} <= set(CHOICES)


@pytest.mark.parametrize("key", sorted(CHOICES))
def test_a_misspelt_choice_names_its_key_and_the_choices(key):
    bad = CHOICES[key][-1] + "x"
    with pytest.raises(ScenarioError, match=re.escape(f"{key} = '{bad}' is not one of {list(CHOICES[key])}")):
        with_overrides(Scenario(), {key: bad})


def test_the_controller_gains_are_their_params():
    """One definition per setting: [controller.adp] and [controller.baseline] are the
    controllers' own params (no twin spec classes), checked when made in Python too."""
    from ftpf.control.adp import ADPParams
    from ftpf.control.baseline import BaselineParams

    assert type(Scenario().controller.adp) is ADPParams and type(Scenario().controller.baseline) is BaselineParams
    with pytest.raises(ScenarioError, match=re.escape("BaselineParams.gain_scaling = 'inertai' is not one of")):
        BaselineParams(gain_scaling="inertai")
    with pytest.raises(ScenarioError, match="ADPParams.k_eq = 'x' must be a number"):
        ADPParams(k_eq="x")
