"""Assembly: a chain of kit modules -> one URDF (through yourdfpy) -> a validated Robot.

Modules are joined output connector on input connector by a fixed joint (optionally turned
by a ``twist`` about the connector's x axis, the chain direction). Names in the assembled URDF:
moving joints ``joint1 .. jointN`` in chain order, links ``m<i>_<module>_<link>`` (i is the
module's index in the chain), and the tool frame keeps the tool module's name (``tcp``).
"""

from __future__ import annotations

import copy
import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._io import atomic_write, cache_home, read_toml
from ..errors import AssemblyError, FtpfError, ModelError
from .kit import ModuleKit, default_robots_dir, load_kit
from .robot import Robot

__all__ = ["assemble", "load_assembly", "assembly_urdf", "ModuleUse", "resolve_assembly_path"]

_ASSEMBLY_KEYS = {"name", "description", "modules", "module_dirs"}
_MODULE_USE_KEYS = {"module", "twist"}


@dataclass(frozen=True)
class ModuleUse:
    """One module placed in a chain: its name and the twist (rad) about the chain axis at
    its input connector."""

    module: str
    twist: float = 0.0


def _as_use(item, index: int, where: str) -> ModuleUse:
    if isinstance(item, ModuleUse):
        return item
    if isinstance(item, str):
        return ModuleUse(item)
    if isinstance(item, dict):
        unknown = set(item) - _MODULE_USE_KEYS
        if unknown or "module" not in item:
            raise AssemblyError(f"module entry {item!r} has keys {sorted(item)}",
                                where=f"{where}, module {index}",
                                hint=f"allowed keys are {sorted(_MODULE_USE_KEYS)}; 'module' is required")
        if isinstance(item.get("twist"), bool):
            raise AssemblyError(f"twist {item['twist']!r} is not a number (rad)", where=f"{where}, module {index}",
                                hint="write e.g. twist = 1.5708")
        try:
            twist = float(item.get("twist", 0.0))
        except (TypeError, ValueError):
            raise AssemblyError(f"twist {item.get('twist')!r} is not a number (rad)",
                                where=f"{where}, module {index}", hint="write e.g. twist = 1.5708") from None
        if not np.isfinite(twist):
            raise AssemblyError(f"twist {twist} is not finite", where=f"{where}, module {index}",
                                hint="give an angle in rad")
        return ModuleUse(str(item["module"]), twist)
    raise AssemblyError(f"module entry {item!r} is neither a name nor a table",
                        where=f"{where}, module {index}", hint='write "joint_z" or { module = "joint_z" }')


def _rot_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    T = np.eye(4)
    T[1:3, 1:3] = [[c, -s], [s, c]]
    return T


def assembly_urdf(chain, *, name: str = "assembly", kit: ModuleKit | None = None,
                  where: str = "assembly") -> tuple[str, str]:
    """Join a chain of modules into one URDF text.

    Parameters
    ----------
    chain : sequence of str, dict or ModuleUse
        Module names from base to tool; a dict ``{"module": ..., "twist": rad}`` turns a module.
    name : str
        Name of the assembled robot.
    kit : ModuleKit, optional
        Where module names are looked up (default: the shipped kit).

    Returns
    -------
    (urdf, tool_frame) : tuple of str
    """
    kit = kit or load_kit()
    uses = [_as_use(item, i, where) for i, item in enumerate(chain)]
    if not uses:
        raise AssemblyError("the chain is empty", where=where, hint="list modules from base to tool")
    specs = []
    for i, use in enumerate(uses):
        if use.module not in kit:
            raise AssemblyError(f"unknown module '{use.module}'", where=f"{where}, module {i}",
                                hint=f"known modules are {kit.names()}")
        specs.append(kit[use.module])
    if specs[0].kind != "base":
        raise AssemblyError(f"no base: the chain starts with '{specs[0].name}' ({specs[0].kind})",
                            where=f"{where}, module 0", hint="start the chain with a base module, e.g. 'base'")
    for i in range(1, len(specs)):
        a, b = specs[i - 1], specs[i]
        if a.out is None or b.inp is None:
            side = (f"'{a.name}' has no output connector" if a.out is None
                    else f"'{b.name}' has no input connector")
            raise AssemblyError(f"connector mismatch between module {i - 1} '{a.name}' and module {i} "
                                f"'{b.name}': {side}", where=where,
                                hint="a base only starts and a tool only ends a chain")
        if a.out.type != b.inp.type:
            raise AssemblyError(f"connector mismatch between module {i - 1} '{a.name}' (out: "
                                f"{a.out.type}) and module {i} '{b.name}' (in: {b.inp.type})",
                                where=where, hint="put an adapter module between them")
    if specs[-1].kind != "tool":
        raise AssemblyError(f"no tool: the chain ends with '{specs[-1].name}' ({specs[-1].kind})",
                            where=where, hint="end the chain with a tool module, e.g. 'tool'")
    if not any(s.kind == "joint" for s in specs):
        raise AssemblyError("no joint at all: the robot could not move", where=where,
                            hint="add joint modules, e.g. 'joint_z'")

    tool_frame = specs[-1].tool_frame
    cached = _cache_path(name, uses, specs)
    if cached is not None and cached.is_file():
        return cached.read_text(encoding="utf-8"), tool_frame
    text = _write_urdf(name, uses, specs)
    if cached is not None:
        try:
            atomic_write(cached, lambda fh: fh.write(text.encode("utf-8")))
        except FtpfError:  # a cache that cannot be written costs time, not the result
            pass
    return text, tool_frame


def _cache_path(name: str, uses, specs) -> Path | None:
    """Where the URDF of this chain is kept between processes (``~/.cache/ftpf/assemblies``):
    named after a hash of everything it is made from (the name, each module's file and the
    twist between them, the yourdfpy version), so a changed module file makes a new one.
    Assembling goes through yourdfpy, whose import alone takes about two seconds; a cached
    chain skips it. None when there is no cache folder."""
    from importlib.metadata import PackageNotFoundError, version


    digest = hashlib.sha1(name.encode())
    try:
        digest.update(version("yourdfpy").encode())
    except PackageNotFoundError:
        return None
    for use, spec in zip(uses, specs):
        digest.update(f"|{spec.name}|{float(use.twist)!r}|".encode())
        digest.update(Path(spec.path).read_bytes())
    return cache_home() / "assemblies" / f"{digest.hexdigest()[:20]}.urdf"


def _write_urdf(name: str, uses, specs) -> str:
    """The assembled URDF text of a checked chain (through yourdfpy)."""
    import yourdfpy  # here, not at the top: it costs about two seconds to import (trimesh, scipy)

    links, joints, materials = [], [], {}
    n_moving = 0
    prev_out = None
    tool_frame = specs[-1].tool_frame
    for i, (use, spec) in enumerate(zip(uses, specs)):
        module = yourdfpy.URDF.load(str(spec.path), build_scene_graph=False, load_meshes=False,
                                    build_collision_scene_graph=False, load_collision_meshes=False)
        prefix = f"m{i}_{spec.name}_"
        rename = {}
        for link in module.robot.links:
            rename[link.name] = tool_frame if (spec.kind == "tool" and link.name == tool_frame) \
                else prefix + link.name
        for link in module.robot.links:
            new = copy.deepcopy(link)
            new.name = rename[link.name]
            links.append(new)
        for joint in module.robot.joints:
            new = copy.deepcopy(joint)
            new.parent, new.child = rename[joint.parent], rename[joint.child]
            if joint.type == "fixed":
                new.name = prefix + joint.name
            else:
                n_moving += 1
                new.name = f"joint{n_moving}"
            joints.append(new)
        for mat in module.robot.materials:
            materials.setdefault(mat.name, copy.deepcopy(mat))
        if prev_out is not None:
            joints.append(yourdfpy.Joint(name=f"m{i - 1}_to_m{i}", type="fixed", parent=prev_out,
                                         child=rename[spec.inp.link], origin=_rot_x(use.twist)))
        prev_out = rename[spec.out.link] if spec.out is not None else None

    robot = yourdfpy.Robot(name=name, links=links, joints=joints, materials=list(materials.values()))
    urdf = yourdfpy.URDF(robot=robot, build_scene_graph=False, load_meshes=False)
    text = urdf.write_xml_string()
    return text.decode() if isinstance(text, bytes) else text


def assemble(chain, *, name: str = "assembly", module_dirs=(), source: str | None = None) -> Robot:
    """Assemble kit modules into a :class:`Robot`: ``chain`` as :func:`assembly_urdf` takes
    it, ``module_dirs`` folders of modules on top of the shipped kit. The robot keeps both
    (``robot.modules``, ``robot.module_dirs``): a scenario records them to build it again.

    >>> robot = assemble(["base", "joint_z", "link_1m", "joint_z", "link_1m", "tool"])
    >>> robot.nv
    2
    """
    uses = tuple(_as_use(item, i, source or "assembly") for i, item in enumerate(chain))
    if isinstance(module_dirs, (str, os.PathLike)):
        raise AssemblyError(f"module_dirs = {os.fspath(module_dirs)!r} is one folder, not a list of them",
                            where=source or "assembly", hint=f"write module_dirs=[{os.fspath(module_dirs)!r}]")
    dirs = tuple(os.fspath(Path(d).resolve()) for d in module_dirs)
    urdf, tool_frame = assembly_urdf(uses, name=name, kit=load_kit(dirs), where=source or "assembly")
    try:
        return Robot.from_urdf_string(urdf, name=name, tool_frame=tool_frame,
                                      source=source or "assembly", modules=uses, module_dirs=dirs)
    except ModelError as exc:
        raise AssemblyError(f"the assembled robot is not valid: {exc.what}",
                            where=f"{source or 'assembly'} ({exc.where})",
                            hint=exc.hint or "check the order of the modules") from None


def resolve_assembly_path(path_or_name) -> Path:
    """A path to an assembly file; a bare name (``"paper_a"``) resolves to the shipped
    ``robots/assemblies/<name>.toml``."""

    path = Path(path_or_name)
    if os.path.isfile(path):  # never raises (a name too long for the file system is no file)
        return path
    shipped = default_robots_dir() / "assemblies" / f"{path.stem if path.suffix == '.toml' else path}.toml"
    if path.suffix in ("", ".toml") and os.path.isfile(shipped) and len(path.parts) <= 1:
        return shipped
    known = sorted(p.stem for p in (default_robots_dir() / "assemblies").glob("*.toml"))
    raise AssemblyError("assembly file not found", where=str(path),
                        hint=f"give a path, or one of the shipped assemblies {known}")


def load_assembly(path_or_name) -> Robot:
    """Load an assembly file (TOML: ``name``, ``description``, ``modules``, optional
    ``module_dirs`` relative to the file) and assemble it."""
    path = resolve_assembly_path(path_or_name)
    data = read_toml(path, AssemblyError)
    unknown = set(data) - _ASSEMBLY_KEYS
    if unknown:
        raise AssemblyError(f"unknown keys {sorted(unknown)}", where=str(path),
                            hint=f"allowed keys are {sorted(_ASSEMBLY_KEYS)}")
    if not isinstance(data.get("modules"), list):
        raise AssemblyError("'modules' must be a list of module names", where=str(path),
                            hint='write modules = ["base", "joint_z", "link_1m", "tool"]')
    for key in ("name", "description"):
        if key in data and not isinstance(data[key], str):
            raise AssemblyError(f"{key} = {data[key]!r} is not a string", where=str(path),
                                hint=f'write {key} = "..."')
    module_dirs = data.get("module_dirs", [])
    if not isinstance(module_dirs, list) or not all(isinstance(d, str) for d in module_dirs):
        raise AssemblyError(f"module_dirs = {module_dirs!r} is not a list of folder names", where=str(path),
                            hint='write module_dirs = ["my_modules"] (folders relative to the assembly file)')
    dirs = [(path.parent / d) for d in module_dirs]
    return assemble(data["modules"], name=str(data.get("name", path.stem)), module_dirs=dirs,
                    source=str(path))
