"""The compiled digital loop of ``ftpf.closed_loop.simulate``: measurements (noise, the
low-pass filter of ``ftpf.run.filtering``), the controller (:mod:`ftpf.compiled.controller_terms`),
the zero-order hold over the plant's RK4 or semi-implicit Euler sub-steps
(:mod:`ftpf.compiled.plant_terms`), the logs and the divergence checks, in one numba kernel;
``ftpf.compiled.backend`` packs a built scenario into its records.

Nothing here allocates per tick: the kernels write into work arrays that :func:`run`
allocates once per call, as Pinocchio's Model/Data split does (at these sizes an allocation
costs as much as the arithmetic it serves).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .._kernels.jit import entry, kernel
from .._kernels.linalg import copy_to
from ..model.chain import chain_data, difference, integrate
from ..plant.contact import ContactKind
from ..plant.events import plant_data, release_tensile
from ..plant.faults import FaultKind, fault_torque
from ..plant.integrators import euler_increment, rk4_increment, rk4_stage
from ..run.digital import delayed_tick
from ..run.filtering import low_pass, low_pass_tangent
from ..run.sensor import sense
from .controller_terms import ADP, controller_step, terms_work
from .plant_terms import (
    Status,
    contact_after_step,
    plant_solve,
    plant_terms,
    update_locks,
)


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
    (:class:`~ftpf.plant.events.LockState`, changed in place), the joints' friction
    (:func:`ftpf.plant.friction.friction_table`; (0, n): none), the contact model
    (:class:`ftpf.plant.contact.ContactLaw`) and its state (:class:`~ftpf.plant.events.ContactState`,
    changed in place), and the joint stops (:class:`~ftpf.plant.events.StopState`, changed in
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
    """What stands between the plant and the controller: the force sensor
    (:func:`ftpf.run.sensor.sense`: s_a (k,) its low-pass coefficients, empty: the ideal sensor;
    s_bias, s_drift (k,); s_y (k,) its low-pass state and s_line (D + 1, k) its delay line, kept
    across chunks), additive noise (C, 2 nv + k, a
    chunk's rows as the reference's, the q part a tangent vector; empty: none), the
    measurement delay (ring buffers d_q (N + 1, nq), d_v (N + 1, nv), d_f (N + 1, k) of the
    last N + 1 measurements, kept across chunks; one row: no delay) and the filter
    (coefficients a (2 nv + k,): 1 passes, empty: no filter; y_q (nq,), y_v (nv,), y_f (k,):
    its last outputs, kept across chunks)."""

    s_a: np.ndarray
    s_bias: np.ndarray
    s_drift: np.ndarray
    s_y: np.ndarray
    s_line: np.ndarray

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


@kernel(inline=True)
def _finite(x):
    for c in range(x.shape[0]):
        if not np.isfinite(x[c]):
            return False
    return True


@kernel(inline=True)
def _absmax(x):
    m = 0.0
    for c in range(x.shape[0]):
        m = max(m, abs(x[c]))
    return m


@kernel
def _filter(first, meas, model, q_m, v_m, f_m, dq):
    """The first-order low-pass of ``ftpf.run.filtering.FilterParams.step`` on the measurements, in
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


@kernel(inline=True)
def _delay(i, meas, q_m, v_m, f_m):
    """The measurement delay of ``ftpf.run.digital.delayed_tick``, in place: tick i's measurement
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


class LoopWork(NamedTuple):
    """The loop's work arrays, allocated once per run (:func:`loop_work`): the plant's chain
    data and evaluation arrays, the controller's model terms', configurations (4, nq),
    vectors (6, nv), forces (3, 1: f_c, the measured, the sensed), and the RK4 stages' velocities and accelerations (4, nv)
    each (row 0: the step's start)."""

    chain: tuple
    plant: tuple
    terms: tuple
    qbuf: np.ndarray
    buf: np.ndarray
    fbuf: np.ndarray
    vel: np.ndarray
    acc: np.ndarray


def loop_work(plant, cmodel_pin) -> LoopWork:
    """The work arrays of :func:`run` (allocated in Python, once per run), for the plant's
    chain model and the controller's ``pin.Model``."""
    n, nq = plant.model.parent.shape[0], plant.model.nq
    return LoopWork(chain_data(n), plant_data(n), terms_work(cmodel_pin), np.zeros((4, nq)), np.zeros((6, n)),
                    np.zeros((3, 1)), np.zeros((4, n)), np.zeros((4, n)))


#: the evaluations of the plant in a step (:func:`run`): at its start, the RK4 stages 1-3, at its end
START, END = 0, 4
#: the RK4 stages' fractions of the step
STAGE_FRACTION = (0.0, 0.5, 0.5, 1.0)


@entry
def run(i0, i1, x, s, plant, cmodel, ctrl, ref, meas, logs, work):
    """Ticks i0 .. i1 - 1 of the digital loop, from the plant record x = (q, v, f_c, phi,
    t_plant) (updated in place, so that the loop runs in chunks: ``ref``, ``meas.noise`` and
    ``logs`` hold the chunk's rows, row j for tick i0 + j; the plant's time is
    accumulated step by step as the Python simulator does); fills the logs and returns (next
    tick, status, t of the failure, a value for the message). The run is over when the next
    tick exceeds ``s.n_ticks`` or the status is not OK. The controller is ``ctrl`` (a
    :class:`~ftpf.compiled.controller_terms.ControllerRecord`) on the chain model ``cmodel``;
    ``plant.effort`` saturates the commanded torque before the fault and the plant, as
    ``Simulator.saturate``; ``work`` is :func:`loop_work`'s. The one entry of the loop from
    Python: every argument is of the same type for every scenario the loop runs, so numba
    compiles it once (``tests/compiled/test_compiled.py`` checks it)."""
    # Each record is read into its parts once, here: numba keeps every variable in a stack
    # slot and loads the whole of it at each use, and LLVM's SROA splits each such load into
    # its scalars; loads of the plant's or the controller's record in the tick loop cost tens
    # of seconds of compile (the controller's holds both laws, some 1 400 scalars).
    model, env, faults, effort = plant.model, plant.env, plant.faults, plant.effort
    locks, stops, friction, law, contact = plant.locks, plant.stops, plant.friction, plant.law, plant.contact
    alpha, beta, rank_tol = s.alpha, s.beta, s.rank_tol
    adp = ctrl.kind == ADP
    F_fault, W_K = ctrl.adp.data.regressor.F_fault, ctrl.adp.data.critic.W  # what is logged of the ADP law
    noise, filtered, delayed = meas.noise, meas.a.shape[0] > 0, meas.d_q.shape[0] > 1
    sensing = meas.s_a.shape[0] > 0
    n, nq = model.parent.shape[0], model.nq
    cd, pd, tw = work.chain, work.plant, work.terms
    qbuf, buf, vel, acc = work.qbuf, work.buf, work.vel, work.acc
    q, q_m, qs, q0 = qbuf[0], qbuf[1], qbuf[2], qbuf[3]
    v_m, u, u_app, v_new, dv, dq = buf[0], buf[1], buf[2], buf[3], buf[4], buf[5]  # u_app: u saturated
    v, a1 = vel[0], acc[0]
    f_c, f_m, f_read = work.fbuf[0], work.fbuf[1], work.fbuf[2]
    for c in range(nq):
        q[c] = x[c]
    for c in range(n):
        v[c] = x[nq + c]
    f_c[0] = x[nq + n]
    phi = x[nq + n + 1]
    tp = x[nq + n + 2]
    Tc, substeps, euler = s.Tc, s.substeps, s.euler
    h = Tc / substeps
    # what can change the plant's rows, tested once: the event kernels take the large records,
    # and a call of one costs more than the arithmetic of a 2-joint tick
    locking = _any_lock(faults)
    releasing = law.kind == ContactKind.UNILATERAL or _any_finite(stops.lower, stops.upper)
    impacting = law.kind != ContactKind.BILATERAL or _any_finite(stops.lower, stops.upper)
    if locking:
        update_locks(tp, q, v, model, cd, pd, env, faults, locks, stops, rank_tol, law, contact)  # as Simulator.reset
    fresh = False  # the terms at (q, v) of the last step's end serve the next step's start
    for i in range(i0, i1):
        t = i * Tc
        j = i - i0  # the chunk's row
        f_s = f_c
        if sensing:  # the force sensor's reading
            sense(i, t, f_c, meas.s_a, meas.s_bias, meas.s_drift, meas.s_y, meas.s_line, f_read)
            f_s = f_read
        if noise.shape[0] > 0:
            for c in range(n):
                dq[c] = noise[j, c]
                v_m[c] = v[c] + noise[j, n + c]
            integrate(model, q, dq, q_m)
            f_m[0] = f_s[0] + noise[j, 2 * n]
        else:
            copy_to(q, q_m)
            copy_to(v, v_m)
            f_m[0] = f_s[0]
        if delayed:
            _delay(i, meas, q_m, v_m, f_m)
        if filtered:
            _filter(i == 0, meas, model, q_m, v_m, f_m, dq)
        controller_step(ctrl, cmodel, env, tw, u, q_m, v_m, f_m, ref.q_d[j], ref.v_d[j], ref.a_d[j], ref.f_d[j], Tc)
        copy_to(q, logs.q[j])
        copy_to(v, logs.v[j])
        logs.f_c[j, 0], logs.phi[j, 0] = f_c[0], phi
        for c in range(n):
            u_app[c] = min(max(u[c], -effort[c]), effort[c]) if effort.shape[0] > 0 else u[c]
        fault_torque(t, u_app, faults, logs.fault[j])
        copy_to(u, logs.tau[j])
        if adp:
            copy_to(F_fault, logs.fault_hat[j])  # the controller's fault estimate
            copy_to(W_K, logs.W_K[j])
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
        for _s in range(substeps):
            ts = tp
            if locking and update_locks(ts, q, v, model, cd, pd, env, faults, locks, stops, rank_tol, law, contact):
                fresh = False
            # The plant step as its evaluations, each at (qe, ve, te) into a_out, in one loop
            # with one call of plant_terms and plant_solve (inlined here once, not at each of
            # the five places a step evaluates the plant): START at the step's start (again
            # after a tensile release), the RK4 stages 1-3 (or the Euler step), END at its end
            # (again after an impact).
            stage, released, checked, phi0 = START, False, False, 0.0
            qe, ve, te, a_out = q, v, ts, a1
            while True:
                if not fresh:
                    terms = plant_terms(qe, ve, te, model, cd, pd, env, locks, stops, alpha, beta, rank_tol, friction,
                                        law, contact)
                fresh = False
                if stage == END and not checked:
                    checked = True
                    if impacting and terms.status == Status.OK and contact_after_step(
                            tp, q, v, model, pd, terms, law, contact, locks, stops, rank_tol, phi0, q0):
                        continue  # v or the rows changed: the end again
                lam, st = plant_solve(cd, pd, terms, te, u_app, faults, a_out)
                if stage == START and st == Status.OK and releasing and not released:
                    released = True
                    first = 1 + locks.count[0] - terms.r0  # the first stop's multiplier in pd.lam
                    if release_tensile(-lam, pd.lam[first:first + stops.count[0]], ts, law, contact, stops):
                        continue  # a row went: the start again
                if st != Status.OK:
                    return i + 1, st, te, terms.smin
                if stage == END:
                    phi = terms.phi
                    f_c[0] = -lam
                    fresh = True
                    break
                if stage == START:
                    phi0 = terms.phi  # the step's start, for the restitution of an impact at its end
                    copy_to(q, q0)
                if euler or stage == 3:
                    if euler:
                        euler_increment(h, v, a1, dv, v_new)
                    else:
                        rk4_increment(h, v, vel[1], vel[2], vel[3], a1, acc[1], acc[2], acc[3], dv, v_new)
                    integrate(model, q, dv, q)
                    copy_to(v_new, v)
                    if not (_finite(q) and _finite(v)):
                        return i + 1, Status.NONFINITE_STATE, ts + h, 0.0
                    tp = ts + h
                    stage, qe, ve, te, a_out = END, q, v, tp, a1
                    continue
                stage += 1  # RK4 stage k: v + c_k h a_{k-1} at q + c_k h v_{k-1}
                ch = STAGE_FRACTION[stage] * h
                rk4_stage(ch, v, acc[stage - 1], vel[stage - 1], vel[stage], dv)
                integrate(model, q, dv, qs)
                qe, ve, te, a_out = qs, vel[stage], ts + ch, acc[stage]
        for c in range(nq):
            x[c] = q[c]
        for c in range(n):
            x[nq + c] = v[c]
        x[nq + n], x[nq + n + 1], x[nq + n + 2] = f_c[0], phi, tp
    return i1, Status.OK, (i1 - 1) * Tc, 0.0


@kernel(inline=True)
def _any_lock(faults):
    for s in range(faults.kind.shape[0]):
        if faults.kind[s] == FaultKind.LOCK:
            return True
    return False


@kernel(inline=True)
def _any_finite(lower, upper):
    for c in range(lower.shape[0]):
        if np.isfinite(lower[c]) or np.isfinite(upper[c]):
            return True
    return False


@entry
def time_controller(n, cmodel, env, ctrl, q, v, f_c, ref, Tc, tw, u):
    """Run the controller on n recorded measurements (for the benchmark; ``tw`` from
    :func:`~ftpf.compiled.controller_terms.terms_work`, u (nv,) scratch)."""
    total = 0.0
    for i in range(n):
        controller_step(ctrl, cmodel, env, tw, u, q[i], v[i], f_c[i], ref.q_d[i], ref.v_d[i], ref.a_d[i],
                        ref.f_d[i], Tc)
        total += u[0]
    return total
