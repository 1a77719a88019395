"""The task-space reference's IK (ftpf.control.ik.solve_path) in Pinocchio and numpy: the same
projected Gauss-Newton steps, warm start, stopping rule and differential kinematics, with
LAPACK's SVD for the pseudo-inverse and ``pin.integrate`` / ``pin.difference`` on the
configuration manifold. The oracle of tests/control/test_task_reference.py."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ftpf.control.references import IK_RANK, IK_SINGULAR, IK_TOL, path_samples

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class Failed(Exception):
    """The solve failed at sample ``i`` (``what``: "singular" or "unreachable")."""

    def __init__(self, what: str, i: int):
        super().__init__(f"{what} at sample {i}")
        self.what, self.i = what, i


def solve(robot, path, *, duration: float, rate: float, q_posture, frame_id: int, null_gain: float = 1.0,
          max_iter: int = 100):
    """(Q (T, nq), V (T, nv), A (T, nv)) of the path on the grid i / rate."""
    model, data = robot.model, robot.create_data()
    n = int(round(duration * rate)) + 1
    P, dP, ddP = path_samples(path, np.arange(n) / rate)
    Q, V, A = np.empty((n, model.nq)), np.empty((n, model.nv)), np.empty((n, model.nv))
    q_post = np.asarray(q_posture, dtype=float)
    h = 1.0 / rate

    def pos_jac(q):
        pin.framesForwardKinematics(model, data, q)
        p = data.oMf[frame_id].translation.copy()
        J = pin.computeFrameJacobian(model, data, q, frame_id, _LWA).reshape(6, model.nv)[:3]
        return p, J

    def pinv(J, i):
        U, s, Vt = np.linalg.svd(J, full_matrices=False)
        rank = int(np.sum(s > IK_RANK * max(s[0], 1e-12)))
        if rank == 0 or s[rank - 1] < IK_SINGULAR * max(s[0], 1.0):
            raise Failed("singular", i)
        return (Vt[:rank].T / s[:rank]) @ U[:, :rank].T

    def sample(i, q):
        for _ in range(max_iter):
            p, J = pos_jac(q)
            Jp = pinv(J, i)
            r = P[i] - p
            dq = pin.difference(model, q, q_post)
            null = null_gain * (dq - Jp @ (J @ dq))
            if r @ r < IK_TOL**2 and null @ null < 1e-20:
                return q, J, Jp
            q = pin.integrate(model, q, Jp @ r + null)
        p, J = pos_jac(q)
        r = P[i] - p
        Jp = pinv(J, i)
        if np.linalg.norm(r - J @ (Jp @ r)) > 1e-9 or np.linalg.norm(r) > 1e-9:
            raise Failed("unreachable", i)
        return q, J, Jp

    def derivatives(i, J, Jp):
        q, last = Q[i], n - 1
        lo, hi = max(i - 1, 0), min(i + 1, last)
        dq = pin.difference(model, Q[lo], Q[hi]) / ((hi - lo) * h) if hi > lo else np.zeros(model.nv)
        ddq = ((pin.difference(model, q, Q[hi]) - pin.difference(model, Q[lo], q)) / h**2 if hi - lo == 2
               else np.zeros(model.nv))
        v = dq + Jp @ (dP[i] - J @ dq)
        pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
        pin.updateFramePlacement(model, data, frame_id)
        acc0 = pin.getFrameClassicalAcceleration(model, data, frame_id, _LWA).linear
        V[i] = v
        A[i] = ddq + Jp @ (ddP[i] - acc0 - J @ ddq)

    q = q_post.copy()
    jac = []
    for i in range(n):
        if i >= 2:
            q = pin.integrate(model, Q[i - 1], pin.difference(model, Q[i - 2], Q[i - 1]))
        q, J, Jp = sample(i, q)
        Q[i] = q
        jac = jac[-1:] + [(J, Jp)]
        if i >= 1:
            derivatives(i - 1, *jac[0])
    derivatives(n - 1, *jac[-1])
    return Q, V, A
