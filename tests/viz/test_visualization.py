"""meshcat scenes, the self-contained HTML export, the live viewer's server, and real-browser
checks in headless Chromium (the tool drawn on the surface; a surface drawn at the scenario's
raw offset is caught)."""

from __future__ import annotations

import asyncio
import errno
import itertools
import json
import re
import shutil
import socket
import subprocess
import sys
import threading

import numpy as np
import pytest

from ftpf.cli import main
from ftpf.closed_loop import simulate
from ftpf.errors import VisualizationError
from ftpf.run.build import build
from ftpf.scenario import (
    load_scenario,
    paper_scenario,
    scenario_to_dict,
    with_overrides,
)

from ..run.test_closed_loop import _hold_scenario

meshcat = pytest.importorskip("meshcat")
umsgpack = pytest.importorskip("umsgpack")

from ftpf import viz as V  # noqa: E402
from ftpf.viz import scene as viz_scene  # noqa: E402
from ftpf.viz import server as viz_server  # noqa: E402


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


@pytest.fixture(scope="module")
def wall_result():
    """A planar 4R arm on a wall put through its tool (environment.through_tool), 0.3 s."""
    return simulate(load_scenario("planar-4-wall", {"simulation.duration": 0.3}))


def _objects(commands):
    return {c["path"] for c in commands if c["type"] == "set_object"}


def _last_transform(commands, path):
    m = [c["matrix"] for c in commands if c["type"] == "set_transform" and c["path"] == path][-1]
    return np.array(m).reshape(4, 4).T  # meshcat sends the matrix column-major


@pytest.mark.parametrize("which", ["paper_a_result", "six_joint_result"])
def test_scene_holds_robot_surface_arrow(which, request):
    result = request.getfixturevalue(which)
    result = result[0] if isinstance(result, tuple) else result
    scene = V.build_scene(result)
    paths = _objects(scene.vis.window.commands)
    assert len(scene.robot_paths) == scene.robot.visual_model.ngeoms > 0
    for p in scene.robot_paths:
        assert f"/meshcat/{p}" in paths
    for p in ("environment/surface", "environment/desired_path", "tool", "force/arrow/shaft", "force/arrow/head"):
        assert f"/meshcat/{p}" in paths
    assert f"{V.READOUT}/panel" in paths
    assert [f"/meshcat/faults/joint{j}" in paths for j in scene.faulty] == [True] * len(scene.faulty)
    assert scene.faulty == [1]


# ------------------------------------------------------------------ the environment the run used
@pytest.mark.parametrize("name", ["ur5-table-line", "planar-4-wall"])
def test_through_tool_plane_is_the_builders(name):
    """The viewer's plane is the builder's (through the tool at reference.q0), not the file's
    raw environment.offset."""
    scenario = load_scenario(name)
    assert scenario.environment.through_tool
    built = build(scenario).constraint
    mine = V.environment_constraint(scenario_to_dict(scenario))
    assert mine.offset == pytest.approx(built.offset, abs=1e-12)
    assert np.allclose(mine.normal, built.normal)
    assert abs(mine.offset - scenario.environment.offset) > 0.1  # the old drawing was this far off


def test_the_drawn_slab_face_passes_through_the_tool(wall_result):
    scene = V.build_scene(wall_result)
    s = scene.surface
    assert s.kind == "plane" and s.offset == pytest.approx(build(load_scenario(
        "planar-4-wall", {"simulation.duration": 0.3})).constraint.offset)
    T = _last_transform(scene.vis.window.commands, "/meshcat/environment/surface")
    face = T[:3, 3] - s.normal * (0.04 * scene.size / 2)  # the slab's centre is half its thickness in
    assert s.normal @ face == pytest.approx(s.offset, abs=1e-9)
    tool0 = viz_scene._tool_positions(scene.robot, wall_result.q_d[:1], scene.tool_id)[0]
    assert s.normal @ tool0 == pytest.approx(s.offset, abs=1e-6)


def test_a_planar_arm_is_seen_along_its_axis_and_a_spatial_one_is_not(wall_result, six_joint_result):
    planar = V.build_scene(wall_result)
    assert np.allclose(planar.planar_axis, [0.0, 0.0, 1.0])
    view = (planar.eye - planar.target) / np.linalg.norm(planar.eye - planar.target)
    assert view[2] > 0.999  # from above
    spatial = V.build_scene(six_joint_result)
    assert spatial.planar_axis is None
    view = (spatial.eye - spatial.target) / np.linalg.norm(spatial.eye - spatial.target)
    n = spatial.surface.normal_at(spatial.target)
    # on the robot's side of the surface (against the normal), ELEVATION_DEG above it
    assert np.degrees(np.arcsin(-view @ n)) == pytest.approx(V.ELEVATION_DEG, abs=1e-6)
    # the camera target is the tool path's centre, shifted to the origin (meshcat orbits about it)
    assert np.allclose(_last_transform(spatial.vis.window.commands, "/meshcat")[:3, 3], -spatial.target)


# ------------------------------------------------------------------ colours and readout
def test_colours_are_distinct_and_used(paper_a_result):
    colours = [V.SURFACE_COLOR, V.TOOL_COLOR, V.ARROW_COLOR, V.FAULT_COLOR, V.PATH_COLOR]
    assert len(set(colours)) == len(colours)
    scene = V.build_scene(paper_a_result[0])
    mats = {c["path"]: c["object"]["materials"][0]["color"] for c in scene.vis.window.commands
            if c["type"] == "set_object" and c["object"].get("materials")}
    assert mats["/meshcat/force/arrow/shaft"] == mats["/meshcat/force/arrow/head"] == V.ARROW_COLOR
    assert mats["/meshcat/faults/joint1"] == V.FAULT_COLOR != V.ARROW_COLOR
    assert mats["/meshcat/environment/surface"] == V.SURFACE_COLOR
    assert mats["/meshcat/tool"] == V.TOOL_COLOR


def _value_at(keys, frame):
    """The value of a discrete (boolean) track at ``frame``."""
    return [k["value"] for k in keys if k["time"] <= frame][-1]


def _readout_at(anims, frame, number):
    """The characters a digit widget shows at ``frame``, from the .visible tracks of its nodes."""
    places = {}
    for path, keys in anims.items():
        m = re.fullmatch(re.escape(f"{V.READOUT}/{number}/") + r"(\d+)/(\w+)", path)
        if m:
            place, ch = int(m.group(1)), m.group(2)
            places.setdefault(place, " ")
            if _value_at(keys, frame):
                places[place] = "-" if ch == "minus" else ch
    return "".join(places[p] for p in sorted(places))


def test_the_html_holds_a_readout_of_t_force_and_fault(paper_a_result, tmp_path):
    result, _ = paper_a_result
    html = V.export_html(result, tmp_path / "run.html", fps=20.0).read_text()
    commands = V.decode_html(html)
    paths = _objects(commands)
    for label in ("t_label", "t_unit", "f_label", "f_unit", "fd_label", "fault/0", "fault/1", "panel"):
        assert f"{V.READOUT}/{label}" in paths
    textures = [c for c in commands if c["type"] == "set_object" and c["path"].startswith(V.READOUT + "/")
                and c["object"].get("images")]
    assert textures and all(t["object"]["images"][0]["url"].startswith("data:image/png;base64,") for t in textures)
    anim = [c for c in commands if c["type"] == "set_animation"][0]
    tracks = {a["path"]: [k for t in a["clip"]["tracks"] if t["name"] == ".visible" for k in t["keys"]]
              for a in anim["animations"]}
    tracks = {p: k for p, k in tracks.items() if k}
    clock = json.loads(re.search(r"var ftpfClock = (\{.*?\});", html).group(1))
    frames = viz_scene._indices(result, 20.0, 1.0, None)
    assert clock["times"] == [round(float(result.t[k]), 6) for k in frames]
    for i in (0, 7, len(frames) - 1):
        k = frames[i]
        t_shown = _readout_at(tracks, i, "t")
        assert t_shown.replace(" ", "") == f"{result.t[k]:.2f}".replace(".", "")
        f = float(result.f_c[k, 0])
        sign = "-" if f < 0 and f"{abs(f):.2f}" != "0.00" else ""
        assert _readout_at(tracks, i, "f").replace(" ", "") == sign + f"{abs(f):.2f}".replace(".", "")
        faulty_now = result.fault[k, 1] != 0.0
        assert _value_at(tracks[f"{V.READOUT}/fault/1"], i) == faulty_now  # fault/1: joint2 active
        assert _value_at(tracks[f"{V.READOUT}/fault/0"], i) == (not faulty_now)  # fault/0: none
        assert _value_at(tracks["/meshcat/faults/joint1"], i) == faulty_now  # the marker too


def test_the_readout_names_a_faulty_joint_by_index_and_model_name(paper_a_result):
    """A kit's joints are named from 1 and every index is 0-based: the readout says both, so
    "fault: joint1" never stands beside the marker of joint 0."""
    result, _ = paper_a_result
    scene = V.build_scene(result)
    texts = {node: text for node, text, _, _ in scene.readout.images if node.startswith("fault/")}
    assert sorted(texts.values()) == ["fault: joint 1 (joint2)", "fault: none"], texts


def test_html_is_self_contained_and_holds_the_frames(paper_a_result, tmp_path):
    result, _ = paper_a_result
    out = V.export_html(result, tmp_path / "run.html", fps=20.0)
    html = out.read_text()
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", html, re.I)
    assert "<link" not in html.lower() and "@import" not in html
    assert "fetch(" not in html.split("var viewer = new MeshCat.Viewer", 1)[1]
    assert "MeshCat.Viewer" in html
    commands = V.decode_html(html)
    anims = [c for c in commands if c["type"] == "set_animation"]
    assert len(anims) == 1
    frames = len(np.arange(result.t[0], result.t[-1] + 1e-12, 1.0 / 20.0))
    clips = {a["path"]: a["clip"] for a in anims[0]["animations"]}
    link_clip = clips[f"/meshcat/{V.build_scene(result).robot_paths[-1]}"]
    times = {k["time"] for track in link_clip["tracks"] for k in track["keys"]}
    assert len(times) == frames
    ends = {max(k["time"] for t in c["tracks"] for k in t["keys"]) for c in clips.values()}
    assert ends == {frames - 1}  # every clip ends on the last frame, so they all end together


def test_view_cli_writes_html(paper_a_result, tmp_path, capsys):
    _, path = paper_a_result
    out = tmp_path / "v.html"
    assert main(["view", str(path), "--html", str(out), "--window", "0.1", "0.5", "--at", "0.3"]) == 0
    assert out.is_file() and "wrote" in capsys.readouterr().out
    assert json.loads(re.search(r"var ftpfClock = (\{.*?\});", out.read_text()).group(1))["at"] == 0.3


# ------------------------------------------------------------------ the live viewer
class _FakeProc:
    def __init__(self, code=None):
        self.code = code

    def poll(self):
        return self.code

    @property
    def returncode(self):
        return self.code


def test_live_view_prints_once_waits_replays_then_serves_until_ctrl_c(paper_a_result, monkeypatch, capsys):
    _, path = paper_a_result
    events = []
    window = V.RecordingWindow()
    window.web_url = "http://127.0.0.1:7000/static/"
    fake = meshcat.Visualizer(window=window)
    monkeypatch.setattr(V, "start_viewer", lambda open_browser=False, host=None: events.append(("start", open_browser,
                                                                                             host)) or fake)
    monkeypatch.setattr(V, "wait_for_browser", lambda vis: events.append("wait"))
    real_replay = V.replay
    monkeypatch.setattr(V, "replay", lambda *a, **k: events.append("replay") or real_replay(*a, **{**k, "speed": 50.0}))

    def ctrl_c(vis):
        events.append("serve")
        raise KeyboardInterrupt

    monkeypatch.setattr(V, "serve_forever", ctrl_c)
    monkeypatch.setattr(V, "stop_viewer", lambda vis: events.append("stop"))
    assert main(["view", str(path), "--open"]) == 130
    captured = capsys.readouterr()
    assert captured.out.count(window.web_url) == 1
    assert events == [("start", True, "127.0.0.1"), "wait", "replay", "serve", "stop"]  # loopback by default
    assert "replayed" in captured.out and "still serving" in captured.out
    assert captured.err == "stopped the meshcat server\n" and "Traceback" not in captured.err


def test_ctrl_c_while_waiting_is_exit_130(paper_a_result, monkeypatch, capsys):
    _, path = paper_a_result
    window = V.RecordingWindow()
    window.web_url = "http://127.0.0.1:7000/static/"
    monkeypatch.setattr(V, "start_viewer", lambda open_browser=False, host=None: meshcat.Visualizer(window=window))

    def interrupted(vis):
        raise KeyboardInterrupt

    monkeypatch.setattr(V, "wait_for_browser", interrupted)
    monkeypatch.setattr(V, "replay", lambda *a, **k: pytest.fail("replayed before a browser came"))
    assert main(["view", str(path)]) == 130
    assert "stopped the meshcat server" in capsys.readouterr().err


def test_wait_returns_at_once_where_the_server_cannot_say():
    vis = meshcat.Visualizer(window=V.RecordingWindow())  # no server at all
    assert V.browsers(vis) is None
    V.wait_for_browser(vis)


def test_serve_forever_says_when_the_server_dies():
    vis = meshcat.Visualizer(window=V.RecordingWindow())
    vis.window.server_proc = _FakeProc(code=-9)
    with pytest.raises(VisualizationError, match="server stopped"):
        V.serve_forever(vis, poll=0.0)


def _connect_a_page(port: int, seconds: float):
    """A websocket client standing in for a browser tab, for ``seconds``."""
    import tornado.websocket

    async def page():
        ws = await tornado.websocket.websocket_connect(f"ws://127.0.0.1:{port}/")
        await asyncio.sleep(seconds)
        ws.close()

    thread = threading.Thread(target=lambda: asyncio.run(page()), daemon=True)
    thread.start()
    return thread


def test_the_server_listens_on_localhost_only_and_waits_for_a_page(capsys):
    vis = V.start_viewer()
    try:
        assert capsys.readouterr().out == ""  # meshcat's own "You can open the visualizer" is not printed
        url = vis.url()
        assert url.startswith("http://127.0.0.1:")
        port = int(url.split(":")[2].split("/")[0])
        # another loopback address is free on that port: the server is not on 0.0.0.0
        with socket.socket() as s:
            try:
                s.bind(("127.0.0.2", port))
            except OSError as exc:
                assert exc.errno == errno.EADDRNOTAVAIL, exc  # no 127.0.0.2 here (not Linux): no check
        assert V.browsers(vis) == 0
        page = _connect_a_page(port, 3.0)
        waited = threading.Thread(target=V.wait_for_browser, args=(vis,), daemon=True)
        waited.start()
        waited.join(20)
        assert not waited.is_alive(), "wait_for_browser did not see the page"
        # the server still answers commands after the wait (meshcat's own wait leaves it deaf)
        sent = threading.Thread(target=lambda: vis["check"].set_transform(np.eye(4)), daemon=True)
        sent.start()
        sent.join(10)
        assert not sent.is_alive(), "the server stopped answering after the wait"
        page.join(10)
    finally:
        V.stop_viewer(vis)
    assert vis.window.server_proc.poll() is not None


def test_no_server_is_one_line_and_exit_1(paper_a_result, monkeypatch, capsys):
    _, path = paper_a_result

    def refuse(host):
        raise OSError("address in use")

    monkeypatch.setattr(viz_server, "_launch_server", refuse)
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


# ------------------------------------------------------------------ in a real browser
def _chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


needs_chromium = pytest.mark.skipif(_chromium() is None, reason="chromium is not installed (Debian package "
                                                                  "'chromium'; .ci/run installs it)")


def _screenshot(html, tmp_path, fragment: str = "", size=(800, 600)):
    shot = tmp_path / f"shot{next(_shots)}.png"
    cmd = [_chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           f"--user-data-dir={tmp_path / 'profile'}", f"--window-size={size[0]},{size[1]}",
           "--virtual-time-budget=4000", f"--screenshot={shot}", html.as_uri() + fragment]
    subprocess.run(cmd, capture_output=True, timeout=120)
    assert shot.is_file(), "chromium wrote no screenshot"
    import matplotlib.image

    return matplotlib.image.imread(shot)[..., :3]


_shots = itertools.count()


def _tool_to_surface(img):
    """(distance from the tool marker's centre to the nearest surface pixel, the marker's
    radius), px. The marker is exact magenta (unlit, drawn on top); the surface is tan
    (SURFACE_COLOR's hue and saturation under any lighting), a colour nothing else has."""
    import matplotlib.colors

    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    tool = (r > 0.8) & (b > 0.8) & (g < 0.3)
    hsv = matplotlib.colors.rgb_to_hsv(img)
    tan = matplotlib.colors.rgb_to_hsv(np.array([[[(V.SURFACE_COLOR >> s & 0xFF) / 255 for s in (16, 8, 0)]]]))[0, 0]
    surface = (np.abs(hsv[..., 0] - tan[0]) < 0.025) & (np.abs(hsv[..., 1] - tan[1]) < 0.1) & (hsv[..., 2] > 0.35)
    assert tool.sum() > 30, "no tool marker in the picture"
    ys, xs = np.nonzero(tool)
    radius = float(np.sqrt(tool.sum() / np.pi))
    sy, sx = np.nonzero(surface)
    if not len(sy):
        return np.inf, radius
    return float(np.min(np.hypot(sy - ys.mean(), sx - xs.mean()))), radius


@needs_chromium
def test_the_tool_is_drawn_on_the_surface_in_a_browser(wall_result, tmp_path, monkeypatch):
    """Rendered by Chromium at t = 0.2 s (the #t= fragment): the surface touches the tool marker
    (the nearest tan pixel is at the marker's rim). Drawn at the file's raw environment.offset
    (what the viewer did before it used the builder's plane) it does not: the check can fail."""
    html = V.export_html(wall_result, tmp_path / "wall.html")
    img = _screenshot(html, tmp_path, "#t=0.2")
    assert img.std() > 0.05  # not a blank page
    gap, radius = _tool_to_surface(img)
    assert gap <= radius + 3, f"the tool marker is {gap - radius:.0f} px off the surface"

    from ftpf.plant.constraints import Plane
    from ftpf.run.build import robot_from_spec
    from ftpf.scenario import scenario_from_dict

    env = wall_result.scenario["environment"]
    robot = robot_from_spec(scenario_from_dict(wall_result.scenario).robot)
    raw = Plane(robot, normal=env["normal"], offset=env["offset"])
    monkeypatch.setattr(viz_scene, "environment_constraint", lambda scenario: raw)  # where build_scene looks it up
    wrong = V.export_html(wall_result, tmp_path / "raw.html", at=0.2)
    gap, radius = _tool_to_surface(_screenshot(wrong, tmp_path))
    assert gap > radius + 15, "the negative control (the raw offset) passed the check"


@needs_chromium
def test_html_renders_the_fault_marker_and_readout_in_a_browser(paper_a_result, tmp_path):
    result, _ = paper_a_result
    html = V.export_html(result, tmp_path / "run.html")
    img = _screenshot(html, tmp_path, "#t=0.5")  # the fault is on from 0.3 s
    red = (img[..., 0] > 0.8) & (img[..., 1] < 0.2) & (img[..., 2] < 0.2)
    cyan = (img[..., 0] < 0.3) & (img[..., 1] > 0.6) & (img[..., 2] > 0.8)
    assert red.sum() > 50 and cyan.sum() > 20  # the fault marker and the force arrow
    h, w = red.shape
    panel = img[: h // 4, : w // 2]  # the readout: dark text on a light panel in the top left
    assert ((panel.max(axis=2) < 0.25).sum()) > 200


def test_live_view_shows_a_run_while_it_is_simulated():
    """``ftpf run --view``: the monitor puts each shown instant in the scene, readout included."""
    scenario = with_overrides(paper_scenario("b", duration=0.2), {"faults": [
        {"kind": "step", "joint": 0, "value": 1.0, "onset": 0.1}]})
    vis = meshcat.Visualizer(window=V.RecordingWindow())
    live = V.LiveView(vis, scenario)
    assert live.scene.surface.kind == "plane" and live.scene.surface.offset == pytest.approx(1.0)
    before = len(vis.window.commands)
    result = simulate(scenario, monitor=live)
    assert result.success
    shown = [c for c in vis.window.commands[before:] if c["type"] == "set_property" and c["property"] == "visible"]
    assert any(c["path"] == "/meshcat/faults/joint0" and c["value"] for c in shown)  # the fault came on
    assert any(c["path"] == f"{V.READOUT}/fault/1" and c["value"] for c in shown)
    assert any(c["path"].startswith(f"{V.READOUT}/t/") and c["value"] for c in shown)
