"""The model-error identifier of the ``ftc`` mode: a scale of each body's inertial parameters,
fitted through the joint-torque regressor before the fault and frozen when a fault is
detected, so that the fault observer's residual after the fault is the fault.

The controller's nominal model is the plant's with each body's inertial parameters pi_i off
by a factor (the fair protocol: masses and rotational inertias x1.2, x0.8, ...). The
inverse dynamics is linear in the parameters, ``tau = Y(q, v, a) pi`` (Pinocchio's
``computeJointTorqueRegressor``, 10 parameters per body), so with pi_i = (1 + delta_i) pi_nom,i

    tau = sum_i (1 + delta_i) Y_i(q, v, a),     Y_i = Y_block_i(q, v, a) pi_nom,i,

where the column Y_i (nv,) is the joint torque of body i's own motion on the nominal model
(``ftpf.model.chain.body_torques``, which both backends call; ``tests/reference/regressor.py``
forms it from Pinocchio's regressor to test it). The
observer on the nominal model (``ftpf.control.observer``, inertia gain) estimates the lumped
disturbance ``d = F_a + Y delta`` through ``H(s) = gamma_F / (s^2 + alpha2 s + gamma_F)``
in every direction: F_hat ~ H[F_a] + H[Y] delta. The identifier

1. filters the columns Y_i(q, v, a_d) through the same H, in the observer's own discrete
   form (explicit Euler of ``dy/dt = HY - Y - alpha2 y``, ``dHY/dt = -gamma_F y``). The
   columns are those of the motion feedforward, at the reference acceleration a_d rather
   than the measured one: the same body torques serve both, and a_d carries no measurement
   noise (an acceleration from differenced velocities does, 1.4 rad/s^2 for a 1e-3 rad/s
   velocity noise at 1 kHz). The error this makes, M_i (a - a_d) delta_i, is that of the
   tracking, which the feedforward keeps small;
2. fits delta by recursive least squares (one scalar update per joint row, prior delta = 0
   with variance ``p0``, so that an unexcited direction keeps the nominal value) on
   ``F_hat = H[Y] delta`` from ``t_start``;
3. from ``t_warmup``, declares a fault when ``max_j |F_hat - H[Y] delta|_j > threshold``
   and freezes delta from then on (a fit that kept running would learn the part of a slow
   fault that is collinear with the regressor over a finite window);
4. gives the isolated fault estimate ``F_fault = F_hat - H[Y] delta``.

What is learned is delta, the scale of each body's nominal parameters: an error of mass and
rotational inertia together (the fair protocol's, a wrong density or a uniformly scaled
link). A centre-of-mass shift or a payload is not in its span; its torque stays in F_hat (the
controller still compensates it through F_hat; only the isolation degrades). Only the
combinations the motion excites are learned: a body whose torque is held by the constraint
keeps its prior.

A fault smaller than ``threshold`` (or one that ramps in so slowly that the residual never
crosses it) is never detected: the fit keeps running and absorbs the part of it that the
regressor can explain, so ``F_fault`` under-reports it. The control law compensates F_hat
as a whole with the nominal feedforward, so control is unaffected; with the learned
feedforward the absorbed part is compensated by the feedforward instead. ``detected``
(the time of detection, NaN when none) says which case a run is in.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .._kernels.jit import kernel
from .config import RegressorParams  # noqa: F401 - this module's API

__all__ = ["RegressorParams", "RegressorConstants", "RegressorData", "update"]


class RegressorConstants(NamedTuple):
    """The record the kernel reads (see :class:`RegressorParams`)."""

    enabled: bool
    t_start: float     # s
    t_warmup: float    # s
    threshold: float   # N·m
    p0: float          # prior variance of each delta_i
    alpha2: float      # 1/s, the observer's velocity gain (H's damping)
    gamma_F: float     # 1/s^2, the observer's inertia-scaled gain (H's stiffness)


class RegressorData(NamedTuple):
    """The identifier's state, changed in place: delta (nv,), P (nv, nv) the fit's covariance,
    y and HY (nv, nv) the filter of the regressor columns, clock (2,) = (t since the start, t
    of detection or NaN), F_fault (nv,) the isolated fault estimate."""

    delta: np.ndarray
    P: np.ndarray
    y: np.ndarray
    HY: np.ndarray
    clock: np.ndarray
    F_fault: np.ndarray


@kernel
def update(params, data, Y, F_hat, dt, Pphi):
    """One tick: filter the regressor columns Y (nv, nv) at (q, v, a_d) through H, fit delta
    while no fault is detected (from t_start), test the residual (from t_warmup), and write
    F_fault = F_hat - H[Y] delta. F_hat is the observer's estimate after this tick's update;
    Pphi (nv,) is scratch."""
    n = F_hat.shape[0]
    d, P, y, HY, clock, F = data.delta, data.P, data.y, data.HY, data.clock, data.F_fault
    if not params.enabled:
        for c in range(n):
            F[c] = F_hat[c]
        return
    a2, g = params.alpha2, params.gamma_F
    for r in range(n):
        for c in range(n):
            y0 = y[r, c]
            y[r, c] = y0 + dt * (HY[r, c] - Y[r, c] - a2 * y0)
            HY[r, c] = HY[r, c] - dt * g * y0
    t = clock[0]
    fitting = t >= params.t_start and np.isnan(clock[1])
    if fitting:
        for r in range(n):  # one scalar RLS update per joint row
            e = F_hat[r]
            for c in range(n):
                e -= HY[r, c] * d[c]
            den = 1.0
            for i in range(n):
                s = 0.0
                for j in range(n):
                    s += P[i, j] * HY[r, j]
                Pphi[i] = s
                den += HY[r, i] * s
            for i in range(n):
                d[i] += Pphi[i] * e / den
            for i in range(n):
                for j in range(n):
                    P[i, j] -= Pphi[i] * Pphi[j] / den
    worst = 0.0
    for r in range(n):
        s = F_hat[r]
        for c in range(n):
            s -= HY[r, c] * d[c]
        F[r] = s
        worst = max(worst, abs(s))
    if t >= params.t_warmup and np.isnan(clock[1]) and worst > params.threshold:
        clock[1] = t
    clock[0] = t + dt
