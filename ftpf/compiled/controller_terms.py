"""The controllers in the compiled loop: the model terms each law reads, from the chain
kernels of the controller's own model, then the law itself, which is the one in
``ftpf.control.adp`` (the ADP law (40)) or ``ftpf.control.baseline`` (the robust baseline): the same
kernel the Python controllers call with Pinocchio's terms.

A controller travels as a :class:`ControllerRecord`: which law runs (``kind``) and a
:class:`LawRecord` (constants, state, inputs, scratch) for each of the two laws, the one that
does not run a blank of the same types. Every controller, mode and switch is then one type,
so numba compiles the loop once (a record that were "ADP or None" would make one
specialisation of the whole loop per controller).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from .._kernels.jit import kernel
from .._kernels.linalg import copy_matrix_to
from ..control import adp as controllers
from ..control import baseline as baselines
from ..model.chain import body_torques, chain_data, difference, dynamics, integrate
from .plant_terms import constraint, constraint_jdot

__all__ = ["ControllerRecord", "LawRecord", "ADP", "BASELINE", "EXTERNAL", "TermsWork", "terms_work", "adp_inputs", "baseline_inputs", "controller_step",
           "record"]


#: ControllerRecord.kind: the ADP law (ftpf.control.adp), the baseline (ftpf.control.baseline),
#: or no law: the torque the caller sets in ``ControllerRecord.torque`` (:class:`ftpf.rt.Plant`)
ADP, BASELINE, EXTERNAL = 0, 1, 2


class LawRecord(NamedTuple):
    """A law for the kernel: ``params`` (constants), ``data`` (its states, changed in place),
    ``inputs`` (filled every tick) and ``work`` (scratch)."""

    params: tuple
    data: tuple
    inputs: tuple
    work: tuple


class ControllerRecord(NamedTuple):
    """The controller of a run: ``kind`` (:data:`ADP` or :data:`BASELINE`) says which of the
    two laws runs; the other is a blank of the same types, never read. With :data:`EXTERNAL`
    neither runs and the torque is ``torque`` (nv,), which the caller sets between ticks."""

    kind: int
    adp: LawRecord
    baseline: LawRecord
    torque: np.ndarray


class TermsWork(NamedTuple):
    """Scratch of the model terms: the controller's chain data, the neutral configuration (nq,),
    a tangent step (nv,), the tool point's Jacobian derivative (3, nv), a zero vector (nv,)."""

    chain: tuple
    q0: np.ndarray
    dq: np.ndarray
    Jl_dot: np.ndarray
    zero: np.ndarray


def terms_work(model) -> TermsWork:
    """The :class:`TermsWork` of a controller on the ``pin.Model`` ``model``."""
    n = model.nv
    return TermsWork(chain_data(n), pin.neutral(model), np.zeros(n), np.zeros((3, n)), np.zeros(n))


@kernel
def adp_inputs(ctrl, cmodel, env, tw, q, v, f_c, q_d, v_d, a_d, f_d):
    """The inputs of ``ftpf.control.adp.law`` at a tick (the tangent vectors by
    ``ftpf.model.chain.difference``, as ``pin.difference`` in the Python controller)."""
    p, inp, obs = ctrl.params, ctrl.inputs, ctrl.data.observer
    cd = tw.chain
    n = v.shape[0]
    difference(cmodel, q_d, q, inp.e)
    difference(cmodel, tw.q0, q, inp.z)
    difference(cmodel, obs.x1, q, inp.e_obs)
    for c in range(n):
        inp.de[c] = v[c] - v_d[c]
        inp.v[c] = v[c]
        inp.a_d[c] = a_d[c]
    inp.f_c[0] = f_c[0]
    inp.f_d[0] = f_d[0]
    need_M, need_Y = controllers.needs_mass_matrix(p), controllers.needs_body_torques(p)
    at_q = False  # the kinematics at q are in cd (for the constraint)
    if need_Y:  # the body torques at (q, v, a_d), and M(q) with them
        body_torques(q, v, a_d, cmodel, cd)
        copy_matrix_to(cd.Yb, inp.Y_ff)
        if need_M:
            copy_matrix_to(cd.M, inp.M)
        at_q = True
    elif need_M:
        dynamics(q, tw.zero, tw.zero, cmodel, cd, False, False)
        copy_matrix_to(cd.M, inp.M)
        at_q = True
    phi, _ = constraint(env, q, v, cmodel, cd, inp.J[0], not at_q)
    inp.phi[0] = phi
    if p.fusion.scalar_integral:  # dJ/dt along v, from the tool point that constraint left in cd
        constraint_jdot(env, q, v, cmodel, cd, tw.Jl_dot, inp.Jdot[0])
    if p.observer.rigid_model:
        dynamics(obs.x1, obs.x2, tw.zero, cmodel, cd, True, False)
        copy_matrix_to(cd.M, inp.M_obs)
        for c in range(n):
            inp.h_obs[c] = cd.h[c]


@kernel
def baseline_inputs(ctrl, cmodel, env, tw, q, v, f_c, q_d, v_d, a_d, f_d):
    """The inputs of ``ftpf.control.baseline.law`` at a tick, from the nominal model."""
    inp, cd = ctrl.inputs, tw.chain
    n = v.shape[0]
    dynamics(q, v, tw.zero, cmodel, cd, True, False)
    copy_matrix_to(cd.M, inp.M)
    difference(cmodel, q_d, q, inp.e)
    for c in range(n):
        inp.h[c] = cd.h[c]
        inp.de[c] = v[c] - v_d[c]
        inp.v[c] = v[c]
        inp.a_d[c] = a_d[c]
    phi, jdv = constraint(env, q, v, cmodel, cd, inp.J[0], False)
    inp.Jdot_v[0] = jdv
    inp.phi[0] = phi
    inp.f_c[0] = f_c[0]
    inp.f_d[0] = f_d[0]


@kernel(inline=True)
def controller_step(ctrl, cmodel, env, tw, u, q, v, f_c, q_d, v_d, a_d, f_d, dt):
    """One tick of the controller ``ctrl`` (a :class:`ControllerRecord`): its law's inputs, the
    law, the torque into u. Inlined into the loop (its one call site there): as a level of its
    own it linked and compiled both laws once more (11 s of a cold start)."""
    if ctrl.kind == ADP:
        adp = ctrl.adp
        adp_inputs(adp, cmodel, env, tw, q, v, f_c, q_d, v_d, a_d, f_d)
        controllers.law(adp.params, adp.data, adp.inputs, adp.work, u, dt)
        x1, dx1 = adp.data.observer.x1, adp.work.observer.dx1
        for c in range(dx1.shape[0]):
            tw.dq[c] = dt * dx1[c]
        integrate(cmodel, x1, tw.dq, x1)  # x1 <- x1 + dt dx1 on the manifold
    elif ctrl.kind == BASELINE:
        baseline = ctrl.baseline
        baseline_inputs(baseline, cmodel, env, tw, q, v, f_c, q_d, v_d, a_d, f_d)
        baselines.law(baseline.params, baseline.data, baseline.inputs, baseline.work, u, dt)
    else:  # EXTERNAL: the caller's torque
        for c in range(u.shape[0]):
            u[c] = ctrl.torque[c]


def _law_record(controller, q0, v0) -> LawRecord:
    return LawRecord(controller.constants, controller.create_state(q0, v0), controller.create_inputs(),
                     controller.create_work())


def record(controller, q0, v0) -> ControllerRecord:
    """A Python controller (``ADPController`` or ``RobustHybridController``) as the kernel's
    record, its state initialised at (q0, v0); the other law is a blank with its default
    settings on the same model and environment."""
    torque = np.zeros(controller.robot.nv)
    if controller.kind == "baseline":
        blank = controllers.ADPController(controller.robot, controller.constraint)
        return ControllerRecord(BASELINE, _law_record(blank, q0, v0), _law_record(controller, q0, v0), torque)
    blank = baselines.RobustHybridController(controller.robot, controller.constraint)
    return ControllerRecord(ADP, _law_record(controller, q0, v0), _law_record(blank, q0, v0), torque)
