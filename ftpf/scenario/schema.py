"""The scenario tree: frozen dataclasses describing one closed-loop run, and its files.

``Scenario()`` with the defaults alone is a valid run (the paper's configuration A, corrected
ADP). Every field comments its unit. Plain dicts (from TOML or JSON) fill the tree with
:func:`scenario_from_dict`; unknown keys raise :class:`~ftpf.errors.ScenarioError` listing the
allowed ones; :func:`scenario_to_dict` gives the resolved scenario stored with the results.
:func:`with_overrides` and :func:`parse_override` change it by dotted keys, :func:`load_scenario`
reads a scenario file or a shipped name (:func:`shipped_scenarios`), and :func:`paper_scenario`
gives the paper's two configurations with Table 1's values.

Turning a scenario into the objects of a run is :mod:`ftpf.run.build`.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._io import atomic_write, cache_home, read_toml
from ..control.config import ADPParams, BaselineParams, RegressorParams
from ..errors import ScenarioError
from ..plant.config import COMPLIANCES, CONTACTS, INTEGRATORS, SimulatorParams
from ..settings.fields import (
    Checked,
    check_value,
    choice,
    coerce,
    is_internal,
    joint,
    names,
    nonnegative,
    numbers,
    positive,
    setting,
    vector3,
)

__all__ = ["RobotSpec", "EnvironmentSpec", "ReferenceSpec", "ADPParams", "FtcSpec", "BaselineParams", "ControllerSpec",
           "MODELS", "ENVIRONMENTS", "REFERENCES",
           "SimulationSpec", "NoiseSpec", "FilterSpec", "SensorSpec", "Scenario", "scenario_from_dict", "scenario_to_dict",
           "with_overrides", "parse_override", "load_scenario", "resolve_scenario_path", "shipped_scenarios",
           "default_scenarios_dir", "paper_scenario", "check_value", "absolute_paths", "is_robot_file", "urdf_file"]


#: The environments, references and controller models a scenario names.
ENVIRONMENTS = ("paper_a", "paper_b", "paper_b_literal", "plane", "sphere", "cylinder")
REFERENCES = ("paper_a", "paper_b", "hold", "line", "circle")
MODELS = ("nominal", "exact")


#: the controller kinds (``controller.kind``): each is made by ftpf.run.build.CONTROLLERS
CONTROLLER_KINDS = ("adp", "baseline")


@dataclass(frozen=True)
class RobotSpec:
    """Which robot: at most one source, ``assembly`` (file or shipped name), ``modules`` (an
    assembly written inline, as an assembly file's ``modules``; how a run of an arm from
    ``ftpf.assemble`` records it), ``urdf`` or ``example``; none of them is the paper's arm
    (the shipped assembly ``paper_a``). Two set at once is an error (one would silently win);
    an override of one source (``--set robot.example=ur5``) replaces the robot, clearing the
    others unless they are set in the same overrides."""

    assembly: str = ""          # assembly .toml or shipped name ("" and no other source: paper_a)
    modules: tuple = ()         # an assembly inline: kit module names from base to tool, each a name or
                             # a table {module = "joint_x", twist = 1.5708} (rad about the chain axis)
    module_dirs: tuple = names()  # with modules: folders of more modules, each with its modules.toml, on
                             # top of the shipped kit (relative ones against the scenario file's folder)
    urdf: str = ""              # path to a URDF file
    example: str = ""           # example-robot-data name, e.g. "ur5"
    tool_frame: str = ""        # frame touching the environment ("" = the robot's tool frame)
    lock: tuple = names()      # joint names fixed at their neutral position (e.g. Panda fingers)

    def __post_init__(self):
        # each module a name, or its table as sorted (key, value) pairs: the spec stays hashable
        # (the robot is cached by it); the keys and values are the assembly's to check when built
        if not isinstance(self.modules, (tuple, list)):
            raise ScenarioError(f"robot.modules = {self.modules!r} must be a list", where="scenario",
                                hint='list the modules from base to tool, e.g. ["base", "joint_z", "link_1m", "tool"]')
        entries = []
        for i, entry in enumerate(self.modules):
            if isinstance(entry, tuple) and all(isinstance(p, tuple) and len(p) == 2 for p in entry):
                entry = dict(entry)
            if isinstance(entry, dict) and all(isinstance(k, str) and isinstance(v, (str, int, float))
                                               for k, v in entry.items()):
                entry = tuple(sorted(entry.items()))
            elif not isinstance(entry, str):
                raise ScenarioError(f"robot.modules[{i}] = {entry!r} is neither a module name nor a table",
                                    where="scenario", hint='write "joint_z" or { module = "joint_x", twist = 1.5708 }')
            entries.append(entry)
        object.__setattr__(self, "modules", tuple(entries))

    def chain(self) -> list:
        """``modules`` as an assembly file lists them (names and tables), for
        :func:`ftpf.model.assembly.assemble`."""
        return [dict(entry) if isinstance(entry, tuple) else entry for entry in self.modules]


#: ``environment.damping`` / ``dissipation`` = -1: from ``environment.damping_ratio``
#: (:func:`ftpf.run.build.contact_damping`)
AUTO_DAMPING = -1.0


@dataclass(frozen=True)
class EnvironmentSpec(Checked):
    """The rigid environment Phi(q) = 0 (see ftpf.plant.constraints) and its contact-force sign: the
    measured f_c = -lambda is the force the tool exerts along +grad Phi, positive when it
    pushes towards the side where Phi > 0. paper_a: Phi_A = l1 + l2 cos q2 - offset (the
    wheel), f_c > 0 presses it; paper_b: Phi_B = x - wall, f_c > 0 pushes the wall along +x;
    plane: Phi = n.p - offset, f_c > 0 pushes along +normal; sphere: Phi = |p - center| - radius
    (distance form), f_c > 0 pushes away from the centre (a tool pressing on the outside of a
    ball has f_c < 0; flip the sign of f_d, or press from inside); cylinder: the same about
    the axis through center along axis. Baumgarte gains stabilise the constraint's drift."""

    kind: str = choice("paper_a", ENVIRONMENTS)  # paper_a | paper_b | paper_b_literal | plane | sphere | cylinder
    l1: float = setting(1.0, ge=1e-6)  # m, link lengths of the paper's joint-space constraints (a micrometre
                             # at least: a shorter link has no length a constraint can hold)
    l2: float = setting(1.0, ge=1e-6)  # m
    offset: float = 1.5         # m, Phi_A = l1 + l2 cos q2 - offset; plane: n.p - offset
    wall: float = 1.0           # m, Phi_B: the wall x = wall
    normal: tuple = numbers((1.0, 0.0, 0.0))   # plane normal (unit after normalisation)
    center: tuple = numbers((0.0, 0.0, 0.0))   # m, sphere centre / a point on the cylinder axis
    axis: tuple = numbers((0.0, 0.0, 1.0))     # cylinder axis direction
    radius: float = positive(1.0)  # m, sphere / cylinder radius
    form: str = choice("distance", ("distance", "squared"))  # sphere/cylinder: distance (|d| - r) | squared ((|d|^2 - r^2)/2)
    through_tool: bool = False  # plane: set the offset so that it passes through the tool at reference.q0
    baumgarte_alpha: float = nonnegative(SimulatorParams.baumgarte_alpha)  # 1/s, the plant's constraint
                             # stabilisation (ftpf.plant.simulator.SimulatorParams, whose defaults these are)
    baumgarte_beta: float = nonnegative(SimulatorParams.baumgarte_beta)  # 1/s
    contact: str = choice(SimulatorParams.contact, CONTACTS)  # bilateral (the paper's rigid Phi = 0) |
                             # unilateral (rigid, pushes only: separation, impacts) | compliant (a force
                             # from the penetration Phi > 0); ftpf.plant.contact, docs/contact.md
    compliance: str = choice(SimulatorParams.compliance, COMPLIANCES)  # compliant: linear (k delta + d
                             # delta_dot) | hunt_crossley (k delta (1 + c delta_dot))
    stiffness: float = positive(SimulatorParams.stiffness)  # N/m, the compliant surface's k
    damping: float = setting(AUTO_DAMPING, ge=AUTO_DAMPING)  # N·s/m, the linear law's d; -1: from
                             # damping_ratio, d = 2 zeta sqrt(k m) with m the arm's effective mass at the contact
    dissipation: float = setting(AUTO_DAMPING, ge=AUTO_DAMPING)  # s/m, the Hunt-Crossley law's c; -1: from
                             # damping_ratio, its damping k c delta at rest (delta = f_d / k) that same d: c = d / f_d
    damping_ratio: float = positive(1.0)  # zeta of the damping left at -1 (1: critical at the contact)
    restitution: float = setting(SimulatorParams.restitution, ge=0.0, le=1.0)  # unilateral impacts:
                             # J v+ = -e J v- (0: plastic, the tool stays on the surface; 1: elastic)
    retract_depth: float = nonnegative(0.0)  # compliant: how far the surface retracts, m (units of Phi; 0:
                             # never), from retract_at over retract_ramp, held retract_hold, back over retract_back
    retract_at: float = nonnegative(0.0)  # s, when the surface starts to retract
    retract_hold: float = nonnegative(0.0)  # s, how long it stays retracted
    retract_ramp: float = positive(SimulatorParams.retract_ramp)  # s, how long it takes to go away
    retract_back: float = positive(SimulatorParams.retract_back)  # s, how long it takes to come back


@dataclass(frozen=True)
class ReferenceSpec(Checked):
    """The desired motion and force."""

    kind: str = choice("paper_a", REFERENCES)  # paper_a | paper_b | hold (q_d = q0) | line | circle (tool path, IK)
    q0: tuple = numbers(())              # rad: the held configuration (hold), or the IK posture (line, circle)
    path_offset: tuple = vector3((0.0, 0.0, 0.0))  # m, path centre relative to the tool at q0 (line, circle)
    path_dir: tuple = vector3((0.0, 1.0, 0.0), direction=True)  # line direction / the circle's first axis
    path_dir2: tuple = vector3((1.0, 0.0, 0.0), direction=True)  # the circle's second axis
    path_size: float = nonnegative(0.1)  # m, line amplitude / circle radius
    path_omega: float = 1.0     # rad/s
    f_d: float = 5.0            # desired contact force (multiplier units: N for normalised Phi)
    initial_offset: float = 0.05  # rad, q(0) = q_d(0) + offset on joint `offset_joint`, along Phi
    offset_joint: int = joint(0)  # the joint of the initial offset: 0-based index or joint name

    def __post_init__(self):
        super().__post_init__()
        a, b = (np.asarray(v, dtype=float) for v in (self.path_dir, self.path_dir2))
        if self.kind == "circle" and a.shape == b.shape == (3,) and \
                np.linalg.norm(np.cross(a, b)) <= 1e-9 * np.linalg.norm(a) * np.linalg.norm(b):
            raise ScenarioError(f"reference.path_dir = {list(self.path_dir)!r} and reference.path_dir2 = "
                                f"{list(self.path_dir2)!r} are parallel: a circle needs two axes", where="scenario",
                                hint="give two directions in the circle's plane, e.g. [1, 0, 0] and [0, 1, 0]")


@dataclass(frozen=True)
class FtcSpec(Checked):
    """The gains the ``ftc`` mode uses in place of [controller.adp]'s (which keep Table 1's
    values for the paper and corrected modes); every other ADP gain, the fusion's k_deq and
    k_eq among them, is [controller.adp]'s (docs/ftc.md)."""

    Q: float = positive(45000.0)  # cost weight on |m_a|^2: with R the loop gain k = sqrt(Q / R), N·m per unit m_a
    R: float = positive(4.5)  # cost weight on |u_fb|^2, 1/(N·m)^2
    k_tau: float = nonnegative(2.0, vector=True)  # force-integral weight in m_a (k k_tau dt = 0.2)
    alpha_K: float = nonnegative(5.0)  # 1/s, the normalised critic gradient's rate
    critic_eps: float = positive(ADPParams.critic_eps)  # its regularisation (dimensionless: h^T h + eps |m|^4)
    p_max: float = positive(5000.0)  # upper edge of the eigenvalue band of P(W_K)
    alpha2: float = positive(RegressorParams.alpha2)  # 1/s, observer gain on v
    gamma_F: float = positive(RegressorParams.gamma_F)  # 1/s^2, observer adaptation gain
                             # (H(s) = gamma_F / (s^2 + alpha2 s + gamma_F))
    # the model-error identifier (ftpf.control.regressor.RegressorParams, whose defaults these are)
    t_start: float = nonnegative(RegressorParams.t_start)  # s, the model-error fit starts
    t_warmup: float = nonnegative(RegressorParams.t_warmup)  # s, fault detection is armed
    threshold: float = positive(RegressorParams.threshold)  # N·m, a residual |F_hat - H[Y] delta| above it is a fault
    p0: float = positive(RegressorParams.p0)  # prior variance of each body's parameter scale


@dataclass(frozen=True)
class ControllerSpec(Checked):
    """Which controller, its mode and switches, the gains of each, and the model it gets.

    The fair protocol: every model-based part of every controller (the ADP observer and
    feedforward, the baseline's computed torque) uses the same nominal model, the plant's with
    each link's mass and rotational inertia scaled by 1 + e (``model_mass_error`` e: a scalar
    gives +e, -e, ... alternating over the links; ``noise.mass_error`` adds a seeded random
    part). The plant's exact model is the named idealisation ``model = "exact"``."""

    kind: str = choice("adp", CONTROLLER_KINDS)  # adp | baseline
    mode: str = choice("corrected", ("paper", "corrected", "ftc"))  # paper | corrected | ftc (ADP only)
    model: str = choice("nominal", MODELS)  # nominal | exact: the controller's robot model
    model_mass_error: float = setting(0.2, gt=-1.0, vector=True)  # relative link-mass error
                                # of the nominal model: a scalar (+e, -e, ...) or one value per link
    switches: tuple = field(default=(), metadata={"table": True})  # (name, value) overrides of the mode's ADPSwitches
    adp: ADPParams = field(default_factory=ADPParams)
    ftc: FtcSpec = field(default_factory=FtcSpec)
    baseline: BaselineParams = field(default_factory=BaselineParams)


@dataclass(frozen=True)
class SimulationSpec(Checked):
    """Digital loop and plant integration."""

    duration: float = positive(60.0)  # s
    control_rate: float = positive(1000.0)  # Hz, controller ticks (zero-order hold in between)
    substeps: int = nonnegative(0)  # plant steps per control tick; 0: chosen from the contact (1 for a rigid
                                    # one; for a compliant one, enough that the stiffest mode is stable)
    measurement_delay: int = nonnegative(0)  # control ticks: the controller receives at tick i the
                             # measurement taken at tick i - N (tick 0's before), the filter after it
    log_every: int = positive(1)  # log one sample every N control ticks (and the last tick run);
                                   # the controller and the plant still run every tick
    integrator: str = choice(SimulatorParams.integrator, INTEGRATORS)  # rk4 | euler
    gravity: tuple = numbers(())         # m/s^2 override of gravity (() = the model's, -9.81 along z)
    max_torque: float = positive(1e4)  # N·m, a larger |u| stops the run (divergence)
    max_velocity: float = positive(1e3)  # rad/s, a larger |v| stops the run
    raise_on_failure: bool = False  # raise SimulationError instead of returning success=False
    seed: int = nonnegative(0)  # seed of every random choice of the run
    engine: str = choice("pinocchio", ("pinocchio", "mujoco"))  # the plant: pinocchio (ftpf's own) | mujoco
                                # (the optional extra ftpf[mujoco]: MuJoCo's contact; ftpf.plant.mujoco_engine)
    backend: str = choice("auto", ("auto", "python", "compiled"))  # auto | python | compiled: the loop in Python, or the numba kernel
                                # (ftpf.compiled; auto = compiled where supported and numba is installed)
    joint_limits: str = choice("note", ("note", "stop", "ignore"))  # note | stop | ignore: q outside the model's position limits (ftpf.run.violations)
    effort_limits: str = choice("note", ("note", "stop", "ignore", "saturate"))  # note | stop | ignore | saturate: |u| above the model's effort limits
                                 # (saturate: the actuators clip the torque the plant receives)
    viscous_friction: float = nonnegative(0.0, vector=True)  # N·m·s/rad, the plant's joint friction
                             # b v (ftpf.plant.friction; 0: none; the controllers do not know it)
    coulomb_friction: float = nonnegative(0.0, vector=True)  # N·m, the plant's Coulomb level F_c,
                             # smoothed as F_c tanh(v / friction_velocity)
    friction_velocity: float = positive(SimulatorParams.friction_velocity)  # rad/s, the velocity
                             # scale of the smooth Coulomb term
    tensile_contact: str = choice("note", ("note", "stop", "ignore"))  # note | stop | ignore: f_c < 0, the robot pulling on the surface
    joint_stops: bool = SimulatorParams.joint_stops  # the model's position limits as hard stops in the
                             # plant (unilateral, impacts; ftpf.plant.contact), not only checked (joint_limits)
    stop_restitution: float = setting(SimulatorParams.stop_restitution, ge=0.0, le=1.0)  # the stops'
                             # impacts: v_j+ = -e v_j- (0: plastic, the joint rests on its stop)


@dataclass(frozen=True)
class NoiseSpec(Checked):
    """Seeded randomness of a run, drawn from ``simulation.seed`` (ftpf.run.noise): Gaussian
    measurement noise on what the controller sees, and an uncertain set-up. All zero: the run
    is deterministic and the seed has no effect."""

    # standard deviations of the measurement noise: a scalar, or one value per channel
    q: float = nonnegative(0.0, vector=True)  # rad, each joint angle
    v: float = nonnegative(0.0, vector=True)  # rad/s, each joint velocity
    f_c: float = nonnegative(0.0, vector=True)  # each contact force (N for a normalised Phi)
    initial_offset: float = nonnegative(0.0)  # rad, std of a random extra initial offset on reference.offset_joint
    mass_error: float = nonnegative(0.0)  # std of a random relative error of each link mass of the
                                 # controller's nominal model, on top of its fixed mass error


@dataclass(frozen=True)
class FilterSpec(Checked):
    """A first-order low-pass filter on what the controller measures (ftpf.run.filtering), after
    the measurement noise. Cutoffs in Hz, a scalar or one per channel; 0 = not filtered (all
    zero: no filter, the run is the unfiltered one)."""

    q: float = nonnegative(0.0, vector=True)  # Hz, joint angles
    v: float = nonnegative(0.0, vector=True)  # Hz, joint velocities
    f_c: float = nonnegative(0.0, vector=True)  # Hz, contact forces


@dataclass(frozen=True)
class SensorSpec(Checked):
    """The force sensor between the contact and what the controller measures (ftpf.run.sensor):
    its bandwidth, bias, drift and delay, in that order; the white noise of [noise] f_c is added
    to its reading. All zero: the ideal sensor, and the run is the one without it."""

    bandwidth: float = nonnegative(0.0, vector=True)  # Hz, a first-order low-pass on the contact force (0: none)
    bias: float = setting(0.0, vector=True)  # a constant offset of the reading (N for a normalised Phi)
    drift: float = setting(0.0, vector=True)  # per s: the offset grows by this every second from t = 0
    delay: int = nonnegative(0)  # control ticks from the contact's force to the sensor's reading


@dataclass(frozen=True)
class Scenario:
    """One closed-loop run."""

    name: str = "paper-a"      # the run's name: its results go to runs/<name>/ (no folders in it)
    robot: RobotSpec = field(default_factory=RobotSpec)
    environment: EnvironmentSpec = field(default_factory=EnvironmentSpec)
    reference: ReferenceSpec = field(default_factory=ReferenceSpec)
    faults: tuple = field(default=(), metadata={"faults": True})  # fault tables {"kind": ..., "joint": ..., ...} (ftpf.plant.faults)
    controller: ControllerSpec = field(default_factory=ControllerSpec)
    simulation: SimulationSpec = field(default_factory=SimulationSpec)
    noise: NoiseSpec = field(default_factory=NoiseSpec)
    filter: FilterSpec = field(default_factory=FilterSpec)
    sensor: SensorSpec = field(default_factory=SensorSpec)


# ---------------------------------------------------------------------------- dict <-> tree
def _from_dict(cls, data, path: str):
    if isinstance(data, cls):
        return data
    if not isinstance(data, dict):
        raise ScenarioError(f"[{path or 'scenario'}] must be a table, got {data!r}", where="scenario",
                            hint="write it as a TOML table")
    fields = {f.name: f for f in dataclasses.fields(cls) if not is_internal(f)}  # internal: set by ftpf
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ScenarioError(f"unknown key(s) {unknown} in [{path or 'scenario'}]", where="scenario",
                            hint=f"allowed keys are {sorted(fields)}")
    kwargs = {}
    defaults = cls()
    for name, value in data.items():
        sub = f"{path}.{name}" if path else name
        default = getattr(defaults, name)
        if dataclasses.is_dataclass(default):
            kwargs[name] = _from_dict(type(default), value, sub)
        else:
            meta = fields[name].metadata
            kwargs[name] = coerce(value, default, sub, meta.get("vector", False), meta.get("numbers", False),
                                   meta.get("joint", False))
            check_value(kwargs[name], fields[name], sub)
    return cls(**kwargs)


def scenario_from_dict(data: dict) -> Scenario:
    """A :class:`Scenario` from nested dicts; missing keys take the defaults."""
    return _from_dict(Scenario, data, "")


def _plain(value):
    if dataclasses.is_dataclass(value):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value) if not is_internal(f)}
    if isinstance(value, tuple):
        if value and all(isinstance(v, tuple) and len(v) == 2 and isinstance(v[0], str) for v in value):
            return {k: _plain(v) for k, v in value}
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


def scenario_to_dict(scenario: Scenario) -> dict:
    """The scenario as nested plain dicts and lists (JSON/TOML-serialisable)."""
    return _plain(scenario)


#: The dotted keys of the robot's sources: an override of one clears the others.
ROBOT_SOURCES = ("robot.assembly", "robot.modules", "robot.urdf", "robot.example")


def with_overrides(scenario: Scenario, overrides: dict) -> Scenario:
    """A copy with dotted keys replaced: ``{"simulation.duration": 5.0}``."""
    data = scenario_to_dict(scenario)
    sources = [k for k, v in overrides.items() if k in ROBOT_SOURCES and v]
    cleared = (*ROBOT_SOURCES, "robot.module_dirs")  # the inline assembly's folders go with it
    for key in cleared:  # a new robot source replaces the robot: the others are cleared
        if sources and key not in overrides and not (key == "robot.module_dirs" and "robot.modules" in sources):
            data["robot"][key.split(".")[1]] = getattr(RobotSpec(), key.split(".")[1])
    for key, value in overrides.items():
        node = data
        parts = key.split(".")
        for i, part in enumerate(parts[:-1]):
            if part == "switches" and i == 1 and parts[0] == "controller" and node.get(part) == []:
                node[part] = {}  # no switch set yet: controller.switches.<name>=<value> starts the table
            if not isinstance(node.get(part), dict):
                raise ScenarioError(f"override '{key}': '{part}' is not a table", where="scenario",
                                    hint="use dotted keys of the scenario tree, e.g. simulation.duration")
            node = node[part]
        in_switches = parts[:2] == ["controller", "switches"] and len(parts) == 3  # names checked by the mode
        if parts[-1] not in node and parts[-1] != "switches" and not in_switches:
            raise ScenarioError(f"override '{key}': unknown key '{parts[-1]}'", where="scenario",
                                hint=f"allowed keys there are {sorted(node)}")
        node[parts[-1]] = value
    return scenario_from_dict(data)


# ---------------------------------------------------------------------------- files
def default_scenarios_dir() -> Path:
    """The shipped scenario files (examples/scenarios in a checkout, ftpf/_scenarios in a wheel)."""
    here = Path(__file__).resolve().parents[1]  # ftpf/ (this file is ftpf/scenario/schema.py)
    checkout = here.parent / "examples" / "scenarios"
    return checkout if checkout.is_dir() else here / "_scenarios"


def shipped_scenarios() -> list[str]:
    """Names of the shipped scenarios (``paper-a``, ``paper-b``, ...)."""
    return sorted(p.stem.replace("_", "-") for p in default_scenarios_dir().glob("*.toml"))


def resolve_scenario_path(name_or_path) -> Path:
    """A scenario file: an existing path, or a shipped name such as ``paper-a``."""
    path = Path(name_or_path)
    if os.path.isfile(path):  # never raises (a name too long for the file system is no file)
        return path
    shipped = default_scenarios_dir() / f"{str(name_or_path).replace('-', '_')}.toml"
    if path.suffix in ("", ".toml") and len(path.parts) == 1 and os.path.isfile(shipped):
        return shipped
    raise ScenarioError("scenario file not found", where=str(name_or_path),
                        hint=f"give a path to a .toml file or one of {shipped_scenarios()}")


def parse_override(text: str) -> tuple[str, object]:
    """``"a.b=value"`` -> ``("a.b", value)``; the value is read as TOML (numbers, booleans,
    lists, quoted strings), else taken as a plain string."""
    import tomllib

    if "=" not in text:
        raise ScenarioError(f"override '{text}' has no '='", where="--set",
                            hint="write key=value, e.g. simulation.duration=5")
    key, raw = (part.strip() for part in text.split("=", 1))
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key, value


def is_robot_file(text: str) -> bool:
    """A robot source naming a file (a suffix or a folder in it), not a shipped or example name."""
    return bool(text) and (Path(text).suffix in (".toml", ".urdf") or len(Path(text).parts) > 1)


def absolute_paths(scenario: Scenario, base) -> Scenario:
    """``scenario`` with relative robot files (``robot.assembly``, ``robot.urdf``) and module
    folders (``robot.module_dirs``) made absolute against the folder ``base``: a scenario
    file's own folder, or the working directory for a scenario made in Python; shipped and
    example names are left as they are."""
    spec, base = scenario.robot, Path(base)
    paths = {key: str((base / getattr(spec, key)).resolve()) for key in ("assembly", "urdf")
             if is_robot_file(getattr(spec, key)) and not Path(getattr(spec, key)).is_absolute()}
    if any(not Path(d).is_absolute() for d in spec.module_dirs):
        paths["module_dirs"] = tuple(str((base / d).resolve()) for d in spec.module_dirs)
    return dataclasses.replace(scenario, robot=dataclasses.replace(spec, **paths)) if paths else scenario


def load_scenario(name_or_path="paper-a", overrides: dict | None = None) -> Scenario:
    """Read a scenario file (TOML) or a shipped name, then apply dotted-key overrides. Robot
    files named in the file resolve against the file's folder (:func:`absolute_paths`); those
    given in ``overrides`` against the working directory."""
    path = resolve_scenario_path(name_or_path)
    data = read_toml(path, ScenarioError)
    try:
        scenario = scenario_from_dict(data)
    except ScenarioError as exc:
        raise ScenarioError(exc.what, where=f"{path}", hint=exc.hint) from None
    scenario = absolute_paths(scenario, path.resolve().parent)
    return absolute_paths(with_overrides(scenario, overrides), Path.cwd()) if overrides else scenario


# ---------------------------------------------------------------------------- presets
_PAPER_GAINS = {"a": (1.1, 6.4, 4.1), "b": (0.95, 3.34, 1.45)}


def paper_scenario(config: str = "a", *, controller: str = "adp", mode: str = "corrected",
                   duration: float = 60.0) -> Scenario:
    """The paper's configuration A or B (Sec. IV, Table 1), fault from 30 s."""
    config = config.lower().removeprefix("paper-").removeprefix("paper_")
    if config not in _PAPER_GAINS:
        raise ScenarioError(f"unknown paper configuration '{config}'", where="paper_scenario",
                            hint="use 'a' or 'b'")
    k_deq, k_eq, k_tau = _PAPER_GAINS[config]
    if config == "a":
        env = EnvironmentSpec(kind="paper_a")
        ref = ReferenceSpec(kind="paper_a", f_d=5.0)
        faults = ({"kind": "sinusoid", "joint": 1, "amplitude": 3.0, "omega": 0.2, "onset": 30.0},
                  {"kind": "sinusoid", "joint": 1, "amplitude": 1.0, "omega": 1.0,
                   "phase": math.pi / 2, "onset": 30.0})
    else:
        env = EnvironmentSpec(kind="paper_b")
        ref = ReferenceSpec(kind="paper_b", f_d=10.0)
        faults = ({"kind": "step", "joint": 0, "value": 5.0, "onset": 30.0},)
    return Scenario(
        name=f"paper-{config}",
        robot=RobotSpec(assembly=f"paper_{config}"),
        environment=env, reference=ref, faults=faults,
        controller=ControllerSpec(kind=controller, mode=mode,
                                  adp=ADPParams(k_deq=k_deq, k_eq=k_eq, k_tau=k_tau,
                                              W0=(20.0, 25.0, 30.0))),
        simulation=SimulationSpec(duration=duration))


def urdf_file(text: str) -> Path:
    """The file in ftpf's cache folder holding the URDF ``text`` (named by its hash, written
    once, atomically): how a scenario names a robot it has only as text, the URDF a saved run
    embeds (``Result.robot_urdf``) or a robot built from a URDF string."""
    import hashlib

    path = cache_home() / "robots" / f"{hashlib.sha256(text.encode()).hexdigest()[:20]}.urdf"
    if not path.is_file():  # atomic_write makes the folder, or names it in an OutputError
        atomic_write(path, lambda fh: fh.write(text.encode()))
    return path


def from_result(result) -> Scenario:
    """The :class:`Scenario` of a finished run (a :class:`~ftpf.results.Result`), to replay or
    re-run it from any folder: the saved (resolved) scenario, its robot the URDF the run used
    when the result holds it (``result.robot_urdf``): the run's own file while it still holds
    that text, so that the meshes it names resolve beside it as they did for the run, else a
    copy in ftpf's cache folder (:func:`urdf_file`); without it, the shipped or
    example-robot-data model, or the shipped kit's modules, it names."""
    scenario = scenario_from_dict(result.scenario)
    if not result.robot_urdf:
        return scenario
    spec = scenario.robot
    if not (spec.urdf and _holds(Path(spec.urdf), result.robot_urdf)):
        spec = RobotSpec(urdf=str(urdf_file(result.robot_urdf)), tool_frame=spec.tool_frame, lock=spec.lock)
    return dataclasses.replace(scenario, robot=spec)


def _holds(path: Path, text: str) -> bool:
    """Whether the file ``path`` exists and holds ``text``."""
    try:
        return path.is_file() and path.read_text() == text
    except (OSError, UnicodeDecodeError):
        return False
