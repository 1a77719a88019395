"""Rigid-body dynamics of kinematic trees of 1-DoF joints, compiled with numba.

Model/Data split, as in Pinocchio: the model (:class:`ChainModel`, read once from a
``pin.Model`` by :func:`chain_arrays`) and the data (:class:`ChainData`, work arrays allocated
once per run by :func:`chain_data`) are named tuples of arrays, which the kernels fill in
place, so that a call allocates nothing (at these sizes an allocation costs as much as the
arithmetic). The kernels work in world coordinates with spatial vectors taken at the world
origin (angular part first), so no frame transforms are needed between bodies:

* :func:`forward_kinematics`: joint frames and world axes z_i (the motion subspace of joint
  i is S_i = (z_i, p_i x z_i) for a rotational joint, (0, z_i) for a prismatic one), into the
  data;
* :func:`dynamics`: M = sum over bodies of m Jvᵀ Jv + Jωᵀ I Jω and, optionally, M a + C(q, v) v
  + G(q) by recursive Newton-Euler, from one forward-kinematics pass;
* :func:`body_torques`: the same inverse dynamics split into the torque of each body's own
  motion (a column per body);
* :func:`lagrangian_gradient`: dL/dq = C(q, v)^T v - g(q) (the generalized-momentum
  observer's term), from the same pass;
* :func:`tool_point`: the tool point (a point fixed on a body) from the data's kinematics:
  position, translational Jacobian (LOCAL_WORLD_ALIGNED), velocity and classical acceleration
  at zero joint acceleration (J̇ v);
* :func:`tool_jacobian_dot`: the time derivative J̇ (3, n) of that translational Jacobian
  along v;
* :func:`integrate`, :func:`difference`, :func:`neutral`: the configuration space's
  operations, as ``pin.integrate``, ``pin.difference`` and ``pin.neutral``.

Joints (``ChainModel.kind``): :data:`REVOLUTE` (RX, RY, RZ, RevoluteUnaligned: q = θ),
:data:`PRISMATIC` (PX, PY, PZ, PrismaticUnaligned: q = the displacement) and
:data:`CONTINUOUS` (RUBX, RUBY, RUBZ, RevoluteUnboundedUnaligned: q = (cos θ, sin θ)), each
with one velocity. Body i is the child of joint i + 1 of the ``pin.Model``; there are n = nv
bodies, q has ``model.nq`` entries (joint i's from ``model.idx_q[i]``) and v, a have n.

:func:`mass_matrix`, :func:`rnea`, :func:`mass_and_bias`, :func:`point_kinematics` and
:func:`point_jacobian_dot` are
allocating conveniences over them (for tests and one-off calls).

Each is tested against Pinocchio (``tests/model/test_chain.py``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .._kernels.jit import kernel

#: joint kinds (``ChainModel.kind``): q = θ; q = the displacement along the axis; q = (cos θ, sin θ)
REVOLUTE, PRISMATIC, CONTINUOUS = 0, 1, 2

# Pinocchio's 1-DoF joints: shortname -> (kind, axis, or None when the joint model holds it)
_JOINTS = {
    "JointModelRX": (REVOLUTE, (1.0, 0.0, 0.0)), "JointModelRY": (REVOLUTE, (0.0, 1.0, 0.0)),
    "JointModelRZ": (REVOLUTE, (0.0, 0.0, 1.0)), "JointModelRevoluteUnaligned": (REVOLUTE, None),
    "JointModelPX": (PRISMATIC, (1.0, 0.0, 0.0)), "JointModelPY": (PRISMATIC, (0.0, 1.0, 0.0)),
    "JointModelPZ": (PRISMATIC, (0.0, 0.0, 1.0)), "JointModelPrismaticUnaligned": (PRISMATIC, None),
    "JointModelRUBX": (CONTINUOUS, (1.0, 0.0, 0.0)), "JointModelRUBY": (CONTINUOUS, (0.0, 1.0, 0.0)),
    "JointModelRUBZ": (CONTINUOUS, (0.0, 0.0, 1.0)), "JointModelRevoluteUnboundedUnaligned": (CONTINUOUS, None),
}


class ChainModel(NamedTuple):
    """The chain model the kernels take (n bodies, body i moved by joint i + 1 of the
    ``pin.Model``). The first eleven fields keep the positions of the former plain tuple."""
    parent: np.ndarray      # (n,) int: the parent body, -1 for a child of the world
    Xp_R: np.ndarray        # (n, 3, 3): joint placement in the parent body, rotation
    Xp_p: np.ndarray        # (n, 3): and translation
    axis: np.ndarray        # (n, 3): the joint axis, in the joint frame
    mass: np.ndarray        # (n,)
    com: np.ndarray         # (n, 3): centre of mass, in the joint frame
    inertia: np.ndarray     # (n, 3, 3): rotational inertia about the centre of mass, joint frame
    gravity: np.ndarray     # (3,)
    tool_joint: int         # the body the tool point is fixed on
    tool_R: np.ndarray      # (3, 3): the tool frame in that body, rotation
    tool_p: np.ndarray      # (3,): and translation (the tool point)
    kind: np.ndarray        # (n,) int: REVOLUTE, PRISMATIC or CONTINUOUS
    idx_q: np.ndarray       # (n,) int: the joint's first entry in q
    nq: int                 # the size of q


class ChainData(NamedTuple):
    """The work arrays of an n-body chain (:func:`chain_data`); the first 21 fields keep the
    positions of the former plain tuple. World coordinates, spatial vectors at the origin."""
    R: np.ndarray       # (n, 3, 3): body rotations
    p: np.ndarray       # (n, 3): joint origins
    z: np.ndarray       # (n, 3): joint axes
    c: np.ndarray       # (n, 3): centres of mass
    Iw: np.ndarray      # (n, 3, 3): rotational inertias about them
    Jv: np.ndarray      # (n, 3): one body's centre-of-mass Jacobian columns (mass matrix)
    Iz: np.ndarray      # (n, 3): Iw zw, one body's (mass matrix)
    w: np.ndarray       # (n, 3): body angular velocities
    vo: np.ndarray      # (n, 3): linear velocities of the body point at the origin
    al: np.ndarray      # (n, 3): angular accelerations (+ gravity as a base acceleration)
    ao: np.ndarray      # (n, 3): linear accelerations at the origin
    Fn: np.ndarray      # (n, 3): moments at the origin (Newton-Euler)
    Ff: np.ndarray      # (n, 3): forces
    pz: np.ndarray      # (n, 3): the linear part of the motion subspace (p x z; z if prismatic)
    M: np.ndarray       # (n, n): mass matrix
    h: np.ndarray       # (n,): inverse dynamics M a + C v + G (a = 0: the bias h)
    Jt: np.ndarray      # (3, n): the tool point's translational Jacobian
    pt: np.ndarray      # (3, 3): its position, velocity, J̇ v (rows)
    s3: np.ndarray      # (5, 3): scratch
    s33: np.ndarray     # (3, 3, 3): scratch
    path: np.ndarray    # (n,) int: the tool body's path to the root
    zw: np.ndarray      # (n, 3): the angular part of the motion subspace (z; 0 if prismatic)
    Yb: np.ndarray      # (n, n): column i, the joint torques of body i's own motion (body_torques)


def _joint(model, j):
    """(kind, axis) of joint j of ``model``, or None if the kernels do not know it. An unaligned
    joint's axis is read from its motion subspace S = (linear, angular), which every joint
    model exposes (the bindings give RevoluteUnboundedUnaligned no ``axis``)."""
    jm = model.joints[j]
    entry = _JOINTS.get(jm.shortname())
    if entry is None:
        return None
    kind, axis = entry
    if axis is None:
        jd = jm.createData()
        jm.calc(jd, np.array([1.0, 0.0]) if kind == CONTINUOUS else np.zeros(1))
        S = np.array(jd.S, dtype=float).reshape(6)
        axis = S[:3] if kind == PRISMATIC else S[3:]
    return kind, axis


def unsupported_joint(model, continuous: bool = False) -> str:
    """'' when the kernels can take every joint of ``model``, else why not (the first joint
    that they cannot take, and its type). They take 1-DoF revolute, prismatic and continuous
    joints; continuous ones (nq = 2 != nv = 1) only with ``continuous=True`` (which every
    caller of ftpf passes: the closed loop, the IK of ``ftpf.control.ik``)."""
    for j in range(1, model.njoints):
        name = model.joints[j].shortname()
        entry = _joint(model, j)
        if entry is None:
            return (f"joint '{model.names[j]}' is a {name} (nq = {model.joints[j].nq}, nv = {model.joints[j].nv}): "
                    f"the compiled kernels take 1-DoF revolute, prismatic and continuous joints only")
        if entry[0] == CONTINUOUS and not continuous:
            return (f"joint '{model.names[j]}' is a {name}, a continuous joint (nq = 2 != nv = 1), which this "
                    f"caller does not take")
    return ""


def chain_arrays(model, frame_id: int) -> ChainModel:
    """The :class:`ChainModel` of ``model`` with the tool point at the origin of frame
    ``frame_id`` (n = nv bodies). Raises ValueError for a joint the kernels do not know."""
    reason = unsupported_joint(model, continuous=True)
    if reason:
        raise ValueError(reason)
    n = model.njoints - 1
    parent = np.array([model.parents[j] - 1 for j in range(1, model.njoints)], dtype=np.int64)
    Xp_R = np.array([model.jointPlacements[j].rotation for j in range(1, n + 1)]).reshape(n, 3, 3)
    Xp_p = np.array([model.jointPlacements[j].translation for j in range(1, n + 1)]).reshape(n, 3)
    axis = np.zeros((n, 3))
    kind = np.zeros(n, dtype=np.int64)
    idx_q = np.array([model.joints[j].idx_q for j in range(1, n + 1)], dtype=np.int64)
    for j in range(1, n + 1):
        kind[j - 1], axis[j - 1] = _joint(model, j)
    mass = np.array([model.inertias[j].mass for j in range(1, n + 1)], dtype=float)
    com = np.array([model.inertias[j].lever for j in range(1, n + 1)]).reshape(n, 3)
    inertia = np.array([model.inertias[j].inertia for j in range(1, n + 1)]).reshape(n, 3, 3)
    frame = model.frames[frame_id]
    return ChainModel(parent, Xp_R, Xp_p, axis, mass, com, inertia, np.array(model.gravity.linear, dtype=float),
                      int(frame.parentJoint) - 1, np.array(frame.placement.rotation),
                      np.array(frame.placement.translation), kind, idx_q, int(model.nq))


@kernel
def _rot_cs(axis, c, s, R):
    """Rodrigues, into R: the rotation about the unit ``axis`` by the angle of cosine c, sine s."""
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


@kernel
def _matmul3(A, B, out):
    for r in range(3):
        for c in range(3):
            out[r, c] = A[r, 0] * B[0, c] + A[r, 1] * B[1, c] + A[r, 2] * B[2, c]


@kernel
def _matvec3(A, x, out):
    for r in range(3):
        out[r] = A[r, 0] * x[0] + A[r, 1] * x[1] + A[r, 2] * x[2]


@kernel
def _cross_to(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


def chain_data(n):
    """The :class:`ChainData` work arrays of an n-body chain (allocated in Python, once per
    run: a jitted allocator would cost a compile of its own, and a boxing of every array)."""
    return ChainData(np.zeros((n, 3, 3)), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)),
                     np.zeros((n, 3, 3)), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)),
                     np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)),
                     np.zeros((n, n)), np.zeros(n), np.zeros((3, n)), np.zeros((3, 3)), np.zeros((5, 3)),
                     np.zeros((3, 3, 3)), np.zeros(n, dtype=np.int64), np.zeros((n, 3)), np.zeros((n, n)))


@kernel(inline=True)
def _revolute_only(kind):
    """True when every joint is REVOLUTE: the kernels' bodies then skip the per-joint test of
    the joint's kind (``general`` False)."""
    for i in range(kind.shape[0]):
        if kind[i] != REVOLUTE:
            return False
    return True


@kernel(inline=True)
def _forward_kinematics(q, model, data, general):
    parent, Xp_R, Xp_p, axis, kind, idx_q = model.parent, model.Xp_R, model.Xp_p, model.axis, model.kind, \
        model.idx_q
    R, p, z, zw = data.R, data.p, data.z, data.zw
    R0, Rj = data.s33[0], data.s33[1]
    tmp = data.s3[0]
    for i in range(parent.shape[0]):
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
        iq = idx_q[i]
        _matvec3(R0, axis[i], z[i])
        if general and kind[i] == PRISMATIC:
            for r in range(3):
                p[i, r] += z[i, r] * q[iq]
                zw[i, r] = 0.0
                for s in range(3):
                    R[i, r, s] = R0[r, s]
            continue
        if general and kind[i] == CONTINUOUS:  # q = (cos, sin), used as they are (as Pinocchio does)
            c, s = q[iq], q[iq + 1]
        else:
            c, s = np.cos(q[iq]), np.sin(q[iq])
        ax = axis[i]
        if ax[0] == 0.0 and ax[1] == 0.0 and ax[2] == 1.0:  # about z (most URDF joints): R0 Rz by columns
            for r in range(3):
                a0, a1 = R0[r, 0], R0[r, 1]
                R[i, r, 0] = c * a0 + s * a1
                R[i, r, 1] = c * a1 - s * a0
                R[i, r, 2] = R0[r, 2]
        else:
            _rot_cs(ax, c, s, Rj)
            _matmul3(R0, Rj, R[i])
        for r in range(3):
            zw[i, r] = z[i, r]


@kernel
def forward_kinematics(q, model, data):
    """World rotations R, joint origins p, world joint axes z and angular subspaces zw at q
    (size ``model.nq``), into ``data``. (Off the tick's hot path: one copy of the body, with
    the joint-kind branches.)"""
    _forward_kinematics(q, model, data, not _revolute_only(model.kind))


@kernel
def _root_path(parent, body, path):
    """The bodies from ``body`` to the root into ``path`` (body first); returns their count."""
    m = 0
    j = body
    while j >= 0:
        path[m] = j
        m += 1
        j = parent[j]
    return m


@kernel(inline=True)
def _tool_point(v, model, data, general):
    parent, kind, body, point_p = model.parent, model.kind, model.tool_joint, model.tool_p
    R, p, z, Jt, pt = data.R, data.p, data.z, data.Jt, data.pt
    d, t1 = data.s3[0], data.s3[1]
    pos, vel, acc = pt[0], pt[1], pt[2]
    _matvec3(R[body], point_p, pos)
    for r in range(3):
        pos[r] += p[body, r]
    Jt[:, :] = 0.0
    j = body
    while j >= 0:
        if general and kind[j] == PRISMATIC:
            for r in range(3):
                Jt[r, j] = z[j, r]
        else:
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
    path = data.path
    m = _root_path(parent, body, path)
    for idx in range(m - 1, -1, -1):
        i = path[idx]
        if general and kind[i] == PRISMATIC:
            sw0 = sw1 = sw2 = 0.0
            sv0, sv1, sv2 = z[i, 0] * v[i], z[i, 1] * v[i], z[i, 2] * v[i]
        else:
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
def tool_point(v, model, data):
    """The tool point of ``model`` from the kinematics in ``data`` (call
    :func:`forward_kinematics` or :func:`dynamics` at q first): its world position, velocity
    and classical acceleration at zero joint acceleration (J̇ v) into the rows of ``data.pt``,
    its translational Jacobian (3, n) into ``data.Jt`` (columns of joints off its path are 0)."""
    _tool_point(v, model, data, not _revolute_only(model.kind))


@kernel
def tool_jacobian_dot(v, model, data, out):
    """J̇ (3, n) of the tool point's translational Jacobian along v into ``out``, from the
    kinematics in ``data`` (call :func:`tool_point` at (q, v) first: it leaves the tool
    point's position and velocity in ``data.pt``). Column j of a rotational joint on the
    tool's path, J_j = z_j x (p - p_j), gives ż_j x (p - p_j) + z_j x (ṗ - ṗ_j) with ż_j =
    w_j x z_j and ṗ_j = vo_j + w_j x p_j (w_j, vo_j: the spatial velocity of body j at the
    origin); a prismatic one, J_j = z_j, gives w_j x z_j; joints off the path give 0
    (Pinocchio's ``getFrameJacobianTimeVariation``, LOCAL_WORLD_ALIGNED, linear rows)."""
    parent, kind, body = model.parent, model.kind, model.tool_joint
    p, z, pt, path = data.p, data.z, data.pt, data.path
    pos, vel = pt[0], pt[1]
    general = not _revolute_only(kind)
    out[:, :] = 0.0
    m = _root_path(parent, body, path)
    w0 = w1 = w2 = 0.0
    vo0 = vo1 = vo2 = 0.0
    for idx in range(m - 1, -1, -1):
        i = path[idx]
        z0, z1, z2 = z[i, 0], z[i, 1], z[i, 2]
        prismatic = general and kind[i] == PRISMATIC
        if prismatic:
            vo0 += z0 * v[i]
            vo1 += z1 * v[i]
            vo2 += z2 * v[i]
        else:
            sw0, sw1, sw2 = z0 * v[i], z1 * v[i], z2 * v[i]
            w0 += sw0
            w1 += sw1
            w2 += sw2
            vo0 += p[i, 1] * sw2 - p[i, 2] * sw1
            vo1 += p[i, 2] * sw0 - p[i, 0] * sw2
            vo2 += p[i, 0] * sw1 - p[i, 1] * sw0
        dz0, dz1, dz2 = w1 * z2 - w2 * z1, w2 * z0 - w0 * z2, w0 * z1 - w1 * z0
        if prismatic:
            out[0, i], out[1, i], out[2, i] = dz0, dz1, dz2
            continue
        d0, d1, d2 = pos[0] - p[i, 0], pos[1] - p[i, 1], pos[2] - p[i, 2]
        # the velocity of the joint origin, a point of body i: vo + w x p_i
        e0 = vel[0] - (vo0 + w1 * p[i, 2] - w2 * p[i, 1])
        e1 = vel[1] - (vo1 + w2 * p[i, 0] - w0 * p[i, 2])
        e2 = vel[2] - (vo2 + w0 * p[i, 1] - w1 * p[i, 0])
        out[0, i] = (dz1 * d2 - dz2 * d1) + (z1 * e2 - z2 * e1)
        out[1, i] = (dz2 * d0 - dz0 * d2) + (z2 * e0 - z0 * e2)
        out[2, i] = (dz0 * d1 - dz1 * d0) + (z0 * e1 - z1 * e0)


@kernel(inline=True)
def _dynamics(v, a, model, data, bias, general, per_body):
    """:func:`dynamics` from the kinematics in ``data``; with ``per_body`` (and ``bias``) also
    :func:`body_torques`' columns into ``data.Yb``."""
    parent, kind, mass, com, inertia, gravity = model.parent, model.kind, model.mass, model.com, model.inertia, \
        model.gravity
    R, p, z, zw, c, Iw, Jv, Iz = data.R, data.p, data.z, data.zw, data.c, data.Iw, data.Jv, data.Iz
    w, vo, al, ao, Fn, Ff, pz, M, h = data.w, data.vo, data.al, data.ao, data.Fn, data.Ff, data.pz, data.M, data.h
    s3, tmp = data.s3, data.s33[2]
    d, t1, t2, t3 = s3[0], s3[1], s3[2], s3[3]
    n = parent.shape[0]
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
            if general and kind[j] == PRISMATIC:
                for r in range(3):
                    Jv[j, r] = z[j, r]
                    Iz[j, r] = 0.0
            else:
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
                    + zw[jj, 0] * Iz[i, 0] + zw[jj, 1] * Iz[i, 1] + zw[jj, 2] * Iz[i, 2]
                jj = parent[jj]
            i = parent[i]
        if not bias:
            continue
        # Newton-Euler forward pass
        if general and kind[k] == PRISMATIC:
            for r in range(3):
                pz[k, r] = z[k, r]
        else:
            _cross_to(p[k], z[k], pz[k])
        jp = parent[k]
        for r in range(3):
            sw = zw[k, r] * v[k]
            w[k, r] = (w[jp, r] if jp >= 0 else 0.0) + sw
            vo[k, r] = (vo[jp, r] if jp >= 0 else 0.0) + pz[k, r] * v[k]
            t3[r] = sw
        _cross_to(w[k], t3, t1)
        for r in range(3):
            al[k, r] = (al[jp, r] if jp >= 0 else 0.0) + zw[k, r] * a[k] + t1[r]
            t3[r] = pz[k, r] * v[k]
        _cross_to(w[k], t3, t1)
        for r in range(3):
            t3[r] = zw[k, r] * v[k]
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
        if per_body:  # body k's own spatial force through every joint that carries it
            for i in range(n):
                data.Yb[i, k] = 0.0
            j = k
            while j >= 0:
                data.Yb[j, k] = zw[j, 0] * Fn[k, 0] + zw[j, 1] * Fn[k, 1] + zw[j, 2] * Fn[k, 2] \
                    + pz[j, 0] * Ff[k, 0] + pz[j, 1] * Ff[k, 1] + pz[j, 2] * Ff[k, 2]
                j = parent[j]
    for i in range(n):
        for j in range(i):
            M[j, i] = M[i, j]
    h[:] = 0.0
    if not bias:
        return
    for i in range(n - 1, -1, -1):
        h[i] = zw[i, 0] * Fn[i, 0] + zw[i, 1] * Fn[i, 1] + zw[i, 2] * Fn[i, 2] \
            + pz[i, 0] * Ff[i, 0] + pz[i, 1] * Ff[i, 1] + pz[i, 2] * Ff[i, 2]
        j = parent[i]
        if j >= 0:
            for r in range(3):
                Fn[j, r] += Fn[i, r]
                Ff[j, r] += Ff[i, r]


@kernel
def dynamics(q, v, a, model, data, bias, per_body):
    """M(q) into ``data.M`` and, when ``bias``, the inverse dynamics M a + C v + G by recursive
    Newton-Euler into ``data.h`` (h = 0 otherwise), from one forward-kinematics pass at q (left
    in ``data`` for :func:`tool_point`). q has ``model.nq`` entries, v and a n. ``per_body``
    (with ``bias``): also :func:`body_torques`' columns. The bodies of forward kinematics and
    dynamics are inlined here (numba's IR), once: a call of either passes both records, some
    40 arrays, and the tick's plant and controllers call this a few times each."""
    general = not _revolute_only(model.kind)
    _forward_kinematics(q, model, data, general)
    _dynamics(v, a, model, data, bias, general, per_body)


@kernel
def body_torques(q, v, a, model, data):
    """:func:`dynamics` with the bias, and the inverse dynamics split by body into ``data.Yb``
    (n, n): column i is the joint torque that body i's own motion (a, v at q, gravity) needs,
    so that ``data.h`` is the sum of the columns. A column is the joint-torque regressor's
    block of body i times the body's inertial parameters: the derivative of the inverse
    dynamics with respect to a scale of body i's mass and rotational inertia
    (``ftpf.control.regressor``)."""
    dynamics(q, v, a, model, data, True, True)


@kernel
def lagrangian_gradient(model, data, out):
    """out (n,) = dL/dq = C(q, v)^T v - g(q), L = T - U the Lagrangian, from the kinematics
    and velocities that :func:`dynamics` (with ``bias``) or :func:`body_torques` left in
    ``data`` at (q, v); C^T v = dT/dq holds for Pinocchio's Coriolis matrix (Mdot = C + C^T).
    Moving q_i with v held moves the subtree of joint i by the screw S_i, so with V_i the
    spatial velocity of body i, H_i the spatial momentum of its subtree and G_i the gravity
    wrench on it (about the origin), dT/dq_i = -S_i . (V_i x* H_i) and -dU/dq_i = S_i . G_i.
    Overwrites ``data.Fn``, ``data.Ff`` (H) and ``data.Jv``, ``data.Iz`` (G): the dynamics
    has finished with them."""
    parent, mass, gravity = model.parent, model.mass, model.gravity
    w, vo, c, Iw, zw, pz = data.w, data.vo, data.c, data.Iw, data.zw, data.pz
    Hn, Hf, Gn, Gf = data.Fn, data.Ff, data.Jv, data.Iz
    t1, t2 = data.s3[0], data.s3[1]
    n = parent.shape[0]
    for k in range(n):
        _cross_to(w[k], c[k], t1)
        for r in range(3):
            Hf[k, r] = mass[k] * (vo[k, r] + t1[r])     # linear momentum
            Gf[k, r] = mass[k] * gravity[r]
        _matvec3(Iw[k], w[k], t1)
        _cross_to(c[k], Hf[k], t2)
        for r in range(3):
            Hn[k, r] = t1[r] + t2[r]                     # angular momentum about the origin
        _cross_to(c[k], Gf[k], Gn[k])
    for i in range(n - 1, -1, -1):
        j = parent[i]
        if j >= 0:
            for r in range(3):
                Hn[j, r] += Hn[i, r]
                Hf[j, r] += Hf[i, r]
                Gn[j, r] += Gn[i, r]
                Gf[j, r] += Gf[i, r]
    for i in range(n):
        # V x* H = (w x Hn + vo x Hf, w x Hf)
        _cross_to(w[i], Hn[i], t1)
        _cross_to(vo[i], Hf[i], t2)
        s = 0.0
        for r in range(3):
            s += zw[i, r] * (t1[r] + t2[r])
        _cross_to(w[i], Hf[i], t1)
        for r in range(3):
            s += pz[i, r] * t1[r]
        out[i] = zw[i, 0] * Gn[i, 0] + zw[i, 1] * Gn[i, 1] + zw[i, 2] * Gn[i, 2] \
            + pz[i, 0] * Gf[i, 0] + pz[i, 1] * Gf[i, 1] + pz[i, 2] * Gf[i, 2] - s


# ---------------------------------------------------------------------------- configuration space
@kernel
def integrate(model, q, dv, out):
    """out (nq,) = q ⊕ dv (dv (n,)), as ``pin.integrate``; ``out`` may be ``q``. A continuous
    joint turns (cos, sin) by the angle dv and renormalises to first order, as Pinocchio's
    SO(2): out *= (3 - |out|²) / 2."""
    kind, idx_q = model.kind, model.idx_q
    for i in range(kind.shape[0]):
        iq = idx_q[i]
        if kind[i] == CONTINUOUS:
            ca, sa = q[iq], q[iq + 1]
            co, so = np.cos(dv[i]), np.sin(dv[i])
            x = co * ca - so * sa
            y = so * ca + co * sa
            scale = (3.0 - (x * x + y * y)) / 2.0
            out[iq] = x * scale
            out[iq + 1] = y * scale
        else:
            out[iq] = q[iq] + dv[i]


@kernel
def difference(model, q0, q1, out):
    """out (n,) = q1 ⊖ q0, as ``pin.difference``: the tangent dv with q0 ⊕ dv = q1. A
    continuous joint gives the angle of the relative rotation R0ᵀ R1 by Pinocchio's SO(2) log
    (asin near 0, acos elsewhere, ±π beyond), in [-π, π]."""
    kind, idx_q = model.kind, model.idx_q
    for i in range(kind.shape[0]):
        iq = idx_q[i]
        if kind[i] == CONTINUOUS:
            c0, s0, c1, s1 = q0[iq], q0[iq + 1], q1[iq], q1[iq + 1]
            cos_ = c0 * c1 + s0 * s1        # R(0, 0) = R(1, 1)
            sin_ = c0 * s1 - s0 * c1        # R(1, 0) = -R(0, 1)
            tr = cos_ + cos_
            if tr > 2.0:
                out[i] = 0.0
            elif tr < -2.0:
                out[i] = np.pi if sin_ >= 0.0 else -np.pi
            elif tr > 2.0 - 1e-2:
                out[i] = np.arcsin((sin_ + sin_) / 2.0)
            else:
                out[i] = np.arccos(tr / 2.0) if sin_ >= 0.0 else -np.arccos(tr / 2.0)
        else:
            out[i] = q1[iq] - q0[iq]


@kernel
def neutral(model, out):
    """The neutral configuration (nq,) into out, as ``pin.neutral``: 0, and (1, 0) for a
    continuous joint."""
    kind, idx_q = model.kind, model.idx_q
    for i in range(kind.shape[0]):
        iq = idx_q[i]
        if kind[i] == CONTINUOUS:
            out[iq] = 1.0
            out[iq + 1] = 0.0
        else:
            out[iq] = 0.0


# ---------------------------------------------------------------------------- allocating conveniences
def mass_matrix(q, model):
    """M(q), (n, n) (allocating)."""
    n = model.parent.shape[0]
    data = chain_data(n)
    zero = np.zeros(n)
    dynamics(np.ascontiguousarray(q, dtype=float), zero, zero, model, data, False, False)
    return data.M.copy()


def rnea(q, v, a, model):
    """Inverse dynamics tau = M a + C v + G (allocating)."""
    data = chain_data(model.parent.shape[0])
    dynamics(*(np.ascontiguousarray(x, dtype=float) for x in (q, v, a)), model, data, True, False)
    return data.h.copy()


def mass_and_bias(q, v, model):
    """(M(q), h(q, v) = C v + G) (allocating)."""
    n = model.parent.shape[0]
    data = chain_data(n)
    dynamics(*(np.ascontiguousarray(x, dtype=float) for x in (q, v)), np.zeros(n), model, data, True, False)
    return data.M.copy(), data.h.copy()


def point_jacobian_dot(q, v, model):
    """J̇ (3, n) of the tool point at (q, v) (allocating)."""
    data = chain_data(model.parent.shape[0])
    v = np.ascontiguousarray(v, dtype=float)
    forward_kinematics(np.ascontiguousarray(q, dtype=float), model, data)
    tool_point(v, model, data)
    out = np.zeros((3, model.parent.shape[0]))
    tool_jacobian_dot(v, model, data, out)
    return out


def point_kinematics(q, v, model):
    """The tool point at (q, v): (position (3,), Jacobian (3, n), velocity, J̇ v) (allocating)."""
    data = chain_data(model.parent.shape[0])
    forward_kinematics(np.ascontiguousarray(q, dtype=float), model, data)
    tool_point(np.ascontiguousarray(v, dtype=float), model, data)
    return data.pt[0].copy(), data.Jt.copy(), data.pt[1].copy(), data.pt[2].copy()
