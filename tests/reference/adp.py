"""The ADP controller, law (40) composing the fusion, observer, identifier and critic, in
numpy and Pinocchio: the oracle of tests/control/test_laws.py. Its settings are ftpf's own (the
component Params that ftpf.control.adp.ADPController builds from ADPParams)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pinocchio as pin

from ftpf.control import adp as controllers
from ftpf.model.dynamics import symmetric_from_upper

from . import critic, fusion, identifier, observer, regressor
from .constraints import jacobian_derivative
from .contact import NormalDamping
from .regressor import body_torques


class ADPController:
    """The reference of ftpf.control.adp.ADPController (the same protocol)."""

    def __init__(self, robot, constraint, params: controllers.ADPParams):
        c = controllers.ADPController(robot, constraint, params)
        self.fusion, self.observer, self.identifier, self.critic = c.fusion, c.observer, c.identifier, c.critic
        self.regressor = c.regressor
        lim = np.asarray(robot.model.effortLimit, dtype=float)
        self._limit = np.where(np.isfinite(lim) & (lim > 0), lim, np.inf)  # the model's effort limits
        self.model, self.constraint, self.params, self.nv = robot.model, constraint, params, robot.nv
        self._q0 = pin.neutral(robot.model)
        self._gain = -self.fusion.k_deq / (2.0 * params.R)
        sw = params.switches
        self._damping = dict(rate=params.normal_damping if sw.normal_damping else 0.0,
                             corner=params.normal_damping_corner,
                             integral_corner=params.integral_corner if sw.integral_schedule else 0.0,
                             lost=params.contact_lost if sw.flight_hold else 0.0,
                             flight_rate=params.flight_damping if sw.flight_hold else 0.0, k=constraint.k)

    def create_data(self, q0, v0):
        d = SimpleNamespace(fusion=SimpleNamespace(I=self.fusion.create_data().I.copy()),
                            observer=SimpleNamespace(x1=np.array(q0, dtype=float), x2=np.array(v0, dtype=float),
                                                     F_hat=np.zeros(self.nv)),
                            identifier=SimpleNamespace(**self.identifier.create_data()._asdict()),
                            critic=SimpleNamespace(W=np.array(self.critic.W0)), pdata=self.model.createData(),
                            regressor=SimpleNamespace(delta=np.zeros(self.nv), P=self.regressor.p0 * np.eye(self.nv),
                                                      y=np.zeros((self.nv, self.nv)), HY=np.zeros((self.nv, self.nv)),
                                                      t=0.0, t_detect=np.nan,
                                                      F_fault=np.zeros(self.nv)),
                            damping=NormalDamping(**self._damping))
        return d

    def step(self, data, t, q, v, f_c, ref, *, dt):
        fu, model, sw = self.fusion, self.model, self.params.switches
        e = pin.difference(model, ref.q_d, q)
        de = v - ref.v_d
        if sw.observer_velocity:
            de = data.observer.x2 - ref.v_d
        cval = self.constraint.calc(data.pdata, q, v)
        J = cval.J
        Jdot = jacobian_derivative(self.constraint, data.pdata, model, q, v) if fu.force_integral == "scalar" else None
        M = symmetric_from_upper(pin.crba(model, data.pdata, q))
        flying = data.damping.read(f_c, ref.f_d, cval.phi, dt)
        step = dt * data.damping.scale(M, J)
        if flying:
            data.fusion.I = data.damping.leak(data.fusion.I, dt)
        elif sw.fresh_force:
            data.fusion.I = data.fusion.I + step * fusion.integral_rate(fu, J, f_c, ref.f_d)
        D = identifier.activations(self.identifier, pin.difference(model, self._q0, q))
        f_hat, g_hat = identifier.estimates(self.identifier, data.identifier, D)
        m_motion, m_force = fusion.deviation_parts(fu, data.fusion.I, e, de, J)
        W, F_hat = data.critic.W, data.observer.F_hat
        tau_ext = -(J.T @ f_c)
        e_tau = fusion.torque_error(fu, J, f_c, ref.f_d)
        v_motion, v_force = fusion.v_term_parts(fu, data.fusion.I, ref.a_d, de, e_tau, Jdot)
        P = critic.P_of_W(W, self.nv)
        learned = sw.motion_ff == "learned"
        comp = np.clip(data.regressor.F_fault if learned else F_hat, -self._limit, self._limit)  # compensated
        if self.params.gain_scaling == "inertia":  # z coordinates: dq = L^-T dz, L L^T = M / m_ref
            L = np.linalg.cholesky(M / self.params.m_ref)
            cov_z = np.linalg.solve(L, np.column_stack((m_force, tau_ext, F_hat, v_force, comp)))
            m_zm = L.T @ m_motion
            m_z = m_zm + cov_z[:, 0]
            ext_z, F_z = cov_z[:, 1], cov_z[:, 2]
            v_z = L.T @ v_motion + cov_z[:, 3]
            u_z = self._gain * g_hat * (P @ m_z)
            u = L @ u_z
            u_fb = u_z
            u_m = L @ (self._gain * g_hat * (P @ m_zm))
            if sw.fault_ff:
                u, u_z = u + comp, u_z + cov_z[:, 4]
        else:
            m_z, ext_z, F_z, v_z = m_motion + m_force, tau_ext, F_hat, v_motion + v_force
            u = u_fb = self._gain * g_hat * (P @ m_z)
            u_m = self._gain * g_hat * (P @ m_motion)
            if sw.fault_ff:
                u = u + comp
            u_z = u
        if sw.feedback_projection:  # u -= J^T Lam J M^-1 u_m
            MinvJt = np.linalg.solve(M, J.T)
            u = u - J.T @ (np.linalg.solve(J @ MinvJt, MinvJt.T @ u_m))
        if sw.critic_cost == "feedback":
            critic.update(self.critic, data.critic, m_z, u_fb, F_z, fu.k_deq * g_hat * u_fb, dt=dt)
        else:
            Mdot_a = fu.k_deq * (f_hat + g_hat * (u_z + ext_z) - g_hat * F_z) + v_z  # (25)
            critic.update(self.critic, data.critic, m_z, u_z, F_z, Mdot_a, dt=dt)
        identifier.update(self.identifier, data.identifier, D, m_z, fu.k_deq, u_z, ext_z, F_z, dt=dt)
        delta = data.regressor.delta
        Y = body_torques(model, data.pdata, q, v, ref.a_d)
        if sw.motion_ff != "none":
            u = u + Y @ ((1.0 + delta) if learned else np.ones(self.nv))
        if sw.contact_ff:
            u = u + J.T @ ref.f_d
        u = u + data.damping.torque(J, v, M)
        observer.update(self.observer, data.observer, model, data.pdata, q, v, u, tau_ext, dt=dt, f_hat=f_hat,
                        g_hat=g_hat)
        regressor.update(self.regressor, data.regressor, Y, data.observer.F_hat, dt=dt)
        if not sw.fresh_force and not flying:
            data.fusion.I = data.fusion.I + step * fusion.integral_rate(fu, J, f_c, ref.f_d)
        return u
