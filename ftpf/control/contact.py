"""What the force loops do about the surface they press on (docs/contact.md#the-surface-as-it-is):
measure its stiffness, and on a soft one slow the force integral or damp the normal motion, so
that their stability does not depend on the surface; and off the surface, let the integral
decay and damp the approach.

**Why.** A force loop with an integral of gain K_I (1/s: the force it commands grows by K_I
times the force error each second) against a compliant surface of stiffness k and damping d,
through the arm's effective mass m at the contact, closes
``m s^3 + (d + m b) s^2 + k s + K_I k = 0`` along the normal (b: a damping the controller adds).
It is stable when ``d / m + b > K_I``. A rigid surface has d / m = infinity; a soft, lightly
damped one does not (foam: 1e3 N/m, damping ratio 0.1, on paper A d / m = 13 /s), against the
integral gains that hold the paper's force accuracy on a rigid one (the ftc mode's K_I is
200 /s).

**The stiffness it measures.** ``k_hat = LP(f_c) / LP(Phi(q))``: the measured force over the
penetration of the controller's rigid surface model, both through a 2 Hz low-pass
(:data:`ESTIMATE_CUTOFF`), gives the contact's frequency ``w_hat^2 = k_hat / Lam_hat``, with
``Lam_hat = (J M_hat^-1 J^T)^-1`` the controller's own model of the inertia at the contact. A
rigid surface (no penetration) reads as infinitely fast.

Two ways to use it, each a setting of its own:

* **The integral's schedule** (``integral_corner`` w_i): the integral runs at the rate
  ``min(1, w_hat / w_i)`` of its own. With ``d / m = 2 zeta w`` the loop is stable when
  ``2 zeta w > K_I min(1, w / w_i)``, that is for every surface whose damping ratio is above
  ``K_I / (2 w_i)``, however stiff: w_i = 1500 rad/s and K_I = 200 /s hold ``zeta > 0.067``.
  It adds no signal, so no noise; a soft surface gets a slower force loop.
* **The normal damping** (``rate`` b, ``corner`` w_s): ``u -= J^T Lam_hat (b_r J v)`` with
  ``b_r = b / (1 + (w_hat / w_s)^8)``: all of b on a surface slower than w_s, none on a rigid
  one. It keeps the force loop's speed on a soft surface, but feeds the velocity noise into the
  force there (q 1e-4 rad, v 1e-3 rad/s: the ftc mode's force error on paper B at 1e5 N/m went
  from 0.044 to 1.0 N).

**Off the surface** (the measured force below ``lost`` times f_d: an edge, a retracting
surface, a bounce) a force integral only winds up: it drives the force error of a contact
that is not there, and the tool meets the surface again at the speed it gathered.
:func:`read_contact` marks such rows. The laws then let their integrals decay to 0 (time
constant :data:`FLIGHT_LEAK`, :func:`leak`): an integral merely held would keep what the
last impact's force spike wound into it, and hold the tool off the surface for good. The
approach is damped at ``flight_rate`` b_f, so that the push that is left, f_d, brings the tool
back at about f_d / (Lam b_f) (0.08 m/s on paper B at 500 /s).

The kernels are shared by the ADP law (:mod:`.adp`) and the baseline (:mod:`.baseline`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._kernels.jit import kernel

__all__ = ["ContactConstants", "ContactData", "contact_constants", "read_contact", "integral_scale", "leak",
           "normal_damping", "needs_inertia", "ESTIMATE_CUTOFF", "FLIGHT_LEAK"]


#: Hz, the low-pass of the force and the penetration whose ratio is the stiffness estimate
ESTIMATE_CUTOFF = 2.0
#: s, the time constant of a force integral's decay while the tool is off the surface (a
#: bounce of a few ticks leaves it nearly whole)
FLIGHT_LEAK = 0.05


class ContactConstants(NamedTuple):
    """The constants of the kernels (rad/s for the corners; 0 turns each part off): the normal
    damping's rate b (1/s) and corner w_s, the integral schedule's corner w_i, the estimate's
    low-pass, ``lost`` (the share of f_d below which a row's contact is lost) and the approach's
    damping rate off the surface (1/s)."""

    rate: float
    corner: float
    integral_corner: float
    omega_k: float
    lost: float
    flight_rate: float


class ContactData(NamedTuple):
    """Changed in place, each (k,): the filtered force and penetration of the stiffness
    estimate, the damping's rate at the last tick (1/s), 1 for a row off the surface, and the
    integral's rate at the last tick (a share of its own)."""

    f_bar: np.ndarray
    d_bar: np.ndarray
    rate: np.ndarray
    flight: np.ndarray
    scale: np.ndarray

    @classmethod
    def create(cls, k: int) -> "ContactData":
        return cls(np.zeros(k), np.zeros(k), np.zeros(k), np.zeros(k), np.ones(k))


def contact_constants(*, rate: float = 0.0, corner: float = 0.0, integral_corner: float = 0.0, lost: float = 0.0,
                      flight_rate: float = 0.0) -> ContactConstants:
    """The record from the settings: rates in 1/s, corners in Hz, ``lost`` a share of f_d (all
    checked by the caller's settings, nonnegative; 0 turns a part off)."""
    tau = 2.0 * math.pi
    return ContactConstants(float(rate), tau * float(corner), tau * float(integral_corner), tau * ESTIMATE_CUTOFF,
                            float(lost), float(flight_rate))


@kernel(inline=True)
def needs_inertia(params):
    """Whether the kernels read Lam_hat (the laws compute it then)."""
    return params.rate > 0.0 or params.integral_corner > 0.0 or params.flight_rate > 0.0


@kernel
def read_contact(params, data, f_c, f_d, phi, dt):
    """This tick's measurements into the estimate's low-passes (backward Euler) and the flight
    flags: each row off the surface (``data.flight``) when its measured force is below
    ``lost`` f_d (rows with f_d > 0 only). ``phi`` (k,) is the controller's Phi(q). Returns
    whether any row is off the surface."""
    ak = params.omega_k * dt / (1.0 + params.omega_k * dt)
    any_off = False
    for r in range(f_c.shape[0]):
        data.f_bar[r] += ak * (f_c[r] - data.f_bar[r])
        data.d_bar[r] += ak * (phi[r] - data.d_bar[r])
        off = params.lost > 0.0 and f_d[r] > 0.0 and f_c[r] < params.lost * f_d[r]
        data.flight[r] = 1.0 if off else 0.0
        any_off = any_off or off
    return any_off


@kernel
def _frequency_squared(data, Lam, r):
    """w_hat^2 of row r (rad^2/s^2), or -1 for a surface that reads as rigid (no penetration,
    no force, or no normal direction)."""
    den = Lam[r, r] * data.d_bar[r]
    if not (math.isfinite(Lam[r, r]) and den > 0.0 and data.f_bar[r] > 0.0):
        return -1.0
    return data.f_bar[r] / den


@kernel
def integral_scale(params, data, Lam):
    """The share of its own rate the force integral runs at this tick (:func:`read_contact`
    first): ``min(1, w_hat / w_i)`` over the rows, 1 on a rigid surface or without a schedule."""
    s = 1.0
    for r in range(data.f_bar.shape[0]):
        x = 1.0
        if params.integral_corner > 0.0:
            w2 = _frequency_squared(data, Lam, r)
            if w2 >= 0.0:
                x = min(1.0, math.sqrt(w2) / params.integral_corner)
        data.scale[r] = x
        s = min(s, x)
    return s


@kernel
def leak(I, dt):
    """One tick of a force integral's decay off the surface: I (any length) *= 1 / (1 + dt / FLIGHT_LEAK)
    (backward Euler)."""
    g = 1.0 / (1.0 + dt / FLIGHT_LEAK)
    for r in range(I.shape[0]):
        I[r] *= g


@kernel
def normal_damping(params, data, J, v, Lam, u):
    """u (nv,) -= J^T Lam (b_r J v) (:func:`read_contact` first): b_r the flight rate for a row
    off the surface, else the scheduled rate ``b / (1 + (w_hat / w_s)^8)`` (none on a surface
    that reads as rigid; all of b with no corner). Lam (k, k) is the controller's
    ``(J M_hat^-1 J^T)^-1``."""
    k, n = J.shape[0], J.shape[1]
    any_rate = False
    for r in range(k):
        b = 0.0
        if not math.isfinite(Lam[r, r]):  # no normal direction (J = 0): nothing to damp
            b = 0.0
        elif data.flight[r] > 0.0:  # off the surface: the approach at f_d / (Lam b_f)
            b = params.flight_rate
        elif params.rate > 0.0:
            b = params.rate
            if params.corner > 0.0:
                w2 = _frequency_squared(data, Lam, r)
                if w2 < 0.0:
                    b = 0.0
                else:
                    x = w2 / (params.corner * params.corner)
                    x = x * x
                    b = b / (1.0 + x * x)
        data.rate[r] = b
        any_rate = any_rate or b > 0.0
    if not any_rate:
        return
    for q in range(k):  # row q's damping force b_q (J v)_q, through Lam onto every row r
        if data.rate[q] == 0.0:
            continue
        vq = 0.0
        for c in range(n):
            vq += J[q, c] * v[c]
        fq = data.rate[q] * vq
        for r in range(k):
            g = Lam[r, q] * fq
            for c in range(n):
                u[c] -= J[r, c] * g
