"""Objects in: a scenario made of the objects a Python user already holds.

:func:`compose` turns a robot (a :class:`~ftpf.model.robot.Robot`, a name or a path), an
environment (a constraint object of :mod:`ftpf.plant.constraints`, e.g. ``ftpf.Plane(robot, ...)``,
or an :class:`EnvironmentSpec`), a reference, faults (``ftpf.make_fault(...)`` specs),
a controller (:func:`ADP`, :func:`Baseline` or a :class:`ControllerSpec`) and simulation
settings into the :class:`~ftpf.scenario.Scenario` that ``ftpf.simulate`` runs and the saved
``Result`` records, so that an objects-in run replays and re-runs as a file-made one does.
Each object is read back through its public attributes (a robot assembled in memory by its
modules, one built from a URDF string by its text); one that a scenario cannot describe (a
robot reduced at a non-neutral configuration) is a :class:`~ftpf.errors.ScenarioError`
saying so.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Mapping
from pathlib import Path

from ..errors import ScenarioError
from ..model.kit import default_robots_dir
from .schema import (
    ControllerSpec,
    EnvironmentSpec,
    FilterSpec,
    FtcSpec,
    NoiseSpec,
    ReferenceSpec,
    SensorSpec,
    RobotSpec,
    Scenario,
    SimulationSpec,
    scenario_from_dict,
    scenario_to_dict,
    urdf_file,
)

__all__ = ["ADP", "Baseline", "compose"]


def _spec(cls, value, what: str):
    """``value`` as a ``cls`` spec: the spec itself, or a mapping of its keys (checked, with
    dotted keys, as a scenario file's section)."""
    if isinstance(value, cls):
        return value
    if isinstance(value, Mapping):
        section = {f.name: f for f in dataclasses.fields(Scenario)}[what]
        return getattr(scenario_from_dict({what: dict(value)}), section.name)
    raise ScenarioError(f"{what} = {value!r} is not a {cls.__name__} or a table of its keys", where="ftpf.simulate",
                        hint=f"e.g. ftpf.{cls.__name__}(...) or a dict of [{what}] keys (docs/scenario-keys.md)")


def ADP(mode: str = "corrected", *, model: str = "nominal", model_mass_error=0.2, switches: Mapping | None = None,
        ftc: FtcSpec | Mapping | None = None, **gains) -> ControllerSpec:
    """The ADP controller: ``mode`` (paper | corrected | ftc), the controller's model (the fair
    protocol's ``nominal`` with ``model_mass_error``, or ``exact``), ``switches`` (overrides
    of the mode's), the ftc mode's gains ``ftc`` and any gain of ``[controller.adp]``
    (``ADP(k_eq=5.0, gain_scaling="inertia")``)."""
    return _controller({"kind": "adp", "mode": mode, "model": model, "model_mass_error": model_mass_error,
                        "switches": dict(switches or {}), "adp": gains,
                        "ftc": dataclasses.asdict(ftc) if isinstance(ftc, FtcSpec) else dict(ftc or {})})


def Baseline(*, model: str = "nominal", model_mass_error=0.2, **gains) -> ControllerSpec:
    """The robust hybrid baseline, with any gain of ``[controller.baseline]``; the same model
    protocol as :func:`ADP`."""
    return _controller({"kind": "baseline", "model": model, "model_mass_error": model_mass_error,
                        "baseline": gains})


def _controller(table: dict) -> ControllerSpec:
    return scenario_from_dict({"controller": table}).controller


def _robot(robot) -> tuple[RobotSpec, str]:
    """(RobotSpec, the run's default name) of a Robot object (by its source), a RobotSpec, a
    mapping, or a name or path: ``*.urdf`` a URDF file, ``*.toml`` an assembly file, a shipped
    assembly name, else an example-robot-data name.

    A Robot is recorded by what it was built from: an example-robot-data name, its file (a
    shipped assembly by name), else its kit modules and module folders (``ftpf.assemble``),
    else its URDF text (``Robot.from_urdf_string``, or a file gone since it was loaded), kept
    in ftpf's cache folder by :func:`~ftpf.scenario.schema.urdf_file` as a saved run keeps it.
    ``ftpf.simulate`` then checks that the recorded source builds this very robot
    (:func:`ftpf.run.build.check_recorded_robot`)."""
    # deferred: the configuration imports no implementation; objects in need Pinocchio
    from ..model.robot import Robot

    if isinstance(robot, (RobotSpec, Mapping)):
        spec = _spec(RobotSpec, robot, "robot")
        return spec, Path(spec.example or spec.assembly or spec.urdf).stem or "run"
    if isinstance(robot, (str, Path)):
        text = str(robot)
        if text.endswith(".urdf"):
            spec = RobotSpec(urdf=str(Path(text).resolve()))
        elif text.endswith(".toml") or text in _shipped_assemblies():
            spec = RobotSpec(assembly=str(Path(text).resolve()) if text.endswith(".toml") else text)
        else:
            spec = RobotSpec(example=text)
        return spec, Path(text).stem or "run"
    if not isinstance(robot, Robot):
        raise ScenarioError(f"robot = {robot!r} is not a Robot, a RobotSpec or a name", where="ftpf.simulate",
                            hint="ftpf.Robot.from_example('ur5'), ftpf.assemble([...]), ftpf.load_assembly(...), "
                                 "or a name or path")
    if robot.locked is None:
        raise ScenarioError(f"robot '{robot.name}' has joints fixed away from their neutral position, which a "
                            "scenario cannot describe", where="ftpf.simulate",
                            hint="lock joints with RobotSpec(lock=[...]) (at neutral), or save the reduced URDF")
    source = robot.source or ""
    common = {"tool_frame": robot.tool_frame, "lock": tuple(robot.locked)}
    if source.startswith("example-robot-data:"):
        return RobotSpec(example=source.split(":", 1)[1], **common), source.split(":", 1)[1]
    if source.endswith((".urdf", ".toml")) and Path(source).is_file():
        path = Path(source).resolve()
        if path.parent == _assemblies_dir():  # a shipped assembly: by name, whatever the install
            return RobotSpec(assembly=path.stem, **common), path.stem
        return RobotSpec(**{"urdf" if path.suffix == ".urdf" else "assembly": str(path)}, **common), path.stem
    if robot.modules:  # assembled in memory: the chain and the kit's folders build it again
        chain = tuple(use.module if not use.twist else {"module": use.module, "twist": use.twist}
                      for use in robot.modules)
        return RobotSpec(modules=chain, module_dirs=robot.module_dirs, **common), _name(robot.name)
    return RobotSpec(urdf=str(urdf_file(robot.to_urdf())), **common), _name(robot.name)


def _name(text: str) -> str:
    """A run's default name from its robot's name: folder-safe (``runs/<name>/``)."""
    return re.sub(r"[^\w.-]+", "-", text).strip("-.") or "run"


def _assemblies_dir() -> Path:
    return (default_robots_dir() / "assemblies").resolve()


def _shipped_assemblies() -> set[str]:
    return {p.stem for p in _assemblies_dir().glob("*.toml")}


def _environment(env) -> tuple[EnvironmentSpec, str]:
    """(EnvironmentSpec, tool frame or '') of a constraint object or an EnvironmentSpec."""
    # deferred: the configuration imports no implementation; objects in need Pinocchio
    from ..plant import constraints as c

    if isinstance(env, (EnvironmentSpec, Mapping)):
        return _spec(EnvironmentSpec, env, "environment"), ""
    if isinstance(env, c.Plane):
        return EnvironmentSpec(kind="plane", normal=tuple(env.normal), offset=env.offset), env.frame
    if isinstance(env, c.Cylinder):
        return EnvironmentSpec(kind="cylinder", center=tuple(env.center), axis=tuple(env.axis), radius=env.radius,
                               form=env.form), env.frame
    if isinstance(env, c.Sphere):
        return EnvironmentSpec(kind="sphere", center=tuple(env.center), radius=env.radius, form=env.form), env.frame
    if isinstance(env, c.PaperConstraint):
        r = env.record
        if (int(r.i), int(r.j)) != (0, 1):
            raise ScenarioError(f"the paper's constraint on joints ({r.i}, {r.j}) cannot be described by a "
                                "scenario (its joints are 0 and 1)", where="ftpf.simulate",
                                hint="build it on joints (0, 1)")
        extra = {"offset": float(r.offset)} if env.name == "paper_a" else {"wall": float(r.offset)}
        return EnvironmentSpec(kind=env.name, l1=float(r.l1), l2=float(r.l2), **extra), ""
    raise ScenarioError(f"environment = {env!r} is not a plane, sphere, cylinder, the paper's constraint or an "
                        "EnvironmentSpec", where="ftpf.simulate",
                        hint="ftpf.Plane(robot, normal=..., offset=...), ftpf.Sphere(...), ftpf.Cylinder(...), "
                             "ftpf.paper_constraint_a(robot) or ftpf.EnvironmentSpec(...)")


def _faults(faults) -> tuple:
    # deferred: the configuration imports no implementation; objects in need Pinocchio
    from ..plant.faults import FaultSpec

    out = []
    for i, f in enumerate(faults):
        if isinstance(f, FaultSpec):
            out.append(f.to_dict())
        elif isinstance(f, Mapping):
            out.append(dict(f))
        else:
            raise ScenarioError(f"faults[{i}] = {f!r} is not a fault", where="ftpf.simulate",
                                hint="ftpf.make_fault('step', joint=1, value=2.0, onset=10.0), or a dict of its fields")
    return tuple(out)


def compose(scenario: Scenario | None = None, *, robot=None, environment=None, reference=None, faults=None,
            controller=None, noise=None, filter=None, sensor=None, name: str | None = None,
            **simulation) -> Scenario:
    """``scenario`` (default ``Scenario()``) with each given part replacing its section; the
    keyword arguments left over are ``[simulation]`` keys (``duration=20.0``). The result is
    checked as a scenario file is (a bad value names its dotted key)."""
    base = scenario if scenario is not None else Scenario()
    if not isinstance(base, Scenario):
        raise ScenarioError(f"{base!r} is not a Scenario", where="ftpf.simulate",
                            hint="ftpf.simulate(scenario) or ftpf.simulate(robot, environment=..., ...)")
    parts, robot_name = {}, ""
    if robot is not None:
        parts["robot"], robot_name = _robot(robot)
    if environment is not None:
        parts["environment"], frame = _environment(environment)
        if frame:
            parts["robot"] = dataclasses.replace(parts.get("robot", base.robot), tool_frame=frame)
    if reference is not None:
        parts["reference"] = _spec(ReferenceSpec, reference, "reference")
    if faults is not None:
        parts["faults"] = _faults(faults)
    if controller is not None:
        parts["controller"] = _spec(ControllerSpec, controller, "controller")
    if noise is not None:
        parts["noise"] = _spec(NoiseSpec, noise, "noise")
    if filter is not None:
        parts["filter"] = _spec(FilterSpec, filter, "filter")
    if sensor is not None:
        parts["sensor"] = _spec(SensorSpec, sensor, "sensor")
    if simulation:
        table = scenario_to_dict(Scenario(simulation=base.simulation))["simulation"]
        parts["simulation"] = _spec(SimulationSpec, {**table, **simulation}, "simulation")
    if name is not None:
        parts["name"] = name
    elif "robot" in parts and scenario is None:
        parts["name"] = robot_name
    return scenario_from_dict(scenario_to_dict(dataclasses.replace(base, **parts)))
