"""The readout of the scene: the time, the contact force and the active fault.

A panel in the top-left corner of the view, drawn as a child of the camera (it stays put
while the view is turned): ``t = ... s``, ``f_c = ... N`` (``|f_c|`` for k > 1 constraint
rows) with ``f_d``, and ``fault: <joint names>`` or ``fault: none``. It is made of PNG images
of text (rendered here with the DejaVu Sans Mono font shipped with matplotlib), one per label
and one per digit value of each digit place, shown and hidden per frame: in the live viewer
by ``visible`` properties, in the HTML export by ``.visible`` tracks of the meshcat
animation, which therefore needs no server, no script of its own and no network.
"""

from __future__ import annotations

import functools
import io
from pathlib import Path

import numpy as np

from .base import _ON_TOP, _kinds, _meshcat, _translate
from .camera import CAMERA, FOV_DEG

#: The readout's node, under the camera node (in camera coordinates).
READOUT = CAMERA + "/ftpf_readout"

_FONT_PX = 40
_CELL_H = 64  # px, the height of every text image


@functools.lru_cache(maxsize=None)
def _font():
    # deferred: matplotlib (for its font) and Pillow load only when a readout is drawn
    import matplotlib
    from PIL import ImageFont

    return ImageFont.truetype(str(Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSansMono.ttf"),
                              _FONT_PX)


def _advance() -> float:
    """Width of one character of the readout's monospaced font, px."""
    return float(_font().getlength("0"))


@functools.lru_cache(maxsize=None)
def _text_png(text: str) -> tuple[bytes, int]:
    """A PNG of ``text`` (dark grey on transparent, left-aligned, _CELL_H px high, the width a
    power of two) and its width in px."""
    # deferred, as above
    from PIL import Image, ImageDraw

    font = _font()
    width = 1 << max(3, int(np.ceil(np.log2(max(len(text), 1) * _advance() + 2))))
    img = Image.new("RGBA", (width, _CELL_H), (0, 0, 0, 0))
    ascent, descent = font.getmetrics()
    ImageDraw.Draw(img).text((1, (_CELL_H - ascent - descent) // 2), text, font=font, fill=(20, 20, 28, 255))
    buf = io.BytesIO()
    img.save(buf, format="PNG")
    return buf.getvalue(), width


class _Number:
    """A number shown in fixed digit places: an optional sign, ``whole`` digits (leading zeros
    blank), a static point and ``decimals`` digits; each place holds one image node per digit."""

    def __init__(self, name: str, values, decimals: int = 2):
        finite = np.asarray(values, dtype=float)
        finite = finite[np.isfinite(finite)]
        top = float(np.max(np.abs(finite))) if finite.size else 0.0
        self.name, self.decimals = name, decimals
        self.signed = bool(finite.size and finite.min() < 0)
        self.whole = len(f"{top:.{decimals}f}".split(".")[0]) + 1  # a spare place (a live run can exceed the seed)
        self.places = (1 if self.signed else 0) + self.whole + decimals

    def chars(self, v: float) -> list[str]:
        """The character of each place (" " is blank)."""
        if not np.isfinite(v):
            return [" "] * self.places
        top = 10.0**self.whole - 10.0**-self.decimals
        whole, frac = f"{min(abs(v), top):.{self.decimals}f}".split(".")
        out = ([("-" if v < 0 and float(f"{abs(v):.{self.decimals}f}") > 0 else " ")] if self.signed else [])
        return out + list(whole.rjust(self.whole)) + list(frac)


class _Readout:
    """The text panel of the scene (see the module docstring)."""

    def __init__(self, vis, result, robot, faulty, *, k_rows: int):
        self.line_h = 0.06  # camera units: the panel is drawn 1 unit in front of the camera
        self.px = self.line_h / _CELL_H  # camera units per image px
        self.images: list[tuple[str, str, int, float]] = []  # (node, text, line, column) of every image
        self.dynamic: list[str] = []  # the nodes shown and hidden per frame
        t = np.asarray(result.t, dtype=float)
        f = np.asarray(result.f_c, dtype=float)
        fd = np.asarray(result.f_d, dtype=float)
        self.k = k_rows
        f_shown = f[:, 0] if k_rows == 1 else np.linalg.norm(f, axis=1)
        fd_shown = fd[:, 0] if k_rows == 1 else np.linalg.norm(fd, axis=1)
        label = "f_c" if k_rows == 1 else "|f_c|"
        self.t_num = _Number("t", t)
        self.f_num = _Number("f", f_shown)
        fd_const = fd_shown.size == 0 or np.allclose(fd_shown, fd_shown[0])
        self.fd_num = None if fd_const else _Number("fd", fd_shown)
        col = self._label("t_label", "t =", 0, 0)
        col = self._number(self.t_num, 0, col + 1)
        self._label("t_unit", "s", 0, col + 1)
        col = self._label("f_label", f"{label} =", 1, 0)
        col = self._number(self.f_num, 1, col + 1)
        col = self._label("f_unit", "N", 1, col + 1)
        if self.fd_num is None:
            fd0 = float(fd_shown[0]) if fd_shown.size else 0.0
            col = self._label("fd_label", f"(f_d = {fd0:g} N)", 1, col + 2)
        else:
            col = self._label("fd_label", "(f_d =", 1, col + 2)
            col = self._number(self.fd_num, 1, col + 1)
            col = self._label("fd_unit", "N)", 1, col + 1)
        on = np.asarray(result.fault)[:, faulty] != 0.0
        rows = np.unique(on, axis=0) if on.size else np.zeros((0, len(faulty)), dtype=bool)
        self.fault_sets = sorted({tuple(j for j, a in zip(faulty, row) if a) for row in rows} | {()})
        names = [robot.dof_label(j) for j in range(robot.nv)]
        self.fault_nodes = {}
        width = col
        for i, s in enumerate(self.fault_sets):
            text = "fault: " + (", ".join(names[j] for j in s) if s else "none")
            node = f"fault/{i}"
            self.fault_nodes[s] = node
            self.dynamic.append(node)
            self.images.append((node, text, 2, 0))
            width = max(width, len(text))
        self.width = width
        self._draw(vis)

    def _label(self, node: str, text: str, line: int, column: float) -> float:
        self.images.append((node, text, line, column))
        return column + len(text)

    def _number(self, num: _Number, line: int, column: float) -> float:
        col = column
        for p in range(num.places):
            if p == num.places - num.decimals:
                self._label(f"{num.name}/point", ".", line, col)
                col += 1
            glyphs = "-" if num.signed and p == 0 else "0123456789"
            for ch in glyphs:
                node = f"{num.name}/{p}/{'minus' if ch == '-' else ch}"
                self.dynamic.append(node)
                self.images.append((node, ch, line, col))
            col += 1
        return col

    def _draw(self, vis) -> None:
        g = _meshcat().geometry
        OrderedMesh, PlaneGeometry = _kinds()
        adv = _advance() * self.px
        tan_half = np.tan(np.radians(FOV_DEG) / 2)
        left, top = -0.95 * tan_half, 0.95 * tan_half  # camera units, at distance 1 (aspect >= 1 assumed)
        pad = 0.3 * self.line_h
        panel_w, panel_h = self.width * adv + 2 * pad, 3 * self.line_h + 2 * pad
        T = np.eye(4)
        T[:3, 3] = [left, top, -1.0]
        vis[READOUT].set_transform(T)
        back = g.MeshBasicMaterial(color=0xFFFFFF, opacity=0.75, transparent=True, depthTest=False, depthWrite=False)
        vis[READOUT + "/panel"].set_object(OrderedMesh(PlaneGeometry(panel_w, panel_h), back, _ON_TOP + 10))
        vis[READOUT + "/panel"].set_transform(_translate([panel_w / 2, -panel_h / 2, 0.0]))
        for node, text, line, column in self.images:
            png, width = _text_png(text)
            tex = g.ImageTexture(g.PngImage(png), minFilter=1006, magFilter=1006)  # linear, no mipmaps
            mat = g.MeshBasicMaterial(map=tex, transparent=True, depthTest=False, depthWrite=False)
            w, h = width * self.px, _CELL_H * self.px
            path = f"{READOUT}/{node}"
            vis[path].set_object(OrderedMesh(PlaneGeometry(w, h), mat, _ON_TOP + 20))
            vis[path].set_transform(_translate([pad + column * adv + w / 2, -pad - (line + 0.5) * self.line_h, 0.0]))

    def wanted(self, t: float, f_row, fd_row, active: tuple) -> dict[str, bool]:
        """Visibility of each dynamic node for one instant."""
        out = dict.fromkeys(self.dynamic, False)
        f_row, fd_row = np.atleast_1d(f_row), np.atleast_1d(fd_row)
        f = float(f_row[0]) if self.k == 1 else float(np.linalg.norm(f_row))
        fd = float(fd_row[0]) if self.k == 1 else float(np.linalg.norm(fd_row))
        for num, v in ((self.t_num, t), (self.f_num, f), (self.fd_num, fd)):
            if num is None:
                continue
            for p, ch in enumerate(num.chars(v)):
                if ch != " ":
                    key = f"{num.name}/{p}/{'minus' if ch == '-' else ch}"
                    if key in out:
                        out[key] = True
        node = self.fault_nodes.get(active)
        if node is not None:
            out[node] = True
        return out

