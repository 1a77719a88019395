"""Enumerating the module chains of a task: base, then (joint, links) n times, then a tool.

:func:`enumerate_chains` lists every chain the task's limits allow, in a fixed order (joint
count, then the modules in the kit's name order), and sorts out, before any assembly, the
ones whose connectors do not mate, the ones longer than ``chain.max_length`` and the
duplicates: chains whose joints, segment transforms and segment masses are the same (e.g.
``link_0.25m, link_0.5m`` and ``link_0.5m, link_0.25m`` between two joints), of which the
first one is kept. Module geometry (:class:`ModuleGeometry`: the in-to-out transform at the
joint's zero, the mass) is read once per module from its URDF.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from ..errors import DesignError
from ..model.kit import ModuleKit, load_kit
from .task import DesignTask

__all__ = ["ModuleGeometry", "Candidate", "Enumeration", "enumerate_chains", "module_geometry", "chain_id",
           "allowed_modules"]

#: Digits the duplicate signature rounds transforms (m) and masses (kg) to.
SIGNATURE_DIGITS = 9


@dataclass(frozen=True)
class ModuleGeometry:
    """What enumeration needs of a module: its in-to-out (or in-to-tool-frame) transform at
    zero joint angles, 4 x 4, and its mass, kg."""

    name: str
    kind: str
    transform: np.ndarray
    mass: float

    @property
    def length(self) -> float:
        """m, the connector offset: how far the module moves the next one."""
        return float(np.linalg.norm(self.transform[:3, 3]))


@dataclass(frozen=True)
class Candidate:
    """One chain of modules, base to tool."""

    chain_id: str                   # a hash of the modules: the chain's name in every output
    modules: tuple                  # module names, base to tool
    joints: int                     # moving joints
    length: float                   # m, stretched out (the sum of the connector offsets)
    mass: float                     # kg, of the moving modules (the base left out)

    @property
    def label(self) -> str:
        return " ".join(self.modules)


@dataclass
class Enumeration:
    """The chains of a task and what was sorted out before any assembly."""

    candidates: list                # unique chains within the limits, Candidate, in enumeration order
    enumerated: int = 0             # chains the grammar gives (base, (joint, links) x n, tool)
    rejected: dict = None           # reason -> count: connector, too_long, duplicate
    duplicates: dict = None         # chain_id of a duplicate -> chain_id of the chain kept

    def __post_init__(self):
        self.rejected = self.rejected or {"connector": 0, "too_long": 0, "duplicate": 0}
        self.duplicates = self.duplicates or {}


def chain_id(modules) -> str:
    """A short stable name of a chain (a hash of its modules)."""
    return "c" + hashlib.sha1(json.dumps(list(modules)).encode()).hexdigest()[:8]


def _urdf_mass(path) -> float:
    root = ET.parse(path).getroot()
    return float(sum(float(m.get("value", 0.0)) for m in root.iter("mass")))


def module_geometry(kit: ModuleKit, name: str) -> ModuleGeometry:
    """The geometry of one kit module (its URDF through Pinocchio, joints at zero)."""
    import pinocchio as pin

    spec = kit[name]
    model = pin.buildModelFromUrdf(str(spec.path))
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    target = spec.tool_frame if spec.kind == "tool" else spec.out.link
    if not model.existFrame(target):
        raise DesignError(f"module '{name}' has no frame '{target}'", where=str(spec.path),
                          hint="its catalogue entry names a link the URDF lacks")
    oMin = data.oMf[model.getFrameId(spec.inp.link)] if spec.inp is not None else pin.SE3.Identity()
    oMt = data.oMf[model.getFrameId(target)]
    return ModuleGeometry(name, spec.kind, (oMin.inverse() * oMt).homogeneous.copy(), _urdf_mass(spec.path))


def allowed_modules(task: DesignTask, kit: ModuleKit) -> dict:
    """kind -> the allowed module names of that kind (kit order), after the kit subset and the
    chain limits; an unknown or wrong-kind name is a DesignError."""
    where = task.source or "design task"
    subset = task.modules or tuple(kit.names())
    for name in subset:
        if name not in kit:
            raise DesignError(f"kit.modules names '{name}', which is not in the kit", where=where,
                              hint=f"known modules are {kit.names()}")
    by_kind = {k: [n for n in kit.names() if n in subset and kit[n].kind == k] for k in ("base", "joint", "link", "tool")}
    for key, kind, names in (("chain.bases", "base", task.chain.bases), ("chain.joint_modules", "joint",
                             task.chain.joint_modules), ("chain.link_modules", "link", task.chain.link_modules),
                             ("chain.tools", "tool", task.chain.tools)):
        for name in names:
            if name not in kit:
                raise DesignError(f"{key} names '{name}', which is not in the kit", where=where,
                                  hint=f"known modules are {kit.names()}")
            if kit[name].kind != kind:
                raise DesignError(f"{key} names '{name}', a {kit[name].kind} module, not a {kind} one", where=where,
                                  hint=f"the {kind} modules are {[n for n in kit.names() if kit[n].kind == kind]}")
        if names:
            by_kind[kind] = [n for n in by_kind[kind] if n in names]
    return by_kind


def _connectors_mate(kit: ModuleKit, modules) -> bool:
    return all(kit[a].out is not None and kit[b].inp is not None and kit[a].out.type == kit[b].inp.type
               for a, b in zip(modules, modules[1:]))


def _signature(modules, geometry: dict) -> tuple:
    """What makes two chains the same arm: the joint modules in order, and between them the
    composed transform and the mass of each segment (links, and the tool at the end)."""
    parts, T, m = [], np.eye(4), 0.0
    for name in modules:
        g = geometry[name]
        if g.kind == "joint":
            parts.append((tuple(np.round(T, SIGNATURE_DIGITS).ravel()), round(m, SIGNATURE_DIGITS), name))
            T, m = g.transform.copy(), g.mass
        else:
            T, m = T @ g.transform, m + g.mass
    parts.append((tuple(np.round(T, SIGNATURE_DIGITS).ravel()), round(m, SIGNATURE_DIGITS)))
    return tuple(parts)


def enumerate_chains(task: DesignTask, kit: ModuleKit | None = None) -> Enumeration:
    """Every chain the task allows (see the module docstring), duplicates and over-long ones
    sorted out and counted.

    Raises
    ------
    DesignError
        The kit (or its subset) has no module of a kind every chain needs.
    """
    kit = kit if kit is not None else load_kit(task.module_dirs)
    where = task.source or "design task"
    by_kind = allowed_modules(task, kit)
    for kind in ("base", "joint", "tool") + (("link",) if task.chain.links_per_joint[0] > 0 else ()):
        if not by_kind[kind]:
            raise DesignError(f"the kit offers no {kind} module for the chains", where=where,
                              hint=f"every chain needs a {kind}: add one to kit.modules (or chain."
                                   f"{'bases' if kind == 'base' else kind + '_modules' if kind != 'tool' else 'tools'})")
    geometry = {n: module_geometry(kit, n) for kind in by_kind.values() for n in kind}
    lo, hi = task.chain.links_per_joint
    link_seqs = [seq for k in range(lo, hi + 1) for seq in itertools.product(by_kind["link"], repeat=k)]
    out = Enumeration(candidates=[])
    seen = {}
    for n in range(task.chain.joints[0], task.chain.joints[1] + 1):
        segment = [(j, *seq) for j in by_kind["joint"] for seq in link_seqs]
        for base, middle, tool in itertools.product(by_kind["base"], itertools.product(segment, repeat=n),
                                                    by_kind["tool"]):
            modules = (base, *itertools.chain.from_iterable(middle), tool)
            out.enumerated += 1
            if not _connectors_mate(kit, modules):
                out.rejected["connector"] += 1
                continue
            length = sum(geometry[m].length for m in modules)
            if length > task.chain.max_length + 1e-12:
                out.rejected["too_long"] += 1
                continue
            cid = chain_id(modules)
            sig = _signature(modules, geometry)
            if sig in seen:
                out.rejected["duplicate"] += 1
                out.duplicates[cid] = seen[sig]
                continue
            seen[sig] = cid
            mass = sum(geometry[m].mass for m in modules if geometry[m].kind != "base")
            out.candidates.append(Candidate(cid, modules, n, float(length), float(mass)))
    return out

