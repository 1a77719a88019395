"""Robots built in memory run as they are: an arm from ``ftpf.assemble`` (recorded by its modules
and kit), one from a URDF string (by its text), and the saved run replays and re-runs from another
folder; a model changed after it was built is refused, naming what changed."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

import ftpf
from ftpf.cli import main
from ftpf.errors import AssemblyError, ScenarioError
from ftpf.model.kit import default_robots_dir
from ftpf.results import ARRAY_NAMES

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")

#: Kit chains of 2, 3 and 4 joints, and a posture of each (rad) with the tool clear of the base.
CHAINS = {
    2: (["base", "joint_z", "link_1m", "joint_z", "link_0.5m", "tool"], (0.3, 0.8)),
    3: (["base", "joint_z", "link_1m", "joint_z", "link_0.5m", "joint_z", "link_0.5m", "tool_gripper"],
        (0.3, 0.8, 0.6)),
    4: (["base", "joint_z", "link_1m", "joint_z", "link_0.5m", "joint_z", "link_0.5m", "joint_z", "link_0.25m",
         "tool"], (0.3, 0.8, 0.6, 0.4)),
}


def _objects(robot, q0, *, duration=1.0, **kw):
    """The objects of a short run: a wall x = const through the tool at q0, holding q0 with
    5 N, a 5 N·m step on joint 0 halfway, the ftc mode (inertia-scaled gains: the light distal
    links of the 4-joint arm)."""
    x = robot.frame_placement(np.array(q0)).translation[0]
    return dict(environment=ftpf.Plane(robot, normal=[1, 0, 0], offset=x),
                reference=ftpf.ReferenceSpec(kind="hold", q0=q0, f_d=5.0, initial_offset=0.02),
                faults=[ftpf.make_fault("step", joint=0, value=5.0, onset=duration / 2)],
                controller=ftpf.ADP(mode="ftc", gain_scaling="inertia"), duration=duration, **kw)


def _kit(folder):
    """A folder of one module of the user's, ``rod`` (the kit's 1 m link under another name)."""
    folder.mkdir()
    shutil.copy(default_robots_dir() / "modules" / "link_1m.urdf", folder / "rod.urdf")
    (folder / "modules.toml").write_text('[rod]\nfile = "rod.urdf"\nkind = "link"\n'
                                         'in = { link = "in", type = "flange-63" }\n'
                                         'out = { link = "out", type = "flange-63" }\n')
    return folder


def _same(a, b):
    for name in ARRAY_NAMES:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


@pytest.mark.parametrize("n", [3, 2])
def test_an_assembled_arm_runs_and_its_run_replays_and_reruns_from_another_folder(n, tmp_path, monkeypatch, capsys):
    from ftpf import viz

    chain, q0 = CHAINS[n]
    here, there = tmp_path / "made", tmp_path / "elsewhere"
    here.mkdir(), there.mkdir()
    monkeypatch.chdir(here)
    arm = ftpf.assemble(chain)
    first = ftpf.simulate(arm, **_objects(arm, q0))
    assert first.success and first.q.shape[1] == n
    assert np.max(np.abs(first.e_q[-1])) < 3e-3  # rad: back on the posture after the fault (measured 2e-4, 8e-4)
    robot = first.scenario["robot"]
    assert (robot["modules"], robot["module_dirs"], robot["urdf"], robot["assembly"]) == (chain, [], "", "")
    assert first.robot_urdf == ""  # the shipped kit goes by name, as the shipped assemblies do
    saved = first.save(here / "arm.npz")

    monkeypatch.chdir(there)
    loaded = ftpf.Result.load(saved)
    _same(ftpf.simulate(ftpf.scenario.from_result(loaded)), first)
    assert viz.build_scene(loaded).surface.kind == "plane"
    assert main(["view", str(saved), "--html", str(there / "arm.html")]) == 0
    assert main(["run", str(saved), "--out", str(there / "out"), "-q", "--no-plots"]) == 0
    _same(ftpf.Result.load(there / "out" / "adp-ftc.npz"), first)
    capsys.readouterr()


def test_an_arm_of_a_users_modules_keeps_its_robot_when_the_folder_is_gone(tmp_path, monkeypatch):
    """The kit's own folder is recorded by path, and the run keeps the URDF as it keeps a
    user's robot file: replayed after the folder moved, it is the same run."""
    kit = _kit(tmp_path / "my_modules")
    chain = ["base", "joint_z", "rod", "joint_z", {"module": "link_0.5m", "twist": np.pi}, "joint_z", "link_0.5m",
             "tool"]
    monkeypatch.chdir(tmp_path)
    arm = ftpf.assemble(chain, module_dirs=["my_modules"])
    first = ftpf.simulate(arm, **_objects(arm, (0.3, 0.8, 0.6), duration=0.3))
    robot = first.scenario["robot"]
    assert robot["module_dirs"] == [str(kit.resolve())]
    assert robot["modules"][4] == {"module": "link_0.5m", "twist": np.pi} and first.robot_urdf == arm.to_urdf()
    saved = first.save(tmp_path / "arm.npz")
    kit.rename(tmp_path / "moved")
    with pytest.raises(AssemblyError, match="module_dirs = 'moved' is one folder, not a list") as info:
        ftpf.assemble(chain, module_dirs="moved")
    assert info.value.hint == "write module_dirs=['moved']"
    _same(ftpf.simulate(ftpf.scenario.from_result(ftpf.Result.load(saved))), first)


def test_a_robot_from_a_urdf_string_is_recorded_by_its_text(tmp_path, monkeypatch):
    chain, q0 = CHAINS[4]
    text = ftpf.assemble(chain, name="from-a-string").to_urdf()
    robot = ftpf.Robot.from_urdf_string(text)
    first = ftpf.simulate(robot, **_objects(robot, q0, duration=0.3))
    assert first.success and first.scenario["name"] == "from-a-string"
    assert first.robot_urdf == text  # the one way a run keeps a robot it cannot name
    cached = first.scenario["robot"]["urdf"]
    assert ftpf.Robot.from_urdf(cached).to_urdf() == text
    saved = first.save(tmp_path / "string.npz")
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "elsewhere")
    Path(cached).unlink()  # another machine: the cache holds nothing yet
    _same(ftpf.simulate(ftpf.scenario.from_result(ftpf.Result.load(saved))), first)


def _edit_mass(model):
    model.inertias[2].mass *= 1.5


def _edit_placement(model):
    model.jointPlacements[2].translation = model.jointPlacements[2].translation + np.array([0.1, 0.0, 0.0])


def _edit_limit(model):
    model.upperPositionLimit[1] = 0.5


@pytest.mark.parametrize("n", [2, 3])
@pytest.mark.parametrize("edit,changed", [(_edit_mass, "joint 'joint2' body mass: "),
                                          (_edit_placement, "joint 'joint2' placement: "),
                                          (_edit_limit, "joint 'joint2' upper position limit: 0.5 vs ")])
def test_a_model_edited_after_it_was_built_is_refused_naming_what_changed(n, edit, changed):
    chain, q0 = CHAINS[n]
    for robot in (ftpf.assemble(chain), ftpf.Robot.from_urdf_string(ftpf.assemble(chain).to_urdf())):
        objects = _objects(robot, q0, duration=0.1)
        edit(robot.model)
        with pytest.raises(ScenarioError, match="differs from the robot its recorded source") as info:
            ftpf.simulate(robot, **objects)
        assert changed in str(info.value) and "cannot be recorded" in info.value.hint
        assert info.value.where == "ftpf.simulate"


def test_a_robot_file_changed_since_it_was_loaded_and_a_robots_own_gravity_are_refused(tmp_path):
    chain, q0 = CHAINS[2]
    path = tmp_path / "arm.urdf"
    ftpf.assemble(chain).to_urdf(path)
    robot = ftpf.Robot.from_urdf(path)
    path.write_text(path.read_text().replace('<mass value="1.0"/>', '<mass value="2.0"/>', 1))
    with pytest.raises(ScenarioError, match=f"robot.urdf = '{path}'.*joint 'joint1' body mass: 1 vs 2") as info:
        ftpf.simulate(robot, **_objects(robot, q0, duration=0.1))
    assert "load it again" in info.value.hint
    flat = ftpf.assemble(chain).with_gravity([0.0, 0.0, 0.0])
    with pytest.raises(ScenarioError, match=r"gravity: \[0\. 0\. 0\.\] vs") as info:
        ftpf.simulate(flat, **_objects(flat, q0, duration=0.1))
    assert info.value.hint.startswith("a robot's own gravity is not recorded: pass gravity=")
    assert ftpf.simulate(flat, **_objects(flat, q0, duration=0.1), gravity=[0.0, 0.0, 0.0]).success


def test_a_scenario_file_names_an_assembly_inline(tmp_path, monkeypatch):
    """``[robot] modules = [...]`` with ``module_dirs`` relative to the file; an override of
    another source replaces it; bad entries name their key, module and index."""
    chain, _ = CHAINS[3]
    kit = _kit(tmp_path / "kit")
    modules = ", ".join(f'"{m}"' for m in chain).replace('"link_1m"', '{ module = "rod", twist = 0.0 }')
    (tmp_path / "inline.toml").write_text(f'name = "inline"\n[robot]\nmodules = [{modules}]\nmodule_dirs = ["kit"]\n'
                                          '[simulation]\nduration = 0.01\n')
    monkeypatch.chdir(tmp_path.parent)
    scenario = ftpf.load_scenario(tmp_path / "inline.toml")
    assert scenario.robot.module_dirs == (str(kit.resolve()),)
    built = ftpf.build(ftpf.with_overrides(scenario, {"environment.kind": "plane", "environment.through_tool": True,
                                                      "reference.kind": "hold", "reference.q0": [0.3, 0.8, 0.6]}))
    assert built.robot.nv == 3 and [use.module for use in built.robot.modules][2] == "rod"
    assert ftpf.scenario_from_dict(ftpf.scenario_to_dict(scenario)) == scenario  # the saved form reads back
    moved = ftpf.with_overrides(scenario, {"robot.example": "ur5"})
    assert (moved.robot.modules, moved.robot.module_dirs, moved.robot.example) == ((), (), "ur5")
    with pytest.raises(ScenarioError, match=r"scenario: robot.modules\[1\] = 3 is neither a module name nor a table"):
        ftpf.with_overrides(scenario, {"robot.modules": ["base", 3]})
    with pytest.raises(ScenarioError, match="scenario: robot.modules = 'base' must be a list"):
        ftpf.RobotSpec(modules="base")
    with pytest.raises(AssemblyError, match=r"scenario \[robot\] modules, module 2: unknown module 'joint_q'"):
        ftpf.build(ftpf.with_overrides(scenario, {"robot.modules": ["base", "joint_z", "joint_q", "tool"]}))
    with pytest.raises(ScenarioError, match="robot.assembly = 'planar_3' and robot.modules = .* are both set"):
        ftpf.build(ftpf.with_overrides(scenario, {"robot.assembly": "planar_3", "robot.modules": chain}))
    with pytest.raises(ScenarioError, match="robot.module_dirs = .* without robot.modules") as info:
        ftpf.build(ftpf.scenario_from_dict({"robot": {"module_dirs": ["kit"]}}))
    assert "robot.modules" in info.value.hint
