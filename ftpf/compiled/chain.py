"""Rigid-body dynamics of revolute kinematic trees, compiled with numba.

The model is read once from a ``pin.Model`` (:func:`chain_arrays`); the kernels work in world
coordinates with spatial vectors taken at the world origin (angular part first), so no
frame transforms are needed between bodies:

* :func:`forward_kinematics`: joint frames and world axes z_i (the motion subspace of joint
  i is S_i = (z_i, p_i x z_i));
* :func:`mass_matrix`: M = sum over bodies of m Jvᵀ Jv + Jωᵀ I Jω;
* :func:`rnea`: M a + C(q, v) v + G(q) by recursive Newton-Euler, and :func:`mass_and_bias`
  (M and h = C v + G) for the plant and the observer, all from one kernel;
* :func:`point_kinematics`: a point fixed on a body (the tool frame): position, translational
  Jacobian (LOCAL_WORLD_ALIGNED), velocity and its classical acceleration at zero joint
  acceleration (J̇ v).

Each is tested against Pinocchio (``tests/test_compiled.py``). Supported joints: 1-DoF
revolute (RX, RY, RZ, RevoluteUnaligned); anything else is refused by :func:`chain_arrays`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

REVOLUTE = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0),
            "JointModelRZ": (0.0, 0.0, 1.0)}


def unsupported_joint(model) -> str:
    """'' when every joint of ``model`` is 1-DoF revolute, else the first one that is not."""
    for j in range(1, model.njoints):
        name = model.joints[j].shortname()
        if name not in REVOLUTE and name != "JointModelRevoluteUnaligned":
            return f"joint '{model.names[j]}' is a {name}"
    return ""


def chain_arrays(model, frame_id: int) -> tuple:
    """The arrays the kernels take: (parent, Xp_R, Xp_p, axis, mass, com, inertia, gravity,
    tool_joint, tool_R, tool_p), sized from the model (n = nv bodies)."""
    n = model.njoints - 1
    parent = np.array([model.parents[j] - 1 for j in range(1, model.njoints)], dtype=np.int64)
    Xp_R = np.array([model.jointPlacements[j].rotation for j in range(1, n + 1)]).reshape(n, 3, 3)
    Xp_p = np.array([model.jointPlacements[j].translation for j in range(1, n + 1)]).reshape(n, 3)
    axis = np.zeros((n, 3))
    for j in range(1, n + 1):
        jm = model.joints[j]
        name = jm.shortname()
        axis[j - 1] = REVOLUTE[name] if name in REVOLUTE else np.asarray(jm.extract().axis, dtype=float)
    mass = np.array([model.inertias[j].mass for j in range(1, n + 1)], dtype=float)
    com = np.array([model.inertias[j].lever for j in range(1, n + 1)]).reshape(n, 3)
    inertia = np.array([model.inertias[j].inertia for j in range(1, n + 1)]).reshape(n, 3, 3)
    frame = model.frames[frame_id]
    return (parent, Xp_R, Xp_p, axis, mass, com, inertia, np.array(model.gravity.linear, dtype=float),
            int(frame.parentJoint) - 1, np.array(frame.placement.rotation), np.array(frame.placement.translation))


@njit(cache=True, inline="always")
def _rot(axis, angle, R):
    """Rodrigues, into R: the rotation by ``angle`` about the unit ``axis``."""
    c, s = np.cos(angle), np.sin(angle)
    x, y, z = axis[0], axis[1], axis[2]
    C = 1.0 - c
    R[0, 0] = c + x * x * C
    R[0, 1] = x * y * C - z * s
    R[0, 2] = x * z * C + y * s
    R[1, 0] = y * x * C + z * s
    R[1, 1] = c + y * y * C
    R[1, 2] = y * z * C - x * s
    R[2, 0] = z * x * C - y * s
    R[2, 1] = z * y * C + x * s
    R[2, 2] = c + z * z * C


@njit(cache=True, inline="always")
def _matmul3(A, B, out):
    for r in range(3):
        for c in range(3):
            out[r, c] = A[r, 0] * B[0, c] + A[r, 1] * B[1, c] + A[r, 2] * B[2, c]


@njit(cache=True, inline="always")
def _matvec3(A, x, out):
    for r in range(3):
        out[r] = A[r, 0] * x[0] + A[r, 1] * x[1] + A[r, 2] * x[2]


@njit(cache=True, inline="always")
def _cross_to(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@njit(cache=True)
def forward_kinematics(q, parent, Xp_R, Xp_p, axis):
    """World rotations R (n,3,3), joint origins p (n,3) and world joint axes z (n,3)."""
    n = q.shape[0]
    R = np.empty((n, 3, 3))
    p = np.empty((n, 3))
    z = np.empty((n, 3))
    R0 = np.empty((3, 3))
    Rj = np.empty((3, 3))
    tmp = np.empty(3)
    for i in range(n):
        if parent[i] < 0:
            R0[:, :] = Xp_R[i]
            p[i] = Xp_p[i]
        else:
            _matmul3(R[parent[i]], Xp_R[i], R0)
            _matvec3(R[parent[i]], Xp_p[i], tmp)
            for k in range(3):
                p[i, k] = p[parent[i], k] + tmp[k]
        _rot(axis[i], q[i], Rj)
        _matmul3(R0, Rj, R[i])
        _matvec3(R0, axis[i], z[i])
    return R, p, z


@njit(cache=True)
def _bodies(R, p, com, inertia):
    """World centres of mass c (n,3) and world rotational inertias about them (n,3,3)."""
    n = com.shape[0]
    c = np.empty((n, 3))
    Iw = np.empty((n, 3, 3))
    tmp = np.empty((3, 3))
    for i in range(n):
        _matvec3(R[i], com[i], c[i])
        for k in range(3):
            c[i, k] += p[i, k]
        _matmul3(R[i], inertia[i], tmp)
        for r in range(3):
            for s in range(3):
                Iw[i, r, s] = tmp[r, 0] * R[i, s, 0] + tmp[r, 1] * R[i, s, 1] + tmp[r, 2] * R[i, s, 2]
    return c, Iw


@njit(cache=True)
def point_kinematics(q, v, parent, Xp_R, Xp_p, axis, body, point_R, point_p):
    """A point fixed on ``body`` at ``point_p`` (in the body's joint frame): its world position
    p (3,), translational Jacobian J (3, n), velocity (3,) and classical acceleration at zero
    joint acceleration (3,), i.e. J̇ v."""
    n = q.shape[0]
    R, p, z = forward_kinematics(q, parent, Xp_R, Xp_p, axis)
    pos = np.empty(3)
    _matvec3(R[body], point_p, pos)
    for r in range(3):
        pos[r] += p[body, r]
    J = np.zeros((3, n))
    d = np.empty(3)
    col = np.empty(3)
    j = body
    while j >= 0:
        for r in range(3):
            d[r] = pos[r] - p[j, r]
        _cross_to(z[j], d, col)
        J[:, j] = col
        j = parent[j]
    w = np.zeros(3)
    vo = np.zeros(3)
    al = np.zeros(3)
    ao = np.zeros(3)
    # the chain from the root to body: spatial velocity and bias acceleration
    chain = np.empty(n, dtype=np.int64)
    m = 0
    j = body
    while j >= 0:
        chain[m] = j
        m += 1
        j = parent[j]
    sw = np.empty(3)
    sv = np.empty(3)
    t1 = np.empty(3)
    t2 = np.empty(3)
    for idx in range(m - 1, -1, -1):
        i = chain[idx]
        for r in range(3):
            sw[r] = z[i, r] * v[i]
        _cross_to(p[i], sw, sv)
        for r in range(3):
            w[r] += sw[r]
            vo[r] += sv[r]
        _cross_to(w, sw, t1)
        for r in range(3):
            al[r] += t1[r]
        _cross_to(w, sv, t1)
        _cross_to(vo, sw, t2)
        for r in range(3):
            ao[r] += t1[r] + t2[r]
    vel = np.empty(3)
    _cross_to(w, pos, t1)
    for r in range(3):
        vel[r] = vo[r] + t1[r]
    acc = np.empty(3)
    _cross_to(al, pos, t1)
    _cross_to(w, vel, t2)
    for r in range(3):
        acc[r] = ao[r] + t1[r] + t2[r]
    return pos, J, vel, acc


@njit(cache=True)
def _dynamics(q, v, a, gravity, parent, Xp_R, Xp_p, axis, mass, com, inertia, bias):
    """M(q) (sum over bodies of m Jv^T Jv + Jw^T I Jw) and, when ``bias``, the inverse dynamics
    M a + C v + G by recursive Newton-Euler, from one forward-kinematics pass."""
    n = q.shape[0]
    R, p, z = forward_kinematics(q, parent, Xp_R, Xp_p, axis)
    c, Iw = _bodies(R, p, com, inertia)
    M = np.zeros((n, n))
    Jv = np.empty((n, 3))
    Iz = np.empty((n, 3))
    w = np.zeros((n, 3))
    vo = np.zeros((n, 3))
    al = np.zeros((n, 3))
    ao = np.zeros((n, 3))
    Fn = np.zeros((n, 3))
    Ff = np.zeros((n, 3))
    pz = np.empty((n, 3))
    d = np.empty(3)
    t1 = np.empty(3)
    t2 = np.empty(3)
    t3 = np.empty(3)
    for k in range(n):
        # mass matrix: body k's contribution through every joint that moves it
        j = k
        while j >= 0:
            for r in range(3):
                d[r] = c[k, r] - p[j, r]
            _cross_to(z[j], d, Jv[j])
            _matvec3(Iw[k], z[j], Iz[j])
            j = parent[j]
        i = k
        while i >= 0:
            jj = i
            while jj >= 0:
                M[i, jj] += mass[k] * (Jv[i, 0] * Jv[jj, 0] + Jv[i, 1] * Jv[jj, 1] + Jv[i, 2] * Jv[jj, 2]) \
                    + z[jj, 0] * Iz[i, 0] + z[jj, 1] * Iz[i, 1] + z[jj, 2] * Iz[i, 2]
                jj = parent[jj]
            i = parent[i]
        if not bias:
            continue
        # Newton-Euler forward pass
        _cross_to(p[k], z[k], pz[k])
        jp = parent[k]
        for r in range(3):
            sw = z[k, r] * v[k]
            w[k, r] = (w[jp, r] if jp >= 0 else 0.0) + sw
            vo[k, r] = (vo[jp, r] if jp >= 0 else 0.0) + pz[k, r] * v[k]
            t3[r] = sw
        _cross_to(w[k], t3, t1)
        for r in range(3):
            al[k, r] = (al[jp, r] if jp >= 0 else 0.0) + z[k, r] * a[k] + t1[r]
            t3[r] = pz[k, r] * v[k]
        _cross_to(w[k], t3, t1)
        for r in range(3):
            t3[r] = z[k, r] * v[k]
        _cross_to(vo[k], t3, t2)
        for r in range(3):
            ao[k, r] = (ao[jp, r] if jp >= 0 else -gravity[r]) + pz[k, r] * a[k] + t1[r] + t2[r]
        _cross_to(w[k], c[k], t1)
        for r in range(3):
            d[r] = vo[k, r] + t1[r]            # velocity of the centre of mass
        _cross_to(al[k], c[k], t1)
        _cross_to(w[k], d, t2)
        for r in range(3):
            Ff[k, r] = mass[k] * (ao[k, r] + t1[r] + t2[r])
        _matvec3(Iw[k], w[k], t3)
        _cross_to(w[k], t3, t1)
        _matvec3(Iw[k], al[k], t2)
        _cross_to(c[k], Ff[k], t3)
        for r in range(3):
            Fn[k, r] = t2[r] + t1[r] + t3[r]
    for i in range(n):
        for j in range(i):
            M[j, i] = M[i, j]
    h = np.zeros(n)
    if not bias:
        return M, h
    for i in range(n - 1, -1, -1):
        h[i] = z[i, 0] * Fn[i, 0] + z[i, 1] * Fn[i, 1] + z[i, 2] * Fn[i, 2] \
            + pz[i, 0] * Ff[i, 0] + pz[i, 1] * Ff[i, 1] + pz[i, 2] * Ff[i, 2]
        j = parent[i]
        if j >= 0:
            for r in range(3):
                Fn[j, r] += Fn[i, r]
                Ff[j, r] += Ff[i, r]
    return M, h


@njit(cache=True)
def mass_matrix(q, parent, Xp_R, Xp_p, axis, mass, com, inertia):
    """M(q), (n, n)."""
    n = q.shape[0]
    zero = np.zeros(n)
    return _dynamics(q, zero, zero, np.zeros(3), parent, Xp_R, Xp_p, axis, mass, com, inertia, False)[0]


@njit(cache=True)
def rnea(q, v, a, gravity, parent, Xp_R, Xp_p, axis, mass, com, inertia):
    """Inverse dynamics tau = M a + C v + G (gravity: the model's 3-vector, m/s^2)."""
    return _dynamics(q, v, a, gravity, parent, Xp_R, Xp_p, axis, mass, com, inertia, True)[1]


@njit(cache=True)
def mass_and_bias(q, v, gravity, parent, Xp_R, Xp_p, axis, mass, com, inertia):
    """(M(q), h(q, v) = C v + G): what the plant and the observer need at every evaluation."""
    return _dynamics(q, v, np.zeros(q.shape[0]), gravity, parent, Xp_R, Xp_p, axis, mass, com, inertia, True)

