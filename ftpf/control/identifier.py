"""RBF neural-network "identifier" of f(x) and g(x), eqs. (16)-(23).

One 1-N_c-1 RBF net per joint on the input q_i (docs/corrections.md#rbf-input): ``D_ij =
exp(-(q_i - c_j)^2 / (2 b^2))``, ``f_hat_i = sum_j Wf_ij D_ij`` and a diagonal
``g_hat = diag_i(sum_j Wg_ij D_ij)``. Weight laws (22)-(23):

``dWf_ij/dt = alpha_f k_deq m_i D_ij`` and ``dWg_ij/dt = alpha_g k_deq m_i D_ij (u_i + tau_ext_i - F_hat_i)``.

``g_mode`` (docs/corrections.md#g-hat): ``"adapt"`` (the paper; drives g_hat through zero),
``"frozen"`` (no update of Wg), ``"projected"`` (an update that takes g_hat_i out of
[g_min, g_max] is dropped for that joint) or ``"unit"`` (g_hat = 1, the ``ftc`` mode's: the
law's gain is then set by the critic alone, and the inertia by the gain scaling).

On a robot with nq != nv (continuous joints) the input is the tangent vector
``pin.difference(neutral, q)`` (the joint angles); the caller provides it.
"""

from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple

import numpy as np

from .._kernels.jit import kernel
from .config import G_MODES, IdentifierParams  # noqa: F401 - this module's API

__all__ = ["IdentifierParams", "IdentifierData", "IdentifierConstants", "GMode", "G_MODES", "activations",
           "estimates", "update"]


class GMode(IntEnum):
    """How the g_hat weights learn (the scenario's names, in the kernel)."""

    ADAPT = 0
    FROZEN = 1
    PROJECTED = 2
    UNIT = 3


class IdentifierConstants(NamedTuple):
    """The record the kernels read (see :class:`IdentifierParams`)."""

    centres: np.ndarray  # (N_c,)
    width: float
    alpha_f: float
    alpha_g: float
    g_mode: int          # a GMode
    g_min: float
    g_max: float


class IdentifierData(NamedTuple):
    """RBF weights Wf, Wg, each (nv, N_c); changed in place."""

    Wf: np.ndarray
    Wg: np.ndarray


@kernel
def activations(params, z, D):
    """D (nv, N_c): D_ij = exp(-(z_i - c_j)^2 / (2 b^2)), eq. (16)."""
    c, b = params.centres, params.width
    for i in range(z.shape[0]):
        for j in range(c.shape[0]):
            D[i, j] = np.exp(-((z[i] - c[j]) ** 2) / (2.0 * b * b))


@kernel
def estimates(params, data, D, f_hat, g_hat):
    """f_hat (nv,) and the diagonal of g_hat (nv,), eqs. (17)-(18) (g_hat = 1 in ``"unit"``)."""
    for i in range(D.shape[0]):
        sf = sg = 0.0
        for j in range(D.shape[1]):
            sf += data.Wf[i, j] * D[i, j]
            sg += data.Wg[i, j] * D[i, j]
        f_hat[i], g_hat[i] = sf, (1.0 if params.g_mode == GMode.UNIT else sg)


@kernel
def update(params, data, D, k_deq, m, u, tau_ext, F_hat, dt, Wg_new):
    """Explicit-Euler step of (22)-(23) on the weights; Wg_new (nv, N_c) is scratch."""
    Wf, Wg = data.Wf, data.Wg
    n, Nc = D.shape
    if not (params.g_mode == GMode.FROZEN or params.g_mode == GMode.UNIT or params.alpha_g == 0.0):
        for i in range(n):
            x = k_deq[i] * m[i] * (u[i] + tau_ext[i] - F_hat[i])
            so = sn = 0.0
            for j in range(Nc):
                Wg_new[i, j] = Wg[i, j] + dt * params.alpha_g * x * D[i, j]
                so += Wg[i, j] * D[i, j]
                sn += Wg_new[i, j] * D[i, j]
            out = (sn < params.g_min and sn < so) or (sn > params.g_max and sn > so)
            if not (params.g_mode == GMode.PROJECTED and out):
                for j in range(Nc):
                    Wg[i, j] = Wg_new[i, j]
    for i in range(n):
        km = k_deq[i] * m[i]
        for j in range(Nc):
            Wf[i, j] = Wf[i, j] + dt * params.alpha_f * km * D[i, j]
