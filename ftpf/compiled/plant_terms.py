"""The compiled plant: the constraint rows (the environment's, from the chain kernels of
:mod:`ftpf.model.chain`, then the held locks' and the stops'), the actuator faults and the
constrained forward dynamics (KKT + Baumgarte) of ``ftpf.plant.simulator``, checked against the
Python plant run for run by ``tests/compiled/test_compiled.py``.

The event laws (locks, tensile release, impacts and stops) and their records are
:mod:`ftpf.plant.events`' kernels, which the Python plant calls too; this module evaluates
what they need (M's factor, the environment's row) with the chain kernels and calls them. The
environment's equations are ``ftpf.plant.constraints``' kernels over its
:class:`~ftpf.plant.constraints.ConstraintModel`, the faults ``ftpf.plant.faults``'
:func:`~ftpf.plant.faults.fault_torque` over its :class:`~ftpf.plant.faults.FaultTable`.

The environment has one row here (k_env = 1), row 0 of :class:`~ftpf.plant.events.PlantData`'s
arrays, always computed (its Phi, J and M^-1 J^T serve the logs, the compliant force and
impacts); it is a KKT row (r0 = 0) for the bilateral contact and a unilateral one in contact.
"""

from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple

import numpy as np

from .._kernels.jit import kernel
from .._kernels.linalg import chol_solve_to, cholesky_to, dot
from ..model.chain import dynamics, forward_kinematics, tool_jacobian_dot, tool_point
from ..plant.constraints import ConstraintKind, joint_space_jdot_row, joint_space_row, surface_jdot_row, surface_row
from ..plant.contact import ContactKind, compliant_force, penetration
from ..plant.events import (
    add_locks,
    apply_impacts,
    env_row,
    impact_candidates,
    joint_rows,
    kkt_factor,
    lock_demand,
    minv_rows,
    project_velocity,
    rank_ok,
)
from ..plant.faults import fault_torque
from ..plant.friction import friction_torque
from ..plant.integrators import baumgarte

#: the environment's rows in the compiled plant
K_ENV = 1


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


@kernel
def constraint_jdot(env, q, v, model, cd, Jl_dot, Jd):
    """dJ/dt along v (n,) of the scalar environment ``env`` into Jd: ``ftpf.plant.constraints``'
    kernels (:func:`~ftpf.plant.constraints.joint_space_jdot_row`,
    :func:`~ftpf.plant.constraints.surface_jdot_row`), for a surface with the tool point's
    Jacobian derivative from the chain (:func:`~ftpf.model.chain.tool_jacobian_dot`; the
    tool point at (q, v) must be in ``cd``: call :func:`constraint` first). Jl_dot (3, n) is
    scratch."""
    if env.kind <= ConstraintKind.PAPER_B_LITERAL:
        joint_space_jdot_row(env, q, v, Jd)
        return
    tool_jacobian_dot(v, model, cd, Jl_dot)
    surface_jdot_row(env, cd.pt[0], cd.pt[1], cd.Jt, Jl_dot, Jd, cd.s3)


@kernel(inline=True)
def plant_terms(q, v, t, model, cd, pd, env, locks, stops, alpha, beta, rank_tol, friction, law, contact):
    """L, h, the active rows J, M^-1 J^T and gamma at (q, v) into ``cd`` (the chain data) and
    ``pd``; returns the :class:`PlantTerms`. h holds the joints' friction tau_f(v) too
    (``friction``: the table of :func:`ftpf.plant.friction.friction_table`, (0, n) for none), so
    that the solve subtracts it with C v + G; ``law`` and ``contact`` are the contact model and
    its state (the compliant force is computed here, from Phi and J v; for a compliant
    surface the terms' phi and Jv are its penetration and rate at time t, retracting or not)."""
    L, MinvJ, J = pd.L, pd.MinvJ, pd.J
    dynamics(q, v, pd.zero, model, cd, True, False)
    if friction.shape[0] > 0:
        friction_torque(v, friction, pd.tau)  # pd.tau is scratch until plant_solve
        for c in range(v.shape[0]):
            cd.h[c] += pd.tau[c]
    phi, jdv = constraint(env, q, v, model, cd, J[0], False)
    k = joint_rows(q, v, model.idx_q, pd, locks, stops, K_ENV, alpha, beta)
    n = v.shape[0]
    Jv = 0.0
    for c in range(n):
        Jv += J[0, c] * v[c]
    pd.gamma[0] = baumgarte(jdv, Jv, phi, alpha, beta)
    r0 = env_row(law, contact, K_ENV)
    ok, smin = rank_ok(pd, r0, k, rank_tol)
    cholesky_to(cd.M, L)
    minv_rows(pd, 0, k)
    if k - r0 > 1:
        kkt_factor(pd, r0, k)
    JMJ = 0.0
    if r0 < k:
        for c in range(n):
            JMJ += J[r0, c] * MinvJ[r0, c]
    f_env = 0.0
    if law.kind == ContactKind.COMPLIANT:  # the penetration of the (retracting) surface
        phi, Jv = penetration(law, t, phi, Jv)
        f_env = compliant_force(law, phi, Jv)
    status = Status.OK if ok else Status.RANK_LOSS
    return PlantTerms(JMJ, pd.gamma[r0] if r0 < k else 0.0, phi, status, smin, k, r0, Jv, f_env)


@kernel(inline=True)
def plant_solve(cd, pd, terms, t, u, faults, a):
    """Constrained forward dynamics under the commanded torque u at time t (faults applied),
    from :func:`plant_terms`: the acceleration into a; returns (the environment's multiplier,
    status)."""
    n = a.shape[0]
    if terms.status != Status.OK:
        a[:] = 0.0
        return 0.0, terms.status
    h, tau, Fa, L, J, MinvJ = cd.h, pd.tau, pd.fault, pd.L, pd.J, pd.MinvJ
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




@kernel
def update_locks(t, q, v, model, cd, pd, env, faults, locks, stops, rank_tol, law, contact):
    """The locks' laws (:func:`ftpf.plant.events.lock_demand`, :func:`~ftpf.plant.events.add_locks`,
    :func:`~ftpf.plant.events.project_velocity`) at the start of a plant step, on the chain's
    environment row and M. Returns whether the set of locks changed (the caller's terms at
    (q, v) are then stale)."""
    if not lock_demand(t, faults, locks, pd.want):
        return False
    r0 = env_row(law, contact, K_ENV)
    constraint(env, q, v, model, cd, pd.J[0], True)
    if add_locks(t, q, v, model.idx_q, pd, locks, stops, K_ENV, r0, rank_tol):
        dynamics(q, v, pd.zero, model, cd, False, False)
        cholesky_to(cd.M, pd.L)
        project_velocity(q, v, model.idx_q, pd, locks, stops, K_ENV, r0)
    return True


@kernel
def contact_after_step(t, q, v, model, pd, terms, law, contact, locks, stops, rank_tol, phi_before, q_before):
    """The impacts' laws (:func:`ftpf.plant.events.impact_candidates`,
    :func:`~ftpf.plant.events.apply_impacts`) at the end of a plant step, from the terms at the
    new state (q, v) (its rows and M's factor in ``pd``). Returns whether v or the set of rows
    changed (the terms are then stale)."""
    env_hit, p = impact_candidates(t, q, v, model.idx_q, pd, terms.k, terms.phi, terms.Jv, law, contact, locks,
                                   stops)
    if not env_hit and p == 0:
        return False
    return apply_impacts(t, q, v, model.idx_q, pd, terms.k, terms.r0, env_hit, p, terms.Jv, law, contact, locks,
                         stops, rank_tol, phi_before, q_before)
