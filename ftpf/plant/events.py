"""The plant's event laws, one kernel each, which both backends call: the Python simulator
with Pinocchio's M and environment rows, the compiled loop with its chain kernels' (so each
law is written once, and the backends differ only in how they evaluate M, h, J and Jdot v).

The constraint rows of a plant evaluation live in :class:`PlantData`'s ``J`` (rows 0 ..
k - 1): first the environment's ``k_env`` rows (the caller's, from its kinematics), then a
row per held joint lock (``Phi = q_j - q_lock``, :class:`LockState`), then a row per joint
resting on a stop (``Phi = side (q_j - limit)``, :class:`StopState`), both written by
:func:`joint_rows`. The KKT rows are rows r0 .. k - 1: r0 = 0 when the environment's rows are
KKT rows (the bilateral contact, a unilateral one in contact), else k_env (:func:`env_row`).

The laws:

* **Lock hold and release** (:func:`lock_demand`, :func:`add_locks`): the lock faults active
  at t become rows, in ascending joint order; a release drops its row and tests the redundant
  locks again; a lock whose row would make the KKT rows rank deficient (by ``rank_tol``,
  :func:`rank_ok`) adds no row and is logged as redundant. When a row is added the velocity
  is projected onto J v = 0 in the metric of M (:func:`project_velocity`, an inelastic impact).
* **Tensile release** (:func:`release_tensile`): at a plant step's start, a unilateral contact
  whose force is tensile separates, and a stop whose multiplier is tensile frees its joint.
* **Impacts and stops** (:func:`impact_candidates`, :func:`apply_impacts`): at a step's end, a
  unilateral surface in flight that penetrates while approaching and the joints reaching a
  stop while moving outwards impact, as one velocity jump over those rows and the held ones
  (:func:`ftpf.plant.contact.velocity_jump`, J v+ = -e J v- impacting, 0 held); a plastic
  impact's row becomes held; a stop the held rows already block is logged once. The compliant
  contact's touch-downs and separations are logged here too.

What happened is kept in the records (:class:`ContactState`, :class:`LockState`), which both
backends turn into the run's events and notes.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .._kernels.jit import kernel
from .._kernels.linalg import chol_solve_to, cholesky_to, dot, eigh_to
from .contact import MAX_EVENTS, ContactKind, restitution_at, velocity_jump
from .faults import FaultKind
from .integrators import baumgarte

__all__ = ["PlantData", "LockState", "ContactState", "StopState", "MAX_LOCK_EVENTS", "plant_data", "lock_state",
           "contact_state", "stop_state", "contact_event", "env_row", "joint_rows", "rank_ok", "minv_rows",
           "kkt_factor", "lock_demand", "add_locks", "project_velocity", "release_tensile", "impact_candidates",
           "apply_impacts"]

#: the most redundant-lock events a run logs for its message
MAX_LOCK_EVENTS = 64


class PlantData(NamedTuple):
    """Work arrays of a plant evaluation, allocated once per run: room for the environment's
    ``k_env`` rows and a row on every joint (m = k_env + n rows)."""

    L: np.ndarray         # (n, n) Cholesky factor of M
    MinvJ: np.ndarray     # (m, n) M^-1 J^T, by rows
    J: np.ndarray         # (m, n) the rows of J_Phi (the first k are the evaluation's)
    gamma: np.ndarray     # (m,) Jdot v + 2 alpha J v + beta^2 Phi
    A: np.ndarray         # (m, m) J M^-1 J^T
    LA: np.ndarray        # (m, m) its Cholesky factor
    V: np.ndarray         # (m, m) scratch of the rank test
    a: np.ndarray         # (m, m) scratch
    work: np.ndarray      # (m, m) scratch (row 0: an impact's gains)
    w: np.ndarray         # (m,) eigenvalues of J J^T
    lam: np.ndarray       # (m,) the multipliers (or an impact's impulses)
    rhs: np.ndarray       # (m,)
    tau: np.ndarray       # (n,)
    fault: np.ndarray     # (n,)
    want: np.ndarray      # (n,) int: joints a lock fault holds now
    hits: np.ndarray      # (n,) int: the joints an impact finds at their stops
    zero: np.ndarray      # (n,) stays 0


class LockState(NamedTuple):
    """The joint locks: a held lock is a constraint row after the environment's, in ascending
    joint order; a redundant one adds no row (the active rows already hold the joint) and is
    logged as an event for the run's notes."""

    held: np.ndarray         # (n,) int: 1 when the joint's lock is a row
    position: np.ndarray     # (n,) the held joint's q at its onset
    redundant: np.ndarray    # (n,) int: 1 when the joint's lock adds no row
    rows: np.ndarray         # (n,) int: the held joints, ascending (the first count[0])
    count: np.ndarray        # (2,) int: held locks, events logged
    event_joint: np.ndarray  # (E,) int: a redundant lock's joint
    event_t: np.ndarray      # (E,) s: and when it was found


class ContactState(NamedTuple):
    """The environment's contact (:mod:`ftpf.plant.contact`): in contact or not, the events
    (``ftpf.plant.contact.EVENT_KINDS`` indices) of the run's first E and their counts."""

    on: np.ndarray             # (1,) int: 1 in contact
    count: np.ndarray          # (4,) int: separations, impacts, events, stop impacts
    impulse: np.ndarray        # (1,) the surface's impacts' total impulse
    event_kind: np.ndarray     # (E,) int
    event_t: np.ndarray        # (E,) s
    event_impulse: np.ndarray  # (E,)
    event_joint: np.ndarray    # (E,) int: -1 for the surface


class StopState(NamedTuple):
    """The joint stops: each joint's limits (-inf / +inf: none), the side of the stop it rests
    on (0: none; those joints, ascending, are the rows after the locks), and whether a blocked
    stop was logged."""

    lower: np.ndarray          # (n,)
    upper: np.ndarray          # (n,)
    restitution: float
    side: np.ndarray           # (n,) int: +1 upper, -1 lower, 0 free
    rows: np.ndarray           # (n,) int: the joints on a stop, ascending (the first count[0])
    count: np.ndarray          # (1,) int
    blocked: np.ndarray        # (n,) int: 1 once a blocked stop of the joint is logged


def plant_data(n: int, k_env: int = 1) -> PlantData:
    m = n + k_env
    return PlantData(np.zeros((n, n)), np.zeros((m, n)), np.zeros((m, n)), np.zeros(m), np.zeros((m, m)),
                     np.zeros((m, m)), np.zeros((m, m)), np.zeros((m, m)), np.zeros((m, m)), np.zeros(m),
                     np.zeros(m), np.zeros(m), np.zeros(n), np.zeros(n), np.zeros(n, dtype=np.int64),
                     np.zeros(n, dtype=np.int64), np.zeros(n))


def lock_state(n: int) -> LockState:
    return LockState(np.zeros(n, dtype=np.int64), np.zeros(n), np.zeros(n, dtype=np.int64),
                     np.zeros(n, dtype=np.int64), np.zeros(2, dtype=np.int64),
                     np.zeros(MAX_LOCK_EVENTS, dtype=np.int64), np.zeros(MAX_LOCK_EVENTS))


def contact_state(on: bool, capacity: int = MAX_EVENTS) -> ContactState:
    """A contact in contact (``on``) or not, with room for ``capacity`` events."""
    return ContactState(np.full(1, int(on), dtype=np.int64), np.zeros(4, dtype=np.int64), np.zeros(1),
                        np.zeros(capacity, dtype=np.int64), np.zeros(capacity), np.zeros(capacity),
                        np.zeros(capacity, dtype=np.int64))


def stop_state(lower, upper, restitution: float) -> StopState:
    n = np.shape(lower)[0]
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
def env_row(law, contact, k_env):
    """r0, the first KKT row: 0 when the environment's rows are KKT rows (bilateral; unilateral
    in contact), else k_env."""
    if law.kind == ContactKind.BILATERAL or (law.kind == ContactKind.UNILATERAL and contact.on[0] == 1):
        return 0
    return k_env


@kernel(inline=True)
def joint_rows(q, v, idx_q, pd, locks, stops, k_env, alpha, beta):
    """The held locks' rows, then the stops', after the environment's k_env rows of pd.J, with
    their gamma (Jdot v = 0: J v = side v_j, Phi = side (q_j - q_held)); returns k, the rows in
    all. ``idx_q`` (n,) is each joint's index in q."""
    k = k_env + locks.count[0]
    for r in range(k_env, k):
        j = locks.rows[r - k_env]
        row = pd.J[r]
        row[:] = 0.0
        row[j] = 1.0
        pd.gamma[r] = baumgarte(0.0, v[j], q[idx_q[j]] - locks.position[j], alpha, beta)
    for s in range(stops.count[0]):
        j = stops.rows[s]
        side = float(stops.side[j])
        limit = stops.upper[j] if stops.side[j] > 0 else stops.lower[j]
        row = pd.J[k + s]
        row[:] = 0.0
        row[j] = side
        pd.gamma[k + s] = baumgarte(0.0, side * v[j], side * (q[idx_q[j]] - limit), alpha, beta)
    return k + stops.count[0]


@kernel(inline=True)
def rank_ok(pd, r0, k, rank_tol):
    """(pd.J's rows r0 .. k - 1 have full row rank: the smallest singular value at least
    ``rank_tol`` times max(1, the largest), that smallest value), from the eigenvalues of
    J J^T for several rows (no row: full rank)."""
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
def minv_rows(pd, r0, k):
    """M^-1 J^T of rows r0 .. k - 1 into pd.MinvJ, from the Cholesky factor pd.L of M."""
    for r in range(r0, k):
        chol_solve_to(pd.L, pd.J[r], pd.MinvJ[r])


@kernel(inline=True)
def kkt_factor(pd, r0, k):
    """J M^-1 J^T over rows r0 .. k - 1 into pd.A[:m, :m] and its Cholesky factor into pd.LA
    (pd.MinvJ's rows computed)."""
    m = k - r0
    A = pd.A[:m, :m]
    for r in range(m):
        for s in range(m):
            A[r, s] = dot(pd.J[r0 + r], pd.MinvJ[r0 + s])
    cholesky_to(A, pd.LA[:m, :m])


@kernel(inline=True)
def _jump(pd, r0, k, v):
    """:func:`ftpf.plant.contact.velocity_jump` over rows r0 .. k - 1, with pd.rhs[:m] (the
    caller's) and M^-1 J^T of the rows in pd.MinvJ; Lambda into pd.lam[:m]."""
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
def lock_demand(t, faults, locks, want):
    """The lock faults active at t into want (n,) int; returns whether the set of locks must
    change. A release is done here: the released rows go and the redundant locks are cleared,
    to be tested again by :func:`add_locks`."""
    want[:] = 0
    f = faults
    for s in range(f.kind.shape[0]):
        if f.kind[s] == FaultKind.LOCK and f.onset[s] <= t and t < f.end[s]:
            want[f.joint[s]] = 1
    same = True
    released = False
    for j in range(want.shape[0]):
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
    return True


@kernel(inline=True)
def add_locks(t, q, v, idx_q, pd, locks, stops, k_env, r0, rank_tol):
    """The wanted locks (pd.want, from :func:`lock_demand`) not held yet, in ascending joint
    order, each a row at its joint's position in q unless it would make the KKT rows rank
    deficient (then redundant: an event at t). pd.J's first k_env rows are the environment's
    at q (the caller's); returns whether a row was added (then :func:`project_velocity`)."""
    added = False
    for j in range(v.shape[0]):
        if pd.want[j] == 0 or locks.held[j] == 1 or locks.redundant[j] == 1:
            continue
        k = joint_rows(q, v, idx_q, pd, locks, stops, k_env, 0.0, 0.0)
        row = pd.J[k]
        row[:] = 0.0
        row[j] = 1.0
        ok, _ = rank_ok(pd, r0, k + 1, rank_tol)
        if ok:
            _insert_row(locks.rows, locks.count, j)
            locks.held[j] = 1
            locks.position[j] = q[idx_q[j]]
            added = True
        else:
            locks.redundant[j] = 1
            e = locks.count[1]
            if e < locks.event_joint.shape[0]:
                locks.event_joint[e], locks.event_t[e] = j, t
            locks.count[1] = e + 1
    return added


@kernel(inline=True)
def project_velocity(q, v, idx_q, pd, locks, stops, k_env, r0):
    """v <- v - M^-1 J^T (J M^-1 J^T)^-1 J v over the KKT rows (in place): the inelastic
    impact of a lock's onset. pd.J's first k_env rows are the environment's at q and pd.L the
    Cholesky factor of M(q) (the caller's)."""
    k = joint_rows(q, v, idx_q, pd, locks, stops, k_env, 0.0, 0.0)
    minv_rows(pd, r0, k)
    for r in range(k - r0):
        pd.rhs[r] = dot(pd.J[r0 + r], v)
    _jump(pd, r0, k, v)


@kernel
def release_tensile(f_env, lam_stops, t, law, contact, stops):
    """At the start of a plant step: a unilateral contact in contact whose force ``f_env``
    (f_c = -lambda) is tensile separates, and a stop whose multiplier (``lam_stops``, the
    stops' rows in order) is tensile (-lambda < 0) frees its joint; returns whether a row
    went (the caller's evaluation is then stale)."""
    released = False
    if law.kind == ContactKind.UNILATERAL and contact.on[0] == 1 and f_env < 0.0:
        contact.on[0] = 0
        contact_event(contact, 0, t, 0.0, -1)
        released = True
    m = 0
    for s in range(stops.count[0]):
        j = stops.rows[s]
        if -lam_stops[s] < 0.0:
            stops.side[j] = 0
            contact_event(contact, 4, t, 0.0, j)
            released = True
        else:
            stops.rows[m] = j
            m += 1
    stops.count[0] = m
    return released


@kernel(inline=True)
def impact_candidates(t, q, v, idx_q, pd, k, phi, Jv, law, contact, locks, stops):
    """At the end of a plant step, at the new state (q, v) whose k rows are in pd.J (the
    environment's Phi and J v: ``phi``, ``Jv``): the compliant contact's touch-down or
    separation (an event), whether the unilateral surface in flight impacts (Phi >= 0 while
    approaching, J v > 0), and the joints reaching a stop moving outwards, whose rows go to
    pd.J[k .. k + p - 1] (their joints to pd.hits). Returns (the surface impacts, p)."""
    if law.kind == ContactKind.COMPLIANT:
        touching = 1 if phi > 0.0 else 0
        if touching != contact.on[0]:
            contact.on[0] = touching
            contact_event(contact, 2 if touching == 1 else 0, t, 0.0, -1)
    env_hit = law.kind == ContactKind.UNILATERAL and contact.on[0] == 0 and phi >= 0.0 and Jv > 0.0
    p = 0
    for j in range(v.shape[0]):
        if stops.side[j] != 0 or locks.held[j] == 1:
            continue
        q_j = q[idx_q[j]]
        side = 1 if (q_j >= stops.upper[j] and v[j] > 0.0) else (-1 if (q_j <= stops.lower[j] and v[j] < 0.0) else 0)
        if side != 0:
            row = pd.J[k + p]
            row[:] = 0.0
            row[j] = float(side)
            pd.hits[p] = j
            p += 1
    return env_hit, p


@kernel(inline=True)
def apply_impacts(t, q, v, idx_q, pd, k, r0, env_hit, p, Jv, law, contact, locks, stops, rank_tol, phi_before,
                  q_before):
    """The impacts :func:`impact_candidates` found (``env_hit``, p stop rows after the k held
    ones), as one velocity jump of v in place over them and the held rows, pd.L the Cholesky
    factor of M at q (the caller's); a plastic impact's row becomes held; stops the held rows
    already block are logged once per joint and dropped. ``phi_before`` (the environment's Phi)
    and ``q_before`` are the step's start, for the restitution
    (:func:`ftpf.plant.contact.restitution_at`). Returns whether v or the rows changed."""
    r_start = 0 if (env_hit or r0 == 0) else r0
    if p > 0:
        ok, _ = rank_ok(pd, r_start, k + p, rank_tol)
        if not ok:  # the active rows already hold these joints: logged once per joint
            for r in range(p):
                j = pd.hits[r]
                if stops.blocked[j] == 0:
                    stops.blocked[j] = 1
                    contact_event(contact, 5, t, 0.0, j)
            p = 0
            if not env_hit:
                return False
    joints = pd.hits
    minv_rows(pd, r_start, k + p)
    e_env = restitution_at(law.restitution, Jv, phi_before) if env_hit else 0.0
    for r in range(r_start, k + p):
        gain = 1.0
        if r == 0 and env_hit:
            gain = 1.0 + e_env
        elif r >= k:
            j = joints[r - k]
            side = 1.0 if pd.J[r, j] > 0.0 else -1.0
            limit = stops.upper[j] if side > 0.0 else stops.lower[j]
            gain = 1.0 + restitution_at(stops.restitution, abs(v[j]), side * (q_before[idx_q[j]] - limit))
        pd.work[0, r - r_start] = gain
        pd.rhs[r - r_start] = gain * dot(pd.J[r], v)  # J v+ = -e J v- on the impacting rows, 0 held
    _jump(pd, r_start, k + p, v)
    if env_hit:
        contact_event(contact, 1, t, pd.lam[0], -1)
        if e_env == 0.0:
            contact.on[0] = 1
    for r in range(p):
        j = joints[r]
        contact_event(contact, 3, t, pd.lam[k + r - r_start], j)
        if pd.work[0, k + r - r_start] == 1.0:
            _insert_row(stops.rows, stops.count, j)
            stops.side[j] = 1 if pd.J[k + r, j] > 0.0 else -1
    return True
