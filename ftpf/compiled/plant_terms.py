"""The compiled plant: the constraint stack (the environment's row and the held locks), the
actuator faults and the constrained forward dynamics (KKT + Baumgarte) of ``ftpf.plant.simulator``,
on the chain kernels of :mod:`ftpf.model.chain` (checked against the Python plant run for
run by ``tests/compiled/test_compiled.py``).

Records: :class:`LockState` (the joint locks), :class:`ContactState` (the unilateral or
compliant contact) and :class:`PlantData` (work arrays, allocated once per run). The environment's equations are ``ftpf.plant.constraints``' kernels over its
:class:`~ftpf.plant.constraints.ConstraintModel`, the faults ``ftpf.plant.faults``'
:func:`~ftpf.plant.faults.fault_torque` over its :class:`~ftpf.plant.faults.FaultTable`: the same kernels
the Python plant calls; the contact models' laws are :mod:`ftpf.plant.contact`'s.

The KKT rows are rows r0 .. k - 1 of the constraint arrays: row 0, the environment's, is
always computed (its Phi, J and M^-1 J^T serve the logs, the compliant force and impacts) and
is a KKT row (r0 = 0) for the bilateral contact and a unilateral one in contact; the rows
after it are the held locks, then the joint stops the joints rest on (:class:`StopState`).
"""

from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple

import numpy as np

from .._kernels.jit import kernel
from .._kernels.linalg import chol_solve_to, cholesky_to, dot, eigh_to
from ..model.chain import chain_data, dynamics, forward_kinematics, tool_point
from ..plant.constraints import ConstraintKind, joint_space_row, surface_row
from ..plant.contact import (
    MAX_EVENTS,
    ContactKind,
    compliant_force,
    restitution_at,
    velocity_jump,
)
from ..plant.faults import FaultKind, fault_torque
from ..plant.friction import friction_torque
from ..plant.integrators import baumgarte


class Status(IntEnum):
    """How a run of the kernel ended (``ftpf.compiled.backend`` turns it into the message)."""

    OK = 0
    DIVERGED_TORQUE = 1
    DIVERGED_VELOCITY = 2
    NONFINITE_TORQUE = 3
    NONFINITE_VELOCITY = 4
    RANK_LOSS = 5
    NONFINITE_ACCEL = 6
    NONFINITE_STATE = 7


class LockState(NamedTuple):
    """The joint locks of the plant (``ftpf.plant.simulator``'s lock rows), kept across the loop's
    chunks: a held lock is a constraint row after the environment's, in ascending joint order;
    a redundant one adds no row (the active rows already hold the joint) and is logged as an
    event for the run's message."""

    held: np.ndarray         # (n,) int: 1 when the joint's lock is a row
    position: np.ndarray     # (n,) the held joint's q at its onset
    redundant: np.ndarray    # (n,) int: 1 when the joint's lock adds no row
    rows: np.ndarray         # (n,) int: the held joints, ascending (the first count[0])
    count: np.ndarray        # (2,) int: held locks, events logged
    event_joint: np.ndarray  # (E,) int: a redundant lock's joint
    event_t: np.ndarray      # (E,) s: and when it was found


class ContactState(NamedTuple):
    """The environment's contact (:mod:`ftpf.plant.contact`), kept across the loop's chunks: in
    contact or not, the events (``ftpf.plant.contact.EVENT_KINDS`` indices) of the run's first
    ``MAX_EVENTS`` and their counts."""

    on: np.ndarray             # (1,) int: 1 in contact
    count: np.ndarray          # (4,) int: separations, impacts, events, stop impacts
    impulse: np.ndarray        # (1,) the surface's impacts' total impulse
    event_kind: np.ndarray     # (E,) int
    event_t: np.ndarray        # (E,) s
    event_impulse: np.ndarray  # (E,)
    event_joint: np.ndarray    # (E,) int: -1 for the surface


class StopState(NamedTuple):
    """The joint stops (``Simulator``'s, ftpf.plant.contact), kept across the loop's chunks: each
    joint's limits (-inf / +inf: none), the side of the stop it rests on (0: none; those
    joints, ascending, are the rows after the locks), and whether a blocked stop was logged."""

    lower: np.ndarray          # (n,)
    upper: np.ndarray          # (n,)
    restitution: float
    side: np.ndarray           # (n,) int: +1 upper, -1 lower, 0 free
    rows: np.ndarray           # (n,) int: the joints on a stop, ascending (the first count[0])
    count: np.ndarray          # (1,) int
    blocked: np.ndarray        # (n,) int: 1 once a blocked stop of the joint is logged


class PlantData(NamedTuple):
    """Work arrays of the plant; the constraint arrays have room for the environment's row and
    a lock on every joint (the first k rows are the active ones)."""

    chain: tuple          # the chain data (ftpf.model.chain.chain_data)
    L: np.ndarray         # (n, n) Cholesky factor of M
    MinvJ: np.ndarray     # (1 + n, n) M^-1 J^T, by rows
    J: np.ndarray         # (1 + n, n) the active rows of J_Phi
    gamma: np.ndarray     # (1 + n,) Jdot v + 2 alpha J v + beta^2 Phi
    A: np.ndarray         # (1 + n, 1 + n) J M^-1 J^T
    LA: np.ndarray        # (1 + n, 1 + n) its Cholesky factor
    V: np.ndarray         # (1 + n, 1 + n) scratch of the rank test (and a, work)
    a: np.ndarray
    work: np.ndarray
    w: np.ndarray         # (1 + n,) eigenvalues of J J^T
    lam: np.ndarray       # (1 + n,) the multipliers
    rhs: np.ndarray       # (1 + n,)
    tau: np.ndarray       # (n,)
    fault: np.ndarray     # (n,)
    want: np.ndarray      # (n,) int: joints a lock fault holds now
    zero: np.ndarray      # (n,) stays 0


class PlantTerms(NamedTuple):
    """What the constrained dynamics at (q, v) needs whatever the torque (with
    :class:`PlantData`'s L, MinvJ, J, gamma and LA): k active rows, the environment's Phi."""

    JMJ: float            # J M^-1 J^T of row r0 when it is the only KKT row
    gamma: float          # and its gamma
    phi: float
    status: int
    smin: float
    k: int
    r0: int               # the first KKT row (1: the environment's row is not one)
    Jv: float             # the environment's J v
    f_env: float          # the compliant contact's force (0 for the rigid ones)


#: the most redundant-lock events a run logs for its message
MAX_LOCK_EVENTS = 64


def plant_data(n):
    m = n + 1
    return PlantData(chain_data(n), np.zeros((n, n)), np.zeros((m, n)), np.zeros((m, n)), np.zeros(m),
                     np.zeros((m, m)), np.zeros((m, m)), np.zeros((m, m)), np.zeros((m, m)), np.zeros((m, m)),
                     np.zeros(m), np.zeros(m), np.zeros(m), np.zeros(n), np.zeros(n), np.zeros(n, dtype=np.int64),
                     np.zeros(n))


def contact_state(on):
    return ContactState(np.full(1, on, dtype=np.int64), np.zeros(4, dtype=np.int64), np.zeros(1),
                        np.zeros(MAX_EVENTS, dtype=np.int64), np.zeros(MAX_EVENTS), np.zeros(MAX_EVENTS),
                        np.zeros(MAX_EVENTS, dtype=np.int64))


def stop_state(lower, upper, restitution):
    n = lower.shape[0]
    return StopState(np.ascontiguousarray(lower, dtype=float), np.ascontiguousarray(upper, dtype=float),
                     float(restitution), np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64),
                     np.zeros(1, dtype=np.int64), np.zeros(n, dtype=np.int64))


@kernel(inline=True)
def contact_event(contact, kind, t, impulse, joint):
    """Log an event of kind index ``kind`` (ftpf.plant.contact.EVENT_KINDS) of ``joint`` (-1: the
    surface) and count it."""
    e = contact.count[2]
    if e < contact.event_kind.shape[0]:
        contact.event_kind[e], contact.event_t[e], contact.event_impulse[e] = kind, t, impulse
        contact.event_joint[e] = joint
    contact.count[2] = e + 1
    if kind < 2:
        contact.count[kind] += 1
    elif kind == 3:
        contact.count[3] += 1
    if kind == 1:
        contact.impulse[0] += impulse


@kernel(inline=True)
def env_row(law, contact):
    """r0: 0 when the environment's row is a KKT row (bilateral; unilateral in contact)."""
    if law.kind == ContactKind.BILATERAL or (law.kind == ContactKind.UNILATERAL and contact.on[0] == 1):
        return 0
    return 1


def lock_state(n):
    return LockState(np.zeros(n, dtype=np.int64), np.zeros(n), np.zeros(n, dtype=np.int64),
                     np.zeros(n, dtype=np.int64), np.zeros(2, dtype=np.int64),
                     np.zeros(MAX_LOCK_EVENTS, dtype=np.int64), np.zeros(MAX_LOCK_EVENTS))


@kernel(inline=True)
def constraint(env, q, v, model, cd, J, need_fk):
    """(phi, Jdot v) of the scalar environment ``env`` at (q, v), its Jacobian row into J (n,):
    ``ftpf.plant.constraints``' kernels, on the tool point of ``model`` from the chain data ``cd``
    for a surface (its kinematics must be at q unless ``need_fk``: then they are computed
    here)."""
    if env.kind <= ConstraintKind.PAPER_B_LITERAL:
        return joint_space_row(env, q, v, J)
    if need_fk:
        forward_kinematics(q, model, cd)
    tool_point(v, model, cd)
    return surface_row(env, cd.pt[0], cd.pt[1], cd.pt[2], cd.Jt, J, cd.s3)


@kernel(inline=True)
def _rows(q, v, model, pd, env, locks, stops, need_fk):
    """The active constraint rows at (q, v) into pd.J (the environment's row first, then the
    held locks, Phi = q_j - q_lock, then the stops, Phi = side (q_j - limit)); returns (k, the
    environment's Phi, its Jdot v)."""
    phi, jdv = constraint(env, q, v, model, pd.chain, pd.J[0], need_fk)
    k = 1 + locks.count[0]
    for r in range(1, k):
        j = locks.rows[r - 1]
        row = pd.J[r]
        row[:] = 0.0
        row[j] = 1.0
    for s in range(stops.count[0]):
        j = stops.rows[s]
        row = pd.J[k + s]
        row[:] = 0.0
        row[j] = float(stops.side[j])
    return k + stops.count[0], phi, jdv


@kernel(inline=True)
def _rank_ok(pd, r0, k, rank_tol):
    """(J's rows r0 .. k - 1 have full row rank by ``rank_tol``, the smallest singular value):
    as ``Simulator._full_rank``, from the eigenvalues of J J^T for several rows (no row: full
    rank)."""
    J = pd.J
    m = k - r0
    if m == 0:
        return True, np.inf
    if m == 1:
        JJ = 0.0
        for c in range(J.shape[1]):
            JJ += J[r0, c] * J[r0, c]
        smin = smax = np.sqrt(JJ)
    else:
        G, V = pd.A[:m, :m], pd.V[:m, :m]
        for r in range(m):
            for s in range(m):
                G[r, s] = dot(J[r0 + r], J[r0 + s])
                V[r, s] = 1.0 if r == s else 0.0
        eigh_to(G, V, pd.w[:m], pd.a[:m, :m], pd.work[:m, :m])
        smin, smax = np.sqrt(max(pd.w[0], 0.0)), np.sqrt(max(pd.w[m - 1], 0.0))
    return np.isfinite(smin) and smin >= rank_tol * max(1.0, smax), smin


@kernel(inline=True)
def _kkt_matrix(pd, r0, k):
    """J M^-1 J^T over rows r0 .. k - 1 into pd.A[:m, :m] and its Cholesky factor into pd.LA."""
    m = k - r0
    A = pd.A[:m, :m]
    for r in range(m):
        for s in range(m):
            A[r, s] = dot(pd.J[r0 + r], pd.MinvJ[r0 + s])
    cholesky_to(A, pd.LA[:m, :m])


@kernel(inline=True)
def _minv_rows(pd, r0, k):
    """M^-1 J^T of rows r0 .. k - 1 into pd.MinvJ, from the Cholesky factor pd.L of M."""
    for r in range(r0, k):
        chol_solve_to(pd.L, pd.J[r], pd.MinvJ[r])


@kernel(inline=True)
def _factor(pd, r0, k):
    """M^-1 J^T (rows 0 .. k - 1) from pd.L, and the KKT rows' J M^-1 J^T with its Cholesky
    factor when there are several."""
    _minv_rows(pd, 0, k)
    if k - r0 > 1:
        _kkt_matrix(pd, r0, k)


@kernel(inline=True)
def _velocity_jump(pd, r0, k, v):
    """:func:`ftpf.plant.contact.velocity_jump` over rows r0 .. k - 1, with pd.rhs[:m] (the caller's)
    and M^-1 J^T of the rows in pd.MinvJ; Lambda into pd.lam[:m]."""
    m = k - r0
    velocity_jump(pd.J[r0:k], pd.MinvJ[r0:k], pd.rhs[:m], pd.A[:m, :m], pd.LA[:m, :m], pd.lam[:m], v)


@kernel(inline=True)
def _insert_row(rows, count, j):
    """Joint j into the ascending list rows[:count[0]] (a held lock's or a stop's)."""
    m = count[0]
    r = m
    while r > 0 and rows[r - 1] > j:
        rows[r] = rows[r - 1]
        r -= 1
    rows[r] = j
    count[0] = m + 1


@kernel(inline=True)
def plant_terms(q, v, model, pd, env, locks, stops, alpha, beta, rank_tol, friction, law, contact):
    """L, h, the active rows J, M^-1 J^T and gamma at (q, v) into ``pd``; returns the
    :class:`PlantTerms`. h holds the joints' friction tau_f(v) too (``friction``: the table of
    :func:`ftpf.plant.friction.friction_table`, (0, n) for none), so that the solve subtracts it with
    C v + G; ``law`` and ``contact`` are the contact model and its state (the compliant force
    is computed here, from Phi and J v)."""
    cd, L, MinvJ, J = pd.chain, pd.L, pd.MinvJ, pd.J
    dynamics(q, v, pd.zero, model, cd, True, False)
    if friction.shape[0] > 0:
        friction_torque(v, friction, pd.tau)  # pd.tau is scratch until plant_solve
        for c in range(v.shape[0]):
            cd.h[c] += pd.tau[c]
    k, phi, jdv = _rows(q, v, model, pd, env, locks, stops, False)
    n = v.shape[0]
    Jv = 0.0
    for c in range(n):
        Jv += J[0, c] * v[c]
    pd.gamma[0] = baumgarte(jdv, Jv, phi, alpha, beta)
    n_locks = 1 + locks.count[0]
    for r in range(1, n_locks):  # a lock's row: Phi = q_j - q_lock, J v = v_j, Jdot v = 0
        j = locks.rows[r - 1]
        pd.gamma[r] = baumgarte(0.0, v[j], q[model.idx_q[j]] - locks.position[j], alpha, beta)
    for r in range(n_locks, k):  # a stop's row: Phi = side (q_j - limit)
        j = stops.rows[r - n_locks]
        side = float(stops.side[j])
        limit = stops.upper[j] if stops.side[j] > 0 else stops.lower[j]
        pd.gamma[r] = baumgarte(0.0, side * v[j], side * (q[model.idx_q[j]] - limit), alpha, beta)
    r0 = env_row(law, contact)
    ok, smin = _rank_ok(pd, r0, k, rank_tol)
    cholesky_to(cd.M, L)
    _factor(pd, r0, k)
    JMJ = 0.0
    if r0 < k:
        for c in range(n):
            JMJ += J[r0, c] * MinvJ[r0, c]
    f_env = compliant_force(law, phi, Jv) if law.kind == ContactKind.COMPLIANT else 0.0
    status = Status.OK if ok else Status.RANK_LOSS
    return PlantTerms(JMJ, pd.gamma[r0] if r0 < k else 0.0, phi, status, smin, k, r0, Jv, f_env)


@kernel(inline=True)
def plant_solve(pd, terms, t, u, faults, a):
    """Constrained forward dynamics under the commanded torque u at time t (faults applied),
    from :func:`plant_terms`: the acceleration into a; returns (the environment's multiplier,
    status)."""
    n = a.shape[0]
    if terms.status != Status.OK:
        a[:] = 0.0
        return 0.0, terms.status
    h, tau, Fa, L, J, MinvJ = pd.chain.h, pd.tau, pd.fault, pd.L, pd.J, pd.MinvJ
    fault_torque(t, u, faults, Fa)
    for c in range(n):
        tau[c] = (u[c] - Fa[c]) - h[c]
    chol_solve_to(L, tau, a)
    if terms.f_env != 0.0:  # the compliant surface's force on the robot, -J^T f
        for c in range(n):
            a[c] -= terms.f_env * MinvJ[0, c]
    k, r0 = terms.k, terms.r0
    m = k - r0
    if m == 0:
        lam = -terms.f_env
        total = lam
        for c in range(n):
            total += a[c]
    elif m == 1:
        Ja0 = 0.0
        for c in range(n):
            Ja0 += J[r0, c] * a[c]
        lam = (-terms.gamma - Ja0) / terms.JMJ
        pd.lam[0] = lam
        total = lam
        for c in range(n):
            a[c] += lam * MinvJ[r0, c]
            total += a[c]
        if r0 == 1:
            lam = -terms.f_env
    else:
        for r in range(m):
            pd.rhs[r] = -pd.gamma[r0 + r] - dot(J[r0 + r], a)
        chol_solve_to(pd.LA[:m, :m], pd.rhs[:m], pd.lam[:m])
        lam = pd.lam[0] if r0 == 0 else -terms.f_env
        total = 0.0
        for r in range(m):
            total += pd.lam[r]
            for c in range(n):
                a[c] += pd.lam[r] * MinvJ[r0 + r, c]
        for c in range(n):
            total += a[c]
    if not np.isfinite(total):
        return lam, Status.NONFINITE_ACCEL
    return lam, Status.OK


@kernel(inline=True)
def _hold(locks, j, q, model):
    """Joint j's lock becomes a row, at its position in q (rows kept ascending)."""
    _insert_row(locks.rows, locks.count, j)
    locks.held[j] = 1
    locks.position[j] = q[model.idx_q[j]]


@kernel
def update_locks(t, q, v, model, pd, env, faults, locks, stops, rank_tol, law, contact):
    """``Simulator._update_locks`` at the start of a plant step: the lock faults active at t
    become rows; a release drops its row and tests the redundant locks again; a lock whose row
    would make J rank deficient is redundant (an event); when a row is added the velocity v is
    projected onto J v = 0 in the metric of M (an inelastic impact). Returns whether the set of
    locks changed (the caller's terms at (q, v) are then stale)."""
    n = v.shape[0]
    want = pd.want
    want[:] = 0
    f = faults
    for s in range(f.kind.shape[0]):
        if f.kind[s] == FaultKind.LOCK and f.onset[s] <= t and t < f.end[s]:
            want[f.joint[s]] = 1
    same = True
    released = False
    for j in range(n):
        have = locks.held[j] == 1 or locks.redundant[j] == 1
        if have != (want[j] == 1):
            same = False
            released = released or have
    if same:
        return False
    if released:
        m = 0
        for r in range(locks.count[0]):
            j = locks.rows[r]
            if want[j] == 1:
                locks.rows[m] = j
                m += 1
            else:
                locks.held[j] = 0
        locks.count[0] = m
        locks.redundant[:] = 0
    added = False
    r0 = env_row(law, contact)
    for j in range(n):
        if want[j] == 0 or locks.held[j] == 1 or locks.redundant[j] == 1:
            continue
        k, _, _ = _rows(q, v, model, pd, env, locks, stops, True)
        row = pd.J[k]
        row[:] = 0.0
        row[j] = 1.0
        ok, _ = _rank_ok(pd, r0, k + 1, rank_tol)
        if ok:
            _hold(locks, j, q, model)
            added = True
        else:
            locks.redundant[j] = 1
            e = locks.count[1]
            if e < locks.event_joint.shape[0]:
                locks.event_joint[e], locks.event_t[e] = j, t
            locks.count[1] = e + 1
    if added:  # v <- v - M^-1 J^T (J M^-1 J^T)^-1 J v over the KKT rows
        dynamics(q, v, pd.zero, model, pd.chain, False, False)
        k, _, _ = _rows(q, v, model, pd, env, locks, stops, False)
        cholesky_to(pd.chain.M, pd.L)
        _minv_rows(pd, r0, k)
        for r in range(k - r0):
            pd.rhs[r] = dot(pd.J[r0 + r], v)
        _velocity_jump(pd, r0, k, v)
    return True


@kernel
def release_tensile(lam, t, pd, terms, law, contact, locks, stops):
    """``Simulator._release_tensile``: at the start of a plant step, a unilateral contact whose
    multiplier lam is tensile (f_c = -lam < 0) separates and a stop whose multiplier is tensile
    releases its joint; returns whether a row went (the caller's terms are then stale)."""
    released = False
    if law.kind == ContactKind.UNILATERAL and contact.on[0] == 1 and -lam < 0.0:
        contact.on[0] = 0
        contact_event(contact, 0, t, 0.0, -1)
        released = True
    first = 1 + locks.count[0] - terms.r0  # the first stop's multiplier in pd.lam
    m = 0
    for s in range(stops.count[0]):
        j = stops.rows[s]
        if -pd.lam[first + s] < 0.0:
            stops.side[j] = 0
            contact_event(contact, 4, t, 0.0, j)
            released = True
        else:
            stops.rows[m] = j
            m += 1
    stops.count[0] = m
    return released


@kernel(inline=True)
def _add_stop(stops, j, side):
    """Joint j rests on its stop of ``side`` (rows kept ascending)."""
    _insert_row(stops.rows, stops.count, j)
    stops.side[j] = side


@kernel
def contact_after_step(t, q, v, model, pd, terms, law, contact, locks, stops, rank_tol, phi_before, q_before):
    """``Simulator._contact_after_step`` at the end of a plant step, from the terms at the new
    state (q, v): the impacts of ftpf.plant.contact, of a unilateral surface in flight that
    penetrates while approaching (Phi >= 0, J v > 0) and of the joints that reach a stop moving
    outwards, as one velocity jump (v in place) over those rows and the active ones (a plastic
    impact's row becomes active); the compliant contact's separations and touch-downs.
    ``phi_before`` (the environment's Phi) and ``q_before`` are the step's start, for the
    restitution (ftpf.plant.contact.restitution_at). Returns whether v or the set of rows changed
    (the terms are then stale)."""
    n, k = v.shape[0], terms.k
    if law.kind == ContactKind.COMPLIANT:
        touching = 1 if terms.phi > 0.0 else 0
        if touching != contact.on[0]:
            contact.on[0] = touching
            contact_event(contact, 2 if touching == 1 else 0, t, 0.0, -1)
    env_hit = law.kind == ContactKind.UNILATERAL and contact.on[0] == 0 and terms.phi >= 0.0 and terms.Jv > 0.0
    p = 0  # the joints reaching a stop: rows k .. k + p - 1
    for j in range(n):
        if stops.side[j] != 0 or locks.held[j] == 1:
            continue
        q_j = q[model.idx_q[j]]
        side = 1 if (q_j >= stops.upper[j] and v[j] > 0.0) else (-1 if (q_j <= stops.lower[j] and v[j] < 0.0) else 0)
        if side != 0:
            row = pd.J[k + p]
            row[:] = 0.0
            row[j] = float(side)
            pd.rhs[k + p] = float(j)  # the joint, kept here until the solve
            p += 1
    if not env_hit and p == 0:
        return False
    r_start = 0 if (env_hit or terms.r0 == 0) else 1
    if p > 0:
        ok, _ = _rank_ok(pd, r_start, k + p, rank_tol)
        if not ok:  # the active rows already hold these joints: logged once per joint
            for r in range(k, k + p):
                j = int(pd.rhs[r])
                if stops.blocked[j] == 0:
                    stops.blocked[j] = 1
                    contact_event(contact, 5, t, 0.0, j)
            p = 0
            if not env_hit:
                return False
    joints = pd.fault  # scratch (the fault torque is recomputed by the next solve): the stops' joints
    for r in range(p):
        joints[r] = pd.rhs[k + r]
    _minv_rows(pd, k, k + p)
    e_env = restitution_at(law.restitution, terms.Jv, phi_before) if env_hit else 0.0
    for r in range(r_start, k + p):
        gain = 1.0
        if r == 0 and env_hit:
            gain = 1.0 + e_env
        elif r >= k:
            j = int(joints[r - k])
            side = 1.0 if pd.J[r, j] > 0.0 else -1.0
            limit = stops.upper[j] if side > 0.0 else stops.lower[j]
            gain = 1.0 + restitution_at(stops.restitution, abs(v[j]), side * (q_before[model.idx_q[j]] - limit))
        pd.work[0, r - r_start] = gain
        pd.rhs[r - r_start] = gain * dot(pd.J[r], v)  # J v+ = -e J v- on the impacting rows, 0 held
    _velocity_jump(pd, r_start, k + p, v)
    if env_hit:
        contact_event(contact, 1, t, pd.lam[0], -1)
        if e_env == 0.0:
            contact.on[0] = 1
    for r in range(p):
        j = int(joints[r])
        contact_event(contact, 3, t, pd.lam[k + r - r_start], j)
        if pd.work[0, k + r - r_start] == 1.0:
            _add_stop(stops, j, 1 if pd.J[k + r, j] > 0.0 else -1)
    return True
