"""The compiled plant: the constraint stack (the environment's row and the held locks), the
actuator faults and the constrained forward dynamics (KKT + Baumgarte) of ``ftpf.simulator``,
on the chain kernels of :mod:`ftpf.compiled.chain` (checked against the Python plant run for
run by ``tests/test_compiled.py``).

Records: :class:`LockState` (the joint locks) and :class:`PlantData` (work arrays, allocated
once per run). The environment's equations are ``ftpf.constraints``' kernels over its
:class:`~ftpf.constraints.ConstraintModel`, the faults ``ftpf.faults``'
:func:`~ftpf.faults.fault_torque` over its :class:`~ftpf.faults.FaultTable`: the same kernels
the Python plant calls.
"""

from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple

import numpy as np
from numba import njit

from ..constraints import ConstraintKind, joint_space_row, surface_row
from ..faults import FaultKind, fault_torque
from ..friction import friction_torque
from .chain import chain_data, dynamics, forward_kinematics, tool_point
from .jit import inline_kernel, kernel
from .linalg import chol_solve_to, cholesky_to, dot, eigh_to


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
    """The joint locks of the plant (``ftpf.simulator``'s lock rows), kept across the loop's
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


class PlantData(NamedTuple):
    """Work arrays of the plant; the constraint arrays have room for the environment's row and
    a lock on every joint (the first k rows are the active ones)."""

    chain: tuple          # the chain data (ftpf.compiled.chain.chain_data)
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

    JMJ: float            # J M^-1 J^T when k = 1
    gamma: float          # gamma when k = 1
    phi: float
    status: int
    smin: float
    k: int


#: the most redundant-lock events a run logs for its message
MAX_LOCK_EVENTS = 64


@njit(cache=True)
def plant_data(n):
    m = n + 1
    return PlantData(chain_data(n), np.zeros((n, n)), np.zeros((m, n)), np.zeros((m, n)), np.zeros(m),
                     np.zeros((m, m)), np.zeros((m, m)), np.zeros((m, m)), np.zeros((m, m)), np.zeros((m, m)),
                     np.zeros(m), np.zeros(m), np.zeros(m), np.zeros(n), np.zeros(n), np.zeros(n, dtype=np.int64),
                     np.zeros(n))


@njit(cache=True)
def lock_state(n):
    return LockState(np.zeros(n, dtype=np.int64), np.zeros(n), np.zeros(n, dtype=np.int64),
                     np.zeros(n, dtype=np.int64), np.zeros(2, dtype=np.int64),
                     np.zeros(MAX_LOCK_EVENTS, dtype=np.int64), np.zeros(MAX_LOCK_EVENTS))


@inline_kernel
def constraint(env, q, v, model, cd, J, need_fk):
    """(phi, Jdot v) of the scalar environment ``env`` at (q, v), its Jacobian row into J (n,):
    ``ftpf.constraints``' kernels, on the tool point of ``model`` from the chain data ``cd``
    for a surface (its kinematics must be at q unless ``need_fk``: then they are computed
    here)."""
    if env.kind <= ConstraintKind.PAPER_B_LITERAL:
        return joint_space_row(env, q, v, J)
    if need_fk:
        forward_kinematics(q, model, cd)
    tool_point(v, model, cd)
    return surface_row(env, cd.pt[0], cd.pt[1], cd.pt[2], cd.Jt, J, cd.s3)


@inline_kernel
def _rows(q, v, model, pd, env, locks, need_fk):
    """The active constraint rows at (q, v) into pd.J and pd.gamma's Jdot v part (the
    environment's row first, then the held locks, Phi = q_j - q_lock); returns (k, the
    environment's Phi, its Jdot v)."""
    phi, jdv = constraint(env, q, v, model, pd.chain, pd.J[0], need_fk)
    k = 1 + locks.count[0]
    for r in range(1, k):
        j = locks.rows[r - 1]
        row = pd.J[r]
        row[:] = 0.0
        row[j] = 1.0
    return k, phi, jdv


@inline_kernel
def _rank_ok(pd, k, rank_tol):
    """(J's first k rows have full row rank by ``rank_tol``, the smallest singular value): as
    ``Simulator._full_rank``, from the eigenvalues of J J^T when k > 1."""
    J = pd.J
    if k == 1:
        JJ = 0.0
        for c in range(J.shape[1]):
            JJ += J[0, c] * J[0, c]
        smin = smax = np.sqrt(JJ)
    else:
        G, V = pd.A[:k, :k], pd.V[:k, :k]
        for r in range(k):
            for s in range(k):
                G[r, s] = dot(J[r], J[s])
                V[r, s] = 1.0 if r == s else 0.0
        eigh_to(G, V, pd.w[:k], pd.a[:k, :k], pd.work[:k, :k])
        smin, smax = np.sqrt(max(pd.w[0], 0.0)), np.sqrt(max(pd.w[k - 1], 0.0))
    return np.isfinite(smin) and smin >= rank_tol * max(1.0, smax), smin


@inline_kernel
def _factor(pd, k):
    """M^-1 J^T (rows) from pd.L, and J M^-1 J^T with its Cholesky factor when k > 1."""
    for r in range(k):
        chol_solve_to(pd.L, pd.J[r], pd.MinvJ[r])
    if k > 1:
        A = pd.A[:k, :k]
        for r in range(k):
            for s in range(k):
                A[r, s] = dot(pd.J[r], pd.MinvJ[s])
        cholesky_to(A, pd.LA[:k, :k])


@inline_kernel
def plant_terms(q, v, model, pd, env, locks, alpha, beta, rank_tol, friction):
    """L, h, the active rows J, M^-1 J^T and gamma at (q, v) into ``pd``; returns the
    :class:`PlantTerms`. h holds the joints' friction tau_f(v) too (``friction``: the table of
    :func:`ftpf.friction.friction_table`, (0, n) for none), so that the solve subtracts it with
    C v + G."""
    cd, L, MinvJ, J = pd.chain, pd.L, pd.MinvJ, pd.J
    dynamics(q, v, pd.zero, model, cd, True)
    if friction.shape[0] > 0:
        friction_torque(v, friction, pd.tau)  # pd.tau is scratch until plant_solve
        for c in range(v.shape[0]):
            cd.h[c] += pd.tau[c]
    k, phi, jdv = _rows(q, v, model, pd, env, locks, False)
    n = v.shape[0]
    Jv = 0.0
    for c in range(n):
        Jv += J[0, c] * v[c]
    pd.gamma[0] = jdv + 2.0 * alpha * Jv + beta * beta * phi
    for r in range(1, k):
        j = locks.rows[r - 1]
        pd.gamma[r] = 2.0 * alpha * v[j] + beta * beta * (q[model.idx_q[j]] - locks.position[j])
    ok, smin = _rank_ok(pd, k, rank_tol)
    cholesky_to(cd.M, L)
    _factor(pd, k)
    JMJ = 0.0
    for c in range(n):
        JMJ += J[0, c] * MinvJ[0, c]
    status = Status.OK if ok else Status.RANK_LOSS
    return PlantTerms(JMJ, pd.gamma[0], phi, status, smin, k)


@inline_kernel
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
    k = terms.k
    if k == 1:
        Ja0 = 0.0
        for c in range(n):
            Ja0 += J[0, c] * a[c]
        lam = (-terms.gamma - Ja0) / terms.JMJ
        total = lam
        for c in range(n):
            a[c] += lam * MinvJ[0, c]
            total += a[c]
    else:
        for r in range(k):
            pd.rhs[r] = -pd.gamma[r] - dot(J[r], a)
        chol_solve_to(pd.LA[:k, :k], pd.rhs[:k], pd.lam[:k])
        lam = pd.lam[0]
        total = 0.0
        for r in range(k):
            total += pd.lam[r]
            for c in range(n):
                a[c] += pd.lam[r] * MinvJ[r, c]
        for c in range(n):
            total += a[c]
    if not np.isfinite(total):
        return lam, Status.NONFINITE_ACCEL
    return lam, Status.OK


@inline_kernel
def _hold(locks, j, q, model):
    """Joint j's lock becomes a row, at its position in q (rows kept ascending)."""
    m = locks.count[0]
    r = m
    while r > 0 and locks.rows[r - 1] > j:
        locks.rows[r] = locks.rows[r - 1]
        r -= 1
    locks.rows[r] = j
    locks.count[0] = m + 1
    locks.held[j] = 1
    locks.position[j] = q[model.idx_q[j]]


@kernel
def update_locks(t, q, v, model, pd, env, faults, locks, rank_tol):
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
    for j in range(n):
        if want[j] == 0 or locks.held[j] == 1 or locks.redundant[j] == 1:
            continue
        k, _, _ = _rows(q, v, model, pd, env, locks, True)
        row = pd.J[k]
        row[:] = 0.0
        row[j] = 1.0
        ok, _ = _rank_ok(pd, k + 1, rank_tol)
        if ok:
            _hold(locks, j, q, model)
            added = True
        else:
            locks.redundant[j] = 1
            e = locks.count[1]
            if e < locks.event_joint.shape[0]:
                locks.event_joint[e], locks.event_t[e] = j, t
            locks.count[1] = e + 1
    if added:  # v <- v - M^-1 J^T (J M^-1 J^T)^-1 J v
        dynamics(q, v, pd.zero, model, pd.chain, False)
        k, _, _ = _rows(q, v, model, pd, env, locks, False)
        cholesky_to(pd.chain.M, pd.L)
        _factor(pd, k)
        for r in range(k):
            pd.rhs[r] = dot(pd.J[r], v)
        chol_solve_to(pd.LA[:k, :k], pd.rhs[:k], pd.lam[:k])  # k >= 2: the environment and a lock
        for r in range(k):
            for c in range(n):
                v[c] -= pd.MinvJ[r, c] * pd.lam[r]
    return True
