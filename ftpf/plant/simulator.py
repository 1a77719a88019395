"""The constrained plant: KKT forward dynamics with Baumgarte stabilisation, actuator faults,
fixed-step integrators and a zero-order hold of the commanded torque.

Plant (eq. (1) with the sign of docs/corrections.md#contact-sign): ``M a + h = tau + J^T lambda``
and ``J a = -gamma`` with ``gamma = Jdot v + 2 alpha J v + beta^2 Phi``, solved by
``pin.forwardDynamics(model, data, q, v, tau, J, gamma)`` (gamma and the RK4 / Euler steps are
:mod:`ftpf.plant.integrators`' kernels, which the compiled loop calls too); the applied torque is
``tau = u - F_a(t, u)`` (less the joints' friction tau_f(v) when ``viscous_friction`` or
``coulomb_friction`` is set, :mod:`ftpf.plant.friction`) and the measured contact force
``f_c = -lambda`` (the force the robot exerts along +grad Phi). That is the ``bilateral``
contact model; ``SimulatorParams.contact`` also takes ``unilateral`` (rigid, complementary:
separation and impacts) and ``compliant`` (a spring-damper or Hunt-Crossley force from the
penetration), whose laws are :mod:`ftpf.plant.contact`'s; what happens to the contact is in
:attr:`Simulator.contact_events`.

The :class:`Simulator` owns its ``pin.Data`` (controllers never see it) and its state; it is
advanced with :meth:`Simulator.step` (one plant step) or :meth:`Simulator.hold` (one control
period of plant sub-steps under a held torque). Joint locks (fault kind ``lock``) become extra
constraint rows while active; at a lock's onset the velocity is projected onto the new
constraint set in the metric of M (an inelastic impact). A lock whose row is, at its onset,
a combination of the rows already active (the joint is already held: locking joint 2 of the
paper's configuration A, whose Phi_A fixes q2) adds no row: the rigid KKT system would be
singular, and the load on the joint is carried by the constraint that already holds it. It
is listed in :attr:`Simulator.redundant_locks`, said in :attr:`Simulator.notes` (which the
closed loop appends to the run's message) and logged. A release tests the remaining
redundant locks again.

The event laws (locks, tensile release, impacts, joint stops) are :mod:`ftpf.plant.events`'
kernels, over the same records as the compiled loop's; this module gives them Pinocchio's M
and environment rows.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .._kernels.linalg import cholesky_to
from ..errors import ConstraintError, SimulationError
from ..model.dynamics import joint_stop_limits, mass_matrix
from ..settings.shapes import as_vector
from .config import INTEGRATORS, SimulatorParams  # noqa: F401 - this module's API
from .constraints import Constraint, ConstraintValue
from .contact import EVENT_KINDS, ContactKind, compliant_force, contact_law, penetration
from .events import (
    add_locks,
    apply_impacts,
    contact_state,
    env_row,
    impact_candidates,
    joint_rows,
    lock_demand,
    lock_state,
    plant_data,
    project_velocity,
    rank_ok,
    release_tensile,
    stop_state,
)
from .faults import FaultKind
from .friction import friction_table, friction_torque
from .integrators import baumgarte_rows, euler_increment, rk4_increment, rk4_stage

__all__ = ["SimulatorParams", "StepRecord", "Simulator", "INTEGRATORS"]

log = logging.getLogger(__name__)

#: |Phi(q0)| above this at reset is an inconsistent initial state (m or rad).
INITIAL_PHI_TOL = 1e-6
#: the contact events a Simulator lists (all are counted; a run's result lists the first
#: ftpf.plant.contact.MAX_EVENTS)
EVENT_CAPACITY = 4096


@dataclass(frozen=True)
class StepRecord:
    """The plant at one instant: state, acceleration, multipliers and torques.

    ``lam`` and ``f_c = -lam`` have one entry per environment constraint row (joint locks are
    not contact forces and are left out); ``phi`` likewise. ``tau`` is the applied torque
    ``u - fault``; ``fault`` the true F_a.
    """

    t: float
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    lam: np.ndarray
    f_c: np.ndarray
    phi: np.ndarray
    tau: np.ndarray
    fault: np.ndarray
    u: np.ndarray


@dataclass
class _Eval:
    a: np.ndarray
    lam: np.ndarray       # the multipliers of the KKT rows
    tau: np.ndarray
    fault: np.ndarray
    f_c: np.ndarray       # the environment's measured force (k,)
    phi: np.ndarray       # and its Phi (k,)


def rank_loss_error(smin: float, t: float, q: np.ndarray) -> SimulationError:
    """The error of a rank-deficient J_Phi (also raised for the compiled loop)."""
    return SimulationError(
        f"the constraint Jacobian J_Phi lost rank (smallest singular value {smin:.3e}): a "
        "singular configuration, the paper's Assumption 2 is broken",
        where=f"t = {t:.6g} s, q = {np.array2string(q, precision=5)}",
        hint="keep the reference away from configurations where the surface normal has no joint-space component")


def nonfinite_acceleration_error(t: float, q: np.ndarray) -> SimulationError:
    return SimulationError("forward dynamics returned a non-finite acceleration or force",
                           where=f"t = {t:.6g} s, q = {np.array2string(q, precision=4)}",
                           hint="the state or the torque has blown up; look at the torque bound")


def nonfinite_state_error(t: float) -> SimulationError:
    return SimulationError("the state became non-finite", where=f"t = {t:.6g} s",
                           hint="reduce dt or bound the torque")


def redundant_lock_note(joint: int, t: float) -> str:
    """The note of a lock that adds no row (also built for the compiled loop)."""
    return (f"the lock of joint {joint} at t = {t:.4f} s adds no constraint row: the active "
            "constraints already hold the joint and carry its load")


class Simulator:
    """Fixed-step simulator of a (constrained, faulty) robot.

    Parameters
    ----------
    robot : Robot
    constraint : Constraint, optional
        The environment Phi(q) = 0 (None: free motion).
    faults : FaultSet, optional
        Actuator faults F_a(t, u) subtracted from the commanded torque.
    params : SimulatorParams
    """

    def __init__(self, robot, *, constraint: Constraint | None = None, faults=None,
                 params: SimulatorParams = SimulatorParams()):
        self.robot = robot
        self.params = params
        self.model = pin.Model(robot.model)  # own copy: gravity may be overridden
        if params.gravity is not None:
            g = np.asarray(params.gravity, dtype=float)
            if g.shape != (3,) or not np.all(np.isfinite(g)):
                raise SimulationError(f"gravity {params.gravity} must be a finite 3-vector",
                                      where="SimulatorParams", hint="m/s^2, e.g. (0, 0, -9.81)")
            self.model.gravity = pin.Motion(g, np.zeros(3))
        self.data = self.model.createData()
        if constraint is not None and constraint.nv != robot.nv:
            raise ConstraintError(f"constraint built for nv = {constraint.nv}, robot has nv = {robot.nv}",
                                  where="Simulator", hint="build the constraint on this robot")
        self.constraint = constraint
        self.faults = faults
        if faults is not None and getattr(faults, "nv", robot.nv) != robot.nv:
            raise SimulationError(f"fault set sized for nv = {faults.nv}, robot has nv = {robot.nv}",
                                  where="Simulator", hint="build the fault set with the robot's nv")
        self.nv, self.nq = robot.nv, robot.nq
        self._limit = as_vector(self.params.effort_limit, self.nv, "effort_limit", where="SimulatorParams") \
            if len(self.params.effort_limit) else None
        p = self.params
        for name in ("viscous_friction", "coulomb_friction"):
            value = np.atleast_1d(np.asarray(getattr(p, name), dtype=float))
            if value.size not in (1, self.nv):
                raise SimulationError(f"{name} has {value.size} values, the robot has nv = {self.nv}",
                                      where="SimulatorParams", hint="a scalar or one value per joint")
        #: the plant's joint friction table (ftpf.plant.friction; (0, nv): none)
        self.friction = friction_table(p.viscous_friction, p.coulomb_friction, p.friction_velocity, self.nv)
        #: the environment's contact model (ftpf.plant.contact.ContactLaw)
        self.contact = contact_law(p.contact, p.compliance, p.stiffness, p.damping, p.dissipation, p.restitution,
                                   (p.retract_at, p.retract_depth, p.retract_hold, p.retract_ramp, p.retract_back))
        if self.contact.kind != ContactKind.BILATERAL and (constraint is None or constraint.k != 1):
            raise ConstraintError(f"the {p.contact} contact model needs a scalar environment (one row of Phi)",
                                  where="Simulator", hint="contact = 'bilateral' for free motion or several rows")
        #: the joint stops' limits (nv,) each, -inf / +inf where none (all without joint_stops)
        #: and each joint's q index (-1: a joint of several coordinates)
        self.stop_limits = joint_stop_limits(robot, p.joint_stops)
        self._idx_q = self.stop_limits[2]
        self._k_env = constraint.k if constraint is not None else 0
        self._faults = faults.table if faults is not None else None
        for j in (self._faults.joint[self._faults.kind == FaultKind.LOCK] if faults is not None else ()):
            if self._idx_q[j] < 0:
                name = robot.model.names[robot.model.getJointId(robot.joint_of_dof(int(j)))]
                raise ConstraintError(f"joint '{name}' (velocity index {j}) has several coordinates",
                                      where="a lock fault", hint="only joints with one angle can be locked")
        #: the work arrays of an evaluation and the records of the event laws (ftpf.plant.events)
        self._pd = plant_data(self.nv, self._k_env)
        self._new_records()
        self.t = 0.0
        self.q = pin.neutral(self.model)
        self.v = np.zeros(self.nv)

    def _new_records(self) -> None:
        lower, upper, _ = self.stop_limits
        self._locks = lock_state(self.nv)
        self._stops = stop_state(lower, upper, self.params.stop_restitution)
        self.contact_state = contact_state(True, EVENT_CAPACITY)
        self._impacting = self.contact.kind != ContactKind.BILATERAL or bool(
            np.isfinite(lower).any() or np.isfinite(upper).any())

    @property
    def contact_events(self) -> list[tuple[float, str, float, int]]:
        """What happened to the contact and the stops, in time order: (t, kind, impulse,
        joint) with kind one of ftpf.plant.contact.EVENT_KINDS (impulse: what the robot
        exerted, N·s or N·m·s; joint -1 for the surface); the first :data:`EVENT_CAPACITY`."""
        c = self.contact_state
        return [(float(c.event_t[e]), EVENT_KINDS[c.event_kind[e]], float(c.event_impulse[e]), int(c.event_joint[e]))
                for e in range(min(int(c.count[2]), c.event_t.shape[0]))]

    @property
    def contact_counts(self) -> tuple[int, int, int, float]:
        """(separations, impacts of the surface, stop impacts, the surface's total impulse)."""
        c = self.contact_state
        return int(c.count[0]), int(c.count[1]), int(c.count[3]), float(c.impulse[0])

    @property
    def redundant_locks(self) -> set[int]:
        """The joints whose lock is active but adds no row (see the module docstring)."""
        return set(np.flatnonzero(self._locks.redundant).tolist())

    @property
    def notes(self) -> list[str]:
        """What happened to the constraint set that a user should read (redundant locks)."""
        locks = self._locks
        return [redundant_lock_note(int(j), float(t))
                for j, t in zip(locks.event_joint[:locks.count[1]], locks.event_t[:locks.count[1]])]

    # ------------------------------------------------------------------ state
    def reset(self, q, v, *, t: float = 0.0, u=None) -> StepRecord:
        """Set the state; returns the record at ``t`` under the commanded torque ``u`` (default 0).

        Raises :class:`ConstraintError` if ``|Phi(q)|`` exceeds ``INITIAL_PHI_TOL``.
        """
        self.q = as_vector(q, self.nq, "q", where="Simulator.reset").copy()
        self.v = as_vector(v, self.nv, "v", where="Simulator.reset").copy()
        if not np.isfinite(t):
            raise SimulationError(f"t = {t} is not finite", where="Simulator.reset", hint="start at 0")
        self.t = float(t)
        self._new_records()
        lower, upper, iq = self.stop_limits
        for j in np.flatnonzero(np.isfinite(lower) | np.isfinite(upper)):
            if not lower[j] - INITIAL_PHI_TOL <= self.q[iq[j]] <= upper[j] + INITIAL_PHI_TOL:
                raise SimulationError(f"joint {j} starts at q = {self.q[iq[j]]:.6g}, outside its stops "
                                      f"[{lower[j]:.6g}, {upper[j]:.6g}]", where="Simulator.reset",
                                      hint="start within the joint limits, or set simulation.joint_stops = false")
        if self.constraint is not None:
            phi = self.constraint.phi(self.data, self.q)
            if np.max(np.abs(phi)) > INITIAL_PHI_TOL:
                raise ConstraintError(f"the initial configuration is off the constraint: |Phi| = "
                                      f"{np.max(np.abs(phi)):.3e} > {INITIAL_PHI_TOL:g}",
                                      where=f"Simulator.reset, q = {np.array2string(self.q, precision=4)}",
                                      hint="start on the surface (solve Phi(q0) = 0 first)")
        self._update_locks()
        u = np.zeros(self.nv) if u is None else as_vector(u, self.nv, "u", where="Simulator.reset")
        return self._record(self._release_tensile(self._evaluate(self.t, self.q, self.v, u), u), u)

    # ------------------------------------------------------------------ dynamics
    def saturate(self, u: np.ndarray) -> np.ndarray:
        """The torque the actuators deliver for the command u: u clipped at
        ``params.effort_limit`` (u itself without limits)."""
        return u if self._limit is None else np.clip(u, -self._limit, self._limit)

    def _env_rows(self, q: np.ndarray, v: np.ndarray) -> ConstraintValue | None:
        """The environment at (q, v) (None for free motion), its rows into the first k_env of
        the evaluation's rows."""
        if self.constraint is None:
            return None
        env = self.constraint.calc(self.data, q, v)
        self._pd.J[:self._k_env] = env.J
        return env

    def _joint_rows(self, q: np.ndarray, v: np.ndarray) -> int:
        """The held locks' and the stops' rows after the environment's; returns k, the rows."""
        if self._locks.count[0] == 0 and self._stops.count[0] == 0:
            return self._k_env
        p = self.params
        return joint_rows(q, v, self._idx_q, self._pd, self._locks, self._stops, self._k_env, p.baumgarte_alpha,
                          p.baumgarte_beta)

    def _r0(self) -> int:
        """The first KKT row (ftpf.plant.events.env_row)."""
        return env_row(self.contact, self.contact_state, self._k_env)

    def _factor_mass(self, q: np.ndarray) -> None:
        """The Cholesky factor of M(q) into the evaluation's L (what the event laws solve with)."""
        cholesky_to(mass_matrix(self.model, self.data, q), self._pd.L)

    def _evaluate(self, t: float, q: np.ndarray, v: np.ndarray, u: np.ndarray) -> _Eval:
        u = self.saturate(u)
        fault = self.faults.torque(t, u) if self.faults is not None else np.zeros(self.nv)
        tau = u - fault
        drive = tau - friction_torque(v, self.friction, np.empty(self.nv)) if self.friction.shape[0] else tau
        pd, k_env, p = self._pd, self._k_env, self.params
        env = self._env_rows(q, v)
        if env is not None:
            baumgarte_rows(np.ascontiguousarray(env.Jdot_v, dtype=float), env.J @ v,
                           np.ascontiguousarray(env.phi, dtype=float), p.baumgarte_alpha, p.baumgarte_beta,
                           pd.gamma[:k_env])
        k, r0 = self._joint_rows(q, v), self._r0()
        if r0 > 0:  # the environment's row is not a KKT row (compliant; unilateral in flight)
            phi_env, f_env = np.array(env.phi[:1], dtype=float), np.zeros(1)
            if self.contact.kind == ContactKind.COMPLIANT:  # the penetration of the (retracting) surface
                phi_env[0], rate = penetration(self.contact, t, phi_env[0], float(env.J[0] @ v))
                f_env[0] = compliant_force(self.contact, phi_env[0], rate)
                drive = drive - env.J[0] * f_env[0]
        if k == r0:
            a = pin.aba(self.model, self.data, q, v, drive).copy()
            lam = np.zeros(0)
        else:
            ok, smin = rank_ok(pd, r0, k, p.rank_tol)
            if not ok:
                raise rank_loss_error(smin, t, q)
            a = pin.forwardDynamics(self.model, self.data, q, v, drive, pd.J[r0:k], pd.gamma[r0:k]).copy()
            lam = self.data.lambda_c.copy()
        if not np.isfinite(a.sum() + lam.sum()):  # one reduction: NaN and Inf propagate
            raise nonfinite_acceleration_error(t, q)
        if r0 == 0:
            f_c, phi = -lam[:k_env], (np.array(env.phi[:k_env], dtype=float) if env is not None else np.zeros(0))
        else:
            f_c, phi = f_env, phi_env
        return _Eval(a, lam, tau, fault, f_c, phi)

    # ------------------------------------------------------------------ events (ftpf.plant.events)
    def _update_locks(self) -> None:
        if self._faults is None or not lock_demand(self.t, self._faults, self._locks, self._pd.want):
            return
        found = int(self._locks.count[1])
        r0 = self._r0()
        self._env_rows(self.q, self.v)
        added = add_locks(self.t, self.q, self.v, self._idx_q, self._pd, self._locks, self._stops, self._k_env, r0,
                          self.params.rank_tol)
        for note in self.notes[found:]:
            log.info(note)
        if added:
            self._factor_mass(self.q)
            self.v = self.v.copy()
            project_velocity(self.q, self.v, self._idx_q, self._pd, self._locks, self._stops, self._k_env, r0)

    def _release_tensile(self, ev: _Eval, u: np.ndarray) -> _Eval:
        """At the start of a plant step (and at reset), under the held torque u: a unilateral
        contact whose force is tensile separates, a joint stop whose multiplier is tensile
        releases its joint; the evaluation at the current state, again if a row went."""
        stops = int(self._stops.count[0])
        if self.contact.kind != ContactKind.UNILATERAL and not stops:
            return ev
        f_env = float(ev.f_c[0]) if ev.f_c.size else 0.0
        lam_stops = np.ascontiguousarray(ev.lam[len(ev.lam) - stops:])  # the stops' rows come last
        if not release_tensile(f_env, lam_stops, self.t, self.contact, self.contact_state, self._stops):
            return ev
        return self._evaluate(self.t, self.q, self.v, u)

    def _contact_after_step(self, q_before: np.ndarray, phi_before: np.ndarray) -> None:
        """At the end of a plant step: the impacts of the unilateral surface in flight and of
        the joints reaching a stop, as one velocity jump, and the compliant contact's
        touch-downs and separations (ftpf.plant.events). ``q_before`` and ``phi_before`` (the
        environment's Phi) are the step's start, for the restitution."""
        if not self._impacting:
            return
        q, v = self.q, self.v
        env = self._env_rows(q, v)
        phi, Jv = (float(env.phi[0]), float(env.J[0] @ v)) if env is not None else (0.0, 0.0)
        if self.contact.kind == ContactKind.COMPLIANT:  # the penetration of the (retracting) surface
            phi, Jv = penetration(self.contact, self.t, phi, Jv)
        k = self._joint_rows(q, v)
        hit, p = impact_candidates(self.t, q, v, self._idx_q, self._pd, k, phi, Jv, self.contact,
                                   self.contact_state, self._locks, self._stops)
        if not (hit or p):
            return
        self._factor_mass(q)
        self.v = v.copy()
        apply_impacts(self.t, q, self.v, self._idx_q, self._pd, k, self._r0(), hit, p, Jv, self.contact,
                      self.contact_state, self._locks, self._stops, self.params.rank_tol,
                      float(phi_before[0]) if phi_before.size else 0.0, q_before)

    # ------------------------------------------------------------------ stepping
    def step(self, u, dt: float | None = None) -> StepRecord:
        """Advance one plant step of ``dt`` (default ``params.dt``) under the commanded torque
        ``u`` (N·m, shape (nv,)); returns the record at the new time, still under ``u``."""
        u = as_vector(u, self.nv, "u", where=f"Simulator.step at t = {self.t:.6g} s")
        return self._step(u, self.params.dt if dt is None else float(dt))

    def hold(self, u, duration: float, substeps: int) -> StepRecord:
        """Zero-order hold: ``substeps`` plant steps of ``duration / substeps`` under ``u``."""
        u = as_vector(u, self.nv, "u", where=f"Simulator.hold at t = {self.t:.6g} s")
        if substeps < 1:
            raise SimulationError(f"substeps = {substeps} must be >= 1", where="Simulator.hold",
                                  hint="one control period holds at least one plant step")
        h = duration / substeps
        rec = None
        for _ in range(substeps):
            rec = self._step(u, h)
        return rec

    def _step(self, u: np.ndarray, h: float) -> StepRecord:
        self._update_locks()
        model, t, q, v = self.model, self.t, self.q, self.v
        e1 = self._release_tensile(self._evaluate(t, q, v, u), u)
        dq, v_new = np.empty(self.nv), np.empty(self.nv)  # the laws are ftpf.plant.integrators' kernels
        if self.params.integrator == "euler":
            euler_increment(h, v, e1.a, dq, v_new)
        else:
            stages, a_prev, v_prev = [v], e1.a, v
            accelerations = [e1.a]
            for c in (0.5, 0.5, 1.0):
                v_k = np.empty(self.nv)
                rk4_stage(c * h, v, a_prev, v_prev, v_k, dq)
                e_k = self._evaluate(t + c * h, pin.integrate(model, q, dq), v_k, u)
                stages.append(v_k)
                accelerations.append(e_k.a)
                a_prev, v_prev = e_k.a, v_k
            rk4_increment(h, *stages, *accelerations, dq, v_new)
        q_new = pin.integrate(model, q, dq)
        if not np.isfinite(q_new.sum() + v_new.sum()):
            raise nonfinite_state_error(t + h)
        self.t, self.q, self.v = t + h, q_new, v_new
        self._contact_after_step(q, e1.phi)
        return self._record(self._evaluate(self.t, self.q, self.v, u), u)  # v after an impact

    def _record(self, ev: _Eval, u: np.ndarray) -> StepRecord:
        f_c = ev.f_c.copy()
        return StepRecord(t=self.t, q=self.q.copy(), v=self.v.copy(), a=ev.a, lam=-f_c, f_c=f_c,
                          phi=ev.phi, tau=ev.tau, fault=ev.fault, u=u.copy())
