"""The diagnosis residual's per-sample terms by Pinocchio, a call per sample: the oracle of
``ftpf.analysis.momentum.terms``."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .regressor import body_torques


def sample_terms(model, q, v, acc, v_s, acc_s):
    """(M (T, n, n), b = C^T v - g (T, n), tau_body (T, n, n), tau_smooth (T, n, n)) on the
    ``pin.Model`` ``model``: CRBA, the Coriolis matrix, the generalized gravity and the
    joint-torque regressor times each body's parameters."""
    data = model.createData()
    T, n = v.shape
    M, b = np.empty((T, n, n)), np.empty((T, n))
    tau_body, tau_smooth = np.empty((T, n, n)), np.empty((T, n, n))
    for t in range(T):
        Mt = pin.crba(model, data, q[t])
        M[t] = np.triu(Mt) + np.triu(Mt, 1).T
        b[t] = pin.computeCoriolisMatrix(model, data, q[t], v[t]).T @ v[t] \
            - pin.computeGeneralizedGravity(model, data, q[t])
        tau_body[t] = body_torques(model, data, q[t], v[t], acc[t])
        tau_smooth[t] = body_torques(model, data, q[t], v_s[t], acc_s[t])
    return M, b, tau_body, tau_smooth
