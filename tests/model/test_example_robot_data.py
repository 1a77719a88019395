"""Every arm of example-robot-data loads, passes the checks of ``ftpf check`` and runs a short
closed loop holding a pose on a table (docs/robots.md: the list, the rule for "arm", the
results and the models left out)."""

from __future__ import annotations

import logging

import numpy as np
import pytest

import ftpf
from ftpf.model.properties import check_dynamics
from ftpf.run.build import robot_from_spec
from ftpf.scenario import RobotSpec

#: The arms of example-robot-data 5.0: a fixed base and one serial chain to the tool, a gripper
#: at its end allowed (docs/robots.md). Left out: bravo7_gripper, whose two finger links have no
#: <inertial> (the finger joints move no mass, so M(q) is singular: a ModelError names the link;
#: bravo7_no_ee is the same arm without the gripper).
ARMS = (
    "asr_twodof", "bravo7_no_ee", "double_pendulum", "double_pendulum_continuous", "double_pendulum_simple",
    "finger_edu", "kinova", "panda", "panda_collision", "so100", "so101", "talos_arm",
    "ur3", "ur3_gripper", "ur3_limited", "ur5", "ur5_gripper", "ur5_limited", "ur10", "ur10_limited",
    "xarm7", "z1",
)

_UR = (0.0, -1.2, 1.5, -1.9, -1.57, 0.0)  # the posture of the shipped ur5-table-line
_PANDA = dict(q0=(0.0, 0.3, 0.0, -2.0, 0.0, 2.3, 0.8),  # panda-table-line: fingers locked
              lock=("panda_finger_joint1", "panda_finger_joint2"))

#: (nq, nv) as ftpf loads each arm, and its hold pose: q0 (one angle per joint, inside the
#: limits, away from postures where the tool cannot move along the plane normal), joints
#: locked, the table's normal (the 2-joint asr_twodof turns about vertical axes: a wall).
HOLD = {
    "asr_twodof": ((2, 2), dict(q0=(0.3, 0.8), normal=(1.0, 0.0, 0.0))),
    "bravo7_no_ee": ((9, 6), dict(q0=(0.0, 2.3, 1.06, 1.57, 1.57, 1.53))),
    "double_pendulum": ((2, 2), dict(q0=(0.3, 0.5))),
    "double_pendulum_continuous": ((4, 2), dict(q0=(0.3, 0.5))),
    "double_pendulum_simple": ((2, 2), dict(q0=(0.3, 0.5))),
    "finger_edu": ((3, 3), dict(q0=(0.0, 0.6, -1.2))),
    "kinova": ((9, 6), dict(q0=(0.0, 2.9, 1.3, -2.07, 1.4, 0.0))),
    "panda": ((9, 9), _PANDA),
    "panda_collision": ((9, 9), _PANDA),
    "so100": ((6, 6), dict(q0=(0.0, 1.0, -1.0, 0.5, 0.0, 0.5))),
    "so101": ((6, 6), dict(q0=(0.0, 0.5, 0.5, 0.5, 0.0, 0.5))),
    "talos_arm": ((7, 7), dict(q0=(0.4, 0.2, -1.2, 0.2, 0.3, 0.1, -0.5))),
    "xarm7": ((7, 7), dict(q0=(0.0, 0.3, 0.0, 1.0, 0.0, 0.7, 0.0))),
    "z1": ((7, 7), dict(q0=(0.0, 1.0, -1.2, 0.3, 0.2, 0.0, -0.5))),
    **{name: ((6, 6), dict(q0=_UR)) for name in ARMS if name.startswith("ur")},
}

DURATION = 0.3  # s at 1 kHz; the fault from half of it


def hold_scenario(name: str, duration: float = DURATION):
    """The shipped ur5-table-line (ADP corrected, inertia scaling, a plane through the tool,
    f_d = 5 N, 0.02 rad initial offset, a 5 N·m step on joint 1) on ``name``, holding its pose,
    the fault moved into the run."""
    pose = HOLD[name][1]
    return ftpf.load_scenario("ur5-table-line", overrides={
        "name": f"{name}-hold", "simulation.duration": duration,
        "robot": {"example": name, "lock": list(pose.get("lock", ()))},
        "environment": {"kind": "plane", "normal": list(pose.get("normal", (0.0, 0.0, -1.0))), "through_tool": True},
        "reference.kind": "hold", "reference.q0": list(pose["q0"]),
        "faults": [{"kind": "step", "joint": 1, "value": 5.0, "onset": duration / 2}]})


def test_every_arm_has_a_hold_pose():
    assert set(HOLD) == set(ARMS)


@pytest.mark.parametrize("name", ARMS)
def test_arm_passes_the_checks_and_holds_a_pose(name):
    (nq, nv), _ = HOLD[name]
    robot = robot_from_spec(RobotSpec(assembly="", example=name))  # what ftpf check example:NAME loads
    assert (robot.nq, robot.nv) == (nq, nv)
    assert robot.model.joints[1].shortname() != "JointModelFreeFlyer"
    failed = [r for r in check_dynamics(robot, samples=5, seed=0) if not r.passed]
    assert not failed, failed
    scenario = hold_scenario(name)
    result = ftpf.simulate(scenario)
    assert result.success, result.message
    assert result.t[-1] == pytest.approx(DURATION)
    for array in (result.q, result.v, result.tau, result.f_c, result.fault_hat, result.phi):
        assert np.all(np.isfinite(array))
    assert np.max(np.abs(result.phi)) < 1e-6
    assert "position limits" not in result.message  # every hold pose is inside the limits


def test_ftpf_check_command_on_an_example_arm(capsys):
    from ftpf.cli import main

    assert main(["check", "example:ur5"]) == 0
    assert "all checks hold" in capsys.readouterr().out


def test_so_arms_have_the_fixed_base_of_their_urdf():
    """example-robot-data loads so100 and so101 on a free-flyer; ftpf gives the arm its URDF
    describes: six joints on a fixed base, with the meshes (ftpf.model.robot._EXAMPLE_FIXED_BASE)."""
    robot = robot_from_spec(RobotSpec(assembly="", example="so100"))
    assert robot.joint_names == ["shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex", "wrist_roll", "gripper"]
    assert robot.source == "example-robot-data:so100" and robot.name == "so100"
    assert len(robot.visual_model.geometryObjects) == 13  # as example-robot-data's model has them
    assert "<robot" in robot.to_urdf()


EMPTY_RANGE = """<?xml version="1.0"?>
<robot name="pendulum">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0 0 0.5"/><mass value="1"/>
    <inertia ixx="0.08" iyy="0.08" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="1 0 0"/>
    <limit {limit} effort="5" velocity="1"/></joint>
</robot>"""


def test_an_empty_position_range_is_read_as_no_limit_and_said(caplog):
    """lower = upper (both 0 when left out, as in example-robot-data's double pendulums): ftpf
    check samples the joint over [-pi, pi], not at that one value, and a run is not out of its
    limits from the first tick; a real range is kept."""
    from ftpf.run.violations import joint_limit_violation

    with caplog.at_level(logging.WARNING, logger="ftpf.model.robot"):
        robot = ftpf.Robot.from_urdf_string(EMPTY_RANGE.format(limit='lower="0" upper="0"'))
    assert "joints ['j1'] declare no position range (lower = upper = 0)" in caplog.text
    assert "no position limit" in caplog.text
    rng = np.random.default_rng(0)
    samples = np.array([robot.random_configuration(rng) for _ in range(20)])
    assert samples.min() < -1.0 and samples.max() > 1.0 and np.all(np.abs(samples) <= np.pi)
    t, q = np.array([0.0, 1.0]), np.array([[0.3], [-2.0]])
    assert joint_limit_violation(t, q, robot.model.lowerPositionLimit, robot.model.upperPositionLimit) is None
    assert robot.with_gravity((0, 0, -9.81)).model.upperPositionLimit[0] > 1e300  # kept by the copies
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="ftpf.model.robot"):
        ranged = ftpf.Robot.from_urdf_string(EMPTY_RANGE.format(limit='lower="-1" upper="2"'))
    assert "position range" not in caplog.text
    assert (ranged.model.lowerPositionLimit[0], ranged.model.upperPositionLimit[0]) == (-1.0, 2.0)


def test_the_double_pendulum_is_checked_away_from_zero():
    robot = robot_from_spec(RobotSpec(assembly="", example="double_pendulum"))
    rng = np.random.default_rng(0)
    q = np.array([robot.random_configuration(rng) for _ in range(5)])
    assert np.all(np.abs(q) > 1e-3) and np.ptp(q) > 1.0  # not all at q = 0, the URDF's lower = upper
