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
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import ConstraintError, SimulationError
from ..model.dynamics import joint_stop_limits, mass_matrix
from ..settings.shapes import as_vector
from .config import INTEGRATORS, SimulatorParams  # noqa: F401 - this module's API
from .constraints import (
    Constraint,
    ConstraintStack,
    ConstraintValue,
    JointLock,
    JointStop,
)
from .contact import (
    ContactKind,
    compliant_force,
    contact_law,
    restitution_at,
    velocity_jump,
)
from .friction import friction_table, friction_torque
from .integrators import baumgarte_rows, euler_increment, rk4_increment, rk4_stage

__all__ = ["SimulatorParams", "StepRecord", "Simulator", "INTEGRATORS"]

log = logging.getLogger(__name__)

#: |Phi(q0)| above this at reset is an inconsistent initial state (m or rad).
INITIAL_PHI_TOL = 1e-6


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
    cval: ConstraintValue | None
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
        self.contact = contact_law(p.contact, p.compliance, p.stiffness, p.damping, p.dissipation, p.restitution)
        if self.contact.kind != ContactKind.BILATERAL and (constraint is None or constraint.k != 1):
            raise ConstraintError(f"the {p.contact} contact model needs a scalar environment (one row of Phi)",
                                  where="Simulator", hint="contact = 'bilateral' for free motion or several rows")
        self._in_contact = True
        #: the joint stops' limits (nv,) each, -inf / +inf where none (all without joint_stops)
        #: and each joint's q index (-1: a joint of several coordinates)
        self.stop_limits = joint_stop_limits(robot, p.joint_stops)
        self._stop_joints = np.flatnonzero(np.isfinite(self.stop_limits[0]) | np.isfinite(self.stop_limits[1]))
        self._stops: dict[int, JointStop] = {}
        self._blocked_stops: set[int] = set()
        #: what happened to the contact and the stops, in time order: (t, kind, impulse, joint)
        #: with kind one of ftpf.plant.contact.EVENT_KINDS (impulse: what the robot exerted, N·s or
        #: N·m·s; joint -1 for the surface)
        self.contact_events: list[tuple[float, str, float, int]] = []
        self._locks: dict[int, JointLock] = {}
        #: joints whose lock is active but adds no row (see the module docstring)
        self.redundant_locks: set[int] = set()
        #: what happened to the constraint set that a user should read (redundant locks)
        self.notes: list[str] = []
        self._k_env = constraint.k if constraint is not None else 0
        self._set_active()
        self.t = 0.0
        self.q = pin.neutral(self.model)
        self.v = np.zeros(self.nv)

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
        self._locks.clear()
        self.redundant_locks = set()
        self.notes = []
        self._in_contact = True
        self.contact_events = []
        self._stops.clear()
        self._blocked_stops = set()
        self._set_active()
        lower, upper, iq = self.stop_limits
        for j in self._stop_joints:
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

    def _evaluate(self, t: float, q: np.ndarray, v: np.ndarray, u: np.ndarray) -> _Eval:
        u = self.saturate(u)
        fault = self.faults.torque(t, u) if self.faults is not None else np.zeros(self.nv)
        tau = u - fault
        drive = tau - friction_torque(v, self.friction, np.empty(self.nv)) if self.friction.shape[0] else tau
        k, env = self._k_env, None
        if self.contact.kind != ContactKind.BILATERAL:  # the environment's row is not (or not always) a KKT row
            env = self.constraint.calc(self.data, q, v)
            phi_env = np.array(env.phi[:1], dtype=float)
            f_env = np.zeros(1)
            if self.contact.kind == ContactKind.COMPLIANT:
                f_env[0] = compliant_force(self.contact, phi_env[0], float(env.J[0] @ v))
                drive = drive - env.J[0] * f_env[0]
        c = self._active
        if c is None:
            a = pin.aba(self.model, self.data, q, v, drive).copy()
            lam, cval = np.zeros(0), None
        else:
            cval = c.calc(self.data, q, v)
            self._check_rank(cval.J, t, q)
            p = self.params
            gamma = np.empty(len(cval.phi))
            baumgarte_rows(np.ascontiguousarray(cval.Jdot_v, dtype=float), cval.J @ v,
                           np.ascontiguousarray(cval.phi, dtype=float), p.baumgarte_alpha, p.baumgarte_beta, gamma)
            a = pin.forwardDynamics(self.model, self.data, q, v, drive, cval.J, gamma).copy()
            lam = self.data.lambda_c.copy()
        if not np.isfinite(a.sum() + lam.sum()):  # one reduction: NaN and Inf propagate
            raise nonfinite_acceleration_error(t, q)
        if env is None or self._env_in_kkt():
            f_c, phi = -lam[:k], (cval.phi[:k].copy() if cval is not None else np.zeros(0))
        else:
            f_c, phi = f_env, phi_env
        return _Eval(a, lam, cval, tau, fault, f_c, phi)

    def _full_rank(self, J: np.ndarray) -> tuple[bool, float]:
        """(J has full row rank by ``rank_tol``, its smallest singular value)."""
        if J.shape[0] == 1:
            smin = smax = math.sqrt(float(J[0] @ J[0]))
        else:
            s = np.linalg.svd(J, compute_uv=False)
            smin, smax = float(s[-1]), float(s[0])
        return bool(np.isfinite(smin) and smin >= self.params.rank_tol * max(1.0, smax)), smin

    def _check_rank(self, J: np.ndarray, t: float, q: np.ndarray) -> None:
        ok, smin = self._full_rank(J)
        if not ok:
            raise rank_loss_error(smin, t, q)

    # ------------------------------------------------------------------ locks
    def _update_locks(self) -> None:
        if self.faults is None:
            return
        mask = self.faults.locked(self.t)
        want = set(np.flatnonzero(mask).tolist())
        have = set(self._locks) | self.redundant_locks
        if want == have:
            return
        if have - want:  # a release: the redundant locks are tested again against what remains
            for j in have - want:
                self._locks.pop(j, None)
            self.redundant_locks = set()
            self._set_active()
            have = set(self._locks)
        added = False
        for j in sorted(want - have):
            lock = JointLock.holding(self.robot, j, self.q)
            rows = [lock.calc(self.data, self.q, self.v).J]
            if self._active is not None:
                rows.insert(0, self._active.calc(self.data, self.q, self.v).J)
            if self._full_rank(np.vstack(rows))[0]:
                self._locks[j] = lock
                self._set_active()
                added = True
            else:
                self.redundant_locks.add(j)
                note = redundant_lock_note(j, self.t)
                self.notes.append(note)
                log.info(note)
        if added:
            self.v = self._project_velocity(self.q, self.v)

    def _env_in_kkt(self) -> bool:
        """Whether the environment's row is a KKT row: always for the bilateral model, while
        in contact for the unilateral one, never for the compliant one."""
        kind = self.contact.kind
        return kind == ContactKind.BILATERAL or (kind == ContactKind.UNILATERAL and self._in_contact)

    def _set_active(self) -> None:
        parts = ([self.constraint] if self.constraint is not None and self._env_in_kkt() else []) + \
            [self._locks[j] for j in sorted(self._locks)] + [self._stops[j] for j in sorted(self._stops)]
        self._active = ConstraintStack(parts) if len(parts) > 1 else (parts[0] if parts else None)

    def _project_velocity(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The velocity after an inelastic impact onto J v = 0, in the metric of M."""
        return self._velocity_jump(q, v, self._active.calc(self.data, q, v).J, 1.0)[0]

    def _velocity_jump(self, q, v, J, gain):
        """(v+, Lambda): the impulsive velocity change of :func:`ftpf.plant.contact.velocity_jump`
        with J M^-1 J^T Lambda = gain * J v (gain 1 + e per row: J v+ = -e J v), on Pinocchio's
        M."""
        J = np.ascontiguousarray(J, dtype=float)
        m = J.shape[0]
        MinvJ = np.ascontiguousarray(np.linalg.solve(mass_matrix(self.model, self.data, q), J.T).T)
        v_new, impulse = np.array(v, dtype=float), np.empty(m)
        velocity_jump(J, MinvJ, np.ascontiguousarray(gain * (J @ v), dtype=float), np.empty((m, m)),
                      np.empty((m, m)), impulse, v_new)
        return v_new, impulse

    # ------------------------------------------------------------------ contact
    def _release_tensile(self, ev: _Eval, u: np.ndarray) -> _Eval:
        """At the start of a plant step (and at reset), under the held torque u: a unilateral
        contact whose multiplier is tensile (the surface would pull) separates, a joint stop
        whose multiplier is tensile releases its joint; the evaluation at the current state,
        again if a row went."""
        released = False
        if self.contact.kind == ContactKind.UNILATERAL and self._in_contact and ev.f_c[0] < 0.0:
            self._in_contact = False
            self.contact_events.append((self.t, "separation", 0.0, -1))
            released = True
        if self._stops:
            first = len(ev.lam) - len(self._stops)  # the stops' rows come last
            for r, j in enumerate(sorted(self._stops)):
                if -ev.lam[first + r] < 0.0:
                    del self._stops[j]
                    self.contact_events.append((self.t, "release", 0.0, j))
                    released = True
        if not released:
            return ev
        self._set_active()
        return self._evaluate(self.t, self.q, self.v, u)

    def _contact_after_step(self, q_before: np.ndarray, phi_before: np.ndarray) -> None:
        """At the end of a plant step: the impacts (ftpf.plant.contact), of the unilateral surface in
        flight (Phi >= 0 while approaching) and of the joints reaching a stop while moving
        outwards, as one velocity jump over those rows and the active ones (a plastic impact's
        row becomes active); the compliant contact's separations and touch-downs. ``q_before``
        and ``phi_before`` (the environment's Phi) are the step's start, for the restitution
        (ftpf.plant.contact.restitution_at)."""
        kind = self.contact.kind
        rows, gains, hits = [], [], []  # the impacting rows, 1 + e, (kind, joint, the stop)
        if kind == ContactKind.COMPLIANT or (kind == ContactKind.UNILATERAL and not self._in_contact):
            env = self.constraint.calc(self.data, self.q, self.v)
            phi, approach = float(env.phi[0]), float(env.J[0] @ self.v)
            if kind == ContactKind.COMPLIANT:
                touching = phi > 0.0
                if touching != self._in_contact:
                    self._in_contact = touching
                    self.contact_events.append((self.t, "contact" if touching else "separation", 0.0, -1))
            elif phi >= 0.0 and approach > 0.0:
                rows.append(env.J[0].copy())
                gains.append(1.0 + restitution_at(self.contact.restitution, approach, float(phi_before[0])))
                hits.append(("impact", -1, None))
        lower, upper, iq = self.stop_limits
        new_stops = []
        for j in self._stop_joints:
            if j in self._stops or j in self._locks:
                continue
            q_j, v_j = self.q[iq[j]], self.v[j]
            side = 1 if (q_j >= upper[j] and v_j > 0.0) else -1 if (q_j <= lower[j] and v_j < 0.0) else 0
            if side:
                new_stops.append((int(j), side))
        if not (rows or new_stops):
            return
        held = self._active.calc(self.data, self.q, self.v).J if self._active is not None else np.zeros((0, self.nv))
        if new_stops:
            candidates = [JointStop(self.robot, j, upper[j] if side > 0 else lower[j], side) for j, side in new_stops]
            stop_rows = [c.calc(self.data, self.q, self.v).J[0] for c in candidates]
            if self._full_rank(np.vstack(rows + [held] + stop_rows))[0]:
                for stop, row in zip(candidates, stop_rows):
                    rows.append(row)
                    before = stop.calc(self.data, q_before, self.v).phi[0]
                    gains.append(1.0 + restitution_at(self.params.stop_restitution, abs(self.v[stop.joint]), before))
                    hits.append(("stop", stop.joint, stop))
            else:  # the active rows already hold these joints: logged once per joint
                for j, _ in new_stops:
                    if j not in self._blocked_stops:
                        self._blocked_stops.add(j)
                        self.contact_events.append((self.t, "blocked", 0.0, j))
        if not rows:
            return
        impacting = len(rows) - sum(h[0] == "stop" for h in hits)  # the surface's row first, then held, then stops
        J = np.vstack(rows[:impacting] + [held] + rows[impacting:])
        gain = np.concatenate([gains[:impacting], np.ones(len(held)), gains[impacting:]])
        self.v, impulse = self._velocity_jump(self.q, self.v, J, gain)  # J v+ = -e J v- impacting, 0 held
        where = list(range(impacting)) + list(range(impacting + len(held), len(J)))
        for r, (what, joint, stop), g in zip(where, hits, gains):
            self.contact_events.append((self.t, what, float(impulse[r]), joint))
            if g == 1.0:  # plastic: the row becomes active
                if stop is None:
                    self._in_contact = True
                else:
                    self._stops[joint] = stop
        self._set_active()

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
