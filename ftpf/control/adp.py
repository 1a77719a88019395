"""The ADP fault-tolerant position-force controller: control law (40) composing the fusion
m_a (fusion.py), the fault observer (observer.py), the RBF identifier (identifier.py) and the
critic (critic.py); and the controller protocol the closed loop uses.

Protocol (shared with :class:`ftpf.control.baseline.RobustHybridController`)::

    data = controller.create_data(q0, v0)
    u = controller.step(data, t, q, v, f_c, ref, dt=Tc)   # torque for the next period; the
                                                          # controller's states advance by Tc
    controller.fault_estimate(data)  # (nv,), NaN without an observer
    controller.critic_weights(data)  # (N,), empty without a critic

A controller sees only the measurements q, v, f_c, the reference and its own models (a
nominal robot model and the known environment); it never sees the simulator.

The law is one allocation-free kernel, :func:`law`, over named records: the constants
(:class:`ADPConstants`), the states (:class:`ADPState`), what it reads at a tick
(:class:`ADPInputs`: the measurements in tangent coordinates and the model terms) and its
scratch (:class:`ADPWork`). :meth:`ADPController.step` fills the inputs from Pinocchio; the
compiled loop (``ftpf.compiled``) fills the same record from its own chain kernels and calls
the same :func:`law`.

Modes (docs/corrections.md): ``"paper"`` is the equations as printed (with the resolutions
of what the paper leaves open); ``"corrected"`` turns on ftpf's minimal corrections, each a
named switch of :class:`ADPSwitches`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from .._kernels.jit import kernel
from .._kernels.linalg import cholesky_to, mtv_to, mv_to, solve_lower_to
from ..errors import ScenarioError
from ..model.chain import body_torques, chain_arrays, chain_data, unsupported_joint
from ..model.dynamics import effort_limit, symmetric_from_upper
from ..plant.constraints import constraint_inertia, project_tangent
from . import critic as critic_mod
from . import contact as contact_mod
from . import fusion as fusion_mod
from . import identifier as identifier_mod
from . import observer as observer_mod
from . import regressor as regressor_mod
from .config import (  # noqa: F401 - this module's API
    GAIN_SCALINGS,
    MODES,
    MOTION_FF,
    ADPParams,
    ADPSwitches,
    switches_for_mode,
)
from .fusion import FusionParams
from .identifier import IdentifierParams
from .observer import ObserverParams, ObserverWork
from .regressor import RegressorConstants, RegressorData

__all__ = ["ADPSwitches", "ADPParams", "GAIN_SCALINGS", "ControllerData", "ADPController", "MODES", "switches_for_mode",
           "ADPConstants", "ADPState", "ADPInputs", "ADPWork", "law", "needs_mass_matrix", "needs_body_torques"]




class ADPConstants(NamedTuple):
    """The constants the kernel :func:`law` reads."""

    fusion: fusion_mod.FusionConstants
    observer: observer_mod.ObserverConstants
    identifier: identifier_mod.IdentifierConstants
    critic: critic_mod.CriticConstants
    inertia_scaling: bool   # gain_scaling == "inertia"
    m_ref: float            # kg·m^2
    fault_ff: bool          # add F_hat to the torque
    regressor: RegressorConstants
    motion_ff: int          # 0 none, 1 nominal, 2 learned
    contact_ff: bool
    fresh_force: bool
    critic_feedback: bool   # critic_cost == "feedback"
    projection: bool        # feedback_projection
    observer_velocity: bool  # de = x2 - v_d in the motion feedback
    comp_limit: np.ndarray   # (nv,) N·m, the bound of the fault compensation (the model's effort limits)
    contact: contact_mod.ContactConstants  # the surface's handling (ftpf.control.contact; 0 without its switches)


class ADPState(NamedTuple):
    """The controller's states, changed in place by :func:`law` (x1 by the caller)."""

    fusion: fusion_mod.FusionData
    observer: observer_mod.ObserverData
    identifier: identifier_mod.IdentifierData
    critic: critic_mod.CriticData
    regressor: RegressorData   # also holds the fault estimate the controller reports (F_fault)
    contact: contact_mod.ContactData  # the stiffness estimate, the flight flags


class ADPInputs(NamedTuple):
    """What :func:`law` reads at one tick, filled by the backend: the measurements in tangent
    coordinates and the controller's model terms (its nominal robot, the known environment).

    Shapes: nv vectors, k-vectors for forces, (k, nv) Jacobians, (nv, nv) matrices."""

    e: np.ndarray       # q - q_d (pin.difference(q_d, q))
    de: np.ndarray      # v - v_d
    v: np.ndarray       # the measured velocity
    a_d: np.ndarray     # the reference acceleration
    z: np.ndarray       # the RBF input: q - neutral (the joint coordinates)
    e_obs: np.ndarray   # q - x1, the observer's position innovation
    f_c: np.ndarray     # the measured contact force (k,)
    f_d: np.ndarray     # the desired contact force (k,)
    J: np.ndarray       # J_Phi(q)
    Jdot: np.ndarray    # dJ_Phi/dt along v (read with the scalar force integral)
    phi: np.ndarray     # Phi(q) (k,): the penetration of the rigid surface model (the stiffness estimate)
    M: np.ndarray       # M_hat(q) (read with the inertia gain scaling)
    M_obs: np.ndarray   # M_hat(x1) (read by the rigid observer)
    h_obs: np.ndarray   # h_hat(x1, x2) = C v + G at the observer's state (rigid observer)
    Y_ff: np.ndarray    # (nv, nv) body torques of the nominal model at (q, v, a_d) (motion_ff, model_error)

    @classmethod
    def create(cls, nv: int, k: int) -> "ADPInputs":
        vec = [np.zeros(nv) for _ in range(6)]
        return cls(*vec, np.zeros(k), np.zeros(k), np.zeros((k, nv)), np.zeros((k, nv)), np.zeros(k),
                   np.zeros((nv, nv)), np.zeros((nv, nv)), np.zeros(nv), np.zeros((nv, nv)))


class ADPWork(NamedTuple):
    """Scratch of :func:`law` (allocated once; nothing in it survives a tick)."""

    observer: ObserverWork
    critic: critic_mod.CriticWork
    D: np.ndarray        # (nv, N_c) RBF activations
    Wg_new: np.ndarray   # (nv, N_c)
    f_hat: np.ndarray
    g_hat: np.ndarray
    m_motion: np.ndarray
    m_force: np.ndarray
    tau_ext: np.ndarray
    e_tau: np.ndarray
    v_motion: np.ndarray
    v_force: np.ndarray
    m_z: np.ndarray
    ext_z: np.ndarray
    F_z: np.ndarray
    v_z: np.ndarray
    u_z: np.ndarray
    Mdot_a: np.ndarray
    t1: np.ndarray
    P: np.ndarray        # (nv, nv) P(W_K)
    L: np.ndarray        # (nv, nv) Cholesky factor of M_hat(q) / m_ref
    Ms: np.ndarray       # (nv, nv) M_hat(q) / m_ref
    u_fb: np.ndarray     # (nv,) the feedback torque (in z)
    m_zm: np.ndarray     # (nv,) the motion part of m_z
    u_m: np.ndarray      # (nv,) the motion part of the feedback torque
    comp: np.ndarray     # (nv,) the compensated fault
    Pphi: np.ndarray     # (nv,)
    Lc: np.ndarray       # (nv, nv) Cholesky factor of M_hat(q) (projection)
    MinvJt: np.ndarray   # (k, nv)
    A: np.ndarray        # (k, k)
    LA: np.ndarray       # (k, k)
    Lam: np.ndarray      # (k, k)
    y1: np.ndarray       # (k,)
    proj: np.ndarray     # (k,)
    de: np.ndarray       # (nv,) the velocity error the law reads

    @classmethod
    def create(cls, nv: int, n_centres: int, k: int = 1) -> "ADPWork":
        return cls(ObserverWork.create(nv), critic_mod.CriticWork.create(nv), np.zeros((nv, n_centres)),
                   np.zeros((nv, n_centres)), *(np.zeros(nv) for _ in range(15)),
                   *(np.zeros((nv, nv)) for _ in range(3)), *(np.zeros(nv) for _ in range(5)), np.zeros((nv, nv)),
                   np.zeros((k, nv)), *(np.zeros((k, k)) for _ in range(3)), np.zeros(k), np.zeros(k), np.zeros(nv))


@kernel(inline=True)  # over the law's large record: a call that is not inlined passes all of it
def needs_mass_matrix(params):
    """Whether the law reads M_hat(q) (``ADPInputs.M``): the inertia scaling, the projected
    feedback or the surface's handling (``ftpf.control.contact``). Both backends ask it (the
    Python controller once, through ``py_func``)."""
    return params.inertia_scaling or params.projection or contact_mod.needs_inertia(params.contact)


@kernel(inline=True)
def needs_body_torques(params):
    """Whether the law reads the body torques at (q, v, a_d) (``ADPInputs.Y_ff``,
    :func:`ftpf.model.chain.body_torques`): the motion feedforward or the model-error
    identifier. Both backends ask it."""
    return params.motion_ff > 0 or params.regressor.enabled


@kernel
def law(params, data, inp, work, u, dt):
    """One control tick: the torque of law (40) into u (nv,), then an explicit-Euler step of
    every state (the force integral, the critic (34)-(35), the identifier (22)-(23), the
    observer (11)-(12), the model-error identifier); the observer's dx1 is left in
    ``work.observer.dx1`` for the caller to integrate on the configuration manifold.

    (40): ``u = -(k_deq / 2) R^-1 g_hat P(W_K) m_a`` (P(W) m = grad_sigma(m)^T W).

    With ``inertia_scaling`` (docs/corrections.md#inertia-scaling) the law works in
    inertia-normalised coordinates z, dq = L^-T dz with L L^T = M_hat(q) / m_ref, in which every
    direction has the inertia m_ref. Vectors (e, de, a_d) map by L^T, covectors (torques,
    J^T I) by L^-1, so m_z = L^T m_motion + L^-1 m_force, and the torque is u = L u_z. The motion
    feedback is then passive (v^T u is a quadratic form in L^T v) and the force loop has the
    gain of a joint of inertia m_ref, whatever the robot's inertia.

    The ``ftc`` switches (:class:`ADPSwitches`, docs/ftc.md) add to this feedback, in order:
    the force integral's fresh sample (before the torque), the projection of the motion part
    of the feedback onto the constraint's tangent space, the critic's feedback cost, the
    motion feedforward Y_ff (1 + delta), the contact feedforward J^T f_d and the fault
    compensation. The surface's handling (``ftpf.control.contact``) first reads its stiffness
    and whether the tool is on it: the force integral's step is scheduled on the stiffness
    (``integral_schedule``) and decays off the surface (``flight_hold``), and the normal
    damping (``normal_damping``, and the approach's off the surface) is added last, outside the
    critic's and the identifier's torque; and after the observer, the model-error identifier
    (``ftpf.control.regressor``)."""
    fu, ob, idn, cr = params.fusion, params.observer, params.identifier, params.critic
    w = work
    n = u.shape[0]
    F_hat = data.observer.F_hat
    kd = fu.k_deq
    if params.projection or contact_mod.needs_inertia(params.contact):  # Lam = (J M_hat^-1 J^T)^-1
        constraint_inertia(inp.M, inp.J, w.Lc, w.MinvJt, w.A, w.LA, w.y1, w.Lam)
    flying = contact_mod.read_contact(params.contact, data.contact, inp.f_c, inp.f_d, inp.phi, dt)
    rate = dt * contact_mod.integral_scale(params.contact, data.contact, w.Lam)  # the integral's step
    if flying:  # off the surface the integral decays instead
        contact_mod.leak(data.fusion.I, dt)
    elif params.fresh_force:
        fusion_mod.integrate_force(fu, data.fusion, inp.J, inp.f_c, inp.f_d, rate)
    identifier_mod.activations(idn, inp.z, w.D)
    identifier_mod.estimates(idn, data.identifier, w.D, w.f_hat, w.g_hat)
    for c in range(n):  # v - v_d, or x2 - v_d
        w.de[c] = inp.de[c] - inp.v[c] + data.observer.x2[c] if params.observer_velocity else inp.de[c]
    fusion_mod.deviation_parts(fu, data.fusion, inp.e, w.de, inp.J, w.m_motion, w.m_force)
    fusion_mod.contact_torque(inp.J, inp.f_c, w.tau_ext)
    fusion_mod.torque_error(fu, inp.J, inp.f_c, inp.f_d, w.e_tau)
    fusion_mod.v_term_parts(fu, data.fusion, inp.a_d, w.de, w.e_tau, inp.Jdot, w.v_motion, w.v_force)
    critic_mod.p_of_w(data.critic.W, w.P)
    learned = params.motion_ff == 2
    for c in range(n):  # the fault the law compensates: the isolated one when the model error is in the ff
        lim = params.comp_limit[c]
        w.comp[c] = min(max(data.regressor.F_fault[c] if learned else F_hat[c], -lim), lim)
    if params.inertia_scaling:
        for i in range(n):
            for j in range(n):
                w.Ms[i, j] = inp.M[i, j] / params.m_ref
        cholesky_to(w.Ms, w.L)
        mtv_to(w.L, w.m_motion, w.m_zm)
        solve_lower_to(w.L, w.m_force, w.t1)
        for c in range(n):
            w.m_z[c] = w.m_zm[c] + w.t1[c]
        solve_lower_to(w.L, w.tau_ext, w.ext_z)
        solve_lower_to(w.L, F_hat, w.F_z)
        mtv_to(w.L, w.v_motion, w.v_z)
        solve_lower_to(w.L, w.v_force, w.t1)
        for c in range(n):
            w.v_z[c] += w.t1[c]
        mv_to(w.P, w.m_z, w.t1)
        for c in range(n):
            w.u_z[c] = -kd[c] / (2.0 * cr.R) * w.g_hat[c] * w.t1[c]  # (40) in z
        mv_to(w.L, w.u_z, u)
        if params.projection:
            mv_to(w.P, w.m_zm, w.t1)
            for c in range(n):
                w.u_fb[c] = -kd[c] / (2.0 * cr.R) * w.g_hat[c] * w.t1[c]
            mv_to(w.L, w.u_fb, w.u_m)
        for c in range(n):
            w.u_fb[c] = w.u_z[c]
        if params.fault_ff:
            solve_lower_to(w.L, w.comp, w.t1)
            for c in range(n):
                u[c] = u[c] + w.comp[c]
                w.u_z[c] = w.u_z[c] + w.t1[c]
    else:
        for c in range(n):
            w.m_zm[c] = w.m_motion[c]
            w.m_z[c] = w.m_motion[c] + w.m_force[c]
            w.ext_z[c] = w.tau_ext[c]
            w.F_z[c] = F_hat[c]
            w.v_z[c] = w.v_motion[c] + w.v_force[c]
        mv_to(w.P, w.m_z, w.t1)
        for c in range(n):
            u[c] = -kd[c] / (2.0 * cr.R) * w.g_hat[c] * w.t1[c]  # (40)
            w.u_fb[c] = u[c]
            if params.fault_ff:
                u[c] = u[c] + w.comp[c]
            w.u_z[c] = u[c]
        if params.projection:
            mv_to(w.P, w.m_zm, w.t1)
            for c in range(n):
                w.u_m[c] = -kd[c] / (2.0 * cr.R) * w.g_hat[c] * w.t1[c]
    if params.projection:  # u -= (I - P_c) u_m: the motion feedback leaves the contact force alone
        project_tangent(inp.J, w.MinvJt, w.Lam, w.u_m, w.y1, w.proj, w.t1)
        for c in range(n):
            u[c] = u[c] - (w.u_m[c] - w.t1[c])
    if params.critic_feedback:  # the cost of the feedback alone, along dm/dt = k_deq g_hat u_fb
        for c in range(n):
            w.Mdot_a[c] = kd[c] * w.g_hat[c] * w.u_fb[c]
        critic_mod.update(cr, data.critic, w.P, w.m_z, w.u_fb, w.F_z, w.Mdot_a, dt, w.critic)
    else:
        for c in range(n):  # (25): dm_a/dt along the identified model
            w.Mdot_a[c] = kd[c] * (w.f_hat[c] + w.g_hat[c] * (w.u_z[c] + w.ext_z[c]) - w.g_hat[c] * w.F_z[c]) \
                + w.v_z[c]
        critic_mod.update(cr, data.critic, w.P, w.m_z, w.u_z, w.F_z, w.Mdot_a, dt, w.critic)
    identifier_mod.update(idn, data.identifier, w.D, kd, w.m_z, w.u_z, w.ext_z, w.F_z, dt, w.Wg_new)
    delta = data.regressor.delta
    for c in range(n):
        if params.motion_ff > 0:  # the inverse dynamics of the controller's model at (q, v, a_d)
            s = 0.0
            for i in range(n):
                s += inp.Y_ff[c, i] * ((1.0 + delta[i]) if learned else 1.0)
            u[c] = u[c] + s
        if params.contact_ff:  # the torque that holds f_d (f_c = -lambda)
            s = 0.0
            for r in range(inp.J.shape[0]):
                s += inp.J[r, c] * inp.f_d[r]
            u[c] = u[c] + s
    contact_mod.normal_damping(params.contact, data.contact, inp.J, inp.v, w.Lam, u)
    observer_mod.update(ob, data.observer, inp.e_obs, inp.v, u, w.tau_ext, inp.M_obs, inp.h_obs, w.f_hat,
                        w.g_hat, dt, w.observer)
    regressor_mod.update(params.regressor, data.regressor, inp.Y_ff, F_hat, dt, w.Pphi)
    if not params.fresh_force and not flying:
        fusion_mod.integrate_force(fu, data.fusion, inp.J, inp.f_c, inp.f_d, rate)


@dataclass
class ControllerData:
    """Mutable data of a Python controller (the ADP law or the baseline): its law's state,
    inputs and scratch records, its own pin.Data and the torque of the last tick."""

    state: tuple
    inputs: tuple
    work: tuple
    pdata: pin.Data
    u: np.ndarray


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
        feedback_cost = sw.critic_cost == "feedback"
        self.critic = critic_mod.CriticParams(n=nv, Q=params.Q, R=params.R, rho=0.0 if feedback_cost else params.rho,
                                              alpha_K=params.alpha_K, W0=tuple(params.W0),
                                              projection=sw.critic_band, p_min=params.p_min,
                                              p_max=params.p_max, normalised=feedback_cost, eps=params.critic_eps)
        if sw.model_error == "regressor":
            if sw.observer_gain != "inertia" or sw.observer_model != "rigid":
                raise ScenarioError("switch model_error = 'regressor' needs observer_gain = 'inertia' and "
                                    "observer_model = 'rigid'", where="controller.switches",
                                    hint="the identifier filters the regressor through the rigid observer's H(s)")
            if robot.model.njoints - 1 != nv:
                raise ScenarioError(f"model_error = 'regressor' on a robot with {robot.model.njoints - 1} bodies and "
                                    f"nv = {nv}", where="controller.switches",
                                    hint="the identifier scales one body per 1-DoF joint")
        self.regressor = replace(params.regressor, enabled=sw.model_error == "regressor", alpha2=float(params.alpha2),
                                 gamma_F=float(params.gamma_F))
        self.n_critic = critic_mod.basis_size(nv)
        self.constants = ADPConstants(self.fusion.constants(), self.observer.constants(),
                                      self.identifier.constants(), self.critic.constants(),
                                      params.gain_scaling == "inertia", float(params.m_ref), bool(sw.fault_ff),
                                      self.regressor.constants(), MOTION_FF.index(sw.motion_ff), bool(sw.contact_ff),
                                      bool(sw.fresh_force), feedback_cost, bool(sw.feedback_projection),
                                      bool(sw.observer_velocity), effort_limit(robot.model),
                                      contact_mod.contact_constants(
                                          rate=params.normal_damping if sw.normal_damping else 0.0,
                                          corner=params.normal_damping_corner,
                                          integral_corner=params.integral_corner if sw.integral_schedule else 0.0,
                                          lost=params.contact_lost if sw.flight_hold else 0.0,
                                          flight_rate=params.flight_damping if sw.flight_hold else 0.0))
        self._q0 = pin.neutral(robot.model)
        self._need_M = bool(needs_mass_matrix.py_func(self.constants))
        self._need_Y = bool(needs_body_torques.py_func(self.constants))
        if self._need_Y:  # the body torques: the chain kernel, the one the compiled loop calls
            reason = unsupported_joint(robot.model, continuous=True)
            if reason:
                raise ScenarioError(f"the motion feedforward and the model-error identifier need the body torques, "
                                    f"which the chain kernels compute: {reason}", where="controller.switches",
                                    hint="motion_ff = 'none' and model_error = 'none' (the corrected mode)")
            self._chain, self._chain_data = chain_arrays(robot.model, 0), chain_data(nv)

    def create_state(self, q0, v0) -> ADPState:
        return ADPState(self.fusion.create_data(), self.observer.create_data(q0, v0),
                        self.identifier.create_data(), self.critic.create_data(), self.regressor.create_data(self.nv),
                        contact_mod.ContactData.create(self.k))

    def create_inputs(self) -> ADPInputs:
        return ADPInputs.create(self.nv, self.k)

    def create_work(self) -> ADPWork:
        return ADPWork.create(self.nv, len(self.identifier.centres), self.k)

    def create_data(self, q0, v0) -> ControllerData:
        return ControllerData(self.create_state(q0, v0), self.create_inputs(), self.create_work(),
                              self.model.createData(), np.zeros(self.nv))

    def _fill_inputs(self, data: ControllerData, q, v, f_c, ref) -> None:
        """The inputs of :func:`law` at this tick, from Pinocchio."""
        model, pdata, inp, c = self.model, data.pdata, data.inputs, self.constants
        obs = data.state.observer
        inp.e[:] = pin.difference(model, ref.q_d, q)
        inp.de[:] = v - ref.v_d
        inp.v[:] = v
        inp.a_d[:] = ref.a_d
        inp.z[:] = pin.difference(model, self._q0, q)
        inp.e_obs[:] = pin.difference(model, obs.x1, q)
        inp.f_c[:] = f_c
        inp.f_d[:] = ref.f_d
        cval = self.constraint.calc(pdata, q, v)
        inp.J[:] = cval.J
        inp.phi[:] = cval.phi
        if c.fusion.scalar_integral:
            inp.Jdot[:] = self.constraint.jacobian_derivative(pdata, q, v)
        if self._need_M:
            inp.M[:] = symmetric_from_upper(pin.crba(model, pdata, q))
        if self._need_Y:
            body_torques(q, v, np.ascontiguousarray(ref.a_d, dtype=float), self._chain, self._chain_data)
            inp.Y_ff[:] = self._chain_data.Yb
        if c.observer.rigid_model:
            inp.M_obs[:] = symmetric_from_upper(pin.crba(model, pdata, obs.x1))
            inp.h_obs[:] = pin.nonLinearEffects(model, pdata, obs.x1, obs.x2)

    def step(self, data: ControllerData, t: float, q, v, f_c, ref, *, dt: float) -> np.ndarray:
        """One control tick (docs/corrections.md#digital-loop): the torque u, then an
        explicit-Euler update of every state."""
        self._fill_inputs(data, q, v, f_c, ref)
        law(self.constants, data.state, data.inputs, data.work, data.u, float(dt))
        obs = data.state.observer
        obs.x1[:] = pin.integrate(self.model, obs.x1, dt * data.work.observer.dx1)
        return data.u.copy()

    def fault_estimate(self, data: ControllerData) -> np.ndarray:
        """The fault estimate: the observer's F_hat, isolated from the model error
        (F_hat - H[Y] delta) with the model-error identifier."""
        return data.state.regressor.F_fault.copy()

    def identified(self, state: ADPState) -> dict:
        """What the model-error identifier found ({} without it): the time the fault was
        detected (s, None if never) and each body's fitted parameter scale 1 + delta_i of the
        nominal model (ftpf.control.regressor)."""
        if not self.regressor.enabled:
            return {}
        t = float(state.regressor.clock[1])
        return {"fault_detected_at": None if np.isnan(t) else t,
                "model_scale": [float(1.0 + d) for d in state.regressor.delta]}

    def critic_weights(self, data: ControllerData) -> np.ndarray:
        return data.state.critic.W.copy()
