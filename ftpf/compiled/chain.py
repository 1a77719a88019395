"""Rigid-body dynamics of revolute kinematic trees, compiled with numba.

Model/Data split, as in Pinocchio: the model is a tuple of arrays read once from a
``pin.Model`` (:func:`chain_arrays`); the data (:func:`chain_data`) is a tuple of work arrays
allocated once per run, which the kernels fill in place, so that a call allocates nothing
(at these sizes an allocation costs as much as the arithmetic). The kernels work in world
coordinates with spatial vectors taken at the world origin (angular part first), so no
frame transforms are needed between bodies:

* :func:`forward_kinematics`: joint frames and world axes z_i (the motion subspace of joint
  i is S_i = (z_i, p_i x z_i)), into the data;
* :func:`dynamics`: M = sum over bodies of m Jvᵀ Jv + Jωᵀ I Jω and, optionally, M a + C(q, v) v
  + G(q) by recursive Newton-Euler, from one forward-kinematics pass;
* :func:`tool_point`: the tool point (a point fixed on a body) from the data's kinematics:
  position, translational Jacobian (LOCAL_WORLD_ALIGNED), velocity and classical acceleration
  at zero joint acceleration (J̇ v).

:func:`mass_matrix`, :func:`rnea`, :func:`mass_and_bias` and :func:`point_kinematics` are
allocating conveniences over them (for tests and one-off calls).

Each is tested against Pinocchio (``tests/test_compiled.py``). Supported joints: 1-DoF
revolute (RX, RY, RZ, RevoluteUnaligned); anything else is refused by :func:`chain_arrays`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .jit import kernel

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
    """The chain model the kernels take: (parent, Xp_R, Xp_p, axis, mass, com, inertia, gravity,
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
def chain_data(n):
    """Work arrays for an n-body chain: (R (n,3,3), p, z, c (n,3), Iw (n,3,3), Jv, Iz, w, vo, al,
    ao, Fn, Ff, pz (n,3), M (n,n), h (n,), Jt (3,n), pt (3,3): tool position, velocity,
    acceleration, s3 (5,3), s33 (3,3,3): scratch, path (n,) int: the tool body's path)."""
    return (np.zeros((n, 3, 3)), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3, 3)),
            np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)),
            np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, n)),
            np.zeros(n), np.zeros((3, n)), np.zeros((3, 3)), np.zeros((5, 3)), np.zeros((3, 3, 3)),
            np.zeros(n, dtype=np.int64))


@kernel
def forward_kinematics(q, model, data):
    """World rotations R, joint origins p and world joint axes z at q, into ``data``."""
    parent, Xp_R, Xp_p, axis = model[0], model[1], model[2], model[3]
    R, p, z = data[0], data[1], data[2]
    R0, Rj = data[19][0], data[19][1]
    tmp = data[18][0]
    for i in range(q.shape[0]):
        pi = parent[i]
        if pi < 0:
            for r in range(3):
                p[i, r] = Xp_p[i, r]
                for s in range(3):
                    R0[r, s] = Xp_R[i, r, s]
        else:
            _matmul3(R[pi], Xp_R[i], R0)
            _matvec3(R[pi], Xp_p[i], tmp)
            for r in range(3):
                p[i, r] = p[pi, r] + tmp[r]
        _rot(axis[i], q[i], Rj)
        _matmul3(R0, Rj, R[i])
        _matvec3(R0, axis[i], z[i])


@kernel
def tool_point(v, model, data):
    """The tool point of ``model`` from the kinematics in ``data`` (call
    :func:`forward_kinematics` or :func:`dynamics` at q first): its world position, velocity
    and classical acceleration at zero joint acceleration (J̇ v) into the rows of data[17],
    its translational Jacobian (3, n) into data[16] (columns of joints off its path are 0)."""
    parent, body, point_p = model[0], model[8], model[10]
    R, p, z, Jt, pt = data[0], data[1], data[2], data[16], data[17]
    d, t1 = data[18][0], data[18][1]
    pos, vel, acc = pt[0], pt[1], pt[2]
    _matvec3(R[body], point_p, pos)
    for r in range(3):
        pos[r] += p[body, r]
    Jt[:, :] = 0.0
    j = body
    while j >= 0:
        for r in range(3):
            d[r] = pos[r] - p[j, r]
        _cross_to(z[j], d, t1)
        for r in range(3):
            Jt[r, j] = t1[r]
        j = parent[j]
    # spatial velocity (w, vo) and bias acceleration (al, ao) of the body, summed along its
    # path from the root (each bias term needs the velocity of the joints before it)
    w0 = w1 = w2 = 0.0
    vo0 = vo1 = vo2 = 0.0
    al0 = al1 = al2 = 0.0
    ao0 = ao1 = ao2 = 0.0
    path = data[20]
    m = 0
    j = body
    while j >= 0:
        path[m] = j
        m += 1
        j = parent[j]
    for idx in range(m - 1, -1, -1):
        i = path[idx]
        sw0, sw1, sw2 = z[i, 0] * v[i], z[i, 1] * v[i], z[i, 2] * v[i]
        sv0 = p[i, 1] * sw2 - p[i, 2] * sw1
        sv1 = p[i, 2] * sw0 - p[i, 0] * sw2
        sv2 = p[i, 0] * sw1 - p[i, 1] * sw0
        w0 += sw0
        w1 += sw1
        w2 += sw2
        vo0 += sv0
        vo1 += sv1
        vo2 += sv2
        al0 += w1 * sw2 - w2 * sw1
        al1 += w2 * sw0 - w0 * sw2
        al2 += w0 * sw1 - w1 * sw0
        ao0 += (w1 * sv2 - w2 * sv1) + (vo1 * sw2 - vo2 * sw1)
        ao1 += (w2 * sv0 - w0 * sv2) + (vo2 * sw0 - vo0 * sw2)
        ao2 += (w0 * sv1 - w1 * sv0) + (vo0 * sw1 - vo1 * sw0)
    vel[0] = vo0 + (w1 * pos[2] - w2 * pos[1])
    vel[1] = vo1 + (w2 * pos[0] - w0 * pos[2])
    vel[2] = vo2 + (w0 * pos[1] - w1 * pos[0])
    acc[0] = ao0 + (al1 * pos[2] - al2 * pos[1]) + (w1 * vel[2] - w2 * vel[1])
    acc[1] = ao1 + (al2 * pos[0] - al0 * pos[2]) + (w2 * vel[0] - w0 * vel[2])
    acc[2] = ao2 + (al0 * pos[1] - al1 * pos[0]) + (w0 * vel[1] - w1 * vel[0])


@kernel
def dynamics(q, v, a, model, data, bias):
    """M(q) into data[14] and, when ``bias``, the inverse dynamics M a + C v + G by recursive
    Newton-Euler into data[15] (h = 0 otherwise), from one forward-kinematics pass at q (left
    in ``data`` for :func:`tool_point`)."""
    parent, mass, com, inertia, gravity = model[0], model[4], model[5], model[6], model[7]
    forward_kinematics(q, model, data)
    R, p, z, c, Iw, Jv, Iz, w, vo, al, ao, Fn, Ff, pz, M, h = data[:16]
    s3, tmp = data[18], data[19][2]
    d, t1, t2, t3 = s3[0], s3[1], s3[2], s3[3]
    n = q.shape[0]
    # world centres of mass and rotational inertias about them
    for i in range(n):
        _matvec3(R[i], com[i], c[i])
        for k in range(3):
            c[i, k] += p[i, k]
        _matmul3(R[i], inertia[i], tmp)
        for r in range(3):
            for s in range(3):
                Iw[i, r, s] = tmp[r, 0] * R[i, s, 0] + tmp[r, 1] * R[i, s, 1] + tmp[r, 2] * R[i, s, 2]
    M[:, :] = 0.0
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
    h[:] = 0.0
    if not bias:
        return
    for i in range(n - 1, -1, -1):
        h[i] = z[i, 0] * Fn[i, 0] + z[i, 1] * Fn[i, 1] + z[i, 2] * Fn[i, 2] \
            + pz[i, 0] * Ff[i, 0] + pz[i, 1] * Ff[i, 1] + pz[i, 2] * Ff[i, 2]
        j = parent[i]
        if j >= 0:
            for r in range(3):
                Fn[j, r] += Fn[i, r]
                Ff[j, r] += Ff[i, r]


@njit(cache=True)
def mass_matrix(q, model):
    """M(q), (n, n) (allocating)."""
    data = chain_data(q.shape[0])
    dynamics(q, q, q, model, data, False)
    return data[14].copy()


@njit(cache=True)
def rnea(q, v, a, model):
    """Inverse dynamics tau = M a + C v + G (allocating)."""
    data = chain_data(q.shape[0])
    dynamics(q, v, a, model, data, True)
    return data[15].copy()


@njit(cache=True)
def mass_and_bias(q, v, model):
    """(M(q), h(q, v) = C v + G) (allocating)."""
    data = chain_data(q.shape[0])
    dynamics(q, v, np.zeros(q.shape[0]), model, data, True)
    return data[14].copy(), data[15].copy()


@njit(cache=True)
def point_kinematics(q, v, model):
    """The tool point at (q, v): (position (3,), Jacobian (3, n), velocity, J̇ v) (allocating)."""
    data = chain_data(q.shape[0])
    forward_kinematics(q, model, data)
    tool_point(v, model, data)
    return data[17][0].copy(), data[16].copy(), data[17][1].copy(), data[17][2].copy()
