"""The module kit: module catalogues, connectors and module lookup.

A module folder (``robots/modules`` ships with ftpf) holds one URDF per module and a
``modules.toml`` catalogue saying, for each module, its file, its kind (``base``, ``joint``,
``link``, ``tool``) and its connectors. A connector is a link of the module's URDF plus a
type: the ``out`` connector of one module is bolted onto the ``in`` connector of the next, frame
on frame, and both must have the same type. ``robots/README.md`` states the convention.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from .._io import read_toml
from ..errors import AssemblyError, ModelError
from .urdf_checks import validate_urdf

__all__ = ["Connector", "ModuleSpec", "ModuleKit", "default_robots_dir", "load_kit", "MODULE_KINDS"]

MODULE_KINDS = ("base", "joint", "link", "tool")
_MODULE_KEYS = {"file", "kind", "description", "in", "out", "tool_frame"}
_CONNECTOR_KEYS = {"link", "type"}


def default_robots_dir() -> Path:
    """The ``robots/`` folder shipped with ftpf (module kit and assemblies)."""
    package = Path(__file__).resolve().parents[1]  # ftpf/ (this file is ftpf/model/kit.py)
    checkout = package.parent / "robots"  # a source checkout or an editable install
    if (checkout / "modules" / "modules.toml").is_file():
        return checkout
    return package / "_robots"  # a wheel: pyproject maps robots/ to ftpf/_robots


@dataclass(frozen=True)
class Connector:
    """A module's mating frame: the URDF link it is attached at and its mechanical type."""

    link: str
    type: str


@dataclass(frozen=True)
class ModuleSpec:
    """One module of a kit, as described by its catalogue entry."""

    name: str
    path: Path
    kind: str
    description: str
    inp: Connector | None
    out: Connector | None
    tool_frame: str | None


@dataclass(frozen=True)
class ModuleKit:
    """A set of modules, looked up by name."""

    modules: dict

    def __getitem__(self, name: str) -> ModuleSpec:
        try:
            return self.modules[name]
        except KeyError:
            raise AssemblyError(f"unknown module '{name}'", where="module kit",
                                hint=f"known modules are {sorted(self.modules)}") from None

    def __contains__(self, name: str) -> bool:
        return name in self.modules

    def names(self) -> list[str]:
        return sorted(self.modules)


def _connector(catalog: Path, name: str, role: str, raw) -> Connector | None:
    if raw is None:
        return None
    where = f"{catalog}, [{name}].{role}"
    if not isinstance(raw, dict) or set(raw) - _CONNECTOR_KEYS or "link" not in raw:
        raise ModelError(f"connector must be a table with keys {sorted(_CONNECTOR_KEYS)}, got {raw!r}",
                         where=where, hint='write in = { link = "in", type = "flange-63" }')
    return Connector(link=str(raw["link"]), type=str(raw.get("type", "default")))


def _read_catalog(folder: Path) -> dict:
    catalog = folder / "modules.toml"
    if not os.path.isfile(catalog):  # never raises (a name too long is no file)
        raise ModelError("no modules.toml catalogue", where=str(folder),
                         hint="a module folder lists its modules in modules.toml (see robots/README.md)")
    entries = read_toml(catalog, ModelError)
    out = {}
    for name, entry in entries.items():
        where = f"{catalog}, [{name}]"
        if not isinstance(entry, dict):
            raise ModelError("each module is a table", where=where, hint=f"write [{name}] then its keys")
        unknown = set(entry) - _MODULE_KEYS
        if unknown:
            raise ModelError(f"unknown keys {sorted(unknown)}", where=where,
                             hint=f"allowed keys are {sorted(_MODULE_KEYS)}")
        kind = entry.get("kind")
        if kind not in MODULE_KINDS:
            raise ModelError(f"kind '{kind}' is not one of {MODULE_KINDS}", where=where,
                             hint="say what the module is")
        path = folder / str(entry.get("file", f"{name}.urdf"))
        spec = ModuleSpec(name=name, path=path, kind=kind,
                          description=str(entry.get("description", "")),
                          inp=_connector(catalog, name, "in", entry.get("in")),
                          out=_connector(catalog, name, "out", entry.get("out")),
                          tool_frame=entry.get("tool_frame"))
        need_in, need_out = kind != "base", kind != "tool"
        if need_in != (spec.inp is not None) or need_out != (spec.out is not None):
            raise ModelError(f"a {kind} module has "
                             + ("an 'in' connector and " if kind != "base" else "no 'in' connector and ")
                             + ("an 'out' connector" if kind != "tool" else "no 'out' connector"),
                             where=where, hint="fix the in/out entries of the catalogue")
        if kind == "tool" and not spec.tool_frame:
            raise ModelError("a tool module names its tool frame", where=where,
                             hint='add tool_frame = "tcp" (a link of the tool URDF)')
        out[name] = spec
    return out


def _check_module_urdf(spec: ModuleSpec) -> None:
    info = validate_urdf(spec.path, require_mass=False)
    for role, conn in (("in", spec.inp), ("out", spec.out)):
        if conn is not None and conn.link not in info.links:
            raise ModelError(f"connector '{role}' names link '{conn.link}', which the URDF lacks",
                             where=str(spec.path), hint=f"links are {list(info.links)}")
    if spec.tool_frame and spec.tool_frame not in info.links:
        raise ModelError(f"tool frame '{spec.tool_frame}' is not a link of the module",
                         where=str(spec.path), hint=f"links are {list(info.links)}")
    if spec.inp is not None and info.root_link != spec.inp.link:
        raise ModelError(f"the 'in' connector '{spec.inp.link}' is not the root link "
                         f"'{info.root_link}'", where=str(spec.path),
                         hint="a module hangs from its input connector: make it the URDF's root")
    joints = len(info.moving_joints)
    if (spec.kind == "joint") != (joints > 0):
        raise ModelError(f"a {spec.kind} module with {joints} moving joint(s)", where=str(spec.path),
                         hint="joint modules have moving joints, other modules none")


@lru_cache(maxsize=16)
def _load_kit_cached(folders: tuple[str, ...]) -> ModuleKit:
    modules: dict[str, ModuleSpec] = {}
    for folder in folders:
        for name, spec in _read_catalog(Path(folder)).items():
            _check_module_urdf(spec)
            modules[name] = spec  # later folders override earlier ones
    return ModuleKit(modules=modules)


def load_kit(extra_dirs=()) -> ModuleKit:
    """The shipped module kit plus the modules in ``extra_dirs`` (which override by name).
    Each module's URDF is validated once."""
    folders = [default_robots_dir() / "modules", *[Path(d) for d in extra_dirs]]
    return _load_kit_cached(tuple(os.fspath(f.resolve()) for f in folders))
