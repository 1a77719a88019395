"""The real-time controller's tick (:mod:`ftpf.rt`) as one compiled kernel: the safety layer
around the closed loop's own controller step (:func:`~ftpf.compiled.controller_terms.controller_step`,
the same law, not a copy).

The controller's records, the reference grid and the safety layer's settings and state travel
as one ``numba.experimental.structref`` (:class:`RTBox`), made once when the controller is
activated: a call of :func:`rt_update` then unboxes one pointer and the four arrays, instead
of the some 260 arrays of the records (a call of the closed loop's entry with them costs about
130 µs on this machine before any work). Once the caller's arrays are known the box holds them
too, and :func:`rt_bound` unboxes nothing but the pointer.
"""

from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple

import numpy as np
from numba import types
from numba.experimental import structref

from .._kernels.jit import entry
from .controller_terms import controller_step

__all__ = ["Status", "RTSafety", "RTState", "RTArrays", "RTBox", "make_box", "rt_update", "rt_bound", "reference_work",
           "STATUS_MESSAGES", "STATUSES", "CALLS", "OVERRUNS", "LATE", "LAST_NS", "PERIOD_NS", "LATE_PERIODS"]


class Status(IntEnum):
    """What :meth:`ftpf.rt.Controller.update` did (``ctrl.stats`` holds the message of each)."""

    OK = 0  # the controller's torque, within the limits
    LIMITED = 1  # the controller's torque, saturated at the effort limits or rate-limited
    HELD = 2  # bad input (NaN/Inf or out of range): the last safe torque held, the controller not stepped
    DAMPED = 3  # bad input: a damping torque -D v_last instead, the controller not stepped
    STALE = 4  # the time did not advance: the last torque held, the controller not stepped
    NONFINITE_TORQUE = 5  # the controller's torque was not finite: the last safe torque held
    BAD_SHAPE = 6  # an array had another size than at the first call: nothing written, nothing stepped


#: the statuses as the kernel returns them (plain ints)
_OK, _LIMITED, _HELD, _DAMPED, _STALE, _NONFINITE_TORQUE, _BAD_SHAPE = (int(s) for s in Status)

#: status code -> Status member (update returns the member: a lookup, no allocation)
STATUSES = tuple(Status)

STATUS_MESSAGES = {
    Status.OK: "the controller's torque, within the limits",
    Status.LIMITED: "the controller's torque, saturated at the effort limits or limited in rate",
    Status.HELD: "a measurement was NaN, Inf or out of range: the last safe torque is held",
    Status.DAMPED: "a measurement was NaN, Inf or out of range: a damping torque is applied",
    Status.STALE: "the time did not advance since the last update: the last torque is held",
    Status.NONFINITE_TORQUE: "the controller's torque was not finite: the last safe torque is held",
    Status.BAD_SHAPE: "an array had another size than the robot's: nothing was written, the controller not stepped",
}


class RTSafety(NamedTuple):
    """The safety layer's settings as the kernel reads them (see :class:`ftpf.rt.Safety`)."""

    Tc: float  # s, the control period the controller's states advance by
    rate: float  # N·m/s, the torque-rate limit (inf: none)
    v_max: float  # rad/s, a larger |v| is out of range (inf: none)
    f_max: float  # N, a larger |f_c| is out of range (inf: none)
    damping: float  # N·m·s/rad, of the damping fallback
    damp: bool  # bad input damps (else the last safe torque is held)


class RTState(NamedTuple):
    """The safety layer's state, changed in place by :func:`rt_update`."""

    u_last: np.ndarray  # (nv,) N·m, the last torque sent
    v_last: np.ndarray  # (nv,) rad/s, the last good velocity
    t: np.ndarray  # (2,) s: the first update's time (t0 of activate) and the last update's time
    ticks: np.ndarray  # (1,) int64: the updates that stepped the controller
    external: np.ndarray  # (1,) bool: the reference comes from ext (set_reference), not the grid
    counts: np.ndarray  # (len(Status),) int64: the updates that returned each status
    times: np.ndarray  # (N,) ns: the updates' times, a ring buffer (each written by the next call)
    watchdog: np.ndarray  # (5,) int64: CALLS, OVERRUNS, LATE, LAST_NS, PERIOD_NS (below)


#: RTState.watchdog: the updates timed, those longer than the period, the calls later than
#: LATE_PERIODS periods after the previous one, the last call's start (ns, perf_counter_ns) and
#: the period (ns)
CALLS, OVERRUNS, LATE, LAST_NS, PERIOD_NS = range(5)
#: a call later than this many control periods after the previous one counts as late
LATE_PERIODS = 1.5


@structref.register
class RTBoxType(types.StructRef):
    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(t)) for name, t in fields)


class RTBox(structref.StructRefProxy):
    """The real-time controller's records in one structref (made by :func:`make_box`)."""


class RTArrays(NamedTuple):
    """The caller's measurement and torque arrays, held by the box so that :func:`rt_bound`
    unboxes none of them (numba wraps each array argument in a reference-counted record: four
    allocations a call)."""

    q: np.ndarray  # (nq,)
    v: np.ndarray  # (nv,)
    f_c: np.ndarray  # (k,)
    out: np.ndarray  # (nv,) the torque, written


FIELDS = ("ctrl", "cmodel", "env", "tw", "u", "grid", "ext", "limit", "safety", "state", "io")
structref.define_proxy(RTBox, RTBoxType, list(FIELDS))


@entry(refcount=True)
def make_box(ctrl, cmodel, env, tw, u, grid, ext, limit, safety, state, io):
    """The :class:`RTBox` of the records and the caller's arrays ``io`` (an :class:`RTArrays`;
    made when the controller is activated and when it is first given its arrays; the
    constructor compiled and cached here, not in every process)."""
    return RTBox(ctrl, cmodel, env, tw, u, grid, ext, limit, safety, state, io)


@entry(refcount=True)
def rt_update(box, t, q, v, f_c, out, start, took):
    """One real-time tick: check the measurements, step the controller on the reference at
    ``t`` (the grid's tick nearest t - t0, or the external reference), then saturate at the
    effort limits and limit the rate; the torque into ``out`` (nv,). Returns a :class:`Status`.
    A bad input or a time that did not advance leaves the controller's states as they were.
    The watchdog: ``start`` (ns) is this call's start, ``took`` (ns) the previous call's time
    (-1: none), kept in the ring buffer and counted against the period."""
    sf, st = box.safety, box.state
    if (q.shape[0] != box.grid.q_d.shape[1] or v.shape[0] != box.limit.shape[0] or f_c.shape[0] != box.grid.f_d.shape[1]
            or out.shape[0] != box.limit.shape[0]):  # the kernel does not check its indices: never read past an array
        st.counts[_BAD_SHAPE] += 1
        return _BAD_SHAPE
    wd = st.watchdog
    if took >= 0:
        st.times[(wd[CALLS] - 1) % st.times.shape[0]] = took
        if took > wd[PERIOD_NS]:
            wd[OVERRUNS] += 1
    if wd[LAST_NS] > 0 and start - wd[LAST_NS] > LATE_PERIODS * wd[PERIOD_NS]:
        wd[LATE] += 1
    wd[LAST_NS] = start
    wd[CALLS] += 1
    nv = out.shape[0]
    status = _OK
    for c in range(q.shape[0]):
        if not np.isfinite(q[c]):
            status = _DAMPED if sf.damp else _HELD
    for c in range(nv):
        if not (np.abs(v[c]) <= sf.v_max):  # NaN too
            status = _DAMPED if sf.damp else _HELD
    for c in range(f_c.shape[0]):
        if not (np.abs(f_c[c]) <= sf.f_max):
            status = _DAMPED if sf.damp else _HELD
    if status == _OK and st.ticks[0] > 0 and not (t > st.t[1]):
        status = _STALE
    if status == _OK:
        if st.external[0]:
            q_d, v_d, a_d, f_d = box.ext.q_d[0], box.ext.v_d[0], box.ext.a_d[0], box.ext.f_d[0]
        else:
            n = box.grid.q_d.shape[0]
            i = min(max(int(np.rint((t - st.t[0]) / sf.Tc)), 0), n - 1)
            q_d, v_d, a_d, f_d = box.grid.q_d[i], box.grid.v_d[i], box.grid.a_d[i], box.grid.f_d[i]
        controller_step(box.ctrl, box.cmodel, box.env, box.tw, box.u, q, v, f_c, q_d, v_d, a_d, f_d, sf.Tc)
        st.ticks[0] += 1
        st.t[1] = t
        for c in range(nv):
            st.v_last[c] = v[c]
            if not np.isfinite(box.u[c]):
                status = _NONFINITE_TORQUE
    du = sf.rate * sf.Tc
    limited = False
    for c in range(nv):
        if status == _OK:
            u = box.u[c]
        elif status == _DAMPED:
            u = -sf.damping * st.v_last[c]
        else:
            u = st.u_last[c]
        lim = box.limit[c]
        if u > lim:
            u, limited = lim, True
        elif u < -lim:
            u, limited = -lim, True
        if u > st.u_last[c] + du:
            u, limited = st.u_last[c] + du, True
        elif u < st.u_last[c] - du:
            u, limited = st.u_last[c] - du, True
        out[c] = u
        st.u_last[c] = u
    if status == _OK and limited:
        status = _LIMITED
    st.counts[status] += 1
    return status


@entry(refcount=True)
def rt_bound(box, t, start, took):
    """:func:`rt_update` on the arrays the box holds (``box.io``): the caller writes its
    measurements into them and reads the torque from ``io.out``. No argument is an array, so
    the call allocates nothing."""
    io = box.io
    return rt_update(box, t, io.q, io.v, io.f_c, io.out, start, took)


@entry
def reference_work(x, n):
    """A fixed piece of arithmetic, ``n`` rounds over the small array x (updated in place, so
    that nothing is optimised away), with no branch on the data and no allocation: what
    ``ftpf bench-rt`` times beside the update to show the machine's own spread of the time of
    a fixed piece of work (:func:`ftpf.rt.bench`)."""
    m = x.shape[0]
    for r in range(n):
        for c in range(m):
            x[c] = 0.999 * x[c] + 0.001 * x[(c + 1) % m] + 1e-9 * r
    return x[0]
