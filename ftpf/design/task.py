"""The design task: what the arm must do, which chains may do it, and which faults it must survive.

A task file (TOML, ``docs/design.md``) fills in a :class:`DesignTask`, a tree of frozen
dataclasses whose every key is checked: an unknown key is a :class:`~ftpf.errors.DesignError`
listing the allowed ones, and the scenario parts (``[environment]``, ``[reference]``,
``[set]``) are checked by the scenario schema itself, so that a design runs exactly the
scenarios ``ftpf run`` would.

The path is given in task space: ``start`` is the tool's point at the centre of the path (on
the surface), and ``[reference]`` is a scenario's ``line`` (or ``circle``) reference without
``q0``: each chain's posture is solved for it (:mod:`ftpf.design.filters`).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._io import read_toml
from ..errors import DesignError, FtpfError

__all__ = ["DesignTask", "ChainLimits", "FaultSpace", "Bounds", "FilterSettings", "SearchSettings",
           "load_task", "task_from_dict", "TOP_KEYS", "DEFAULT_FAULTS", "SEARCH_METHODS"]

TOP_KEYS = ("name", "description", "start", "duration", "controllers", "settle", "post_delay", "top",
            "environment", "reference", "set", "kit", "chain", "faults", "bounds", "filters", "search")
#: the default fault set, on every joint: a constant torque (a step), a seized joint, half the torque
DEFAULT_FAULTS = ({"kind": "step", "value": 2.0}, {"kind": "lock"}, {"kind": "loss_of_effectiveness", "kappa": 0.5})
SEARCH_METHODS = ("enumerate", "optuna")
#: the scenario keys a task may not set: the design sets them per chain and per run
OWNED_KEYS = ("robot", "faults", "reference.q0", "controller.kind", "controller.mode", "simulation.duration",
              "simulation.seed", "environment.through_tool")


def _fail(what: str, where: str, hint: str):
    raise DesignError(what, where=where, hint=hint)


def _table(data: dict, key: str, allowed: tuple, where: str) -> dict:
    value = data.get(key, {})
    if not isinstance(value, dict):
        _fail(f"[{key}] must be a table", where, f"write [{key}] then its keys")
    unknown = sorted(set(value) - set(allowed))
    if unknown:
        _fail(f"unknown key(s) {unknown} in [{key}]", where, f"allowed keys are {list(allowed)}")
    return value


def _number(value, key: str, where: str, *, low: float = -math.inf, strict: bool = False) -> float:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or value < low or (strict and value == low):
        _fail(f"{key} = {value!r} must be a number {'>' if strict else '>='} {low:g}", where,
              f"e.g. {key.split('.')[-1]} = {max(low, 0) + 1:g}")
    return float(value)


def _int_range(value, key: str, where: str, low: int) -> tuple[int, int]:
    if isinstance(value, int) and not isinstance(value, bool):
        value = [value, value]
    if (not isinstance(value, list) or len(value) != 2
            or not all(isinstance(v, int) and not isinstance(v, bool) for v in value)
            or value[0] < low or value[0] > value[1]):
        _fail(f"{key} = {value!r} must be [min, max], integers with {low} <= min <= max", where,
              f"e.g. {key.split('.')[-1]} = [2, 4]")
    return int(value[0]), int(value[1])


def _names(value, key: str, where: str) -> tuple[str, ...]:
    if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
        _fail(f"{key} = {value!r} must be a list of module names", where, f'e.g. {key.split(".")[-1]} = ["joint_z"]')
    return tuple(value)


@dataclass(frozen=True)
class ChainLimits:
    """Which chains are enumerated: base, then ``joints`` times (a joint module, then
    ``links_per_joint`` link modules), then a tool; no longer than ``max_length``."""

    joints: tuple = (2, 4)          # [min, max] moving joints
    links_per_joint: tuple = (1, 1)  # [min, max] link modules after each joint (>= 1: a joint with no link
                                     # after it moves nothing, and two massless joints in a row are singular)
    max_length: float = math.inf    # m, the chain stretched out: the sum of the modules' connector offsets
    bases: tuple = ("base",)        # base modules allowed
    joint_modules: tuple = ()       # joint modules allowed (() = every joint module of the kit)
    link_modules: tuple = ()        # link modules allowed (() = every link module of the kit)
    tools: tuple = ()               # tool modules allowed (() = every tool module of the kit)


@dataclass(frozen=True)
class FaultSpace:
    """The fault set to survive: every kind on every joint (or on ``joints``), one at a time."""

    kinds: tuple = DEFAULT_FAULTS   # fault tables without joint and onset (ftpf.plant.faults)
    joints: tuple = ()              # 0-based joints to fault (() = every joint of each chain)
    onset: float = 2.0              # s


@dataclass(frozen=True)
class Bounds:
    """A fault is survived when its run completes and both post-fault errors are within these."""

    joint_error: float = 0.05       # rad, max |e_q| after onset + post_delay
    force_error: float = 1.0        # N, max |f_c - f_d| after onset + post_delay


@dataclass(frozen=True)
class FilterSettings:
    """The cheap filters run before any simulation (:mod:`ftpf.design.filters`)."""

    ik_starts: int = 12             # random starts of the posture IK at the path's centre
    ik_seed: int = 0                # seed of those starts
    rate: float = 100.0             # Hz, the grid the path is solved on by the filters
    singular_tol: float = 0.02      # m/rad, the smallest task singular value allowed along the path
    torque_margin: float = 0.0      # share of each effort limit the static torque must leave free (0..1)


@dataclass(frozen=True)
class SearchSettings:
    """``enumerate``: simulate every survivor; ``optuna``: a seeded TPE search of ``trials`` chains."""

    method: str = "enumerate"       # enumerate | optuna
    trials: int = 30                # optuna: chains tried (each one screened, survivors simulated)
    batch: int = 6                  # optuna: chains asked per campaign batch
    seed: int = 0                   # optuna: the sampler's seed


@dataclass(frozen=True)
class DesignTask:
    """A parsed task file (docs/design.md)."""

    name: str
    start: tuple                    # m (3,), the tool at the centre of the path, on the surface
    environment: dict               # a scenario's [environment] (a fixed surface: no through_tool)
    reference: dict                 # a scenario's [reference], kind line or circle, without q0
    duration: float = 6.0           # s, simulated time of every run
    controllers: tuple = ({"kind": "adp", "mode": "ftc"},)  # [controller] tables, each run on every chain x fault
    settle: float = 1.0             # s, errors are measured from here
    post_delay: float = 0.5         # s, the post-fault window starts this long after the onset
    top: int = 5                    # chains whose assemblies, scenarios and figures are written
    fixed: tuple = ()               # ((dotted scenario key, value), ...) from [set], on every run
    module_dirs: tuple = ()         # more module folders (absolute), on top of the shipped kit
    modules: tuple = ()             # the kit subset allowed (() = the whole kit)
    chain: ChainLimits = field(default_factory=ChainLimits)
    faults: FaultSpace = field(default_factory=FaultSpace)
    bounds: Bounds = field(default_factory=Bounds)
    filters: FilterSettings = field(default_factory=FilterSettings)
    search: SearchSettings = field(default_factory=SearchSettings)
    description: str = ""
    source: str = ""                # the file it was read from

    def base_scenario(self) -> dict:
        """The scenario dict every run starts from (no robot, no q0, no fault)."""
        return {"name": self.name, "environment": dict(self.environment), "reference": dict(self.reference),
                "simulation": {"duration": self.duration}}


def _check_scenario_parts(task: DesignTask, where: str) -> None:
    """The scenario parts go through the scenario schema: an unknown key or a bad value is named."""
    from ..scenario import scenario_from_dict, with_overrides

    try:
        scenario = scenario_from_dict(task.base_scenario())
        scenario = with_overrides(scenario, dict(task.fixed)) if task.fixed else scenario
        for table in task.controllers:
            with_overrides(scenario, {f"controller.{k}": v for k, v in table.items()})
    except FtpfError as exc:
        _fail(f"{exc.what}" + (f" [{exc.where}]" if exc.where else ""), where, exc.hint or "see docs/scenario-keys.md")


def task_from_dict(data: dict, source: str = "design task") -> DesignTask:
    """A :class:`DesignTask` from the dict of a task file (``source`` names it in errors;
    relative ``kit.module_dirs`` resolve against its folder)."""
    where = str(source)
    if not isinstance(data, dict):
        _fail("a design task must be a table", where, "see docs/design.md")
    unknown = sorted(set(data) - set(TOP_KEYS))
    if unknown:
        _fail(f"unknown key(s) {unknown}", where, f"allowed keys are {list(TOP_KEYS)}")
    name = data.get("name", Path(where).stem)
    if not isinstance(name, str) or not name or any(c in name for c in "/\\") or name in (".", ".."):
        _fail(f"name = {name!r} is not a plain name", where, "e.g. name = 'wall-polish' (the default output "
              "folder is designs/<name>/)")
    start = data.get("start")
    if (not isinstance(start, list) or len(start) != 3
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in start)):
        _fail(f"start = {start!r} must be the tool's point at the centre of the path, 3 numbers in m", where,
              "e.g. start = [1.0, 0.4, 0.0] (on the surface of [environment])")
    env = data.get("environment")
    if not isinstance(env, dict) or not env:
        _fail("no [environment]", where, 'give the surface as a scenario\'s [environment], e.g. kind = "plane", '
              "normal = [1, 0, 0], offset = 1.0")
    if env.get("through_tool"):
        _fail("environment.through_tool = true: the surface would move with each chain's posture", where,
              "give the surface itself (a plane's offset), with start on it")
    ref = data.get("reference", {})
    if not isinstance(ref, dict) or ref.get("kind", "line") not in ("line", "circle"):
        _fail(f"reference = {ref!r} must be a line or circle reference", where,
              'write [reference] kind = "line", path_dir = [0, 1, 0], path_size = 0.1, f_d = 5.0')
    if "q0" in ref:
        _fail("reference.q0 is given: the design solves each chain's posture for the task", where,
              "drop q0; start places the path")
    ref = {"kind": "line", **ref}
    fixed = data.get("set", {})
    if not isinstance(fixed, dict):
        _fail("[set] must be a table of dotted scenario keys", where, '"controller.adp.gain_scaling" = "inertia"')
    for key in fixed:
        if any(key == k or key.startswith(k + ".") for k in OWNED_KEYS):
            _fail(f"[set] '{key}' is set by the design for every chain and run", where,
                  "use the task's own keys: duration, controllers, [faults], [chain]")
    controllers = data.get("controllers", [{"kind": "adp", "mode": "ftc"}])
    if (not isinstance(controllers, list) or not controllers
            or not all(isinstance(c, dict) and c.get("kind") in ("adp", "baseline") for c in controllers)):
        _fail(f"controllers = {controllers!r} must be a non-empty list of [controller] tables", where,
              'e.g. controllers = [{kind = "adp", mode = "ftc"}, {kind = "baseline"}]')

    kit = _table(data, "kit", ("modules", "module_dirs"), where)
    base_dir = Path(where).parent if os.path.isfile(where) else Path.cwd()
    dirs = kit.get("module_dirs", [])
    if not isinstance(dirs, list) or not all(isinstance(d, str) for d in dirs):
        _fail(f"kit.module_dirs = {dirs!r} must be a list of folders", where, 'e.g. module_dirs = ["modules"]')
    module_dirs = tuple(str((base_dir / d).resolve()) for d in dirs)
    modules = _names(kit.get("modules", []), "kit.modules", where) if "modules" in kit else ()
    if "modules" in kit and not modules:
        _fail("kit.modules = []: an empty kit builds no chain", where,
              "list the modules the chains may use, or drop kit.modules for the whole kit")

    c = _table(data, "chain", ("joints", "links_per_joint", "max_length", "bases", "joint_modules",
                               "link_modules", "tools"), where)
    chain = ChainLimits(
        joints=_int_range(c.get("joints", [2, 4]), "chain.joints", where, 1),
        links_per_joint=_int_range(c.get("links_per_joint", [1, 1]), "chain.links_per_joint", where, 0),
        max_length=_number(c["max_length"], "chain.max_length", where, low=0.0, strict=True)
        if "max_length" in c else math.inf,
        bases=_names(c.get("bases", ["base"]), "chain.bases", where),
        joint_modules=_names(c.get("joint_modules", []), "chain.joint_modules", where),
        link_modules=_names(c.get("link_modules", []), "chain.link_modules", where),
        tools=_names(c.get("tools", []), "chain.tools", where))

    f = _table(data, "faults", ("kinds", "joints", "onset"), where)
    kinds = f.get("kinds", [dict(k) for k in DEFAULT_FAULTS])
    if not isinstance(kinds, list) or not all(isinstance(k, dict) and isinstance(k.get("kind"), str) for k in kinds):
        _fail(f"faults.kinds = {kinds!r} must be a list of fault tables", where,
              'e.g. kinds = [{kind = "step", value = 2.0}, {kind = "lock"}]')
    for k in kinds:
        if "joint" in k or "onset" in k:
            _fail(f"faults.kinds entry {k!r} sets joint or onset", where,
                  "faults.joints and faults.onset set them for every kind")
    joints = f.get("joints", [])
    if not isinstance(joints, list) or not all(isinstance(j, int) and not isinstance(j, bool) and j >= 0
                                               for j in joints):
        _fail(f"faults.joints = {joints!r} must be a list of 0-based joint indices", where,
              "e.g. joints = [0, 1] (empty: every joint)")
    duration = _number(data.get("duration", 6.0), "duration", where, low=0.0, strict=True)
    onset = _number(f.get("onset", min(2.0, duration / 2)), "faults.onset", where, low=0.0)
    if onset >= duration:
        _fail(f"faults.onset = {onset:g} s is not before the end of the run (duration = {duration:g} s)", where,
              "put the onset inside the run")
    faults = FaultSpace(kinds=tuple(kinds), joints=tuple(joints), onset=onset)

    b = _table(data, "bounds", ("joint_error", "force_error"), where)
    bounds = Bounds(joint_error=_number(b.get("joint_error", 0.05), "bounds.joint_error", where, low=0.0, strict=True),
                    force_error=_number(b.get("force_error", 1.0), "bounds.force_error", where, low=0.0, strict=True))
    fl = _table(data, "filters", ("ik_starts", "ik_seed", "rate", "singular_tol", "torque_margin"), where)
    starts = fl.get("ik_starts", 12)
    if isinstance(starts, bool) or not isinstance(starts, int) or starts < 1:
        _fail(f"filters.ik_starts = {starts!r} must be an integer >= 1", where, "e.g. ik_starts = 12")
    margin = _number(fl.get("torque_margin", 0.0), "filters.torque_margin", where, low=0.0)
    if margin >= 1.0:
        _fail(f"filters.torque_margin = {margin:g} leaves no torque", where, "a share of the effort limit, 0 <= m < 1")
    filters = FilterSettings(ik_starts=starts, ik_seed=int(fl.get("ik_seed", 0)),
                             rate=_number(fl.get("rate", 100.0), "filters.rate", where, low=0.0, strict=True),
                             singular_tol=_number(fl.get("singular_tol", 0.02), "filters.singular_tol", where, low=0.0),
                             torque_margin=margin)
    s = _table(data, "search", ("method", "trials", "batch", "seed"), where)
    method = s.get("method", "enumerate")
    if method not in SEARCH_METHODS:
        _fail(f"search.method = {method!r} is not one of {SEARCH_METHODS}", where, 'e.g. method = "optuna"')
    ints = {}
    for key, default, low in (("trials", 30, 1), ("batch", 6, 1), ("seed", 0, 0)):
        v = s.get(key, default)
        if isinstance(v, bool) or not isinstance(v, int) or v < low:
            _fail(f"search.{key} = {v!r} must be an integer >= {low}", where, f"e.g. {key} = {max(default, low)}")
        ints[key] = v
    top = data.get("top", 5)
    if isinstance(top, bool) or not isinstance(top, int) or top < 1:
        _fail(f"top = {top!r} must be an integer >= 1", where, "the chains written out, e.g. top = 5")
    task = DesignTask(
        name=name, start=tuple(float(v) for v in start), environment=dict(env), reference=ref,
        duration=duration, controllers=tuple(dict(c) for c in controllers),
        settle=_number(data.get("settle", 1.0), "settle", where, low=0.0),
        post_delay=_number(data.get("post_delay", 0.5), "post_delay", where, low=0.0),
        top=top, fixed=tuple(fixed.items()), module_dirs=module_dirs, modules=modules, chain=chain,
        faults=faults, bounds=bounds, filters=filters, search=SearchSettings(method=method, **ints),
        description=str(data.get("description", "")), source=where)
    if task.settle >= onset:
        _fail(f"settle = {task.settle:g} s is not before the fault onset {onset:g} s", where,
              "the fault-free window [settle, onset] must not be empty")
    _check_scenario_parts(task, where)
    _check_start(task, where)
    return task


def _check_start(task: DesignTask, where: str) -> None:
    env = task.environment
    if env.get("kind") != "plane":
        return
    n = np.asarray(env.get("normal", (1.0, 0.0, 0.0)), dtype=float)
    gap = float(n @ np.asarray(task.start) / np.linalg.norm(n) - float(env.get("offset", 1.5)))
    if abs(gap) > 1e-9:
        _fail(f"start = {list(task.start)} is {gap:.4g} m off the plane n.p = {env.get('offset', 1.5)}", where,
              "put start on the surface (the path's centre is where the tool presses)")


def load_task(path) -> DesignTask:
    """Read a design task file (TOML)."""
    path = Path(path)
    if not os.path.isfile(path):
        _fail("design task file not found", str(path), "give the path to a task .toml (examples/design/ has one)")
    return task_from_dict(read_toml(path, DesignError), source=str(path))
