"""The compiled plant: the scalar constraint environments, the actuator faults and the
constrained forward dynamics (KKT + Baumgarte), the kernels of ``ftpf.simulator`` on the chain
kernels of :mod:`ftpf.compiled.chain` (checked against the Python plant run for run by
``tests/test_compiled.py``).

Records: :class:`ConstraintModel` (the environment, by kind), :class:`FaultTable` (one row per
fault, named columns) and :class:`PlantData` (work arrays, allocated once per run).
"""

from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple

import numpy as np
from numba import njit

from .chain import chain_data, dynamics, forward_kinematics, tool_point
from .jit import kernel
from .linalg import chol_solve_to, cholesky_to, dot, mtv_to


class ConstraintKind(IntEnum):
    """The scalar environments the kernel knows (``ftpf.constraints``)."""

    PAPER_A = 0            # Phi_A = l1 + l2 cos q_j - offset
    PAPER_B = 1            # Phi_B = l1 cos q_i + l2 cos(q_i + q_j) - wall
    PAPER_B_LITERAL = 2    # Phi_B with absolute angles: l1 cos q_i + l2 cos q_j - wall
    PLANE = 3              # n . p - offset
    RADIAL_DISTANCE = 4    # |P (p - c)| - r
    RADIAL_SQUARED = 5     # (|P (p - c)|^2 - r^2) / 2


class FaultKind(IntEnum):
    """The fault profiles of ``ftpf.faults`` the kernel knows (a lock changes the constraints)."""

    CONSTANT = 0           # bias, step
    RAMP = 1
    SINUSOID = 2
    INTERMITTENT = 3
    LOSS_OF_EFFECTIVENESS = 4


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


class ConstraintModel(NamedTuple):
    """A scalar environment; the fields its kind does not use are zeros."""

    kind: int            # a ConstraintKind
    i: int               # paper's constraints: the joints they read
    j: int
    l1: float            # m
    l2: float            # m
    offset: float        # m: Phi_A's offset, the plane's offset, Phi_B's wall
    normal: np.ndarray   # (3,) the plane's unit normal
    center: np.ndarray   # (3,) m: sphere centre, a point on the cylinder axis
    radius: float        # m
    P: np.ndarray        # (3, 3): I (sphere) or I - a a^T (cylinder)


class FaultTable(NamedTuple):
    """One row per fault; a column a kind does not use is 0. ``end`` = inf never clears."""

    kind: np.ndarray      # (F,) int: a FaultKind
    joint: np.ndarray     # (F,) int
    onset: np.ndarray     # s
    end: np.ndarray       # s
    value: np.ndarray     # N·m: bias, step, intermittent
    rate: np.ndarray      # N·m/s: ramp
    limit: np.ndarray     # N·m: ramp's saturation (< 0: none)
    amplitude: np.ndarray
    omega: np.ndarray     # rad/s
    phase: np.ndarray     # rad
    bias: np.ndarray      # N·m: the sinusoid's offset
    on_time: np.ndarray   # s
    off_time: np.ndarray  # s
    kappa: np.ndarray     # loss of effectiveness, 1


class PlantData(NamedTuple):
    """Work arrays of the plant."""

    chain: tuple          # the chain data (ftpf.compiled.chain.chain_data)
    L: np.ndarray         # (n, n) Cholesky factor of M
    MinvJ: np.ndarray     # (n,) M^-1 J^T
    J: np.ndarray         # (n,)
    tau: np.ndarray       # (n,)
    fault: np.ndarray     # (n,)
    zero: np.ndarray      # (n,) stays 0


class PlantTerms(NamedTuple):
    """What the constrained dynamics at (q, v) needs whatever the torque (with
    :class:`PlantData`'s L, MinvJ and J)."""

    JMJ: float
    gamma: float
    phi: float
    status: int
    smin: float


@njit(cache=True)
def plant_data(n):
    return PlantData(chain_data(n), np.zeros((n, n)), np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n),
                     np.zeros(n))


@kernel
def constraint(env, q, v, model, cd, J, need_fk):
    """(phi, Jdot v) of the scalar environment ``env`` at (q, v), its Jacobian row into J (n,).
    The point kinds read the tool point of ``model`` from the chain data ``cd``, whose
    kinematics must be at q unless ``need_fk`` (then they are computed here)."""
    n = v.shape[0]
    kind = env.kind
    if kind == ConstraintKind.PAPER_A:
        J[:] = 0.0
        j, l2 = env.j, env.l2
        J[j] = -l2 * np.sin(q[j])
        return env.l1 + l2 * np.cos(q[j]) - env.offset, -l2 * np.cos(q[j]) * v[j] ** 2
    if kind == ConstraintKind.PAPER_B or kind == ConstraintKind.PAPER_B_LITERAL:
        J[:] = 0.0
        i, j, l1, l2 = env.i, env.j, env.l1, env.l2
        rel = kind == ConstraintKind.PAPER_B
        a = q[i]
        b = q[i] + q[j] if rel else q[j]
        J[i] = -l1 * np.sin(a) - (l2 * np.sin(b) if rel else 0.0)
        J[j] = -l2 * np.sin(b)
        da = v[i]
        db = v[i] + v[j] if rel else v[j]
        return l1 * np.cos(a) + l2 * np.cos(b) - env.offset, -l1 * np.cos(a) * da ** 2 - l2 * np.cos(b) * db ** 2
    if need_fk:
        forward_kinematics(q, model, cd)
    tool_point(v, model, cd)
    Jl, pos, vel, acc = cd.Jt, cd.pt[0], cd.pt[1], cd.pt[2]
    if kind == ConstraintKind.PLANE:
        nrm = env.normal
        for c in range(n):
            J[c] = nrm[0] * Jl[0, c] + nrm[1] * Jl[1, c] + nrm[2] * Jl[2, c]
        return (nrm[0] * pos[0] + nrm[1] * pos[1] + nrm[2] * pos[2]) - env.offset, \
            nrm[0] * acc[0] + nrm[1] * acc[1] + nrm[2] * acc[2]
    # radial: d = P (p - c), sphere (P = I) or cylinder (P = I - a a^T)
    s3 = cd.s3
    d, dd, Pa, un, uP = s3[0], s3[1], s3[2], s3[3], s3[4]
    cP, ctr, r = env.P, env.center, env.radius
    for k in range(3):
        sd = sv = sa = 0.0
        for m in range(3):
            sd += cP[k, m] * (pos[m] - ctr[m])
            sv += cP[k, m] * vel[m]
            sa += cP[k, m] * acc[m]
        d[k], dd[k], Pa[k] = sd, sv, sa
    if kind == ConstraintKind.RADIAL_SQUARED:
        mtv_to(cP, d, uP)
        for c in range(n):
            J[c] = uP[0] * Jl[0, c] + uP[1] * Jl[1, c] + uP[2] * Jl[2, c]
        return 0.5 * (dot(d, d) - r * r), dot(d, Pa) + dot(dd, dd)
    dist = np.sqrt(dot(d, d))
    for k in range(3):
        un[k] = d[k] / dist
    mtv_to(cP, un, uP)
    for c in range(n):
        J[c] = uP[0] * Jl[0, c] + uP[1] * Jl[1, c] + uP[2] * Jl[2, c]
    return dist - r, dot(un, Pa) + (dot(dd, dd) - dot(un, dd) ** 2) / dist


@kernel
def fault_torque(t, u, faults, out):
    """F_a(t, u) into out (n,)."""
    out[:] = 0.0
    f = faults
    for s in range(f.kind.shape[0]):
        onset = f.onset[s]
        if not (onset <= t and t < f.end[s]):
            continue
        kind = f.kind[s]
        if kind == FaultKind.CONSTANT:
            val = f.value[s]
        elif kind == FaultKind.RAMP:
            val = f.rate[s] * (t - onset)
            if f.limit[s] >= 0.0:
                val = min(max(val, -f.limit[s]), f.limit[s])
        elif kind == FaultKind.SINUSOID:
            val = f.amplitude[s] * np.sin(f.omega[s] * t + f.phase[s]) + f.bias[s]
        elif kind == FaultKind.INTERMITTENT:
            phase = np.mod(t - onset, f.on_time[s] + f.off_time[s])
            val = f.value[s] if phase < f.on_time[s] else 0.0
        else:
            val = f.kappa[s] * u[f.joint[s]]
        out[f.joint[s]] += val


@kernel
def plant_terms(q, v, model, pd, env, alpha, beta, rank_tol):
    """L, h, M^-1 J^T and J at (q, v) into ``pd``; returns the :class:`PlantTerms`."""
    cd, L, MinvJ, J = pd.chain, pd.L, pd.MinvJ, pd.J
    dynamics(q, v, pd.zero, model, cd, True)
    phi, jdv = constraint(env, q, v, model, cd, J, False)
    n = v.shape[0]
    JJ = Jv = 0.0
    for c in range(n):
        JJ += J[c] * J[c]
        Jv += J[c] * v[c]
    smin = np.sqrt(JJ)
    cholesky_to(cd.M, L)
    chol_solve_to(L, J, MinvJ)
    JMJ = 0.0
    for c in range(n):
        JMJ += J[c] * MinvJ[c]
    status = Status.OK
    if not np.isfinite(smin) or smin < rank_tol * max(1.0, smin):
        status = Status.RANK_LOSS
    return PlantTerms(JMJ, jdv + 2.0 * alpha * Jv + beta * beta * phi, phi, status, smin)


@kernel
def plant_solve(pd, terms, t, u, faults, a):
    """Constrained forward dynamics under the commanded torque u at time t (faults applied),
    from :func:`plant_terms`: the acceleration into a; returns (lam, status)."""
    n = a.shape[0]
    if terms.status != Status.OK:
        a[:] = 0.0
        return 0.0, terms.status
    h, tau, Fa, L, J, MinvJ = pd.chain.h, pd.tau, pd.fault, pd.L, pd.J, pd.MinvJ
    fault_torque(t, u, faults, Fa)
    for c in range(n):
        tau[c] = (u[c] - Fa[c]) - h[c]
    chol_solve_to(L, tau, a)
    Ja0 = 0.0
    for c in range(n):
        Ja0 += J[c] * a[c]
    lam = (-terms.gamma - Ja0) / terms.JMJ
    total = lam
    for c in range(n):
        a[c] += lam * MinvJ[c]
        total += a[c]
    if not np.isfinite(total):
        return lam, Status.NONFINITE_ACCEL
    return lam, Status.OK
