"""Adaptive fault observer, eqs. (11)-(12), with the resolutions of
docs/corrections.md#observer-gain.

    dx1/dt = x2 + alpha1 (q - x1)
    dx2/dt = f(x_hat) + g(x_hat) (u + tau_ext - F_hat) + alpha2 (v - x2)
    dF_hat/dt = -Gamma_F g^T(x_hat) E2,     E2 = v - x2

``tau_ext = J^T lambda`` is the generalized contact force on the robot
(docs/corrections.md#contact-sign). The model ``f, g`` is the rigid-body model of the
observer's robot (``model="rigid"``: ``f + g tau = M^-1 (tau - h)`` with M and h at x_hat; the
paper's (11) writes the true f, g) or the RBF net's f_hat, g_hat (``model="nn"``). The
adaptation gain is the paper's ``Gamma_F = alpha_F I`` (``gain="paper"``) or
``Gamma_F = gamma_F M M^T`` (``gain="inertia"``), which makes ``dF_hat/dt = -gamma_F M(x1) E2``
and every direction obey s^2 + alpha2 s + gamma_F.

The kernel :func:`update` takes the model terms at the observer's state (M(x1), h(x1, x2),
computed by the caller: Pinocchio in the Python controller, the chain kernels in the compiled
loop) and the position innovation ``q - x1`` as a tangent vector (``pin.difference(x1, q)``);
it advances x2 and F_hat and leaves the tangent rate dx1/dt in ``work.dx1``, which the caller
integrates on the configuration manifold (``x1 <- x1 + dt dx1``, ``pin.integrate``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .._kernels.jit import kernel
from .._kernels.linalg import chol_solve_to, cholesky_to, mv_to
from .config import OBSERVER_GAINS, OBSERVER_MODELS, ObserverParams  # noqa: F401 - this module's API

__all__ = ["ObserverParams", "ObserverData", "ObserverConstants", "ObserverWork", "OBSERVER_GAINS",
           "OBSERVER_MODELS", "update"]


class ObserverConstants(NamedTuple):
    """The record the kernel reads (see :class:`ObserverParams`)."""

    alpha1: float
    alpha2: float
    alpha_F: float
    gamma_F: float
    inertia_gain: bool   # gain == "inertia"
    rigid_model: bool    # model == "rigid"


class ObserverData(NamedTuple):
    """Observer state: x1 (nq,), x2 (nv,), F_hat (nv,); changed in place."""

    x1: np.ndarray
    x2: np.ndarray
    F_hat: np.ndarray


class ObserverWork(NamedTuple):
    """Scratch of :func:`update`, and its output dx1 (nv,)."""

    E2: np.ndarray
    drive: np.ndarray
    acc: np.ndarray
    dF: np.ndarray
    rhs: np.ndarray
    dx1: np.ndarray
    L: np.ndarray   # (nv, nv)

    @classmethod
    def create(cls, nv: int) -> "ObserverWork":
        return cls(*(np.zeros(nv) for _ in range(6)), np.zeros((nv, nv)))


@kernel
def update(params, data, e_obs, v, u, tau_ext, M, h, f_hat, g_hat, dt, work):
    """Explicit-Euler step of (11)-(12) on x2 and F_hat, the rate dx1/dt into ``work.dx1``.

    ``e_obs`` = q - x1 (tangent, nv); ``M``, ``h`` the rigid model's M(x1) and h(x1, x2)
    (read only with ``rigid_model``); ``f_hat``, ``g_hat`` the RBF estimates (read only
    without)."""
    n = v.shape[0]
    x2, F = data.x2, data.F_hat
    E2, drive, acc, dF, rhs, dx1, L = work
    for c in range(n):
        E2[c] = v[c] - x2[c]
        drive[c] = u[c] + tau_ext[c] - F[c]
    if params.rigid_model:
        cholesky_to(M, L)
        for c in range(n):
            rhs[c] = drive[c] - h[c]
        chol_solve_to(L, rhs, acc)  # M^-1 (drive - h): the forward dynamics at x_hat
        if params.inertia_gain:
            mv_to(M, E2, dF)
            for c in range(n):
                dF[c] = -params.gamma_F * dF[c]
        else:
            chol_solve_to(L, E2, dF)
            for c in range(n):
                dF[c] = -params.alpha_F * dF[c]
    else:
        for c in range(n):
            acc[c] = f_hat[c] + g_hat[c] * drive[c]
            dF[c] = -(params.gamma_F / g_hat[c]) * E2[c] if params.inertia_gain \
                else -(params.alpha_F * g_hat[c]) * E2[c]
    for c in range(n):
        dx1[c] = x2[c] + params.alpha1 * e_obs[c]
        x2[c] += dt * (acc[c] + params.alpha2 * E2[c])
        F[c] += dt * dF[c]
