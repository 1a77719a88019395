"""Module kit, assembly into one URDF, round trips, example-robot-data robots."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

import ftpf
from ftpf.errors import AssemblyError, ModelError
from ftpf.model.properties import mass_matrix

from ..conftest import ASSEMBLIES

PAPER_CHAIN = ["base", "joint_z", "link_1m", "joint_z", "link_1m", "tool"]


def test_kit_has_the_modules_the_issue_asks_for():
    kit = ftpf.load_kit()
    kinds = {name: kit[name].kind for name in kit.names()}
    assert kinds["base"] == "base" and kinds["tool"] == "tool"
    assert {"joint_x", "joint_y", "joint_z"} <= {n for n, k in kinds.items() if k == "joint"}
    assert {"link_0.5m", "link_1m"} <= {n for n, k in kinds.items() if k == "link"}


@pytest.mark.parametrize("name,nv", [("paper_a", 2), ("paper_b", 2), ("planar_3", 3), ("planar_4", 4), ("spatial_6", 6)])
def test_shipped_assemblies_load(name, nv):
    robot = ftpf.load_assembly(ASSEMBLIES / f"{name}.toml")
    assert (robot.nq, robot.nv) == (nv, nv)
    assert robot.joint_names == [f"joint{i}" for i in range(1, nv + 1)]
    assert robot.tool_frame == "tcp" and robot.model.existFrame("tcp")
    assert robot.visual_model.ngeoms > 0 and robot.collision_model.ngeoms > 0


def test_shipped_name_resolves_like_the_path():
    a = ftpf.load_assembly("paper_a")
    assert a.to_urdf() == ftpf.load_assembly(ASSEMBLIES / "paper_a.toml").to_urdf()


def test_paper_arm_is_two_uniform_rods(paper_a):
    """l1 = l2 = 1 m, uniform 1 kg rods, COM at l/2, I_zz = m l^2/12, G = 0
    (docs/corrections.md#plant-parameters)."""
    data = paper_a.create_data()
    for q2 in (0.0, 0.7, np.pi / 3):
        q = np.array([0.3, q2])
        M = mass_matrix(paper_a.model, data, q)
        m, l = 1.0, 1.0
        m11 = m * l**2 / 3 + m * (l**2 + l**2 / 3 + l * l * np.cos(q2))
        m12 = m * (l**2 / 3 + l * l * np.cos(q2) / 2)
        np.testing.assert_allclose(M, [[m11, m12], [m12, m * l**2 / 3]], rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(pin.computeGeneralizedGravity(paper_a.model, data, q), 0, atol=1e-12)
    pin.framesForwardKinematics(paper_a.model, data, np.array([0.0, np.pi / 2]))
    np.testing.assert_allclose(data.oMf[paper_a.tool_frame_id].translation, [1, 1, 0], atol=1e-12)


@pytest.mark.parametrize("name", ["paper_a", "spatial_6"])
def test_urdf_round_trip_in_pinocchio_and_yourdfpy(name, tmp_path):
    robot = ftpf.load_assembly(ASSEMBLIES / f"{name}.toml")
    path = tmp_path / f"{name}.urdf"
    text = robot.to_urdf(path)
    assert path.read_text() == text
    plain = pin.buildModelFromUrdf(str(path))
    assert (plain.nq, plain.nv, list(plain.names)) == (robot.nq, robot.nv, list(robot.model.names))
    y = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False)
    assert y.num_actuated_joints == robot.nv
    assert sorted(y.actuated_joint_names) == sorted(robot.joint_names)
    # reload through yourdfpy's writer: the same model again
    again = pin.buildModelFromXML(y.write_xml_string().decode()
                                  if isinstance(y.write_xml_string(), bytes) else y.write_xml_string())
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = robot.random_configuration(rng)
        M = mass_matrix(robot.model, robot.create_data(), q)
        np.testing.assert_allclose(mass_matrix(plain, plain.createData(), q), M, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(mass_matrix(again, again.createData(), q), M, rtol=1e-12, atol=1e-14)
    reloaded = ftpf.Robot.from_urdf(path)
    assert reloaded.tool_frame == "tcp"


def test_twist_turns_the_next_module():
    flat = ftpf.assemble(PAPER_CHAIN)
    turned = ftpf.assemble(["base", "joint_z", "link_1m", {"module": "joint_z", "twist": np.pi / 2},
                            "link_1m", "tool"])
    q = np.array([0.0, np.pi / 2])
    for robot, expected in ((flat, [1, 1, 0]), (turned, [1, 0, 1])):
        data = robot.create_data()
        pin.framesForwardKinematics(robot.model, data, q)
        np.testing.assert_allclose(data.oMf[robot.tool_frame_id].translation, expected, atol=1e-12)


@pytest.mark.parametrize("chain,message", [
    (["base", "joint_q", "link_1m", "tool"], r"module 1: unknown module 'joint_q'.*known modules are \["),
    (["joint_z", "link_1m", "tool"], "no base"),
    (["base", "joint_z", "link_1m"], "no tool"),
    (["base", "link_1m", "tool"], "no joint at all"),
    (["base", "joint_z", "tool", "link_1m", "tool"], "connector mismatch between module 2 'tool' and module 3 'link_1m'"),
    (["base", "joint_z", "base", "link_1m", "tool"], "connector mismatch between module 1 'joint_z' and module 2 'base'"),
    (["base", "joint_z", "tool"], "carries no mass"),
    (["base", "joint_x", "joint_y", "joint_x", "tool_gripper"], "mass matrix is singular"),
    ([], "empty"),
    (["base", {"module": "joint_z", "spin": 1}, "link_1m", "tool"], "allowed keys"),
])
def test_assembly_mistakes_raise_assembly_error(chain, message):
    with pytest.raises(AssemblyError, match=message):
        ftpf.assemble(chain)


def test_connector_type_mismatch(tmp_path):
    (tmp_path / "odd.urdf").write_text((ASSEMBLIES.parent / "modules" / "link_1m.urdf").read_text()
                                       .replace('name="link_1m"', 'name="odd"'))
    (tmp_path / "modules.toml").write_text(
        '[odd_link]\nfile = "odd.urdf"\nkind = "link"\n'
        'in = { link = "in", type = "flange-40" }\nout = { link = "out", type = "flange-40" }\n')
    with pytest.raises(AssemblyError, match=r"module 2 'link_1m' \(out: flange-63\) and module 3 "
                                            r"'odd_link' \(in: flange-40\)"):
        ftpf.assemble(["base", "joint_z", "link_1m", "odd_link", "tool"], module_dirs=[tmp_path])


def test_assembly_file_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\nmodulez = ["base"]\n')
    with pytest.raises(AssemblyError, match=r"unknown keys \['modulez'\].*allowed keys"):
        ftpf.load_assembly(bad)
    bad.write_text('modules = "base"\n')
    with pytest.raises(AssemblyError, match="must be a list"):
        ftpf.load_assembly(bad)
    with pytest.raises(AssemblyError, match="not found.*shipped assemblies"):
        ftpf.load_assembly(tmp_path / "missing.toml")


@pytest.mark.parametrize("name,nq,nv", [("panda", 9, 9), ("ur5", 6, 6), ("kinova", 9, 6)])
def test_example_robot_data(name, nq, nv):
    robot = ftpf.Robot.from_example(name)
    assert (robot.nq, robot.nv) == (nq, nv)
    assert robot.model.existFrame(robot.tool_frame)
    assert "<robot" in robot.to_urdf()


def test_unknown_example_and_frame():
    with pytest.raises(ModelError, match="unknown example robot 'pandaa'.*panda"):
        ftpf.Robot.from_example("pandaa")
    robot = ftpf.assemble(PAPER_CHAIN)
    with pytest.raises(ModelError, match="unknown frame 'tpc'.*tcp"):
        robot.frame_id("tpc")


@pytest.mark.parametrize("chain", [["base", "joint_z", "link_1m", "joint_z", "link_0.5m", "tool"],
                                   ["base", "joint_z", "link_1m", "joint_y", "link_0.5m", "joint_x", "link_0.25m",
                                    "tool_gripper"]])
def test_an_assembled_urdf_is_cached_by_what_it_is_made_of(chain, tmp_path, monkeypatch):
    """The second assembly of a chain reads the first one's URDF (no yourdfpy), the same text;
    a changed module file or twist is another entry."""
    import shutil

    from ftpf.model import assembly
    from ftpf.model.kit import default_robots_dir

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    first = assembly.assembly_urdf(chain)
    entries = list((tmp_path / "cache" / "ftpf" / "assemblies").glob("*.urdf"))
    assert len(entries) == 1 and entries[0].read_text() == first[0]
    monkeypatch.setattr(assembly, "_write_urdf", lambda *a: pytest.fail("assembled again"))
    assert assembly.assembly_urdf(chain) == first
    monkeypatch.undo()
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    twisted = [chain[0], {"module": chain[1], "twist": 0.5}, *chain[2:]]
    assert assembly.assembly_urdf(twisted)[0] != first[0]
    kit = tmp_path / "kit"
    shutil.copytree(default_robots_dir() / "modules", kit)
    urdf = kit / f"{chain[2]}.urdf"
    urdf.write_text(urdf.read_text().replace("<robot", "<!-- changed -->\n<robot", 1))
    assembly.assembly_urdf(chain, kit=ftpf.model.kit.load_kit([kit]))
    assert len(list((tmp_path / "cache" / "ftpf" / "assemblies").glob("*.urdf"))) == 3


@pytest.mark.parametrize("name, nv", [("paper_a", 2), ("spatial_6", 6)])
def test_a_joint_is_shown_by_its_index_and_its_model_name(name, nv):
    """The kit names joints from 1 while every index is 0-based: labels carry both."""
    robot = ftpf.load_assembly(name)
    assert robot.nv == nv
    assert [robot.dof_label(j) for j in (0, nv - 1)] == [f"joint 0 ({robot.joint_of_dof(0)})",
                                                          f"joint {nv - 1} ({robot.joint_of_dof(nv - 1)})"]
    assert robot.dof_label(0) == "joint 0 (joint1)"
