"""The comparison controller: a "traditional robust position-force controller".

The paper compares with a robust controller it cites as [19] (a hypersonic-vehicle paper;
[20] is the likely intended one) without stating it. ftpf's baseline
(docs/corrections.md#baseline):

* computed torque on the controller's **nominal model** (under the fair protocol, the same
  model every controller of the scenario gets: link masses off by x1.2, x0.8, ... alternating,
  ``controller.model_mass_error``; ``ftpf.model.dynamics.nominal_model``), ``tau_m = M_hat (a_d - Lambda de) + h_hat - K_s s - k_r sat(s / phi)``
  with the sliding variable ``s = de + Lambda e``;
* the motion torque projected with the dynamically consistent projector
  ``P_c = I - J^T (J M_hat^-1 J^T)^-1 J M_hat^-1`` (so it produces no normal acceleration);
* a contact force ``J^T f_u`` with ``f_u = f_d + Lambda_c (J M_hat^-1 h_hat - Jdot v) +
  k_i int(f_d - f_c)``: the desired force, the constraint force the nominal motion needs, and
  an integral of the force error;
* the surface's handling (``ftpf.control.contact``): the integral's step scheduled on the
  measured stiffness (stable on a soft, lightly damped surface), its decay while the tool is
  off the surface and the approach's damping there, and an optional normal damping;
* **no fault observer**: faults are rejected only by the sliding term and the integral.

It follows the controller protocol of :mod:`ftpf.control.adp`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from .._kernels.jit import kernel
from .._kernels.linalg import mv_to
from ..model.dynamics import symmetric_from_upper
from ..plant.constraints import constraint_inertia, project_tangent
from . import contact as contact_mod
from .adp import ControllerData
from .config import BaselineParams  # noqa: F401 - this module's API

__all__ = ["BaselineParams", "BaselineData", "BaselineConstants", "BaselineInputs", "BaselineWork",
           "RobustHybridController", "law"]


class BaselineConstants(NamedTuple):
    """The constants the kernel :func:`law` reads (see :class:`BaselineParams`)."""

    Lambda: float
    K_s: float
    k_r: float
    phi: float
    k_i: float
    inertia_scaling: bool   # gain_scaling == "inertia"
    m_ref: float
    contact: contact_mod.ContactConstants


class BaselineData(NamedTuple):
    """The baseline's state: the force integral (k,) and the contact's (the stiffness estimate,
    the flight flags), changed in place."""

    I: np.ndarray
    contact: contact_mod.ContactData


class BaselineInputs(NamedTuple):
    """What :func:`law` reads at one tick, filled by the backend from the nominal model."""

    e: np.ndarray       # q - q_d (nv,)
    de: np.ndarray      # v - v_d (nv,)
    v: np.ndarray       # the measured velocity (nv,)
    a_d: np.ndarray     # (nv,)
    f_c: np.ndarray     # (k,)
    f_d: np.ndarray     # (k,)
    M: np.ndarray       # M_hat(q) (nv, nv)
    h: np.ndarray       # h_hat(q, v) = C v + G (nv,)
    J: np.ndarray       # J_Phi(q) (k, nv)
    Jdot_v: np.ndarray  # Jdot v (k,)
    phi: np.ndarray     # Phi(q) (k,): the penetration of the rigid surface model (the stiffness estimate)

    @classmethod
    def create(cls, nv: int, k: int) -> "BaselineInputs":
        return cls(np.zeros(nv), np.zeros(nv), np.zeros(nv), np.zeros(nv), np.zeros(k), np.zeros(k), np.zeros((nv, nv)),
                   np.zeros(nv), np.zeros((k, nv)), np.zeros(k), np.zeros(k))


class BaselineWork(NamedTuple):
    """Scratch of :func:`law`."""

    s: np.ndarray         # (nv,) sliding variable
    feedback: np.ndarray  # (nv,)
    t1: np.ndarray        # (nv,)
    tau_m: np.ndarray     # (nv,)
    x: np.ndarray         # (nv,)
    MinvJt: np.ndarray    # (k, nv): row r is M^-1 J_r^T
    L: np.ndarray         # (nv, nv) Cholesky factor of M_hat
    A: np.ndarray         # (k, k) J M^-1 J^T
    Lam: np.ndarray       # (k, k) its inverse
    LA: np.ndarray        # (k, k) Cholesky factor of A
    y1: np.ndarray        # (k,)
    y2: np.ndarray        # (k,)
    proj: np.ndarray      # (k,)
    f_u: np.ndarray       # (k,)

    @classmethod
    def create(cls, nv: int, k: int) -> "BaselineWork":
        return cls(*(np.zeros(nv) for _ in range(5)), np.zeros((k, nv)), np.zeros((nv, nv)),
                   *(np.zeros((k, k)) for _ in range(3)), *(np.zeros(k) for _ in range(4)))


@kernel
def law(params, data, inp, work, u, dt):
    """One tick of the baseline: the torque into u (nv,), then the force integral's Euler step.

    ``tau_m = M_hat (a_d - Lambda de) + h_hat - K_s s - k_r sat(s / phi)`` with
    ``s = de + Lambda e`` (the feedback through ``M_hat / m_ref`` with ``inertia_scaling``),
    projected by ``P_c = I - J^T Lam J M_hat^-1`` (``Lam = (J M_hat^-1 J^T)^-1``), plus
    ``J^T f_u`` with ``f_u = f_d + Lam (J M_hat^-1 h_hat - Jdot v) + k_i int(f_d - f_c)``, minus
    the normal damping ``J^T Lam b J v`` (:mod:`ftpf.control.contact`: the integral's step is
    scheduled on the measured stiffness, and decays off the surface)."""
    w = work
    n, k = u.shape[0], inp.J.shape[0]
    M, h, J = inp.M, inp.h, inp.J
    for c in range(n):
        w.s[c] = inp.de[c] + params.Lambda * inp.e[c]
        w.feedback[c] = params.K_s * w.s[c] + params.k_r * min(max(w.s[c] / params.phi, -1.0), 1.0)
    if params.inertia_scaling:  # the gains act on a joint of inertia m_ref
        mv_to(M, w.feedback, w.t1)
        for c in range(n):
            w.feedback[c] = w.t1[c] / params.m_ref
    for c in range(n):
        w.t1[c] = inp.a_d[c] - params.Lambda * inp.de[c]
    mv_to(M, w.t1, w.tau_m)
    for c in range(n):
        w.tau_m[c] = w.tau_m[c] + h[c] - w.feedback[c]
    constraint_inertia(M, J, w.L, w.MinvJt, w.A, w.LA, w.y1, w.Lam)
    project_tangent(J, w.MinvJt, w.Lam, w.tau_m, w.y1, w.proj, w.x)  # x = P_c tau_m
    mv_to(w.MinvJt, h, w.y1)        # J M^-1 h
    for r in range(k):
        w.y1[r] = w.y1[r] - inp.Jdot_v[r]
    mv_to(w.Lam, w.y1, w.y2)
    flying = contact_mod.read_contact(params.contact, data.contact, inp.f_c, inp.f_d, inp.phi, dt)
    rate = dt * contact_mod.integral_scale(params.contact, data.contact, w.Lam)  # the integral's step
    for r in range(k):
        w.f_u[r] = inp.f_d[r] + w.y2[r] + params.k_i * data.I[r]
        if not flying:
            data.I[r] += rate * (inp.f_d[r] - inp.f_c[r])
    if flying:  # off the surface the integral decays instead
        contact_mod.leak(data.I, dt)
    for c in range(n):
        sf = 0.0
        for r in range(k):
            sf += J[r, c] * w.f_u[r]
        u[c] = w.x[c] + sf
    contact_mod.normal_damping(params.contact, data.contact, J, inp.v, w.Lam, u)


class RobustHybridController:
    """Computed-torque + sliding-mode position control in the constraint's tangent space,
    with force feedforward and integral along J^T; no fault observer.

    Parameters
    ----------
    robot : Robot
        The controller's model of the robot (the scenario's nominal model under the fair
        protocol; the plant's own only with ``controller.model = "exact"``).
    constraint : Constraint
        The known environment.
    params : BaselineParams
    """

    kind = "baseline"
    n_critic = 0

    def __init__(self, robot, constraint, params: BaselineParams = BaselineParams()):
        self.robot, self.constraint, self.params = robot, constraint, params
        self.model = robot.model
        self.nv, self.k = robot.nv, constraint.k
        p = params
        self.constants = BaselineConstants(float(p.Lambda), float(p.K_s), float(p.k_r), float(p.phi), float(p.k_i),
                                           p.gain_scaling == "inertia", float(p.m_ref),
                                           contact_mod.contact_constants(
                                               rate=p.normal_damping, corner=p.normal_damping_corner,
                                               integral_corner=p.integral_corner, lost=p.contact_lost,
                                               flight_rate=p.flight_damping if p.contact_lost > 0.0 else 0.0))

    def create_state(self, q0=None, v0=None) -> BaselineData:
        return BaselineData(I=np.zeros(self.k), contact=contact_mod.ContactData.create(self.k))

    def create_inputs(self) -> BaselineInputs:
        return BaselineInputs.create(self.nv, self.k)

    def create_work(self) -> BaselineWork:
        return BaselineWork.create(self.nv, self.k)

    def create_data(self, q0, v0) -> ControllerData:
        return ControllerData(self.create_state(), self.create_inputs(), self.create_work(),
                              self.model.createData(), np.zeros(self.nv))

    def step(self, data: ControllerData, t: float, q, v, f_c, ref, *, dt: float) -> np.ndarray:
        model, d, inp = self.model, data.pdata, data.inputs
        inp.e[:] = pin.difference(model, ref.q_d, q)
        inp.de[:] = v - ref.v_d
        inp.v[:] = v
        inp.a_d[:] = ref.a_d
        inp.f_c[:] = f_c
        inp.f_d[:] = ref.f_d
        inp.M[:] = symmetric_from_upper(pin.crba(model, d, q))
        inp.h[:] = pin.nonLinearEffects(model, d, q, v)
        cval = self.constraint.calc(d, q, v)
        inp.J[:] = cval.J
        inp.Jdot_v[:] = cval.Jdot_v
        inp.phi[:] = cval.phi
        law(self.constants, data.state, inp, data.work, data.u, float(dt))
        return data.u.copy()

    def fault_estimate(self, data) -> np.ndarray:
        return np.full(self.nv, np.nan)

    def critic_weights(self, data) -> np.ndarray:
        return np.zeros(0)
