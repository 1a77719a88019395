"""The Python-first API: objects in, Result out; joints by name or index; runs that stand on
their own (viewed and re-run from another folder); Result's conveniences."""

from __future__ import annotations

import importlib

import numpy as np
import pinocchio as pin
import pytest

import ftpf
from ftpf.cli import main
from ftpf.errors import FaultError, ScenarioError
from ftpf.results import ARRAY_NAMES

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")

Q0 = (0.0, -1.2, 1.5, -1.9, -1.57, 0.0)  # rad, the UR5's pose over the table (ur5-table-line)


def _same(a, b):
    for name in ARRAY_NAMES:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def test_every_public_name_is_exported_and_resolves():
    assert {"simulate", "Result", "ADP", "Baseline", "compose", "Robot", "Plane", "make_fault", "ReferenceSpec",
            "EnvironmentSpec", "ControllerSpec", "SimulationSpec", "load_campaign", "load_table"} <= set(ftpf.__all__)
    for name in ftpf.__all__:
        assert getattr(ftpf, name) is not None, name
    assert importlib.import_module("ftpf").__version__


def test_objects_in_give_the_run_the_same_scenario_file_gives():
    robot = ftpf.Robot.from_example("ur5")
    z = robot.frame_placement(Q0).translation[2]
    objects = ftpf.simulate(robot, environment=ftpf.Plane(robot, normal=[0, 0, -1], offset=-z),
                            reference=ftpf.ReferenceSpec(kind="hold", q0=Q0, f_d=5.0),
                            faults=[ftpf.make_fault("step", joint=1, value=5.0, onset=0.1)],
                            controller=ftpf.ADP(mode="corrected", gain_scaling="inertia"), duration=0.2)
    table = ftpf.scenario_from_dict({
        "name": "ur5", "robot": {"example": "ur5", "tool_frame": robot.tool_frame},
        "environment": {"kind": "plane", "normal": [0, 0, -1], "offset": -z},
        "reference": {"kind": "hold", "q0": list(Q0), "f_d": 5.0},
        "faults": [{"kind": "step", "joint": 1, "value": 5.0, "onset": 0.1}],
        "controller": {"adp": {"gain_scaling": "inertia"}}, "simulation": {"duration": 0.2}})
    assert objects.scenario == ftpf.scenario_to_dict(table)
    _same(objects, ftpf.simulate(table))


def test_objects_replace_parts_of_a_scenario():
    base = ftpf.load_scenario("paper-b", {"simulation.duration": 0.1})
    run = ftpf.simulate(base, controller=ftpf.Baseline(k_i=40.0), duration=0.05)
    assert run.scenario["controller"]["kind"] == "baseline" and run.scenario["controller"]["baseline"]["k_i"] == 40.0
    assert run.scenario["simulation"]["duration"] == 0.05 and run.scenario["environment"]["kind"] == "paper_b"


@pytest.mark.parametrize("kwargs,error,fragment", [
    ({"controller": {"adp": {"k_eq": -1.0}}}, ScenarioError, "controller.adp.k_eq = -1.0 is out of range"),
    ({"faults": [lambda t: 0.0]}, ScenarioError, r"faults\[0\] = .* is not a fault"),
    ({"environment": object()}, ScenarioError, "is not a plane, sphere, cylinder"),
    ({"duration": -1.0}, ScenarioError, "simulation.duration = -1.0 is out of range"),
    ({"frobnicate": 1}, ScenarioError, r"unknown key\(s\) \['frobnicate'\] in \[simulation\]"),
])
def test_bad_objects_name_what_is_wrong(kwargs, error, fragment):
    with pytest.raises(error, match=fragment):
        ftpf.simulate(ftpf.load_scenario("paper-b"), **kwargs)


@pytest.mark.parametrize("scenario,index,name", [("paper-b", 1, "joint2"), ("planar-3-wall", 2, "joint3")])
def test_a_joint_by_name_and_by_index_give_the_same_run(scenario, index, name):
    def run(joint):
        return ftpf.simulate(ftpf.load_scenario(scenario, {
            "simulation.duration": 0.3, "reference.offset_joint": joint,
            "faults": [{"kind": "step", "joint": joint, "value": 2.0, "onset": 0.1}]}))

    by_index, by_name = run(index), run(name)
    _same(by_index, by_name)
    assert np.all(by_index.fault[by_index.t >= 0.1, index] == 2.0)
    assert by_name.scenario["faults"][0]["joint"] == name  # the file's words are kept


def test_make_fault_takes_a_joint_name():
    robot = ftpf.load_assembly("paper_b")
    faults = ftpf.FaultSet.for_robot([ftpf.make_fault("bias", joint="joint2", value=1.0)], robot)
    assert faults.specs[0].joint == 1
    with pytest.raises(FaultError, match=r"faults\[0\].joint = 'elbow' is not a joint of the robot"):
        ftpf.FaultSet.for_robot([{"kind": "bias", "joint": "elbow", "value": 1.0}], robot)
    with pytest.raises(FaultError, match="is a name: the fault set needs the robot"):
        ftpf.FaultSet([ftpf.make_fault("bias", joint="joint2", value=1.0)], 2)


def test_an_unknown_joint_name_in_a_file_lists_the_joints():
    scenario = ftpf.load_scenario("paper-b", {"reference.offset_joint": "elbow"})
    with pytest.raises(ScenarioError, match="reference.offset_joint = 'elbow' is not a joint") as info:
        ftpf.run.build.build(scenario)
    assert "['joint1', 'joint2']" in info.value.hint


def test_a_run_saved_in_one_folder_is_viewed_and_rerun_from_another(tmp_path, monkeypatch, capsys):
    from ftpf import viz

    here, there = tmp_path / "made", tmp_path / "elsewhere"
    here.mkdir(), there.mkdir()
    ftpf.load_assembly("paper_b").to_urdf(here / "arm.urdf")
    (here / "wall.toml").write_text('name = "wall"\n[robot]\nurdf = "arm.urdf"\n'  # relative to this file
                                    '[environment]\nkind = "paper_b"\n[reference]\nkind = "paper_b"\nf_d = 10.0\n'
                                    '[simulation]\nduration = 0.2\n')
    monkeypatch.chdir(there)  # the scenario's robot resolves against its file, not here
    first = ftpf.simulate(ftpf.load_scenario(here / "wall.toml"))
    assert first.success and first.robot_urdf == (here / "arm.urdf").read_text()
    saved = first.save(here / "wall.npz")
    (here / "arm.urdf").rename(here / "moved.urdf")  # the robot's file is gone
    loaded = ftpf.Result.load(saved)
    again = ftpf.simulate(ftpf.scenario.from_result(loaded))
    for name in ARRAY_NAMES:
        np.testing.assert_array_equal(getattr(again, name), getattr(first, name), err_msg=name)
    scene = viz.build_scene(loaded)
    assert scene.surface.kind == "plane"
    assert main(["run", str(saved), "--out", str(there / "out"), "-q"]) == 0
    assert (there / "out" / "adp-corrected.npz").is_file()
    capsys.readouterr()


def test_e_q_is_on_the_manifold_when_nq_differs_from_nv(tmp_path):
    """The run stores its error on the manifold (the Result has no model), and the file keeps
    it; a result without it says how to get it."""
    from ..model.test_example_robot_data import hold_scenario

    result = ftpf.simulate(hold_scenario("double_pendulum_continuous", duration=0.1))
    assert result.q.shape[1] == 4 and result.v.shape[1] == 2
    model = ftpf.run.build.robot_from_spec(ftpf.scenario_from_dict(result.scenario).robot).model
    expected = np.array([pin.difference(model, qd, q) for qd, q in zip(result.q_d, result.q)])
    np.testing.assert_allclose(result.e_q, expected, atol=1e-15)
    assert np.max(np.abs(result.e_q)) > 0
    loaded = ftpf.Result.load(result.save(tmp_path / "run.npz"))
    np.testing.assert_array_equal(loaded.e_q, result.e_q)
    loaded.e_q_manifold = None
    with pytest.raises(ftpf.errors.DimensionError, match="nq != nv.*run it again"):
        loaded.e_q


def test_result_plot_gives_a_figure_or_a_png(tmp_path):
    result = ftpf.simulate(ftpf.load_scenario("paper-b", {"simulation.duration": 0.6}))
    fig = result.plot()
    assert len(fig.axes) == 4 and fig.axes[0].get_ylabel().startswith("max over joints")
    path = result.plot(tmp_path / "overview.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_progress_true_shows_a_bar(capsys):
    ftpf.simulate(ftpf.load_scenario("paper-b", {"simulation.duration": 0.2}), progress=True)
    assert "tick" in capsys.readouterr().err


@pytest.mark.parametrize("call,error,fragment", [
    (lambda: ftpf.simulate(None), ScenarioError, "no scenario: the first argument is None"),
    (lambda: ftpf.Robot.from_urdf(5), ftpf.errors.ModelError, "expected the path of a URDF file, got int 5"),
    (lambda: ftpf.Robot.from_urdf_string(b"<robot/>"), ftpf.errors.ModelError, "expected the URDF as text, got bytes"),
    (lambda: ftpf.Result.load(None), ftpf.errors.FtpfError, "expected the path of a result file, got NoneType"),
])
def test_a_wrong_kind_of_argument_is_an_error_not_a_typeerror(call, error, fragment):
    with pytest.raises(error, match=fragment):
        call()
