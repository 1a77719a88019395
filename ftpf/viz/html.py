"""The HTML export: one self-contained file of the scene and its animation.

:func:`export_html` writes one HTML file holding the viewer's JavaScript, the scene and the
animation: it opens in a browser with no server and no network (``--html OUT.html``). The
scene is recorded by :class:`~ftpf.viz.base.RecordingWindow`, so no server is started for it.
The page plays the run once; ``OUT.html#t=12.5`` (or ``export_html(..., at=12.5)``, ``--at
12.5``) opens it paused at simulated time 12.5 s instead (the frame at or before it).
"""

from __future__ import annotations

import base64
import json
from pathlib import Path

import numpy as np

from .._io import atomic_write_text
from ..errors import VisualizationError
from .base import RecordingWindow, _meshcat
from .scene import Scene, _indices, build_scene, set_state


def _animation(result, scene: Scene, *, fps: float, speed: float, window):
    """(meshcat Animation, the sample index of each frame)."""
    meshcat = _meshcat()
    anim = meshcat.animation.Animation(default_framerate=fps)
    frames = _indices(result, fps, speed, window)
    scene.shown_anim = {}
    for i, k in enumerate(frames):
        with anim.at_frame(scene.vis, i) as frame:
            set_state(scene, result, int(k), target=frame)
    # every visibility track ends on the last frame, so that all clips end together
    last = anim.at_frame(scene.vis, len(frames) - 1)
    for path, on in scene.shown_anim.items():
        last[path].set_property("visible", "boolean", bool(on))
    return anim, frames


def _viewer_js() -> str:
    meshcat = _meshcat()
    path = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
    if not path.is_file():
        raise VisualizationError("meshcat's viewer JavaScript (main.min.js) is missing", where=str(path),
                                 hint="reinstall meshcat")
    return path.read_text()


#: The page's script after the commands: open paused at the frame of ``#t=SECONDS`` (or of
#: ``ftpfClock.at``), else play once.
_SEEK_JS = """
function ftpfSeek() {
  var m = /(?:^#|[#&?])t=([-+0-9.eE]+)/.exec(location.hash);
  var t = m ? parseFloat(m[1]) : ftpfClock.at;
  if (t === null || isNaN(t)) return;
  var times = ftpfClock.times, i = 0;
  while (i + 1 < times.length && times[i + 1] <= t + 1e-9) i++;
  viewer.animator.pause();
  // three.js keeps key times in float32: a thousandth of a frame past the key is on or after it
  viewer.animator.seek((i + 1e-3) / ftpfClock.fps);
  viewer.animator.display_progress(i / ftpfClock.fps);
}
ftpfSeek();
window.addEventListener("hashchange", ftpfSeek);
"""


def scene_html(commands: list[dict], *, clock: dict | None = None) -> str:
    """One HTML page: meshcat's viewer JavaScript and the recorded commands, inlined and
    applied in order when the page loads. ``clock``: ``{"fps", "times", "at"}`` of the
    animation (the simulated time of each frame), for ``#t=SECONDS``."""
    import umsgpack  # deferred: meshcat's dependency, loaded only when a page is written

    blobs = ",\n".join('"' + base64.b64encode(umsgpack.packb(c)).decode() + '"' for c in commands)
    clock = clock or {"fps": 30.0, "times": [], "at": None}
    return ("<!DOCTYPE html>\n<html><head><meta charset=utf-8><title>ftpf run</title>"
            "<style>body{margin:0} #meshcat-pane{width:100vw;height:100vh;overflow:hidden}</style>"
            "</head><body><div id=\"meshcat-pane\"></div>\n<script>\n" + _viewer_js() + "\n</script>\n"
            "<script>\nvar viewer = new MeshCat.Viewer(document.getElementById(\"meshcat-pane\"));\n"
            "var ftpfCommands = [\n" + blobs + "];\n"
            "ftpfCommands.forEach(function (b64) {\n"
            "  var s = atob(b64), a = new Uint8Array(s.length);\n"
            "  for (var i = 0; i < s.length; i++) a[i] = s.charCodeAt(i);\n"
            "  viewer.handle_command_bytearray(a);\n"
            "});\n"
            "var ftpfClock = " + json.dumps(clock) + ";\n" + _SEEK_JS + "</script></body></html>\n")


def decode_html(html: str) -> list[dict]:
    """The meshcat commands inlined in a page written by :func:`scene_html` (for tests and tools)."""
    import re  # deferred: used only here

    import umsgpack  # deferred, as in scene_html

    body = html.split("var ftpfCommands = [", 1)[1].split("];", 1)[0]
    return [umsgpack.unpackb(base64.b64decode(b)) for b in re.findall(r'"([A-Za-z0-9+/=]+)"', body)]


def export_html(result, path, *, fps: float = 30.0, speed: float = 1.0, window=None, at: float | None = None) -> Path:
    """Write a self-contained HTML animation of ``result`` (atomically). ``at``: open paused at
    this simulated time, s (``OUT.html#t=SECONDS`` does the same at view time)."""
    if at is not None and not (isinstance(at, (int, float)) and np.isfinite(at)):
        raise VisualizationError(f"at = {at!r} (--at) is not a finite time", where="export",
                                 hint="a time in s inside the run, e.g. --at 12.5")
    meshcat = _meshcat()
    window_rec = RecordingWindow()
    vis = meshcat.Visualizer(window=window_rec)
    scene = build_scene(result, vis)
    anim, frames = _animation(result, scene, fps=fps, speed=speed, window=window)
    vis.set_animation(anim, play=True, repetitions=1)
    clock = {"fps": float(fps), "times": [round(float(result.t[k]), 6) for k in frames],
             "at": None if at is None else float(at)}
    return atomic_write_text(Path(path), scene_html(window_rec.commands, clock=clock))
