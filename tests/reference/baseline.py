"""The robust hybrid baseline in numpy and Pinocchio: the oracle of tests/control/test_laws.py,
over the settings of ftpf.control.baseline.BaselineParams and its nominal model."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pinocchio as pin

from ftpf.control.baseline import BaselineParams
from ftpf.model.dynamics import symmetric_from_upper

from .contact import NormalDamping


class RobustHybridController:
    """The reference of ftpf.control.baseline.RobustHybridController (the same protocol)."""

    def __init__(self, robot, constraint, params: BaselineParams):
        self.constraint, self.params, self.k = constraint, params, constraint.k
        self.model = robot.model

    def create_data(self, q0, v0):
        return SimpleNamespace(I=np.zeros(self.k), pdata=self.model.createData(),
                               damping=NormalDamping(rate=self.params.normal_damping,
                                                     corner=self.params.normal_damping_corner,
                                                     integral_corner=self.params.integral_corner,
                                                     lost=self.params.contact_lost,
                                                     flight_rate=self.params.flight_damping
                                                     if self.params.contact_lost > 0.0 else 0.0, k=self.k))

    def step(self, data, t, q, v, f_c, ref, *, dt):
        p, model, d = self.params, self.model, data.pdata
        e = pin.difference(model, ref.q_d, q)
        de = v - ref.v_d
        s = de + p.Lambda * e
        M = symmetric_from_upper(pin.crba(model, d, q))
        h = pin.nonLinearEffects(model, d, q, v)
        feedback = p.K_s * s + p.k_r * np.clip(s / p.phi, -1.0, 1.0)
        if p.gain_scaling == "inertia":
            feedback = M @ feedback / p.m_ref
        tau_m = M @ (ref.a_d - p.Lambda * de) + h - feedback
        cval = self.constraint.calc(d, q, v)
        J = cval.J
        MinvJt = np.linalg.solve(M, J.T)
        Lam = np.linalg.inv(J @ MinvJt)
        Pc_tau = tau_m - J.T @ (Lam @ (MinvJt.T @ tau_m))  # P_c tau_m
        f_u = ref.f_d + Lam @ (MinvJt.T @ h - cval.Jdot_v) + p.k_i * data.I
        if data.damping.read(f_c, ref.f_d, cval.phi, dt):
            data.I = data.damping.leak(data.I, dt)
        else:
            data.I = data.I + dt * data.damping.scale(M, J) * (ref.f_d - f_c)
        return Pc_tau + J.T @ f_u + data.damping.torque(J, v, M)
