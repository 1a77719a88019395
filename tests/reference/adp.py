"""Plain-numpy reference of the ADP controller (the oracle of tests/test_kernels.py): control
law (40) composing the fusion
m_a (fusion.py), the fault observer (observer.py), the RBF identifier (identifier.py) and the
critic (critic.py); and the controller protocol the closed loop uses.

Protocol (shared with :class:`ftpf.baselines.RobustHybridController`)::

    data = controller.create_data(q0, v0)
    u = controller.step(data, t, q, v, f_c, ref, dt=Tc)   # torque for the next period; the
                                                          # controller's states advance by Tc
    controller.fault_estimate(data)  # (nv,), NaN without an observer
    controller.critic_weights(data)  # (N,), empty without a critic

A controller sees only the measurements q, v, f_c, the reference and its own models (a
nominal robot model and the known environment); it never sees the simulator.

Modes (docs/corrections.md): ``"paper"`` is the equations as printed (with the dimension resolutions of
what the paper leaves open); ``"corrected"`` turns on ftpf's minimal corrections, each a named
switch of :class:`ADPSwitches` .
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from . import critic as critic_mod
from ftpf.dynamics import symmetric_from_upper
from ftpf.controllers import ADPParams
from ftpf.errors import ScenarioError
from .fusion import FusionData, FusionParams
from .identifier import IdentifierData, IdentifierParams
from .observer import ObserverData, ObserverParams

__all__ = ["ADPData", "ADPController"]


@dataclass
class ADPData:
    """Mutable state of the ADP controller: its children's data and its own pin.Data."""

    fusion: FusionData
    observer: ObserverData
    identifier: IdentifierData
    critic: critic_mod.CriticData
    pdata: pin.Data
    m: np.ndarray  # last m_a, for telemetry


class ADPController:
    """Control law (40): ``u = -(k_deq / 2) R^-1 g_hat^T grad_sigma(m_a)^T W_K``.

    Parameters
    ----------
    robot : Robot
        The controller's model of the robot (for the rigid-body observer and sizes).
    constraint : Constraint
        The known environment (J_Phi, and Jdot for the scalar force integral).
    params : ADPParams
    """

    kind = "adp"

    def __init__(self, robot, constraint, params: ADPParams = ADPParams()):
        self.robot, self.model = robot, robot.model
        self.constraint = constraint
        self.params = params
        nv, k = robot.nv, constraint.k
        sw = params.switches
        self.nv, self.k = nv, k
        self.fusion = FusionParams.make(nv, k, k_deq=params.k_deq, k_eq=params.k_eq, k_tau=params.k_tau,
                                        force_integral=sw.force_integral, contact_sign=sw.contact_sign)
        self.observer = ObserverParams(alpha1=params.alpha1, alpha2=params.alpha2, gain=sw.observer_gain,
                                       alpha_F=params.alpha_F, gamma_F=params.gamma_F, model=sw.observer_model)
        self.identifier = IdentifierParams(nv=nv, centres=params.centres, width=params.width,
                                           alpha_f=params.alpha_f, alpha_g=params.alpha_g, g_mode=sw.g_hat,
                                           g_min=params.g_min, g_max=params.g_max)
        self.critic = critic_mod.CriticParams(n=nv, Q=params.Q, R=params.R, rho=params.rho,
                                              alpha_K=params.alpha_K, W0=tuple(params.W0),
                                              projection=sw.critic_band, p_min=params.p_min,
                                              p_max=params.p_max)
        self.n_critic = critic_mod.basis_size(nv)
        self.nq_is_nv = robot.nq == robot.nv  # RBF inputs: q_i, or the tangent coordinates
        self._q0 = pin.neutral(robot.model)
        self._gain = -self.fusion.k_deq / (2.0 * params.R)
        if params.gain_scaling not in ("none", "inertia") or not params.m_ref > 0:
            raise ScenarioError(f"gain_scaling '{params.gain_scaling}' with m_ref = {params.m_ref}",
                                where="ADP controller", hint="gain_scaling is 'none' or 'inertia', m_ref > 0 kg·m^2")

    def create_data(self, q0, v0) -> ADPData:
        return ADPData(fusion=self.fusion.create_data(), observer=self.observer.create_data(q0, v0),
                       identifier=self.identifier.create_data(), critic=self.critic.create_data(),
                       pdata=self.model.createData(), m=np.zeros(self.nv))

    def step(self, data: ADPData, t: float, q, v, f_c, ref, *, dt: float) -> np.ndarray:
        """One control tick (docs/corrections.md): the torque u, then an explicit-Euler update of every state."""
        fu, model = self.fusion, self.model
        e = pin.difference(model, ref.q_d, q)
        de = v - ref.v_d
        cval = self.constraint.calc(data.pdata, q, v)
        J = cval.J
        Jdot = (self.constraint.jacobian_derivative(data.pdata, model, q, v)
                if fu.force_integral == "scalar" else None)
        D = self.identifier.activations(q if self.nq_is_nv else pin.difference(model, self._q0, q))
        f_hat, g_hat = self.identifier.estimates(data.identifier, D)
        m_motion, m_force = fu.deviation_parts(data.fusion, e, de, J)
        m = m_motion + m_force
        W = data.critic.W
        F_hat = data.observer.F_hat
        tau_ext = -(J.T @ f_c)  # J^T lambda: the contact force on the robot
        e_tau = fu.torque_error(J, f_c, ref.f_d)
        v_motion, v_force = fu.v_term_parts(data.fusion, ref.a_d, de, e_tau, Jdot)
        if self.params.gain_scaling == "inertia":
            # docs/corrections.md: the law works in inertia-normalised coordinates z, dq = L^-T dz with
            # L L^T = M_hat(q) / m_ref, in which every direction has the inertia m_ref. Vectors
            # (e, de, a_d) map by L^T, covectors (torques, J^T I) by L^-1, so m_z =
            # L^T m_motion + L^-1 m_force, and the torque is u = L u_z. The motion feedback is
            # then passive (v^T u is a quadratic form in L^T v) and the force loop has the gain
            # of a joint of inertia m_ref, whatever the robot's inertia.
            L = np.linalg.cholesky(symmetric_from_upper(pin.crba(model, data.pdata, q)) / self.params.m_ref)
            cov_z = np.linalg.solve(L, np.column_stack((m_force, tau_ext, F_hat, v_force)))
            m_z = L.T @ m_motion + cov_z[:, 0]
            ext_z, F_z = cov_z[:, 1], cov_z[:, 2]
            v_z = L.T @ v_motion + cov_z[:, 3]
            u_z = self._gain * g_hat * (critic_mod.P_of_W(W, self.nv) @ m_z)  # (40) in z
            u = L @ u_z
            if self.params.switches.fault_ff:
                u, u_z = u + F_hat, u_z + F_z
        else:
            m_z, ext_z, F_z, v_z = m, tau_ext, F_hat, v_motion + v_force
            u = u_z = self._gain * g_hat * (critic_mod.P_of_W(W, self.nv) @ m)  # (40)
            if self.params.switches.fault_ff:
                u = u_z = u + F_hat
        Mdot_a = fu.k_deq * (f_hat + g_hat * (u_z + ext_z) - g_hat * F_z) + v_z  # (25)
        critic_mod.update(self.critic, data.critic, m_z, u_z, F_z, Mdot_a, dt=dt)  # (34)-(35)
        self.identifier.update(data.identifier, D, m_z, fu.k_deq, u_z, ext_z, F_z, dt=dt)  # (22)-(23)
        self.observer.update(data.observer, model, data.pdata, q, v, u, tau_ext, dt=dt,
                             f_hat=f_hat, g_hat=g_hat)  # (11)-(12)
        data.fusion.I = data.fusion.I + dt * fu.integral_rate(J, f_c, ref.f_d)
        data.m = m
        return u

    def fault_estimate(self, data: ADPData) -> np.ndarray:
        return data.observer.F_hat.copy()

    def critic_weights(self, data: ADPData) -> np.ndarray:
        return data.critic.W.copy()
