"""meshcat scenes, the self-contained HTML export and a real-browser check in headless Chromium."""

from __future__ import annotations

import base64
import re
import shutil
import subprocess
import sys

import numpy as np
import pytest

from ftpf.cli import main
from ftpf.closed_loop import simulate
from ftpf.errors import VisualizationError
from ftpf.scenario import paper_scenario, with_overrides

from .test_closed_loop import _hold_scenario

meshcat = pytest.importorskip("meshcat")
umsgpack = pytest.importorskip("umsgpack")

from ftpf import visualization as V  # noqa: E402


@pytest.fixture(scope="module")
def paper_a_result(tmp_path_factory):
    s = with_overrides(paper_scenario("a", duration=0.6), {"faults": [
        {"kind": "step", "joint": 1, "value": 1.0, "onset": 0.3}]})
    result = simulate(s)
    path = tmp_path_factory.mktemp("runs") / "adp-corrected.npz"
    result.save(path)
    return result, path


@pytest.fixture(scope="module")
def six_joint_result():
    return simulate(_hold_scenario("spatial_6", (0.2, -0.5, 1.0, 0.1, 0.8, 0.1), (0.0, 0.0, 1.0),
                                   duration=0.05))


def _objects(commands):
    return {c["path"] for c in commands if c["type"] == "set_object"}


@pytest.mark.parametrize("which", ["paper_a_result", "six_joint_result"])
def test_scene_holds_robot_surface_arrow(which, request):
    result = request.getfixturevalue(which)
    result = result[0] if isinstance(result, tuple) else result
    scene = V.build_scene(result)
    paths = _objects(scene.vis.window.commands)
    assert len(scene.robot_paths) == scene.robot.visual_model.ngeoms > 0
    for p in scene.robot_paths:
        assert f"/meshcat/{p}" in paths
    for p in ("environment/surface", "environment/desired_path", "force/arrow/shaft", "force/arrow/head"):
        assert f"/meshcat/{p}" in paths
    assert [f"/meshcat/faults/joint{j + 1}" in paths for j in scene.faulty] == [True] * len(scene.faulty)
    assert scene.faulty == [1]


def _decoded(html):
    blobs = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def test_html_is_self_contained_and_holds_the_frames(paper_a_result, tmp_path):
    result, _ = paper_a_result
    out = V.export_html(result, tmp_path / "run.html", fps=20.0)
    html = out.read_text()
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", html, re.I)
    assert "<link" not in html.lower() and "@import" not in html
    assert not re.search(r"""fetch\(\s*["'](?!data:)""", html)
    assert "MeshCat.Viewer" in html
    commands = _decoded(html)
    anims = [c for c in commands if c["type"] == "set_animation"]
    assert len(anims) == 1
    frames = len(np.arange(result.t[0], result.t[-1] + 1e-12, 1.0 / 20.0))
    clips = {a["path"]: a["clip"] for a in anims[0]["animations"]}
    link_clip = clips[f"/meshcat/{V.build_scene(result).robot_paths[-1]}"]
    times = {k["time"] for track in link_clip["tracks"] for k in track["keys"]}
    assert len(times) == frames
    marker = clips["/meshcat/faults/joint2"]["tracks"]
    scales = [k["value"][0] for t in marker if t["name"] == ".scale" for k in t["keys"]]
    assert min(scales) < 1e-3 and max(scales) == 1.0  # hidden before the fault, shown after


def test_view_cli_writes_html(paper_a_result, tmp_path, capsys):
    _, path = paper_a_result
    out = tmp_path / "v.html"
    assert main(["view", str(path), "--html", str(out), "--window", "0.1", "0.5"]) == 0
    assert out.is_file() and "wrote" in capsys.readouterr().out


def test_no_server_is_one_line_and_exit_1(paper_a_result, monkeypatch, capsys):
    _, path = paper_a_result

    def refuse(*a, **k):
        raise OSError("address in use")

    monkeypatch.setattr(meshcat, "Visualizer", refuse)
    assert main(["view", str(path)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "could not start" in err and err.count("\n") == 1


def test_without_meshcat_is_one_line(paper_a_result, monkeypatch, capsys):
    _, path = paper_a_result
    monkeypatch.setitem(sys.modules, "meshcat", None)
    with pytest.raises(VisualizationError, match="meshcat is not installed"):
        V.start_viewer()
    assert main(["view", str(path), "--html", "x.html"]) == 1
    assert "pip install meshcat" in capsys.readouterr().err


def _chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


def test_html_renders_in_headless_chromium(paper_a_result, tmp_path):
    browser = _chromium()
    if browser is None:
        print("SKIP reason: no chromium on this machine (.ci/run installs Debian's chromium)")
        pytest.skip("chromium is not installed (Debian package 'chromium'; .ci/run installs it)")
    result, _ = paper_a_result
    html = V.export_html(result, tmp_path / "run.html")
    shot = tmp_path / "shot.png"
    cmd = [browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           f"--user-data-dir={tmp_path / 'profile'}", "--window-size=800,600",
           "--virtual-time-budget=3000", f"--screenshot={shot}", html.as_uri()]
    subprocess.run(cmd, capture_output=True, timeout=120)
    assert shot.is_file(), "chromium wrote no screenshot"
    import matplotlib.image

    img = matplotlib.image.imread(shot)[..., :3]
    assert img.std() > 0.05  # not a blank page
    # the background, grid, surface and links are blue-grey: reddish pixels are the fault
    # marker, the tool and the force arrow, so the scene itself was drawn (measured: ~200)
    reddish = img[..., 0] > img[..., 2] + 0.15
    assert reddish.sum() > 50
