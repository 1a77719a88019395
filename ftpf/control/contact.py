"""What the force loops do about the surface they press on (docs/contact.md#normal-damping):
damp the motion normal to it, so that their stability does not depend on the surface, and
hold their force integrals while the tool is off it.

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

**Off the surface** (the measured force below ``lost`` times f_d: an edge, a retracting
surface, a bounce) a force integral only winds up: it drives the force error of a contact
that is not there, and the tool meets the surface again at the speed it gathered.
:func:`read_contact` marks such rows. The laws then let their integrals decay to 0 (time
constant :data:`FLIGHT_LEAK`, :func:`leak`): an integral merely held would keep what the
last impact's force spike wound into it, and hold the tool off the surface for good. The
damping takes its whole rate b, so that the push that is left, f_d, brings the tool back at
about f_d / (Lam b) (0.08 m/s on paper B).

The kernels are shared by the ADP law (:mod:`.adp`) and the baseline (:mod:`.baseline`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._kernels.jit import kernel

__all__ = ["ContactConstants", "ContactData", "contact_constants", "read_contact", "leak", "normal_damping",
           "FLIGHT_LEAK"]


#: Hz, the low-pass of the force and the penetration whose ratio is the stiffness estimate
ESTIMATE_CUTOFF = 2.0
#: s, the time constant of a force integral's decay while the tool is off the surface (a
#: bounce of a few ticks leaves it nearly whole)
FLIGHT_LEAK = 0.05


class ContactConstants(NamedTuple):
    """The constants of the kernels: the damping's rate b (1/s; 0: off), the schedule's corner
    w_s (rad/s; 0: no schedule), the estimate's low-pass (rad/s), and ``lost``, the share of
    f_d below which a row's contact is lost (0: never)."""

    rate: float
    corner: float
    omega_k: float
    lost: float


class ContactData(NamedTuple):
    """Changed in place: the filtered force and penetration (k,) of the stiffness estimate, the
    damping's rate at the last tick (k,: 1/s), and 1 for a row off the surface (k,)."""

    f_bar: np.ndarray
    d_bar: np.ndarray
    rate: np.ndarray
    flight: np.ndarray

    @classmethod
    def create(cls, k: int) -> "ContactData":
        return cls(np.zeros(k), np.zeros(k), np.zeros(k), np.zeros(k))


def contact_constants(rate: float, corner: float, lost: float) -> ContactConstants:
    """The record of a rate b (1/s), the schedule's corner (Hz, 0: none) and the share of f_d
    that marks a lost contact (0: never), all checked by the caller's settings (nonnegative)."""
    tau = 2.0 * math.pi
    return ContactConstants(float(rate), tau * float(corner), tau * ESTIMATE_CUTOFF, float(lost))


@kernel
def read_contact(params, data, f_c, f_d):
    """Mark each row off the surface (``data.flight``) when its measured force is below
    ``lost`` f_d (rows with f_d > 0 only); returns whether any row is."""
    any_off = False
    for r in range(f_c.shape[0]):
        off = params.lost > 0.0 and f_d[r] > 0.0 and f_c[r] < params.lost * f_d[r]
        data.flight[r] = 1.0 if off else 0.0
        any_off = any_off or off
    return any_off


@kernel
def leak(I, dt):
    """One tick of a force integral's decay off the surface: I (any length) *= 1 / (1 + dt / FLIGHT_LEAK)
    (backward Euler)."""
    g = 1.0 / (1.0 + dt / FLIGHT_LEAK)
    for r in range(I.shape[0]):
        I[r] *= g


@kernel
def normal_damping(params, data, J, v, phi, f_c, Lam, u, dt):
    """u (nv,) -= J^T Lam (b_r J v) with each row's scheduled rate b_r (all of b for a row off
    the surface, :func:`read_contact` first), after the estimate's low-passes (backward Euler)
    took this tick's f_c (k,) and penetration phi (k,: the controller's Phi(q)). Lam (k, k) is
    the controller's ``(J M_hat^-1 J^T)^-1``. Does nothing with b = 0."""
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
        elif data.flight[r] > 0.0:  # off the surface: all of b, the approach at f_d / (Lam b)
            b = params.rate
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
