"""Plain-numpy reference of the baseline (the oracle of tests/test_kernels.py). The comparison controller: a "traditional robust position-force controller".

The paper compares with a robust controller it cites as [19] (a hypersonic-vehicle paper;
[20] is the likely intended one) without stating it. ftpf's baseline (docs/corrections.md#baseline):


* computed torque on a **nominal model** whose link masses are off (default x1.2, x0.8, ...
  alternating, configurable), ``tau_m = M_hat (a_d - Lambda de) + h_hat - K_s s - k_r sat(s / phi)``
  with the sliding variable ``s = de + Lambda e``;
* the motion torque projected with the dynamically consistent projector
  ``P_c = I - J^T (J M_hat^-1 J^T)^-1 J M_hat^-1`` (so it produces no normal acceleration);
* a contact force ``J^T f_u`` with ``f_u = f_d + Lambda_c (J M_hat^-1 h_hat - Jdot v) +
  k_i int(f_d - f_c)``: the desired force, the constraint force the nominal motion needs, and
  an integral of the force error;
* **no fault observer**: faults are rejected only by the sliding term and the integral.

It follows the controller protocol of :mod:`ftpf.controllers`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ftpf.dynamics import symmetric_from_upper
from ftpf.baselines import BaselineParams, nominal_model

__all__ = ["BaselineData", "RobustHybridController"]


@dataclass
class BaselineData:
    """The force integral (k,) and the controller's pin.Data."""

    I: np.ndarray
    pdata: pin.Data


class RobustHybridController:
    """Computed-torque + sliding-mode position control in the constraint's tangent space,
    with force feedforward and integral along J^T; no fault observer."""

    kind = "baseline"
    n_critic = 0

    def __init__(self, robot, constraint, params: BaselineParams = BaselineParams()):
        self.robot, self.constraint, self.params = robot, constraint, params
        self.model = nominal_model(robot.model, params.mass_error)
        self.nv, self.k = robot.nv, constraint.k

    def create_data(self, q0, v0) -> BaselineData:
        return BaselineData(I=np.zeros(self.k), pdata=self.model.createData())

    def step(self, data: BaselineData, t: float, q, v, f_c, ref, *, dt: float) -> np.ndarray:
        p, model, d = self.params, self.model, data.pdata
        e = pin.difference(model, ref.q_d, q)
        de = v - ref.v_d
        s = de + p.Lambda * e
        M = symmetric_from_upper(pin.crba(model, d, q))
        h = pin.nonLinearEffects(model, d, q, v)
        feedback = p.K_s * s + p.k_r * np.clip(s / p.phi, -1.0, 1.0)
        if p.gain_scaling == "inertia":  # the gains act on a joint of inertia m_ref
            feedback = M @ feedback / p.m_ref
        tau_m = M @ (ref.a_d - p.Lambda * de) + h - feedback
        cval = self.constraint.calc(d, q, v)
        J = cval.J
        MinvJt = np.linalg.solve(M, J.T)
        Lam = np.linalg.inv(J @ MinvJt)
        Pc_tau = tau_m - J.T @ (Lam @ (MinvJt.T @ tau_m))  # P_c tau_m (M symmetric)
        f_u = ref.f_d + Lam @ (MinvJt.T @ h - cval.Jdot_v) + p.k_i * data.I
        data.I = data.I + dt * (ref.f_d - f_c)
        return Pc_tau + J.T @ f_u

    def fault_estimate(self, data) -> np.ndarray:
        return np.full(self.nv, np.nan)

    def critic_weights(self, data) -> np.ndarray:
        return np.zeros(0)
