"""The model-error identifier of the ftc mode (ftpf.control.regressor) in numpy: the filter H of the
body-torque columns, the recursive least squares on F_hat = H[Y] delta, the detection and
the isolated fault estimate, over the settings of ftpf.control.regressor.RegressorParams."""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def body_torques(model, data, q, v, a) -> np.ndarray:
    """(nv, nv): column i is the joint torque of body i's own motion on ``model`` (the
    regressor's block of body i times its inertial parameters), from Pinocchio's
    ``computeJointTorqueRegressor``; the columns sum to ``pin.rnea(model, data, q, v, a)``.
    The oracle of ``ftpf.model.chain.body_torques``."""
    n = model.njoints - 1
    Y = np.asarray(pin.computeJointTorqueRegressor(model, data, q, v, a)).reshape(model.nv, 10 * n)  # 1-D for nv = 1
    out = np.empty((model.nv, n))
    for i in range(n):
        out[:, i] = Y[:, 10 * i:10 * i + 10] @ model.inertias[i + 1].toDynamicParameters()
    return out


def update(p, s, Y, F_hat, *, dt) -> None:
    """One tick on the state s (delta, P, y, HY, t, t_detect, F_fault); Y the body torques at
    (q, v, a_d)."""
    if not p.enabled:
        s.F_fault = F_hat.copy()
        return
    y0 = s.y.copy()
    s.y = y0 + dt * (s.HY - Y - p.alpha2 * y0)
    s.HY = s.HY - dt * p.gamma_F * y0
    if s.t >= p.t_start and np.isnan(s.t_detect):
        for r in range(Y.shape[0]):
            phi = s.HY[r]
            e = F_hat[r] - phi @ s.delta
            Pphi = s.P @ phi
            den = 1.0 + phi @ Pphi
            s.delta = s.delta + Pphi * e / den
            s.P = s.P - np.outer(Pphi, Pphi) / den
    s.F_fault = F_hat - s.HY @ s.delta
    if s.t >= p.t_warmup and np.isnan(s.t_detect) and np.max(np.abs(s.F_fault)) > p.threshold:
        s.t_detect = s.t
    s.t = s.t + dt
