"""Building a scenario: turning a :class:`~ftpf.scenario.Scenario` into the objects of a run.

:func:`build` makes the true robot, the constraint, the reference, the faults, the controller
(with its own model) and the simulator settings, and returns them as :class:`Built`;
:func:`robot_from_spec` gives the robot a :class:`~ftpf.scenario.RobotSpec` names (cached per
process). The scenario tree itself is :mod:`ftpf.scenario.schema`.
"""

from __future__ import annotations

import dataclasses
import functools
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..control.config import RegressorParams
from ..control.references import (
    CirclePath,
    HoldReference,
    LinePath,
    PaperReferenceA,
    PaperReferenceB,
    TaskSpaceReference,
    consistent_initial_state,
    project_onto_constraint,
)
from ..errors import ScenarioError
from ..plant.config import SimulatorParams
from ..scenario.schema import AUTO_DAMPING, ENVIRONMENTS, MODELS, EnvironmentSpec, RobotSpec, Scenario
from .digital import CHUNK

if TYPE_CHECKING:  # the implementations are imported when a scenario is built
    from ..control.protocol import Controller
    from ..model.robot import Robot
    from ..plant.faults import FaultSet

__all__ = ["build", "build_environment", "nominal_robot", "Built", "robot_from_spec", "check_recorded_robot",
           "posture_configuration", "ENVIRONMENTS"]


# ---------------------------------------------------------------------------- building
@dataclass
class Built:
    """The objects of one run, made from a scenario."""

    robot: Robot
    constraint: object  # a constraint of ftpf.plant.constraints (its rows Phi, J_Phi)
    reference: object  # a reference of ftpf.control.references (q_d, v_d, a_d, f_d of t)
    faults: FaultSet
    controller: Controller
    sim_params: SimulatorParams
    q0: np.ndarray
    v0: np.ndarray
    noise: object = None  # ftpf.run.noise.MeasurementNoise, or None without measurement noise
    filter: object = None  # ftpf.run.filtering.FilterParams, or None without a measurement filter
    substeps: int = 1  # plant steps per control tick (simulation.substeps, or chosen: plant_substeps)
    sensor: object = None  # ftpf.run.sensor.SensorParams, or None for the ideal force sensor


#: omega h below which each integrator is stable on an undamped spring (RK4: its stability
#: boundary crosses the imaginary axis at 2 sqrt(2) and the negative real axis at 2.785;
#: semi-implicit Euler: 2)
STABLE_STEP = {"rk4": 2.78, "euler": 2.0}
#: the margin in omega that chosen sub-steps keep below that limit: the contact's effective
#: mass is measured at the initial state, and moving along the path can lower it (a margin of
#: 2.8 in omega is 7.8 in mass)
STEP_MARGIN = 2.8
#: the most sub-steps a run is given; a surface that needs more is refused
MAX_SUBSTEPS = 1000


def contact_mass(robot, constraint, q) -> float:
    """m = 1 / (J M^-1 J^T): the arm's effective mass at the contact at q (kg, or kg m^2 for a
    joint-space row), from the true model (the plant's own), the environment's first row."""
    # deferred: Pinocchio and the kernels of what the scenario uses load when it is built
    from ..model.dynamics import mass_matrix

    data = robot.create_data()
    J = np.atleast_2d(constraint.calc(data, q, np.zeros(robot.nv)).J)[:1]
    return 1.0 / float((J @ np.linalg.solve(mass_matrix(robot.model, data, q), J.T))[0, 0])


def contact_damping(env: EnvironmentSpec, m: float, f_rest: float) -> tuple[float, float]:
    """(d N·s/m, c s/m): the compliant laws' damping, each as set, or, left at -1
    (:data:`~ftpf.scenario.schema.AUTO_DAMPING`), from ``env.damping_ratio`` zeta against the
    effective mass m: d = 2 zeta sqrt(k m), and c such that the Hunt-Crossley law's damping k c
    delta at its rest penetration delta = f / k is that d: c = d / f, with f the reference's
    force at the start (``f_rest``; at least 1 N)."""
    d_auto = 2.0 * env.damping_ratio * np.sqrt(env.stiffness * m) if np.isfinite(m) else 0.0
    for key in ("damping", "dissipation"):
        value = getattr(env, key)
        if value < 0 and value != AUTO_DAMPING:
            raise ScenarioError(f"environment.{key} = {value:g} is negative", where="scenario [environment]",
                                hint=f"a damping >= 0, or {AUTO_DAMPING:g} (from environment.damping_ratio)")
    d = d_auto if env.damping == AUTO_DAMPING else env.damping
    c = d_auto / max(abs(f_rest), 1.0) if env.dissipation == AUTO_DAMPING else env.dissipation
    return float(d), float(c)


def plant_substeps(scenario: Scenario, m: float, damping: float) -> int:
    """The plant steps per control tick: ``simulation.substeps`` when set (a ScenarioError
    when it integrates the compliant surface unstably), else 1 for a rigid contact and, for a
    compliant one, enough that omega h <= STABLE_STEP / STEP_MARGIN, omega the largest root
    magnitude of m s^2 + d s + k = 0 against the effective mass m (:func:`contact_mass` at the
    initial state; the Hunt-Crossley law's damping k c delta vanishes at first touch: d = 0)."""
    sim, env = scenario.simulation, scenario.environment
    compliant = env.contact == "compliant"
    d = damping if env.compliance == "linear" else 0.0
    rate = float(np.max(np.abs(np.roots([m, d, env.stiffness])))) if compliant else 0.0
    limit, Tc = STABLE_STEP[sim.integrator], 1.0 / sim.control_rate
    what = (f"the compliant surface (stiffness {env.stiffness:g} N/m, against the arm's effective mass {m:.3g} at "
            f"the contact at the initial state: a rate of {rate:.4g} 1/s)")
    if sim.substeps:
        wh = rate * Tc / sim.substeps
        if wh > limit:
            need = int(np.ceil(rate * Tc * STEP_MARGIN / limit))
            raise ScenarioError(f"simulation.substeps = {sim.substeps} gives a plant step of {Tc / sim.substeps:.3g} s, "
                                f"in which {what} makes omega h = {wh:.3g}, past {sim.integrator}'s stability limit "
                                f"{limit:g}: the spring would be integrated unstably", where="scenario [simulation]",
                                hint=f"simulation.substeps >= {need}, or 0 (chosen from the surface)")
        return int(sim.substeps)
    need = max(1, int(np.ceil(rate * Tc * STEP_MARGIN / limit)))
    if need > MAX_SUBSTEPS:
        raise ScenarioError(f"{what} needs {need} plant steps per control tick (more than {MAX_SUBSTEPS})",
                            where="scenario [environment]",
                            hint="a stiffer surface is a rigid one: environment.contact = 'unilateral'; or a "
                                 "lower environment.stiffness")
    return need


def robot_from_spec(spec: RobotSpec):
    """The Robot a RobotSpec names (assembly file or inline modules, URDF or
    example-robot-data), joints locked.

    Robots are cached per process (by the spec and the modification time of its file), so a
    campaign worker builds each model once; every user of the cached Robot copies its model
    into its own ``pin.Data`` and never changes it."""
    stamps = tuple(os.stat(p).st_mtime_ns if os.path.isfile(p) else None  # isfile never raises
                   for p in (spec.urdf, spec.assembly) if p)
    return _cached_robot(spec, stamps)


def _sources(spec: RobotSpec) -> list[str]:
    """The robot sources ``spec`` sets, as ``robot.<key> = <value>``."""
    return [f"robot.{key} = {spec.chain() if key == 'modules' else getattr(spec, key)!r}"
            for key in ("assembly", "modules", "urdf", "example") if getattr(spec, key)]


@functools.lru_cache(maxsize=16)
def _cached_robot(spec: RobotSpec, stamps):
    # deferred: Pinocchio and the kernels of what the scenario uses load when it is built
    from ..model.assembly import assemble, load_assembly
    from ..model.robot import Robot

    tool = spec.tool_frame or None
    sources = _sources(spec)
    if len(sources) > 1:
        raise ScenarioError(f"{' and '.join(sources)} are both set: one would silently win",
                            where="scenario [robot]", hint="give one robot source (none: the paper's arm A)")
    if spec.module_dirs and not spec.modules:
        raise ScenarioError(f"robot.module_dirs = {list(spec.module_dirs)!r} without robot.modules: the folders "
                            "are those of an inline assembly's modules", where="scenario [robot]",
                            hint="list the modules (robot.modules = [\"base\", ...]), or give an assembly file "
                                 "its own module_dirs")
    if spec.urdf:
        robot = Robot.from_urdf(Path(spec.urdf), tool_frame=tool)
    elif spec.example:
        robot = Robot.from_example(spec.example, tool_frame=tool)
    else:
        robot = (assemble(spec.chain(), module_dirs=spec.module_dirs, source="scenario [robot] modules")
                 if spec.modules else load_assembly(spec.assembly or "paper_a"))
        if tool:
            robot.frame_id(tool)
            robot.tool_frame = tool
    return robot.reduced(list(spec.lock)) if spec.lock else robot


#: Lines of differences a :func:`check_recorded_robot` error lists (the count of the rest follows).
DIFFERENCES_SHOWN = 6


def check_recorded_robot(robot: Robot, scenario: Scenario) -> None:
    """The Robot object a run was given is the robot its scenario's ``[robot]`` builds (what
    the saved run records and a re-run builds): the same :meth:`~ftpf.model.robot.Robot.fingerprint`
    (inertias, placements, limits, and the gravity unless ``simulation.gravity`` sets it), else
    a ScenarioError naming what differs, so that a changed model (a ``pin.Model`` edited in
    place, a file changed since it was loaded) is never run as another robot."""
    rebuilt = robot_from_spec(scenario.robot)
    changed = robot.differences(rebuilt, gravity=not scenario.simulation.gravity)
    if not changed:
        return
    source = (_sources(scenario.robot) or ["the paper's arm"])[0]
    more = f"; and {len(changed) - DIFFERENCES_SHOWN} more" if len(changed) > DIFFERENCES_SHOWN else ""
    hints = []
    if any(not line.startswith("gravity") for line in changed):
        hints.append("a model changed after it was built cannot be recorded: change its description instead (the "
                     "URDF text, then ftpf.Robot.from_urdf_string; the modules) and build it again; a robot file "
                     "changed since it was loaded: load it again")
    if any(line.startswith("gravity") for line in changed):
        hints.append("a robot's own gravity is not recorded: pass gravity=[gx, gy, gz] (simulation.gravity)")
    raise ScenarioError(f"robot '{robot.name}' differs from the robot its recorded source ({source}) builds, given "
                        f"vs rebuilt: {'; '.join(changed[:DIFFERENCES_SHOWN])}{more}", where="ftpf.simulate",
                        hint="; ".join(hints))


def _tool_position(robot, q, frame) -> np.ndarray:
    import pinocchio as pin

    data = robot.create_data()
    pin.framesForwardKinematics(robot.model, data, np.asarray(q, dtype=float))
    return data.oMf[robot.frame_id(frame or robot.tool_frame)].translation.copy()


def _constraint(spec: EnvironmentSpec, robot, frame, tool_at_q0=None):
    # deferred: Pinocchio and the kernels of what the scenario uses load when it is built
    from ..plant import constraints as c

    if spec.kind == "paper_a":
        return c.paper_constraint_a(robot, l1=spec.l1, l2=spec.l2, offset=spec.offset)
    if spec.kind in ("paper_b", "paper_b_literal"):
        return c.paper_constraint_b(robot, l1=spec.l1, l2=spec.l2, wall=spec.wall,
                                    relative=spec.kind == "paper_b")
    if spec.kind == "plane":
        offset = spec.offset if tool_at_q0 is None else float(
            np.asarray(spec.normal, dtype=float) @ tool_at_q0 / np.linalg.norm(spec.normal))
        return c.Plane(robot, normal=spec.normal, offset=offset, frame=frame)
    if spec.kind == "sphere":
        return c.Sphere(robot, center=spec.center, radius=spec.radius, frame=frame, form=spec.form)
    if spec.kind == "cylinder":
        return c.Cylinder(robot, point=spec.center, axis=spec.axis, radius=spec.radius, frame=frame,
                          form=spec.form)
    raise ScenarioError(f"unknown environment kind '{spec.kind}'", where="scenario [environment]",
                        hint=f"use one of {ENVIRONMENTS}")


def _reference(scenario: Scenario, robot, constraint, data):
    spec, env = scenario.reference, scenario.environment
    if spec.kind == "paper_a":
        ref = PaperReferenceA(robot.nv, f_d=spec.f_d,
                              elbow=float(np.arccos(np.clip((env.offset - env.l1) / env.l2, -1, 1))))
        solve = None
    elif spec.kind == "paper_b":
        ref = PaperReferenceB(robot.nv, f_d=spec.f_d, l1=env.l1, l2=env.l2, wall=env.wall,
                              relative=env.kind != "paper_b_literal")

        def solve(q):
            q = q.copy()
            q[1] = ref.elbow_from(q[0])[0]
            return q
    elif spec.kind in ("line", "circle"):
        posture = posture_configuration(robot, spec.q0)
        frame = scenario.robot.tool_frame or None
        centre = _tool_position(robot, posture, frame) + np.asarray(spec.path_offset, dtype=float)
        path = (LinePath(centre, spec.path_dir, spec.path_size, spec.path_omega) if spec.kind == "line" else
                CirclePath(centre, spec.path_dir, spec.path_dir2, spec.path_size, spec.path_omega))
        ref = TaskSpaceReference(robot, path, duration=scenario.simulation.duration,
                                 rate=scenario.simulation.control_rate, q_posture=posture,
                                 f_d=spec.f_d, k=constraint.k, frame=frame)

        def solve(q):
            return project_onto_constraint(constraint, data, robot.model, q)
    elif spec.kind == "hold":
        q_d = project_onto_constraint(constraint, data, robot.model, posture_configuration(robot, spec.q0))
        ref = HoldReference(q_d, robot.nv, f_d=spec.f_d, k=constraint.k)

        def solve(q):
            return project_onto_constraint(constraint, data, robot.model, q)
    else:
        raise ScenarioError(f"unknown reference kind '{spec.kind}'", where="scenario [reference]",
                            hint="use paper_a, paper_b, hold, line or circle")
    joint = robot.dof_index(spec.offset_joint, key="reference.offset_joint", error=ScenarioError)
    # deferred: Pinocchio and the kernels of what the scenario uses load when it is built
    from .noise import initial_offset

    offset = spec.initial_offset + initial_offset(scenario.noise.initial_offset, scenario.simulation.seed)
    q0, v0 = consistent_initial_state(ref, constraint, data, offset=offset,
                                      joint=joint, solve=solve, model=robot.model)
    return ref, q0, v0


def posture_configuration(robot, q0) -> np.ndarray:
    """``reference.q0`` as a configuration of the robot: one angle per joint (nv values; a
    continuous joint's angle becomes its (cos, sin) pair) or the configuration itself (nq
    values, whose (cos, sin) pairs and quaternions must be unit length)."""
    import pinocchio as pin

    model = robot.model
    q0 = np.asarray(q0, dtype=float).ravel()
    if q0.size == model.nv:
        return pin.integrate(model, pin.neutral(model), q0)
    if q0.size != model.nq:
        raise ScenarioError(f"reference.q0 has {q0.size} values, the robot has nv = {model.nv} joints"
                            + (f" (nq = {model.nq})" if model.nq != model.nv else ""),
                            where="scenario [reference]", hint="one angle per joint, rad (m for a prismatic joint)")
    for j in range(1, model.njoints):
        joint = model.joints[j]
        if joint.nq > joint.nv:
            part = q0[joint.idx_q:joint.idx_q + joint.nq]
            if abs(float(np.linalg.norm(part)) - 1.0) > 1e-9:
                raise ScenarioError(f"reference.q0[{joint.idx_q}:{joint.idx_q + joint.nq}] = "
                                    f"{np.array2string(part, precision=4)} of joint '{model.names[j]}' "
                                    f"has norm {np.linalg.norm(part):.6g}, not 1", where="scenario [reference]",
                                    hint=f"give one angle per joint ({model.nv} values) instead, or unit "
                                         "(cos, sin) pairs and quaternions")
    return q0


#: Tolerances of the reference check: |Phi(q_d)| (the units of Phi: m for a normalised surface)
#: and |J v_d| (per s). The shipped references hold both to round-off (1e-15).
REFERENCE_PHI_TOL = 1e-6
REFERENCE_JV_TOL = 1e-5
#: Control ticks of the reference the check takes over the run (about; the first and the last among them).
REFERENCE_SAMPLES = 201


def _check_reference(reference, constraint, robot, sim) -> None:
    """The desired motion lies on the environment: Phi(q_d) = 0 and J v_d = 0 at about
    REFERENCE_SAMPLES control ticks over the run, else a ScenarioError naming the first time and
    the value (a path that leaves the surface makes the position and force loops fight)."""
    n = max(0, int(round(float(sim.duration) * float(sim.control_rate))))
    ticks = np.unique(np.append(np.arange(0, n + 1, max(1, n // (REFERENCE_SAMPLES - 1))), n))
    times = ticks / float(sim.control_rate)
    q_d, v_d, _, _ = reference.grid(times)
    data = robot.create_data()
    for t, q, v in zip(times, q_d, v_d):
        c = constraint.calc(data, q, v)
        phi, jv = float(np.max(np.abs(c.phi))), float(np.max(np.abs(c.J @ v)))
        if phi > REFERENCE_PHI_TOL or jv > REFERENCE_JV_TOL:
            what = (f"|Phi(q_d)| = {phi:.3g} (tolerance {REFERENCE_PHI_TOL:g})" if phi > REFERENCE_PHI_TOL
                    else f"|J_Phi v_d| = {jv:.3g} /s (tolerance {REFERENCE_JV_TOL:g})")
            raise ScenarioError(f"the reference leaves the environment '{constraint.name}' at t = {t:.4g} s: {what}",
                                where="scenario [reference]",
                                hint="the desired path must lie on the surface (Phi(q_d) = 0, J v_d = 0): put the "
                                     "path in the surface (path_dir, path_dir2 tangent to it) or the surface through "
                                     "the path; f_c > 0 is the tool pushing towards Phi > 0 (a plane: along its "
                                     "normal; a sphere or cylinder: away from the centre or axis)")


#: The log of a run may take at most this share of the machine's memory.
LOG_MEMORY_SHARE = 0.5


def _check_settings(scenario: Scenario) -> None:
    """The checks that join several settings (each field's own range is the schema's)."""
    sim, a, filt = scenario.simulation, scenario.controller.adp, scenario.filter
    ticks = sim.duration * sim.control_rate
    if ticks < 2:
        raise ScenarioError(f"simulation.duration = {sim.duration:g} s at simulation.control_rate = "
                            f"{sim.control_rate:g} Hz is {ticks:.3g} control ticks: a run needs at least 2",
                            where="scenario [simulation]", hint="a longer duration or a higher control rate")
    for low, high in (("p_min", "p_max"), ("g_min", "g_max")):
        if not getattr(a, low) < getattr(a, high):
            raise ScenarioError(f"controller.adp.{low} = {getattr(a, low):g} is not below controller.adp.{high} = "
                                f"{getattr(a, high):g}", where="scenario [controller.adp]",
                                hint="the band [low, high] must not be empty")
    nyquist = sim.control_rate / 2.0
    for channel in ("q", "v", "f_c"):
        cutoff = np.atleast_1d(np.asarray(getattr(filt, channel), dtype=float))
        if np.any(cutoff >= nyquist):
            raise ScenarioError(f"filter.{channel} = {getattr(filt, channel)!r} Hz is not below the Nyquist "
                                f"frequency {nyquist:g} Hz of simulation.control_rate = {sim.control_rate:g} Hz",
                                where="scenario [filter]",
                                hint="a cutoff below half the control rate, or 0 for no filter")
    env = scenario.environment
    if env.retract_depth > 0.0 and env.contact != "compliant":
        raise ScenarioError(f"environment.retract_depth = {env.retract_depth:g}: a retracting surface needs "
                            f"environment.contact = 'compliant', not '{env.contact}'", where="scenario [environment]",
                            hint="set environment.contact = 'compliant' (with its stiffness), or retract_depth = 0")
    name = scenario.name
    if not name or name in (".", "..") or any(c in name for c in "/\\") or name != name.strip():
        raise ScenarioError(f"name = {name!r} cannot name a folder of results", where="scenario",
                            hint="a plain name such as 'my-wall-run' (no path separators, not empty): "
                                 "ftpf run writes runs/<name>/")


def memory_estimate(scenario: Scenario, robot) -> dict:
    """Bytes a run of ``scenario`` on ``robot`` keeps, by part: ``log`` (one row of every logged
    array per logged tick: ``simulation.log_every``), ``reference`` (what a tool-path reference
    keeps: q_d, v_d, a_d on the whole control grid, solved before the run; the others are
    evaluated tick by tick), ``path`` (the path's samples p, dp, ddp, which live only while the
    reference is solved, before the log exists), ``chunk`` (the compiled loop's work rows). The
    bound is rough on the side of caution: it counts 6 constraint rows and nv (nv + 1) / 2
    critic weights. :func:`memory_need` adds the parts that live at the same time."""
    sim = scenario.simulation
    ticks = int(round(sim.duration * sim.control_rate)) + 1
    rows = -(-(ticks - 1) // int(sim.log_every)) + 1
    k = 6
    width = 1 + 2 * robot.nq + 5 * robot.nv + 3 * k + robot.nv * (robot.nv + 1) // 2
    tool_path = scenario.reference.kind in ("line", "circle")
    reference = ticks * 8.0 * (robot.nq + 2 * robot.nv) if tool_path else 0.0
    path = ticks * 8.0 * 9 if tool_path else 0.0
    return {"log": rows * width * 8.0, "reference": reference, "path": path,
            "chunk": min(ticks, CHUNK) * 2 * width * 8.0}


def memory_need(parts: dict) -> float:
    """The peak bytes of a run from its :func:`memory_estimate`: the reference throughout, with
    the path's samples while it is solved, then the log and the work rows."""
    return parts["reference"] + max(parts["path"], parts["log"] + parts["chunk"])


def _check_log_size(scenario: Scenario, robot) -> None:
    """Refuse, before allocating anything, a run whose memory (:func:`memory_need`) would
    exceed :data:`LOG_MEMORY_SHARE` of the machine's memory."""
    sim = scenario.simulation
    parts = memory_estimate(scenario, robot)
    need = memory_need(parts)
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # not on every platform
        return
    if need > LOG_MEMORY_SHARE * total:
        what = ", ".join(f"{name} {size / 2**30:.3g} GiB" for name, size in parts.items() if size)
        hint = "a shorter duration, a lower control rate"
        if parts["log"] > parts["reference"] + parts["path"]:
            every = int(sim.log_every) * max(2, int(np.ceil(parts["log"] / (0.1 * total))))
            hint += f", or decimated logging (simulation.log_every = {every} keeps one tick in {every})"
        else:
            hint += " (a tool path is solved on the whole control grid before the run), or a joint-space reference"
        raise ScenarioError(f"simulation.duration = {sim.duration:g} s at {sim.control_rate:g} Hz is "
                            f"{int(round(sim.duration * sim.control_rate)) + 1:.3g} ticks: the run would need about "
                            f"{need / 2**30:.3g} GiB ({what}), more than {LOG_MEMORY_SHARE:.0%} of this machine's "
                            f"{total / 2**30:.3g} GiB", where="scenario [simulation]", hint=hint)


def note_surprises(scenario: Scenario) -> None:
    """Legal settings a user would want to hear about, said as warnings when the scenario is
    run (a build for a check alone says nothing): a fault whose onset is at or after the end
    never fires; a negative f_d asks the tool to pull on the surface, which only the plant's
    bilateral contact allows."""
    import logging

    log = logging.getLogger("ftpf.scenario")
    end = scenario.simulation.duration
    late = [f"faults[{i}] (onset {f['onset']:g} s)" for i, f in enumerate(scenario.faults)
            if isinstance(f, dict) and isinstance(f.get("onset"), (int, float)) and f["onset"] >= end]
    if late:
        log.warning(f"{scenario.name}: {', '.join(late)} never fire{'s' if len(late) == 1 else ''}: "
                    f"the run ends at {end:g} s")
    if scenario.reference.f_d < 0:
        log.warning(f"{scenario.name}: reference.f_d = {scenario.reference.f_d:g} < 0 asks the tool to pull on "
                    "the surface: the plant's contact is bilateral and holds it, a real contact would separate "
                    "(f_c > 0 is the tool pushing)")


def _controller_model(scenario: Scenario, robot):
    """The robot model every controller of the scenario gets (the fair protocol of
    :class:`~ftpf.scenario.ControllerSpec`): the plant's with the link masses off by
    ``controller.model_mass_error`` (plus the seeded ``noise.mass_error``), or the plant's own
    with ``controller.model = "exact"``."""
    # deferred: Pinocchio and the kernels of what the scenario uses load when it is built
    from ..model.dynamics import nominal_model
    from ..model.robot import Robot
    from .noise import mass_errors

    cs = scenario.controller
    if cs.model not in MODELS:
        raise ScenarioError(f"controller.model = '{cs.model}'", where="scenario [controller]",
                            hint="'nominal' (the fair protocol: link masses off by controller.model_mass_error) "
                                 "or 'exact' (the plant's own model, an idealisation)")
    if cs.model == "exact":
        if scenario.noise.mass_error:
            raise ScenarioError(f"noise.mass_error = {scenario.noise.mass_error} with controller.model = 'exact'",
                                where="scenario [noise]",
                                hint="a random model error needs the nominal model: controller.model = 'nominal'")
        return robot
    n_bodies = robot.model.njoints - 1
    base = cs.model_mass_error
    if isinstance(base, tuple) and len(base) != n_bodies:
        raise ScenarioError(f"controller.model_mass_error has {len(base)} values, the robot has {n_bodies} links",
                            where="scenario [controller]", hint="a scalar (+e, -e, ... alternating) or one per link")
    error = mass_errors(base, scenario.noise.mass_error, n_bodies, scenario.simulation.seed)
    return Robot(nominal_model(robot.model, error), robot.visual_model, robot.collision_model, urdf=robot.to_urdf(),
                 name=robot.name + "-nominal", tool_frame=robot.tool_frame)


def nominal_robot(scenario: Scenario, robot=None):
    """The Robot every controller of ``scenario`` gets (the fair protocol: the plant's with the link
    masses off by ``controller.model_mass_error`` plus the seeded ``noise.mass_error``; the plant's
    own with ``controller.model = "exact"``), made from the plant's ``robot`` (default: the
    scenario's, from :func:`build_environment`). What a diagnosis independent of the controller
    uses (:mod:`ftpf.analysis.diagnosis`)."""
    if robot is None:
        robot = build_environment(scenario)[0]
    return _controller_model(scenario, robot)


def build_environment(scenario: Scenario):
    """(robot, constraint) of a scenario: the plant's robot (its gravity set) and the
    environment as the run uses it (``through_tool`` resolved), without the rest of a build
    (what a viewer of a saved run needs)."""
    robot = robot_from_spec(scenario.robot)
    if scenario.simulation.gravity:  # the plant's and every controller model's gravity
        robot = robot.with_gravity(scenario.simulation.gravity)
    frame = scenario.robot.tool_frame or None
    env = scenario.environment
    if env.through_tool and not scenario.reference.q0:
        raise ScenarioError("environment.through_tool needs reference.q0 (one angle per joint)",
                            where="scenario [environment]", hint="set reference.q0")
    tool_at_q0 = (_tool_position(robot, posture_configuration(robot, scenario.reference.q0), frame)
                  if env.through_tool else None)
    return robot, _constraint(env, robot, frame, tool_at_q0)


def _adp(cs, robot, constraint):
    """The ADP controller of ``[controller]`` (its mode's switches; the ftc mode's own gains in
    place of ``[controller.adp]``'s) on the controller's ``robot``."""
    # deferred: Pinocchio and the kernels of what the scenario uses load when it is built
    from ..control.adp import ADPController, switches_for_mode

    a = cs.adp
    for name in ("k_deq", "k_eq", "k_tau"):
        value = getattr(a, name)
        if isinstance(value, tuple) and len(value) != robot.nv:
            raise ScenarioError(f"controller.adp.{name} has {len(value)} values, the robot has "
                                f"nv = {robot.nv} joints", where="scenario [controller.adp]",
                                hint="give a scalar or one value per joint")
    if cs.mode == "ftc":
        f = cs.ftc
        a = dataclasses.replace(a, Q=f.Q, R=f.R, k_tau=f.k_tau, alpha_K=f.alpha_K, critic_eps=f.critic_eps,
                                p_max=f.p_max, alpha2=f.alpha2, gamma_F=f.gamma_F,
                                regressor=RegressorParams(t_start=f.t_start, t_warmup=f.t_warmup,
                                                          threshold=f.threshold, p0=f.p0))
    sw = switches_for_mode(cs.mode, **dict(cs.switches))
    return ADPController(robot, constraint, dataclasses.replace(a, switches=sw))


def _baseline(cs, robot, constraint):
    """The robust hybrid baseline of ``[controller.baseline]`` on the controller's ``robot``."""
    # deferred: Pinocchio and the kernels of what the scenario uses load when it is built
    from ..control.baseline import RobustHybridController

    return RobustHybridController(robot, constraint, cs.baseline)


#: controller kind (``controller.kind``) -> its maker (controller spec, the controller's robot
#: model, the environment) -> a :class:`~ftpf.control.protocol.Controller`
CONTROLLERS = {"adp": _adp, "baseline": _baseline}


def build(scenario: Scenario) -> Built:
    """Make the robot, environment, reference, faults, controller and plant settings."""
    # deferred: Pinocchio and the kernels of what the scenario uses load when it is built
    from ..plant.faults import FaultSet

    _check_settings(scenario)
    robot, constraint = build_environment(scenario)
    _check_log_size(scenario, robot)
    reference, q0, v0 = _reference(scenario, robot, constraint, robot.create_data())
    _check_reference(reference, constraint, robot, scenario.simulation)
    faults = FaultSet.for_robot(list(scenario.faults), robot)
    cs = scenario.controller
    sim = scenario.simulation
    model_robot = _controller_model(scenario, robot)
    make = CONTROLLERS.get(cs.kind)
    if make is None:
        raise ScenarioError(f"unknown controller kind '{cs.kind}'", where="scenario [controller]",
                            hint=f"use one of {sorted(CONTROLLERS)}")
    controller = make(cs, model_robot, constraint)
    # deferred: Pinocchio and the kernels of what the scenario uses load when it is built
    from .violations import effort_limit

    for name in ("viscous_friction", "coulomb_friction"):
        value = getattr(sim, name)
        if isinstance(value, tuple) and len(value) != robot.nv:
            raise ScenarioError(f"simulation.{name} has {len(value)} values, the robot has nv = {robot.nv} joints",
                                where="scenario [simulation]", hint="give a scalar or one value per joint")
    env = scenario.environment
    m = contact_mass(robot, constraint, q0) if env.contact == "compliant" else float("nan")
    damping, dissipation = contact_damping(env, m, float(np.ravel(reference.evaluate(0.0).f_d)[0]))
    substeps = plant_substeps(scenario, m, damping)
    sim_params = SimulatorParams(dt=1.0 / (sim.control_rate * substeps), integrator=sim.integrator,
                                 baumgarte_alpha=env.baumgarte_alpha, baumgarte_beta=env.baumgarte_beta,
                                 contact=env.contact, compliance=env.compliance, stiffness=env.stiffness,
                                 damping=damping, dissipation=dissipation, restitution=env.restitution,
                                 joint_stops=sim.joint_stops, stop_restitution=sim.stop_restitution,
                                 retract_at=env.retract_at, retract_depth=env.retract_depth,
                                 retract_hold=env.retract_hold, retract_ramp=env.retract_ramp,
                                 retract_back=env.retract_back,
                                 gravity=None,  # already in robot.model
                                 effort_limit=tuple(effort_limit(robot.model)) if sim.effort_limits == "saturate"
                                 else (), viscous_friction=sim.viscous_friction,
                                 coulomb_friction=sim.coulomb_friction, friction_velocity=sim.friction_velocity)
    # deferred: Pinocchio and the kernels of what the scenario uses load when it is built
    from .filtering import FilterParams
    from .noise import MeasurementNoise
    from .sensor import SensorParams

    noise = MeasurementNoise.from_spec(scenario.noise, robot.model, constraint.k, sim.seed)
    filt = FilterParams.from_spec(scenario.filter, robot.model, constraint.k, sim.control_rate)
    sensor = SensorParams.from_spec(scenario.sensor, constraint.k, sim.control_rate)
    return Built(robot, constraint, reference, faults, controller, sim_params, q0, v0, noise, filt, substeps, sensor)
