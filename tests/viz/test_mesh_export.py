"""A user's robot with meshes in the HTML export: its STL and OBJ files (a relative path and a
``package://`` one) are embedded in the page, which draws them in Chromium once their folder is
deleted; a mesh gone before the page is written is a VisualizationError naming it."""

from __future__ import annotations

import json
import shutil
import struct

import numpy as np
import pytest

import ftpf
from ftpf.cli import main
from ftpf.errors import ModelError, VisualizationError
from ftpf.scenario import load_scenario

from .test_visualization import _screenshot, needs_chromium

pytest.importorskip("meshcat")

from ftpf import viz as V  # noqa: E402

#: The two links' colours in the URDF: a hue nothing else in the scene has (the surface's tan
#: has that of the orange at a third of its saturation).
ORANGE, VIOLET = (1.0, 0.5, 0.0), (0.5, 0.0, 1.0)
#: Pixels a link 1 m x 0.1 m covers in an 800 x 600 picture of this scene: 2200 to 3000; the
#: base's axes (its x axis is an orange line) under 50.
LINK_PIXELS = 800

_CUBE = [(x, y, z) for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)]
_FACES = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1),
          (2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3)]  # outward, counter-clockwise


def _write_stl(path) -> None:
    """A unit cube centred on its origin, as binary STL (its normals outward)."""
    with open(path, "wb") as f:
        f.write(b"ftpf test cube".ljust(80, b"\0") + struct.pack("<I", len(_FACES)))
        for face in _FACES:
            a, b, c = (np.array(_CUBE[i]) for i in face)
            n = np.cross(b - a, c - a)
            f.write(struct.pack("<3f", *(n / np.linalg.norm(n))))
            for p in (a, b, c):
                f.write(struct.pack("<3f", *p))
            f.write(b"\0\0")


def _write_obj(path) -> None:
    """The same cube as Wavefront OBJ."""
    lines = [f"v {x} {y} {z}" for x, y, z in _CUBE] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in _FACES]
    path.write_text("\n".join(lines) + "\n")


def _urdf(stl: str, obj: str) -> str:
    inertial = ('<inertial><mass value="1"/><origin xyz="0.5 0 0"/>'
                '<inertia ixx="0.01" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial>')

    def link(name, mesh, colour):
        return (f'<link name="{name}">{inertial}<visual><origin xyz="0.5 0 0"/><geometry>'
                f'<mesh filename="{mesh}" scale="1 0.1 0.1"/></geometry>'
                f'<material name="{name}_colour"><color rgba="{" ".join(map(str, colour))} 1"/></material>'
                '</visual></link>')

    joint = '<joint name="{}" type="revolute"><parent link="{}"/><child link="{}"/>{}<axis xyz="0 0 1"/>' \
            '<limit lower="-3" upper="3" effort="100" velocity="10"/></joint>'
    return ('<robot name="mesh_arm"><link name="base"/>' + link("l1", stl, ORANGE) + link("l2", obj, VIOLET)
            + '<link name="tool"/>' + joint.format("j1", "base", "l1", "")
            + joint.format("j2", "l1", "l2", '<origin xyz="1 0 0"/>')
            + '<joint name="j_tool" type="fixed"><parent link="l2"/><child link="tool"/><origin xyz="1 0 0"/></joint>'
            + "</robot>")


@pytest.fixture
def mesh_robot(tmp_path):
    """(folder, URDF) of a planar two-link arm in ``folder/arm``: link 1 an STL named by a path
    relative to the URDF, link 2 an OBJ named by ``package://arm/...``."""
    folder = tmp_path / "robot"
    (folder / "arm" / "meshes").mkdir(parents=True)
    _write_stl(folder / "arm" / "meshes" / "link.stl")
    _write_obj(folder / "arm" / "meshes" / "link.obj")
    urdf = folder / "arm" / "arm.urdf"
    urdf.write_text(_urdf("meshes/link.stl", "package://arm/meshes/link.obj"))
    return folder, urdf


def _run(urdf, tmp_path):
    """A 50 ms run of the arm pressing on a wall through its tool, saved."""
    scenario = load_scenario("planar-3-wall", {"robot.assembly": "", "robot.urdf": str(urdf),
                                               "reference.q0": [0.3, 0.8], "simulation.duration": 0.05})
    result = ftpf.simulate(scenario)
    path = result.save(tmp_path / "runs" / "mesh-arm.npz")
    return result, path


def _meshes(commands) -> dict[str, str]:
    """{meshcat path: mesh format} of the mesh files the commands hold."""
    return {c["path"].rsplit("/", 1)[-1]: g["format"] for c in commands if c["type"] == "set_object"
            for g in c["object"].get("geometries", []) if g.get("type") == "_meshfile"}


def _pixels_of(img, colour) -> int:
    """Pixels of ``colour``'s hue at its full saturation, under any lighting."""
    import matplotlib.colors

    hsv = matplotlib.colors.rgb_to_hsv(img)
    hue = matplotlib.colors.rgb_to_hsv(np.array(colour))[0]
    return int(((np.abs(hsv[..., 0] - hue) < 0.03) & (hsv[..., 1] > 0.8) & (hsv[..., 2] > 0.3)).sum())


@needs_chromium
def test_the_page_draws_a_user_robots_meshes_with_their_folder_deleted(mesh_robot, tmp_path):
    folder, urdf = mesh_robot
    _, saved = _run(urdf, tmp_path)
    html = V.export_html(ftpf.Result.load(saved), tmp_path / "page" / "mesh-arm.html")
    shutil.rmtree(folder)  # the URDF and its meshes: the page has nothing beside it
    text = html.read_text()
    assert str(folder) not in text and "link.stl" not in text
    commands = V.decode_html(text)
    assert _meshes(commands) == {"l1_0": "stl", "l2_0": "obj"}
    img = _screenshot(html, tmp_path, "#t=0.03")
    drawn = {name: _pixels_of(img, c) for name, c in (("stl", ORANGE), ("obj", VIOLET))}
    assert min(drawn.values()) > LINK_PIXELS, drawn
    # the check sees the meshes themselves: the same page without them has neither colour
    bare = [c for c in commands if not (c["type"] == "set_object" and c["path"].endswith(("/l1_0", "/l2_0")))]
    clock = text.split("var ftpfClock = ", 1)[1].split(";\n", 1)[0]
    without = tmp_path / "page" / "without-meshes.html"
    without.write_text(V.scene_html(bare, clock=json.loads(clock)))
    img = _screenshot(without, tmp_path, "#t=0.03")
    assert max(_pixels_of(img, c) for c in (ORANGE, VIOLET)) < LINK_PIXELS / 4


def test_a_mesh_gone_before_the_page_is_written_is_named(mesh_robot, tmp_path, capsys):
    folder, urdf = mesh_robot
    result, saved = _run(urdf, tmp_path)
    (folder / "arm" / "meshes" / "link.obj").unlink()
    # the robot this process loaded for the run (the URDF unchanged): its mesh is gone since
    with pytest.raises(VisualizationError) as gone:
        V.export_html(result, tmp_path / "a.html")
    assert gone.value.where == str(urdf)
    assert "link.obj of the visual 'l2_0' is gone since the robot was loaded" in gone.value.what
    assert "put the mesh file back" in gone.value.hint
    # read again from the file (another process, ftpf view): pinocchio's lookup fails, named
    from ftpf.run.build import _cached_robot

    _cached_robot.cache_clear()
    with pytest.raises(VisualizationError) as missing:
        V.export_html(result, tmp_path / "b.html")
    assert missing.value.where == str(urdf)
    assert ("mesh file 'package://arm/meshes/link.obj' (link 'l2' visual) is not found in"
            in missing.value.what), missing.value.what
    assert "put the URDF and its meshes back" in missing.value.hint
    # the URDF gone too (the run's own copy is used): the same words, from the command line
    shutil.rmtree(folder)
    _cached_robot.cache_clear()
    assert main(["view", str(saved), "--html", str(tmp_path / "c.html")]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"error: {urdf}: the run's robot cannot be drawn: mesh file 'meshes/link.stl' "
                          "(link 'l1' visual) is not found in"), err
    assert err.count("\n") == 1 and "Traceback" not in err and ". Hint: " in err
    assert not (tmp_path / "c.html").exists()


def test_a_missing_mesh_names_the_link_and_the_folders(mesh_robot):
    folder, urdf = mesh_robot
    (folder / "arm" / "meshes" / "link.stl").unlink()
    with pytest.raises(ModelError) as missing:
        ftpf.Robot.from_urdf(urdf)
    assert missing.value.where == str(urdf)
    assert missing.value.what.startswith("mesh file 'meshes/link.stl' (link 'l1' visual) is not found in ")
    assert str(urdf.parent) in missing.value.what and "package_dirs=" in missing.value.hint
