"""What the viewer's modules share: meshcat, imported when first needed (:func:`_meshcat`),
the two scene elements meshcat 0.3 lacks (:func:`_kinds`), :class:`RecordingWindow` (a
server connection that keeps the commands instead of sending them), the render order of the
markers drawn over the scene and a translation (:func:`_translate`)."""

from __future__ import annotations

import functools

import numpy as np

from ..errors import VisualizationError

_ON_TOP = 900  # renderOrder of the markers drawn over the scene (depthTest off)


def _meshcat():
    try:  # deferred: meshcat loads only when something is drawn
        import meshcat
        import meshcat.animation
        import meshcat.geometry
    except ImportError as exc:
        raise VisualizationError("meshcat is not installed", where="ftpf.viz",
                                 hint="pip install meshcat") from exc
    return meshcat


@functools.lru_cache(maxsize=None)
def _kinds():
    """Two meshcat scene elements meshcat 0.3 lacks: a mesh with a render order (drawn after the
    rest) and three.js's PlaneGeometry (the readout's images)."""
    g = _meshcat().geometry

    class OrderedMesh(g.Mesh):
        def __init__(self, geometry, material, render_order: int):
            super().__init__(geometry, material)
            self.render_order = render_order

        def lower(self):
            data = super().lower()
            data["object"]["renderOrder"] = self.render_order
            return data

        @classmethod
        def line(cls, geometry, material, render_order: int):
            line = cls(geometry, material, render_order)
            line._type = "Line"
            return line

    class PlaneGeometry(g.Geometry):
        def __init__(self, width: float, height: float):
            super().__init__()
            self.width, self.height = float(width), float(height)

        def lower(self, object_data):
            return {"uuid": self.uuid, "type": "PlaneGeometry", "width": self.width, "height": self.height}

    return OrderedMesh, PlaneGeometry


class RecordingWindow:
    """A stand-in for meshcat's server connection that keeps every command (lowered) instead of
    sending it, so a scene can be built and exported without a server."""

    def __init__(self):
        self.commands: list[dict] = []
        self.web_url = None

    def send(self, command):
        self.commands.append(command.lower())

    def open(self):  # pragma: no cover - nothing to open
        return self

    def close(self):
        pass


def _translate(p) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T
