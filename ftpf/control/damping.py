"""Damping of the motion normal to the contact: the term that makes a force loop's stability
independent of the surface it presses on (docs/contact.md#normal-damping).

A force loop with an integral of gain K_I (1/s: the force it commands grows by K_I times the
force error each second) against a compliant surface of stiffness k and damping d, through
the arm's effective mass m at the contact, closes ``m s^3 + (d + m b) s^2 + k s + K_I k = 0``
along the normal. It is stable when ``d / m + b > K_I``, whatever k is. On a rigid surface
d / m is infinite; on a soft, lightly damped one (foam: 1e3 N/m, damping ratio 0.1, on paper
A d / m = 13 /s) it is below the integral gains that hold the paper's force accuracy on a
rigid one (the ftc mode's K_I is 200 /s). The damping rate b supplies what the surface lacks:

    u -= J^T Lam_hat (b v_n),     v_n = J v

with ``Lam_hat = (J M_hat^-1 J^T)^-1`` the controller's own model of the inertia at the
contact (so b is a rate in 1/s, the same on every robot) and v_n = J v the measured normal
velocity.

A rigid surface needs none of it (J v = 0), and there the term would only feed the velocity
noise into the contact force. So the damping is scheduled on the surface it measures: the
stiffness ``k_hat = LP(f_c) / LP(Phi(q))`` (the measured force over the penetration of the
controller's rigid surface model, both through a 2 Hz low-pass) gives the contact's frequency
``w_hat^2 = k_hat / Lam_hat``, and the rate is ``b / (1 + (w_hat / w_s)^8)``: all of b on a
surface slower than the ``corner`` w_s, none on a rigid one (no penetration). With ``corner``
0 the rate is b everywhere.

The kernel is shared by the ADP law (:mod:`.adp`) and the baseline (:mod:`.baseline`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._kernels.jit import kernel

__all__ = ["DampingConstants", "DampingData", "damping_constants", "normal_damping"]


#: Hz, the low-pass of the force and the penetration whose ratio is the stiffness estimate
ESTIMATE_CUTOFF = 2.0


class DampingConstants(NamedTuple):
    """The constants of :func:`normal_damping`: the rate b (1/s; 0: off), the schedule's corner
    w_s (rad/s; 0: no schedule) and the estimate's low-pass (rad/s)."""

    rate: float
    corner: float
    omega_k: float


class DampingData(NamedTuple):
    """Changed in place: the filtered force and penetration (k,) of the stiffness estimate, and
    the rate of the last tick (k,: 1/s)."""

    f_bar: np.ndarray
    d_bar: np.ndarray
    rate: np.ndarray

    @classmethod
    def create(cls, k: int) -> "DampingData":
        return cls(np.zeros(k), np.zeros(k), np.zeros(k))


def damping_constants(rate: float, corner: float) -> DampingConstants:
    """The record of a rate b (1/s) and the schedule's corner (Hz, 0: none), both checked by the
    caller's settings (nonnegative)."""
    tau = 2.0 * math.pi
    return DampingConstants(float(rate), tau * float(corner), tau * ESTIMATE_CUTOFF)


@kernel
def normal_damping(params, data, J, v, phi, f_c, Lam, u, dt):
    """u (nv,) -= J^T Lam (b_r J v) with each row's scheduled rate b_r, after the estimate's
    low-passes (backward Euler) took this tick's f_c (k,) and penetration phi (k,: the
    controller's Phi(q)). Lam (k, k) is the controller's ``(J M_hat^-1 J^T)^-1``. Does nothing
    with b = 0."""
    if params.rate <= 0.0:
        return
    k, n = J.shape[0], J.shape[1]
    ak = params.omega_k * dt / (1.0 + params.omega_k * dt)
    for r in range(k):
        data.f_bar[r] += ak * (f_c[r] - data.f_bar[r])
        data.d_bar[r] += ak * (phi[r] - data.d_bar[r])
        b = params.rate
        if not math.isfinite(Lam[r, r]):  # no normal direction (J = 0): nothing to damp
            b = 0.0
        elif params.corner > 0.0:  # (w_hat / w_s)^2 = f / (Lam w_s^2 delta); no penetration: rigid
            den = Lam[r, r] * params.corner * params.corner * data.d_bar[r]
            if den <= 0.0 or data.f_bar[r] <= 0.0:
                b = 0.0
            else:
                x = data.f_bar[r] / den
                x = x * x
                b = b / (1.0 + x * x)
        data.rate[r] = b
    for c in range(n):
        s = 0.0
        for r in range(k):
            f = 0.0
            for q in range(k):
                if data.rate[q] == 0.0:
                    continue
                vq = 0.0
                for i in range(n):
                    vq += J[q, i] * v[i]
                f += Lam[r, q] * data.rate[q] * vq
            s += J[r, c] * f
        u[c] = u[c] - s
