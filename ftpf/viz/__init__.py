"""meshcat visualisation of runs: the scene, live replay, and a self-contained HTML animation.

One module per topic, in the manner of ``pinocchio.visualize`` (a base plus one file each);
a module imports only those above it in this list, never one below:

* ``base.py``: what the others share: meshcat imported on first use, the two scene elements
  meshcat 0.3 lacks, :class:`RecordingWindow` (keeps the commands instead of sending them to
  a server);
* ``server.py``: the live meshcat server and its zmq bridge: :func:`start_viewer`,
  :func:`stop_viewer`, :func:`browsers`, :func:`wait_for_browser`, :func:`serve_forever`;
* ``surface.py``: the environment the run used and its drawing:
  :func:`environment_constraint`, :class:`Surface`, :func:`surface_of`;
* ``camera.py``: where the camera looks from (a planar arm from above, any other arm from
  its side of the surface), ``ELEVATION_DEG``;
* ``readout.py``: the readout of the time, the contact force and the active fault (PNG
  images of text under the camera), ``READOUT``;
* ``scene.py``: the scene of a Result and its replay: :class:`Scene`, :func:`build_scene`,
  :func:`replay`, the colour constants;
* ``html.py``: the self-contained HTML export: :func:`export_html`, :func:`scene_html`,
  :func:`decode_html`;
* ``live.py``: the live view of a run while it is simulated: :class:`LiveView`.

The names of ``__all__`` (those above, the colour constants and ``ARROW_AT_FD``) are
re-exported here, so ``from ftpf.viz import export_html`` works for each of them; the
modules' other names (``set_state``, ``FOV_DEG``, the private helpers) are imported from
their module.

meshcat is imported inside the functions that need it; without it, or when no server can
start, a :class:`~ftpf.errors.VisualizationError` says so in one line.
"""

from .base import RecordingWindow
from .camera import ELEVATION_DEG
from .html import decode_html, export_html, scene_html
from .live import LiveView
from .readout import READOUT
from .scene import (
    ARROW_AT_FD,
    ARROW_COLOR,
    FAULT_COLOR,
    PATH_COLOR,
    SURFACE_COLOR,
    TOOL_COLOR,
    Scene,
    build_scene,
    replay,
)
from .server import browsers, serve_forever, start_viewer, stop_viewer, wait_for_browser
from .surface import Surface, environment_constraint, surface_of

__all__ = ["RecordingWindow", "Scene", "Surface", "build_scene", "replay", "export_html", "scene_html", "LiveView",
           "start_viewer", "stop_viewer", "browsers", "wait_for_browser", "serve_forever", "environment_constraint",
           "decode_html", "surface_of", "SURFACE_COLOR", "TOOL_COLOR", "ARROW_COLOR", "FAULT_COLOR", "PATH_COLOR",
           "ARROW_AT_FD", "ELEVATION_DEG", "READOUT"]
