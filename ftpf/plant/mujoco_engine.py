"""A second engine for the plant: MuJoCo (``simulation.engine = "mujoco"``, the optional extra
``pip install "ftpf[mujoco]"``).

The same robot (its URDF, compiled by MuJoCo with every link kept as a body and the inertias
as written), the same surface (a MuJoCo plane geom where Phi = 0 meets the tool), the same
faults, joint friction and effort saturation (ftpf's own laws, applied as generalized forces),
and the same closed loop, controllers and :class:`~ftpf.results.Result`:
:class:`MujocoSimulator` has the interface of :class:`ftpf.plant.simulator.Simulator` that
``ftpf.closed_loop.simulate`` uses.

The contact is MuJoCo's own, frictionless (``condim = 1``) and always unilateral and soft
(MuJoCo resolves constraints with a small compliance; it cannot hold a tool on a surface that
pulls). The tool is a sphere of :data:`TOOL_RADIUS` at the tool frame, the plane is shifted by
that radius, so that the sphere touches the plane exactly where Phi(q) = 0:

* ``environment.contact = "unilateral"``: MuJoCo's stiff contact, ``solref = (2 h, 1)`` (the
  time constant at MuJoCo's floor of two plant steps h, critically damped) and ``solimp =
  (0.99, 0.999, 1e-4)``: a near-rigid contact with a penetration of order 1e-5 m under 10 N;
* ``environment.contact = "compliant"`` (``compliance = "linear"`` only): MuJoCo's direct form
  ``solref = (-k', -b')`` at a flat impedance of :data:`COMPLIANT_IMPEDANCE`, with k' and b'
  ftpf's stiffness and damping scaled by MuJoCo's inverse weight of the contact and its
  impedance (:func:`compliant_solref`), so that the force at rest is ftpf's k δ, and in motion
  close to ftpf's k δ + d δ̇;
* ``bilateral`` is refused (MuJoCo's contacts only push), and so are restitution (MuJoCo has
  no Newton impact law) and lock faults (they would need equality constraints).

The measured force f_c is MuJoCo's normal contact force at the new state under the held
torque (``mj_forward`` after each control period, as ftpf's plant measures), 0 without a
contact; Phi is ftpf's, from the Pinocchio model, so the logs mean the same on both engines.
MuJoCo integrates with its RK4 (``simulation.integrator = "rk4"``) or its semi-implicit Euler,
at the plant step; the generalized forces are held over each plant step.

Supported: robots whose joints have one coordinate each (nq = nv), and environments that are a
plane in the tool's task space: ``plane``, and ``paper_b`` where Phi_B equals the tool's x
minus the wall (checked on random configurations). A scenario outside this is a clear
:class:`~ftpf.errors.ScenarioError` before the run.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..errors import ScenarioError, SimulationError
from .constraints import ConstraintKind
from .friction import friction_table, friction_torque
from .simulator import StepRecord

__all__ = ["COMPLIANT_IMPEDANCE", "MujocoSimulator", "TOOL_RADIUS", "compliant_solref"]

#: m, the tool sphere's radius (the plane is shifted by it: contact where Phi = 0)
TOOL_RADIUS = 0.01
#: MuJoCo's impedance d of a compliant contact, flat in the penetration (:func:`compliant_solref`)
COMPLIANT_IMPEDANCE = 0.01
_WHERE = "scenario [simulation] engine = 'mujoco'"


def _mujoco():
    try:
        import mujoco
    except ImportError as exc:
        raise ScenarioError(f"the mujoco engine needs the mujoco package ({exc})", where=_WHERE,
                            hint='pip install "ftpf[mujoco]", or set simulation.engine = "pinocchio"') from None
    return mujoco


def _plane_of(robot, constraint) -> tuple[np.ndarray, float]:
    """(n, offset) of the environment as a plane n . p_tool = offset, checked against Phi."""
    record = getattr(constraint, "record", None)
    kind = None if record is None else record.kind
    if kind == ConstraintKind.PLANE:
        normal, offset = np.asarray(record.normal, dtype=float), float(record.offset)
    elif kind == ConstraintKind.PAPER_B:
        normal, offset = np.array([1.0, 0.0, 0.0]), float(record.offset)
    else:
        raise ScenarioError("the mujoco engine models a plane surface only (environment.kind = plane or paper_b)",
                            where=_WHERE, hint='set simulation.engine = "pinocchio" for this environment')
    data, frame = robot.create_data(), getattr(constraint, "frame_id", robot.tool_frame_id)
    for q in [robot.random_configuration(np.random.default_rng(s)) for s in range(5)]:
        pin.framesForwardKinematics(robot.model, data, q)
        phi = float(constraint.phi(data, q)[0])
        plane = float(normal @ data.oMf[frame].translation) - offset
        if abs(phi - plane) > 1e-9 * max(1.0, abs(phi)):
            raise ScenarioError(f"the environment's Phi ({phi:.6g}) is not the tool's distance to the plane "
                                f"({plane:.6g}) at q = {np.array2string(q, precision=3)}", where=_WHERE,
                                hint="paper_b needs the arm's base at the origin and its tool frame at the tip")
    return normal, offset


def compliant_solref(stiffness: float, damping: float, inverse_weight: float) -> np.ndarray:
    """MuJoCo's direct ``solref = (-k', -b')`` whose contact, at the flat impedance
    :data:`COMPLIANT_IMPEDANCE` = d, pushes with ftpf's ``stiffness · δ + damping · δ̇`` (N).

    MuJoCo's constraint force is ``R⁻¹ (a_ref - J qacc)``, with ``a_ref = -(b'/d) δ̇ - (k'/d) δ``
    and the regulariser ``R = (1 - d) / d · A``, where A is its approximation of the contact's
    inverse inertia: the tool body's ``body_invweight0`` (made once, at the model's reference
    pose; the plane is the world's). At rest the force is therefore ``k' δ / ((1 - d) A)``:
    ``k' = (1 - d) A k`` and ``b' = (1 - d) A b`` make it ftpf's law at any pose, to the solver's
    tolerance. In motion MuJoCo adds ``-R⁻¹ J qacc``, which a small d keeps small against the
    spring (R is then large against the true inverse inertia)."""
    scale = (1.0 - COMPLIANT_IMPEDANCE) * float(inverse_weight)
    return np.array([-stiffness * scale, -damping * scale])


class MujocoSimulator:
    """The plant on MuJoCo, with the interface of :class:`ftpf.plant.simulator.Simulator` that the
    closed loop uses (``reset``, ``hold``, ``step``, ``saturate``, ``notes``,
    ``contact_events``, ``params``)."""

    def __init__(self, robot, *, constraint, faults=None, params):
        mujoco = _mujoco()
        self.robot, self.params, self.constraint, self.faults = robot, params, constraint, faults
        self.nq, self.nv = robot.nq, robot.nv
        if robot.nq != robot.nv:
            raise ScenarioError(f"the mujoco engine needs joints of one coordinate each (this robot has nq = {robot.nq}, "
                                f"nv = {robot.nv})", where=_WHERE, hint='set simulation.engine = "pinocchio"')
        if params.contact == "bilateral":
            raise ScenarioError("MuJoCo's contacts only push: environment.contact = 'bilateral' cannot run on it",
                                where=_WHERE, hint="set environment.contact = 'unilateral' or 'compliant'")
        if params.contact == "unilateral" and params.restitution > 0.0:
            raise ScenarioError(f"environment.restitution = {params.restitution}: MuJoCo has no Newton impact law",
                                where=_WHERE, hint="restitution 0 (MuJoCo's contact is critically damped)")
        if params.contact == "compliant" and params.compliance != "linear":
            raise ScenarioError(f"environment.compliance = '{params.compliance}': MuJoCo's soft contact is linear in "
                                "the penetration and its rate", where=_WHERE,
                                hint="environment.compliance = 'linear' (a stiffness and a damping)")
        if params.retract_depth > 0.0:
            raise ScenarioError(f"environment.retract_depth = {params.retract_depth:g}: the mujoco engine's surface "
                                "does not move", where=_WHERE, hint='set simulation.engine = "pinocchio"')
        if faults is not None and any(s.kind == "lock" for s in faults.specs):
            raise ScenarioError("lock faults need equality constraints, which the mujoco engine does not build",
                                where=_WHERE, hint='set simulation.engine = "pinocchio"')
        normal, offset = _plane_of(robot, constraint)
        self._pin_data = robot.create_data()
        self.m = self._compile(mujoco, normal, offset)
        self.d = mujoco.MjData(self.m)
        self._mj = mujoco
        names = [robot.joint_of_dof(j) for j in range(self.nv)]
        self._qadr = np.array([self.m.joint(name).qposadr[0] for name in names])
        self._vadr = np.array([self.m.joint(name).dofadr[0] for name in names])
        self._limit = np.asarray(params.effort_limit, dtype=float) if len(params.effort_limit) else None
        self.friction = friction_table(params.viscous_friction, params.coulomb_friction, params.friction_velocity,
                                       self.nv)
        self.notes: list[str] = []
        self.contact_events: list[tuple[float, str, float, int]] = []
        self._touching = True
        self._force = np.zeros(6)
        self.t = 0.0

    def _compile(self, mujoco, normal, offset):
        robot, p = self.robot, self.params
        urdf = robot.to_urdf()
        xml = urdf.replace("</robot>", '<mujoco><compiler fusestatic="false" discardvisual="true" '
                                       'balanceinertia="false" inertiafromgeom="false"/></mujoco></robot>')
        try:
            spec = mujoco.MjSpec.from_string(xml)
        except Exception as exc:  # MuJoCo's parser: its own exception class
            raise ScenarioError(f"MuJoCo cannot read the robot's URDF: {exc}", where=_WHERE,
                                hint='set simulation.engine = "pinocchio"') from None
        for geom in spec.geoms:  # only the tool and the surface collide
            geom.contype, geom.conaffinity = 0, 0
        frame = robot.model.frames[getattr(self.constraint, "frame_id", robot.tool_frame_id)]
        body = spec.body(frame.name) if frame.type == pin.FrameType.BODY else None
        if body is None:
            raise ScenarioError(f"the tool frame '{frame.name}' is not a link of the URDF, where MuJoCo can attach "
                                "the tool sphere", where=_WHERE, hint="name a link as robot.tool_frame")
        if p.contact == "compliant":  # the direct form, scaled below once the inverse weights are known
            solref, solimp = [-p.stiffness, -p.damping], [COMPLIANT_IMPEDANCE, COMPLIANT_IMPEDANCE, 1e-4, 0.5, 2.0]
        else:
            solref, solimp = [2.0 * p.dt, 1.0], [0.99, 0.999, 1e-4, 0.5, 2.0]
        body.add_geom(name="ftpf_tool", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[TOOL_RADIUS, 0, 0], contype=1,
                      conaffinity=0, condim=1,
                      mass=0.0, friction=[0, 0, 0], solref=solref, solimp=solimp)
        # the plane's solid side is its local -z: the side Phi > 0, local z along -normal
        quat = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), -normal)
        spec.worldbody.add_geom(name="ftpf_surface", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 1], pos=(offset + TOOL_RADIUS) * normal,
                                quat=[quat.w, quat.x, quat.y, quat.z], contype=0, conaffinity=1, condim=1, friction=[0, 0, 0], solref=solref,
                                solimp=solimp)
        spec.option.timestep = p.dt
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4 if p.integrator == "rk4" else \
            mujoco.mjtIntegrator.mjINT_EULER
        spec.option.gravity = np.asarray(robot.model.gravity.linear if p.gravity is None else p.gravity, dtype=float)
        model = spec.compile()
        if not p.joint_stops:
            model.jnt_limited[:] = 0  # ftpf's plant has no stops unless asked
        if p.contact == "compliant":
            model.geom_solref[[model.geom("ftpf_tool").id, model.geom("ftpf_surface").id]] = \
                compliant_solref(p.stiffness, p.damping, model.body_invweight0[model.body(frame.name).id, 0])
        model.dof_damping[:] = 0.0
        model.dof_armature[:] = 0.0
        model.dof_frictionloss[:] = 0.0
        return model

    # ------------------------------------------------------------------ the Simulator interface
    def saturate(self, u: np.ndarray) -> np.ndarray:
        return u if self._limit is None else np.clip(u, -self._limit, self._limit)

    def reset(self, q, v, *, t: float = 0.0, u=None) -> StepRecord:
        self.d.qpos[self._qadr] = np.asarray(q, dtype=float)
        self.d.qvel[self._vadr] = np.asarray(v, dtype=float)
        self.d.time = self.t = float(t)
        self.notes, self.contact_events, self._touching = [], [], True
        u = np.zeros(self.nv) if u is None else np.asarray(u, dtype=float)
        self._apply(u)
        self._mj.mj_forward(self.m, self.d)
        return self._record(u)

    def step(self, u, dt: float | None = None) -> StepRecord:
        return self.hold(u, self.params.dt if dt is None else dt, 1)

    def hold(self, u, duration: float, substeps: int) -> StepRecord:
        u = np.asarray(u, dtype=float)
        h = duration / substeps
        if abs(h - self.m.opt.timestep) > 1e-12 * h:
            self.m.opt.timestep = h
        for _ in range(substeps):
            self._apply(u)
            self._mj.mj_step(self.m, self.d)
            self.t += h
            if not (np.all(np.isfinite(self.d.qpos)) and np.all(np.isfinite(self.d.qvel))):
                raise SimulationError("the state became non-finite", where=f"t = {self.t:.6g} s (mujoco engine)",
                                      hint="reduce dt or bound the torque")
            touching = self.d.ncon > 0
            if touching != self._touching:
                self._touching = touching
                self.contact_events.append((self.t, "contact" if touching else "separation", 0.0, -1))
        self._apply(u)
        self._mj.mj_forward(self.m, self.d)  # the measurement at the new state, under the held torque
        return self._record(u)

    def _apply(self, u: np.ndarray) -> None:
        """The generalized forces of the plant step: u saturated, less the fault (at the step's
        start) and the joints' friction (at its velocity)."""
        v = self.d.qvel[self._vadr]
        u_a = self.saturate(u)
        fault = self.faults.torque(self.t, u_a) if self.faults is not None else np.zeros(self.nv)
        tau = u_a - fault
        if self.friction.shape[0]:
            tau = tau - friction_torque(v, self.friction, np.empty(self.nv))
        self.d.qfrc_applied[:] = 0.0
        self.d.qfrc_applied[self._vadr] = tau
        self._tau, self._fault = tau, fault

    def _record(self, u: np.ndarray) -> StepRecord:
        q, v = self.d.qpos[self._qadr].copy(), self.d.qvel[self._vadr].copy()
        f = 0.0
        for i in range(self.d.ncon):
            self._mj.mj_contactForce(self.m, self.d, i, self._force)
            f += float(self._force[0])
        phi = np.asarray(self.constraint.phi(self._pin_data, q), dtype=float)[:1]
        f_c = np.array([f])
        return StepRecord(t=self.t, q=q, v=v, a=self.d.qacc[self._vadr].copy(), lam=-f_c, f_c=f_c, phi=phi,
                          tau=self._tau.copy(), fault=self._fault.copy(), u=u.copy())
