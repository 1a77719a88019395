"""The task-space reference's inverse kinematics (``ftpf.control.references.TaskSpaceReference``),
the one implementation of it: a numba kernel over the chain model (``ftpf.model.chain``: 1-DoF
revolute, prismatic and continuous joints), on the configuration manifold (the chain's
``integrate`` / ``difference``, so a continuous joint's (cos, sin) stays on its circle).
Projected Gauss-Newton steps with a null-space pull towards the posture, a warm start from
the linear extrapolation of the last two solutions, and the differential kinematics of v_d
and a_d, with the pseudo-inverse from a one-sided Jacobi SVD of the 3 x n task Jacobian.
``tests/reference/ik.py`` is a plain Pinocchio/NumPy solve of the same steps (LAPACK's SVD,
``pin.integrate``) that ``tests/control/test_task_reference.py`` holds it against.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .._kernels.jit import kernel
from ..model.chain import difference, forward_kinematics, integrate, tool_point

OK, SINGULAR, UNREACHABLE = range(3)


@kernel
def pinv3(J, Jp, A, V, s, rank_tol, singular):
    """J+ (n, 3) of the task Jacobian J (3, n) into Jp, by one-sided Jacobi on A = J^T (n, 3
    scratch; V (3, 3) and s (3,) scratch): A V = U S with orthogonal columns, so J = V S U^T and
    J+ = U S+ V^T over the singular values above ``rank_tol`` times the largest. Returns the
    smallest kept singular value, or -(that value) (0 for rank 0) when it is below ``singular``
    times max(1, the largest) (the path counts as singular there)."""
    n = J.shape[1]
    for i in range(n):
        for k in range(3):
            A[i, k] = J[k, i]
    for r in range(3):
        for c in range(3):
            V[r, c] = 1.0 if r == c else 0.0
    for _sweep in range(60):
        rotated = False
        for p in range(2):
            for q in range(p + 1, 3):
                alpha = beta = gamma = 0.0
                for i in range(n):
                    alpha += A[i, p] * A[i, p]
                    beta += A[i, q] * A[i, q]
                    gamma += A[i, p] * A[i, q]
                if gamma == 0.0 or abs(gamma) <= 1e-15 * np.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = (1.0 if zeta >= 0 else -1.0) / (abs(zeta) + np.sqrt(1.0 + zeta * zeta))
                c = 1.0 / np.sqrt(1.0 + t * t)
                sn = c * t
                for i in range(n):
                    ap, aq = A[i, p], A[i, q]
                    A[i, p] = c * ap - sn * aq
                    A[i, q] = sn * ap + c * aq
                for i in range(3):
                    vp, vq = V[i, p], V[i, q]
                    V[i, p] = c * vp - sn * vq
                    V[i, q] = sn * vp + c * vq
        if not rotated:
            break
    for k in range(3):
        acc = 0.0
        for i in range(n):
            acc += A[i, k] * A[i, k]
        s[k] = np.sqrt(acc)
    smax = max(s[0], max(s[1], s[2]))
    keep_min = np.inf
    for i in range(n):
        for r in range(3):
            Jp[i, r] = 0.0
    for k in range(3):
        if s[k] > rank_tol * max(smax, 1e-12):
            keep_min = min(keep_min, s[k])
            for i in range(n):
                u = A[i, k] / s[k]
                for r in range(3):
                    Jp[i, r] += u / s[k] * V[r, k]
    if keep_min == np.inf:
        return -0.0
    if keep_min < singular * max(smax, 1.0):
        return -keep_min
    return keep_min


@kernel
def _mv3(Jp, x, out):
    """out (n,) = Jp (n, 3) x (3,)."""
    for i in range(Jp.shape[0]):
        out[i] = Jp[i, 0] * x[0] + Jp[i, 1] * x[1] + Jp[i, 2] * x[2]


@kernel
def _jv(J, x, out):
    """out (3,) = J (3, n) x (n,)."""
    for r in range(3):
        acc = 0.0
        for i in range(J.shape[1]):
            acc += J[r, i] * x[i]
        out[r] = acc


@kernel
def _at(q, target, model, cd, J, Jp, A, V, s, r, zero, rank_tol, singular):
    """J, J+ and the residual r = target - p(q) at q; returns (|r|^2, the pinv3 value)."""
    n = J.shape[1]
    forward_kinematics(q, model, cd)
    tool_point(zero, model, cd)
    for a in range(3):
        for i in range(n):
            J[a, i] = cd.Jt[a, i]
    sm = pinv3(J, Jp, A, V, s, rank_tol, singular)
    rr = 0.0
    for a in range(3):
        r[a] = target[a] - cd.pt[0, a]
        rr += r[a] * r[a]
    return rr, sm


@kernel
def _ik_sample(q, target, q_post, null_gain, max_iter, tol, model, cd, J, Jp, A, V, s, w3, w_n, rank_tol,
               singular):
    """The IK solution for one path point from the guess q (nq,; in place), with J and J+ at
    it into J, Jp; returns (status, value): the smallest singular value when SINGULAR, the
    distance left when UNREACHABLE."""
    n = J.shape[1]
    zero = w_n[4]  # never written
    r, Jdq = w3[0], w3[1]
    dq, null, step = w_n[0], w_n[1], w_n[2]
    for _it in range(max_iter):
        rr, sm = _at(q, target, model, cd, J, Jp, A, V, s, r, zero, rank_tol, singular)
        if sm <= 0.0:
            return SINGULAR, -sm
        difference(model, q, q_post, dq)
        _jv(J, dq, Jdq)
        _mv3(Jp, Jdq, step)
        nn = 0.0
        for i in range(n):
            null[i] = null_gain * (dq[i] - step[i])
            nn += null[i] * null[i]
        if rr < tol * tol and nn < 1e-20:
            return OK, 0.0
        _mv3(Jp, r, step)
        for i in range(n):
            step[i] += null[i]
        integrate(model, q, step, q)
    rr, sm = _at(q, target, model, cd, J, Jp, A, V, s, r, zero, rank_tol, singular)
    if sm <= 0.0:
        return SINGULAR, -sm
    _mv3(Jp, r, step)
    _jv(J, step, Jdq)
    left = 0.0
    for a in range(3):
        left += (r[a] - Jdq[a]) ** 2
    if np.sqrt(left) > 1e-9 or np.sqrt(rr) > 1e-9:
        return UNREACHABLE, np.sqrt(rr)
    return OK, 0.0


@kernel
def _derivatives(i, Q, Vd, Ad, dP, ddP, J, Jp, h, model, cd, w3, w_n, w_d):
    """v_d and a_d of sample i (J, J+ at Q[i]; Q[i - 1] and Q[i + 1] solved): the central
    differences of q_d on the manifold, dq = (Q[i+1] - Q[i-1]) / 2h and ddq = ((Q[i+1] - Q[i]) -
    (Q[i] - Q[i-1])) / h^2 (one-sided, and 0, at the ends), corrected by the differential
    kinematics v_d = dq + J+ (dp - J dq), a_d = ddq + J+ (ddp - Jdot v_d - J ddq). w_d (2, n)
    is scratch."""
    n = Vd.shape[1]
    last = Q.shape[0] - 1
    lo, hi = max(i - 1, 0), min(i + 1, last)
    dq, ddq, v, tmp = w_n[0], w_n[1], w_n[2], w_n[3]
    fwd, back = w_d[0], w_d[1]
    x3, y3 = w3[0], w3[1]
    if hi > lo:
        difference(model, Q[lo], Q[hi], dq)
    if hi - lo == 2:
        difference(model, Q[i], Q[hi], fwd)
        difference(model, Q[lo], Q[i], back)
    for c in range(n):
        dq[c] = dq[c] / ((hi - lo) * h) if hi > lo else 0.0
        ddq[c] = (fwd[c] - back[c]) / h ** 2 if hi - lo == 2 else 0.0
    _jv(J, dq, y3)
    for a in range(3):
        x3[a] = dP[i, a] - y3[a]
    _mv3(Jp, x3, tmp)
    for c in range(n):
        v[c] = dq[c] + tmp[c]
        Vd[i, c] = v[c]
    forward_kinematics(Q[i], model, cd)
    tool_point(v, model, cd)
    _jv(J, ddq, y3)
    for a in range(3):
        x3[a] = ddP[i, a] - cd.pt[2, a] - y3[a]
    _mv3(Jp, x3, tmp)
    for c in range(n):
        Ad[i, c] = ddq[c] + tmp[c]


@njit(cache=True)
def solve_path(model, cd, P, dP, ddP, q_post, null_gain, max_iter, tol, rate, rank_tol, singular, Q, Vd, Ad):
    """The whole task-space reference: Q (T, nq), Vd, Ad (T, n) from the path samples P, dP,
    ddP (T, 3) and the posture q_post (nq,), with the chain data ``cd``
    (:func:`~ftpf.model.chain.chain_data`) as work. Each sample starts from the linear
    extrapolation Q[i-1] (+) (Q[i-1] (-) Q[i-2]) of the last two (the posture for the first
    two). Returns (status, sample, value); on a failure Q[sample] holds the last iterate."""
    T = Q.shape[0]
    n = Vd.shape[1]
    J, Jp = np.zeros((2, 3, n)), np.zeros((2, n, 3))
    A, V, s = np.zeros((n, 3)), np.zeros((3, 3)), np.zeros(3)
    w3, w_n, w_d = np.zeros((2, 3)), np.zeros((5, n)), np.zeros((2, n))
    q = q_post.copy()
    h = 1.0 / rate
    for i in range(T):
        if i >= 2:
            difference(model, Q[i - 2], Q[i - 1], w_d[0])
            integrate(model, Q[i - 1], w_d[0], q)
        cur = i % 2
        status, value = _ik_sample(q, P[i], q_post, null_gain, max_iter, tol, model, cd, J[cur], Jp[cur], A, V, s,
                                   w3, w_n, rank_tol, singular)
        Q[i] = q
        if status != OK:
            return status, i, value
        if i >= 1:
            _derivatives(i - 1, Q, Vd, Ad, dP, ddP, J[1 - cur], Jp[1 - cur], h, model, cd, w3, w_n, w_d)
    _derivatives(T - 1, Q, Vd, Ad, dP, ddP, J[(T - 1) % 2], Jp[(T - 1) % 2], h, model, cd, w3, w_n, w_d)
    return OK, T - 1, 0.0
