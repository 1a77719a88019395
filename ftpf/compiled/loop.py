"""The compiled digital loop of ``ftpf.closed_loop.simulate``: measurements (noise, the
low-pass filter of ``ftpf.filtering``), the controller (:mod:`ftpf.compiled.controllers`),
the zero-order hold over the plant's RK4 or semi-implicit Euler sub-steps
(:mod:`ftpf.compiled.plant`), the logs and the divergence checks, in one numba kernel;
``ftpf.compiled.backend`` packs a built scenario into its records.

Nothing here allocates per tick: the kernels write into work arrays that :func:`run`
allocates once per call, as Pinocchio's Model/Data split does (at these sizes an allocation
costs as much as the arithmetic it serves).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .chain import difference, integrate
from .controllers import ADP, controller_step, terms_work
from .jit import entry, kernel
from .linalg import copy_to
from ..digital import delayed_tick
from ..faults import fault_torque
from ..filtering import low_pass, low_pass_tangent
from .plant import (Status, contact_after_step, plant_data, plant_solve, plant_terms, release_tensile,
                    update_locks)


class LoopSettings(NamedTuple):
    """The digital loop's constants."""

    n_ticks: int          # the last tick's index (duration x rate)
    Tc: float             # s, the control period
    substeps: int         # plant steps per period
    euler: bool           # semi-implicit Euler instead of RK4
    alpha: float          # 1/s, Baumgarte
    beta: float           # 1/s
    rank_tol: float
    max_torque: float     # N·m, the divergence bound on |u|
    max_velocity: float   # rad/s, on |v|


class Plant(NamedTuple):
    """The plant: the true robot's chain model, the environment, the faults, the actuators'
    effort limits (N·m per joint; empty: none), the state of the joint locks
    (:class:`~ftpf.compiled.plant.LockState`, changed in place), the joints' friction
    (:func:`ftpf.friction.friction_table`; (0, n): none), the contact model
    (:class:`ftpf.contact.ContactLaw`) and its state (:class:`~ftpf.compiled.plant.ContactState`,
    changed in place), and the joint stops (:class:`~ftpf.compiled.plant.StopState`, changed in
    place)."""

    model: tuple
    env: tuple
    faults: tuple
    effort: np.ndarray
    locks: tuple
    friction: np.ndarray
    law: tuple
    contact: tuple
    stops: tuple


class Reference(NamedTuple):
    """The reference on a chunk of the control grid (row j: tick i0 + j of :func:`run`), time
    first: q_d, v_d, a_d (C, n), f_d (C, k)."""

    q_d: np.ndarray
    v_d: np.ndarray
    a_d: np.ndarray
    f_d: np.ndarray


class Measurement(NamedTuple):
    """What stands between the plant and the controller: additive noise (C, 2 nv + k, a
    chunk's rows as the reference's, the q part a tangent vector; empty: none), the
    measurement delay (ring buffers d_q (N + 1, nq), d_v (N + 1, nv), d_f (N + 1, k) of the
    last N + 1 measurements, kept across chunks; one row: no delay) and the filter
    (coefficients a (2 nv + k,): 1 passes, empty: no filter; y_q (nq,), y_v (nv,), y_f (k,):
    its last outputs, kept across chunks)."""

    noise: np.ndarray
    a: np.ndarray
    y_q: np.ndarray
    y_v: np.ndarray
    y_f: np.ndarray
    d_q: np.ndarray
    d_v: np.ndarray
    d_f: np.ndarray


class Logs(NamedTuple):
    """The logged arrays of a chunk, time first (row j: tick i0 + j of :func:`run`; the caller
    keeps the rows it logs)."""

    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    f_c: np.ndarray
    fault: np.ndarray
    fault_hat: np.ndarray
    W_K: np.ndarray
    phi: np.ndarray


@kernel
def _finite(x):
    for c in range(x.shape[0]):
        if not np.isfinite(x[c]):
            return False
    return True


@kernel
def _absmax(x):
    m = 0.0
    for c in range(x.shape[0]):
        m = max(m, abs(x[c]))
    return m


@kernel
def _filter(first, meas, model, q_m, v_m, f_m, dq):
    """The first-order low-pass of ``ftpf.filtering.FilterParams.step`` on the measurements, in
    place (q on the configuration manifold; dq (nv,) is scratch)."""
    n, k = v_m.shape[0], f_m.shape[0]
    fa = meas.a
    a_q, a_v, a_f = fa[:n], fa[n:2 * n], fa[2 * n:2 * n + k]
    if first:
        copy_to(q_m, meas.y_q)
    elif model.nq == n:  # an unfiltered joint passes through exactly
        low_pass(first, a_q, meas.y_q, q_m)
    else:
        difference(model, meas.y_q, q_m, dq)
        low_pass_tangent(a_q, dq)
        integrate(model, meas.y_q, dq, meas.y_q)
    copy_to(meas.y_q, q_m)
    low_pass(first, a_v, meas.y_v, v_m)
    copy_to(meas.y_v, v_m)
    low_pass(first, a_f, meas.y_f, f_m)
    copy_to(meas.y_f, f_m)


@kernel
def _delay(i, meas, q_m, v_m, f_m):
    """The measurement delay of ``ftpf.digital.delayed_tick``, in place: tick i's measurement
    goes into the ring buffer, the one taken N ticks before (tick 0's until then) comes out."""
    D = meas.d_q.shape[0]  # N + 1
    slot = i % D
    copy_to(q_m, meas.d_q[slot])
    copy_to(v_m, meas.d_v[slot])
    copy_to(f_m, meas.d_f[slot])
    src = delayed_tick(i, D - 1) % D
    copy_to(meas.d_q[src], q_m)
    copy_to(meas.d_v[src], v_m)
    copy_to(meas.d_f[src], f_m)


@kernel
def _rk4_stage(ch, t, q, v, a_prev, v_prev, qs, dv, v_k, a_k, u, plant, pd, s):
    """One RK4 stage at time t: v_k = v + ch a_prev at q + ch v_prev (on the manifold, into qs;
    dv (nv,) is scratch), its acceleration into a_k; returns (status, smin)."""
    for c in range(v.shape[0]):
        v_k[c] = v[c] + ch * a_prev[c]
        dv[c] = ch * v_prev[c]
    integrate(plant.model, q, dv, qs)
    terms = plant_terms(qs, v_k, plant.model, pd, plant.env, plant.locks, plant.stops, s.alpha, s.beta, s.rank_tol,
                        plant.friction, plant.law, plant.contact)
    _, status = plant_solve(pd, terms, t, u, plant.faults, a_k)
    return status, terms.smin


class LoopWork(NamedTuple):
    """The loop's work arrays, allocated once per call of :func:`run`: the plant's, the
    controller's model terms', configurations (4, nq), vectors (14, nv) and forces (2, 1)."""

    plant: tuple
    terms: tuple
    qbuf: np.ndarray
    buf: np.ndarray
    fbuf: np.ndarray


def loop_work(plant, cmodel_pin) -> LoopWork:
    """The work arrays of :func:`run` (allocated in Python, once per run), for the plant's
    chain model and the controller's ``pin.Model``."""
    n, nq = plant.model.parent.shape[0], plant.model.nq
    return LoopWork(plant_data(n), terms_work(cmodel_pin), np.zeros((4, nq)), np.zeros((14, n)), np.zeros((2, 1)))


@entry
def run(i0, i1, x, s, plant, cmodel, ctrl, ref, meas, logs, work):
    """Ticks i0 .. i1 - 1 of the digital loop, from the plant record x = (q, v, f_c, phi,
    t_plant) (updated in place, so that the loop runs in chunks: ``ref``, ``meas.noise`` and
    ``logs`` hold the chunk's rows, row j for tick i0 + j; the plant's time is
    accumulated step by step as the Python simulator does); fills the logs and returns (next
    tick, status, t of the failure, a value for the message). The run is over when the next
    tick exceeds ``s.n_ticks`` or the status is not OK. The controller is ``ctrl`` (a
    :class:`~ftpf.compiled.controllers.ControllerRecord`) on the chain model ``cmodel``;
    ``plant.effort`` saturates the commanded torque before the fault and the plant, as
    ``Simulator.saturate``; ``work`` is :func:`loop_work`'s. The one entry of the loop from
    Python: every argument is of the same type for every scenario the loop runs, so numba
    compiles it once (``tests/test_compiled.py`` checks it)."""
    n, nq = plant.model.parent.shape[0], plant.model.nq
    pd, tw = work.plant, work.terms
    qbuf, buf = work.qbuf, work.buf
    q, q_m, qs, q0 = qbuf[0], qbuf[1], qbuf[2], qbuf[3]
    v, v_m, u, v2, v3, v4, a1, a2, a3, a4, v_new, dv = buf[0], buf[1], buf[2], buf[3], buf[4], buf[5], buf[6], \
        buf[7], buf[8], buf[9], buf[10], buf[11]
    u_app = buf[12]  # what the actuators deliver: u saturated at the effort limits
    dq = buf[13]
    f_c, f_m = work.fbuf[0], work.fbuf[1]
    for c in range(nq):
        q[c] = x[c]
    for c in range(n):
        v[c] = x[nq + c]
    f_c[0] = x[nq + n]
    phi = x[nq + n + 1]
    tp = x[nq + n + 2]
    Tc, effort, faults = s.Tc, plant.effort, plant.faults
    h = Tc / s.substeps
    update_locks(tp, q, v, plant.model, pd, plant.env, faults, plant.locks, plant.stops, s.rank_tol, plant.law,
                 plant.contact)  # as Simulator.reset
    terms = plant_terms(q, v, plant.model, pd, plant.env, plant.locks, plant.stops, s.alpha, s.beta, s.rank_tol,
                        plant.friction, plant.law, plant.contact)
    have_terms = True
    for i in range(i0, i1):
        t = i * Tc
        j = i - i0  # the chunk's row
        if meas.noise.shape[0] > 0:
            for c in range(n):
                dq[c] = meas.noise[j, c]
                v_m[c] = v[c] + meas.noise[j, n + c]
            integrate(plant.model, q, dq, q_m)
            f_m[0] = f_c[0] + meas.noise[j, 2 * n]
        else:
            copy_to(q, q_m)
            copy_to(v, v_m)
            f_m[0] = f_c[0]
        if meas.d_q.shape[0] > 1:
            _delay(i, meas, q_m, v_m, f_m)
        if meas.a.shape[0] > 0:
            _filter(i == 0, meas, plant.model, q_m, v_m, f_m, dq)
        controller_step(ctrl, cmodel, plant.env, tw, u, q_m, v_m, f_m, ref.q_d[j], ref.v_d[j],
                        ref.a_d[j], ref.f_d[j], Tc)
        copy_to(q, logs.q[j])
        copy_to(v, logs.v[j])
        logs.f_c[j, 0], logs.phi[j, 0] = f_c[0], phi
        for c in range(n):
            u_app[c] = min(max(u[c], -effort[c]), effort[c]) if effort.shape[0] > 0 else u[c]
        fault_torque(t, u_app, faults, logs.fault[j])
        copy_to(u, logs.tau[j])
        if ctrl.kind == ADP:
            copy_to(ctrl.adp.data.regressor.F_fault, logs.fault_hat[j])  # the controller's fault estimate
            copy_to(ctrl.adp.data.critic.W, logs.W_K[j])
        if not _finite(u):
            return i + 1, Status.NONFINITE_TORQUE, t, 0.0
        if not _finite(v):
            return i + 1, Status.NONFINITE_VELOCITY, t, 0.0
        umax = _absmax(u)
        if umax > s.max_torque:
            return i + 1, Status.DIVERGED_TORQUE, t, umax
        vmax = _absmax(v)
        if vmax > s.max_velocity:
            return i + 1, Status.DIVERGED_VELOCITY, t, vmax
        if i == s.n_ticks:
            return i + 1, Status.OK, t, 0.0
        for _s in range(s.substeps):
            ts = tp
            if update_locks(ts, q, v, plant.model, pd, plant.env, faults, plant.locks, plant.stops, s.rank_tol, plant.law,
                            plant.contact):
                have_terms = False
            if not have_terms:  # the record's terms at (q, v) serve the first stage too
                terms = plant_terms(q, v, plant.model, pd, plant.env, plant.locks, plant.stops, s.alpha, s.beta, s.rank_tol,
                                    plant.friction, plant.law, plant.contact)
            have_terms = False
            lam1, s1 = plant_solve(pd, terms, ts, u_app, faults, a1)
            if s1 == Status.OK and release_tensile(lam1, ts, pd, terms, plant.law, plant.contact, plant.locks,
                                                   plant.stops):
                terms = plant_terms(q, v, plant.model, pd, plant.env, plant.locks, plant.stops, s.alpha, s.beta, s.rank_tol,
                                    plant.friction, plant.law, plant.contact)
                _, s1 = plant_solve(pd, terms, ts, u_app, faults, a1)
            if s1 != Status.OK:
                return i + 1, s1, ts, terms.smin
            phi0 = terms.phi  # the step's start, for the restitution of an impact at its end
            copy_to(q, q0)
            if s.euler:
                for c in range(n):
                    v_new[c] = v[c] + h * a1[c]
                    dv[c] = h * v_new[c]
                integrate(plant.model, q, dv, q)
            else:
                for c_k, a_prev, v_prev, v_k, a_k in ((0.5, a1, v, v2, a2), (0.5, a2, v2, v3, a3),
                                                      (1.0, a3, v3, v4, a4)):
                    sk, sm = _rk4_stage(c_k * h, ts + c_k * h, q, v, a_prev, v_prev, qs, dv, v_k, a_k, u_app,
                                        plant, pd, s)
                    if sk != Status.OK:
                        return i + 1, sk, ts + c_k * h, sm
                for c in range(n):
                    dv[c] = (h / 6.0) * (v[c] + 2.0 * v2[c] + 2.0 * v3[c] + v4[c])
                    v_new[c] = v[c] + (h / 6.0) * (a1[c] + 2.0 * a2[c] + 2.0 * a3[c] + a4[c])
                integrate(plant.model, q, dv, q)
            copy_to(v_new, v)
            if not (_finite(q) and _finite(v)):
                return i + 1, Status.NONFINITE_STATE, ts + h, 0.0
            tp = ts + h
            terms = plant_terms(q, v, plant.model, pd, plant.env, plant.locks, plant.stops, s.alpha, s.beta, s.rank_tol,
                                plant.friction, plant.law, plant.contact)
            if terms.status == Status.OK and contact_after_step(tp, q, v, plant.model, pd, terms, plant.law, plant.contact,
                                                                plant.locks, plant.stops, s.rank_tol, phi0, q0):
                terms = plant_terms(q, v, plant.model, pd, plant.env, plant.locks, plant.stops, s.alpha, s.beta, s.rank_tol,
                                    plant.friction, plant.law, plant.contact)
            have_terms = True
            lam, s5 = plant_solve(pd, terms, tp, u_app, faults, a1)
            if s5 != Status.OK:
                return i + 1, s5, ts + h, terms.smin
            phi = terms.phi
            f_c[0] = -lam
        for c in range(nq):
            x[c] = q[c]
        for c in range(n):
            x[nq + c] = v[c]
        x[nq + n], x[nq + n + 1], x[nq + n + 2] = f_c[0], phi, tp
    return i1, Status.OK, (i1 - 1) * Tc, 0.0


@entry
def time_controller(n, cmodel, env, ctrl, q, v, f_c, ref, Tc, tw, u):
    """Run the controller on n recorded measurements (for the benchmark; ``tw`` from
    :func:`~ftpf.compiled.controllers.terms_work`, u (nv,) scratch)."""
    total = 0.0
    for i in range(n):
        controller_step(ctrl, cmodel, env, tw, u, q[i], v[i], f_c[i], ref.q_d[i], ref.v_d[i], ref.a_d[i],
                        ref.f_d[i], Tc)
        total += u[0]
    return total
