"""The controller on a real robot: a real-time step with a lifecycle and a safety layer.

::

    ctrl = ftpf.rt.Controller.from_scenario(scenario)    # configure: every allocation is here
    ctrl.activate(q0, v0, t0=0.0)                         # resets every state
    status = ctrl.update(t, q, v, f_c, out=tau)           # fills tau (nv,) in place; a Status
    ctrl.set_reference(q_d, v_d, a_d, f_d)                # optional: an external reference
    ctrl.fault_estimate, ctrl.stats, ctrl.deactivate()

The tick is the closed loop's own controller step, compiled (:mod:`ftpf.compiled.rt_terms`):
the same law and the same model terms as ``ftpf.simulate``'s compiled backend, so that fed the
measurements a run logged, ``update`` gives that run's torques (tests/run/test_rt.py). It
allocates nothing after :meth:`Controller.activate`; the shapes and dtypes of its arrays are
checked at the first call.

The safety layer (:class:`Safety`, on by default, each part a setting): saturation at the
model's effort limits, a torque-rate limit (libfranka's 1,000 N·m/s), a guard against NaN,
Inf or out-of-range measurements that holds the last safe torque or damps, and a watchdog
that counts the updates that took longer than the control period and the calls that came
late. :attr:`Controller.stats` gives the update's time as p50 / p99 / p99.9 / max, not a mean.

What it leaves to the caller: the measurement filter and delay of a scenario (a real sensor
has its own), and the real-time loop itself (a thread or process at the control rate, its
garbage collector off: ``gc.disable()`` around the loop, as ``ftpf bench-rt`` measures), which
:func:`realtime_process` and :func:`wait_until` help to set up.

:class:`Plant` is the other side, for testing such a loop without an arm: the scenario's true
arm with its fault against its environment, stepped one control period at a time with the
torque given, on the closed loop's own compiled plant step (its controller is the torque
given): fed the torques a run logged, it reproduces that run's states.

::

    plant = ftpf.rt.Plant.from_scenario(scenario)
    status = plant.step(tau)                              # one period; plant.q, .v, .f_c, .t

:func:`realtime_process` prepares the process a loop runs in (its own core, the FIFO
scheduler, its memory locked) and says what the system granted; :func:`wait_until` waits for a
period's start by sleeping, then spinning the last fraction of a millisecond.
"""

from __future__ import annotations

import ctypes
import os
import sys
import time
from dataclasses import dataclass

import numba
import numpy as np

from ._kernels.dispatch import entry_point
from .compiled.backend import pack, unsupported
from .compiled.controller_terms import ADP, EXTERNAL, record
from .compiled.loop import Logs, Reference, run
from .compiled.plant_terms import Status as PlantStatus
from .compiled.rt_terms import (
    CALLS,
    LATE,
    OVERRUNS,
    PERIOD_NS,
    STATUS_MESSAGES,
    STATUSES,
    RTArrays,
    RTSafety,
    RTState,
    Status,
    make_box,
    reference_work,
    rt_bound,
    rt_update,
)
from .errors import DimensionError, RealtimeError, ScenarioError, SimulationError
from .model.dynamics import effort_limit
from .run.build import build
from .run.log import log_sizes
from .scenario import Scenario, with_overrides
from .settings.fields import Checked, choice, nonnegative
from .settings.shapes import as_vector

__all__ = ["Controller", "Plant", "PlantStatus", "ProcessSetup", "Safety", "Status", "STATUS_MESSAGES",
           "realtime_process", "wait_until"]

#: update times kept for the statistics (a ring buffer; 100 s at 1 kHz)
TIMES_KEPT = 100_000


@dataclass(frozen=True)
class Safety(Checked):
    """The safety layer of :class:`Controller` (0 turns a bound off)."""

    saturate: bool = True  # clip the torque at the model's effort limits (URDF effort)
    rate_limit: float = nonnegative(1000.0)  # N·m/s, the torque-rate limit (libfranka's); 0: none
    bad_input: str = choice("hold", ("hold", "damp"))  # on NaN/Inf or out-of-range input: hold the
                             # last safe torque, or damp with -damping v_last
    damping: float = nonnegative(2.0)  # N·m·s/rad, of the damping fallback
    v_max: float = nonnegative(50.0)  # rad/s, a larger |v| is out of range; 0: no bound
    f_max: float = nonnegative(1e4)  # N, a larger |f_c| is out of range; 0: no bound
    period: float = nonnegative(0.0)  # s, the control period; 0: the scenario's 1 / control_rate

    @classmethod
    def off(cls) -> "Safety":
        """No saturation, no rate limit, no range bounds (NaN and Inf are still caught)."""
        return cls(saturate=False, rate_limit=0.0, v_max=0.0, f_max=0.0)


def _compiled_build(scenario, where: str, what: str, *, one_row: bool = False):
    """The Built of ``scenario`` for this module's classes: a ScenarioError (naming ``where``,
    ``what`` runs on the compiled kernels) for a non-scenario or a scenario the compiled loop
    does not take (``one_row``: nor an environment of more than one row)."""
    if not isinstance(scenario, Scenario):
        raise ScenarioError(f"a {type(scenario).__name__} is not a scenario", where=where,
                            hint="pass ftpf.load_scenario(...) or ftpf.Scenario(...)")
    built = build(scenario)
    reason = unsupported(scenario, built)
    if not reason and one_row and built.constraint.k != 1:
        reason = f"the environment has {built.constraint.k} rows (one is supported)"
    if reason:
        raise ScenarioError(f"{what} on the compiled kernels, and {reason}", where=f"{where}('{scenario.name}')",
                            hint="see docs/realtime.md for what it supports")
    return built


def _bound(x: float) -> float:
    return float(x) if x > 0 else np.inf


class Controller:
    """A position-force controller of ftpf for a real-time loop (see the module docstring).
    Made by :meth:`from_scenario`: the scenario's robot model (the controller's nominal one,
    the fair protocol's), environment, reference and controller."""

    def __init__(self, scenario: Scenario, built, packed, safety: Safety):
        self.scenario, self.safety = scenario, safety
        self._built, self._packed = built, packed
        robot = built.robot
        self.nq, self.nv, self.k = robot.nq, robot.nv, built.constraint.k
        self.period = safety.period or 1.0 / scenario.simulation.control_rate
        self._grid = packed.references(0, packed.grid.n_ticks + 1)  # the closed loop's reference grid
        self._ext = Reference(np.zeros((1, self.nq)), np.zeros((1, self.nv)), np.zeros((1, self.nv)),
                              np.zeros((1, self.k)))
        self._limit = effort_limit(built.controller.model) if safety.saturate else np.full(self.nv, np.inf)
        self._kernel_safety = RTSafety(float(self.period), _bound(safety.rate_limit), _bound(safety.v_max),
                                       _bound(safety.f_max), float(safety.damping), safety.bad_input == "damp")
        self._box = None
        self._state = None
        self._checked = False
        self._arrays = self._entry = None  # the first update's arrays (the box holds them), rt_bound's entry
        self._external = False  # set_reference's, kept across activate

    @classmethod
    def from_scenario(cls, scenario: Scenario, *, safety: Safety | None = None) -> "Controller":
        """Configure the controller of ``scenario`` (a :class:`~ftpf.scenario.Scenario`): its
        robot, environment, reference and controller, on the compiled kernels. Raises
        :class:`~ftpf.errors.ScenarioError` for a scenario the compiled controller does not take."""
        built = _compiled_build(scenario, "ftpf.rt.Controller.from_scenario", "the real-time controller runs",
                                one_row=True)
        return cls(scenario, built, pack(scenario, built), safety or Safety())

    # ---------------------------------------------------------------- lifecycle
    def activate(self, q0, v0, *, t0: float = 0.0) -> None:
        """Reset every state at the measured (q0 (nq,), v0 (nv,)) at time ``t0`` (s): the
        controller's (observer, identifier, critic, force integral), the safety layer's (the
        last torque is zero) and the statistics. The reference grid starts at ``t0``."""
        q0 = self._vector(q0, self.nq, "q0", "activate")
        v0 = self._vector(v0, self.nv, "v0", "activate")
        ctrl = record(self._built.controller, q0, v0)
        watchdog = np.zeros(5, dtype=np.int64)
        watchdog[PERIOD_NS] = int(self.period * 1e9)
        self._state = RTState(np.zeros(self.nv), v0.copy(), np.array([float(t0), float(t0)]), np.zeros(1, dtype=np.int64),
                              np.array([self._external]), np.zeros(len(Status), dtype=np.int64), np.zeros(TIMES_KEPT),
                              watchdog)
        self._took = -1
        P = self._packed
        self._members = (ctrl, P.cmodel, P.plant.env, P.work.terms, np.zeros(self.nv), self._grid, self._ext,
                         self._limit, self._kernel_safety, self._state)
        io = self._arrays or (np.zeros(self.nq), np.zeros(self.nv), np.zeros(self.k), np.zeros(self.nv))
        self._box = make_box(*self._members, RTArrays(*io))  # the arrays of the first update, once known
        self._ctrl_record = ctrl
        if not rt_update.signatures:  # load the kernels from numba's cache now, not in the first update
            box, f64, i64 = numba.typeof(self._box), numba.typeof(np.zeros(0)), numba.int64
            rt_update.compile((box, numba.float64, f64, f64, f64, f64, i64, i64))
            rt_bound.compile((box, numba.float64, i64, i64))

    def deactivate(self) -> None:
        """Stop: :meth:`update` raises until the next :meth:`activate`."""
        self._box = None

    @property
    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q0 (nq,), v0 (nv,)): the scenario's initial state, where its reference starts (copies)."""
        return self._built.q0.copy(), self._built.v0.copy()

    @property
    def active(self) -> bool:
        return self._box is not None

    # ---------------------------------------------------------------- the tick
    def update(self, t: float, q, v, f_c, out) -> Status:
        """One control tick at time ``t`` (s) from the measured q (nq,), v (nv,), f_c (k,):
        the torque into ``out`` (nv,), float64 arrays. Returns a :class:`Status`. Allocates
        nothing; the arrays' shapes and dtypes are checked at the first call."""
        box = self._box
        if box is None:
            raise SimulationError("update before activate", where="ftpf.rt.Controller.update",
                                  hint="call ctrl.activate(q0, v0) first (and again after deactivate)")
        start = time.perf_counter_ns()
        arrays = self._arrays
        if arrays is not None and q is arrays[0] and v is arrays[1] and f_c is arrays[2] and out is arrays[3] \
                and type(t) is float:  # the arrays the box holds: their compiled entry, no argument an array
            status = self._entry(box, t, start, self._took)
        else:
            self._check(t, q, v, f_c, out)  # the shapes at the first call; later the kernel's BAD_SHAPE
            start = time.perf_counter_ns()
            status = rt_update(box, t, q, v, f_c, out, start, self._took)  # typed by numba's dispatcher
            if arrays is None and isinstance(t, float):  # the first call's arrays: the box holds them from now on
                self._arrays = (q, v, f_c, out)
                self._box = make_box(*self._members, RTArrays(q, v, f_c, out))
                self._entry = entry_point(rt_bound, (self._box, t, start, self._took))
        self._took = time.perf_counter_ns() - start
        return STATUSES[status]

    def set_reference(self, q_d, v_d, a_d, f_d) -> None:
        """Track q_d (nq,), v_d, a_d (nv,) and f_d (k,) from now on instead of the scenario's
        reference (until :meth:`clear_reference`)."""
        for a, b, n, name in ((self._ext.q_d[0], q_d, self.nq, "q_d"), (self._ext.v_d[0], v_d, self.nv, "v_d"),
                              (self._ext.a_d[0], a_d, self.nv, "a_d"), (self._ext.f_d[0], f_d, self.k, "f_d")):
            a[:] = self._vector(b, n, name, "set_reference")
        self._external = True
        if self._state is not None:
            self._state.external[0] = True

    def clear_reference(self) -> None:
        """Track the scenario's reference again."""
        self._external = False
        if self._state is not None:
            self._state.external[0] = False

    # ---------------------------------------------------------------- readouts
    @property
    def fault_estimate(self) -> np.ndarray:
        """(nv,) N·m, the observer's estimate of the actuator fault F_a (NaN for the baseline)."""
        if self._box is None or self._ctrl_record.kind != ADP:
            return np.full(self.nv, np.nan)
        return self._ctrl_record.adp.data.observer.F_hat.copy()

    @property
    def stats(self) -> dict:
        """The update's time (µs: p50, p99, p99.9, max over the last :data:`TIMES_KEPT`
        updates), the watchdog's counts (updates longer than the period, late calls) and how
        often each status came, with its message."""
        if self._state is None:
            wd, times = np.zeros(5, dtype=np.int64), np.zeros(0)
        else:
            wd = self._state.watchdog
            times = self._state.times.copy()
            if wd[CALLS] and self._took >= 0:  # the last call's time, which the next call would keep
                times[(wd[CALLS] - 1) % TIMES_KEPT] = self._took
            times = times[:int(min(wd[CALLS], TIMES_KEPT))] / 1e3
        n = times.shape[0]
        p = np.percentile(times, [50, 99, 99.9]) if n else np.full(3, np.nan)
        counts = self._state.counts if self._state is not None else np.zeros(len(Status), dtype=np.int64)
        return {"calls": int(wd[CALLS]), "p50_us": float(p[0]), "p99_us": float(p[1]), "p999_us": float(p[2]),
                "max_us": float(times.max()) if n else float("nan"), "period_us": self.period * 1e6,
                "overruns": int(wd[OVERRUNS]), "late_calls": int(wd[LATE]),
                "statuses": {s.name: {"count": int(counts[s]), "message": STATUS_MESSAGES[s]} for s in Status}}

    # ---------------------------------------------------------------- checks
    def _vector(self, x, n: int, name: str, where: str) -> np.ndarray:
        try:
            a = np.asarray(x, dtype=float)
        except (TypeError, ValueError):
            raise DimensionError(f"{name} is not an array of numbers", where=f"ftpf.rt.Controller.{where}",
                                 hint=f"give {n} floats") from None
        return as_vector(a, n, name, where=f"ftpf.rt.Controller.{where}")

    def _check(self, t, q, v, f_c, out) -> None:
        """Arrays that are not the ones the first call checked: 1-D, float64, C-contiguous, and, at
        the first call, of the robot's sizes (the kernel is compiled for these; another dtype would
        compile it again inside the loop). After the first call a wrong size is the kernel's
        BAD_SHAPE."""
        first = not self._checked
        if not isinstance(t, (float, int, np.floating, np.integer)) or isinstance(t, bool):
            raise DimensionError(f"t is a {type(t).__name__}, expected a float (s)", where="ftpf.rt.Controller.update",
                                 hint="the time of the measurement, s")
        for a, n, name in ((q, self.nq, "q"), (v, self.nv, "v"), (f_c, self.k, "f_c"), (out, self.nv, "out")):
            if not isinstance(a, np.ndarray) or a.dtype != np.float64 or a.ndim != 1 or (first and a.shape != (n,)) \
                    or not a.flags.c_contiguous:
                got = (f"{a.dtype} array of shape {a.shape}" if isinstance(a, np.ndarray) else type(a).__name__)
                raise DimensionError(f"{name} is a {got}, expected a C-contiguous float64 array of shape ({n},)",
                                     where="ftpf.rt.Controller.update",
                                     hint="allocate the arrays once, before the loop: np.zeros(n) (and copy into them)")
        if not out.flags.writeable:
            raise DimensionError("out is read-only", where="ftpf.rt.Controller.update", hint="pass a writable array")
        self._checked = True


class Plant:
    """The plant of a scenario stepped one control period at a time with the caller's torque (see
    the module docstring): the true arm (not the controllers' nominal model) with the scenario's
    faults, effort saturation and environment, at ``simulation.substeps`` sub-steps a period.
    Made by :meth:`from_scenario`; the state after each :meth:`step` is :attr:`q`, :attr:`v`,
    :attr:`f_c` (read-only views, updated in place) at time :attr:`t`."""

    def __init__(self, scenario: Scenario, built):
        self.scenario, self._built = scenario, built
        self.nq, self.nv, self.k = built.robot.nq, built.robot.nv, built.constraint.k
        self.period = 1.0 / scenario.simulation.control_rate
        sizes = log_sizes(self.nq, self.nv, self.k, built.controller.n_critic)
        self._logs = Logs(*(np.full((1, sizes[name]), np.nan) for name in Logs._fields))
        self._checked = False
        self.reset()

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> "Plant":
        """The plant of ``scenario``, at its initial state. Raises
        :class:`~ftpf.errors.ScenarioError` for a scenario the compiled loop does not take."""
        return cls(scenario, _compiled_build(scenario, "ftpf.rt.Plant.from_scenario", "the plant steps"))

    def reset(self) -> None:
        """Back to the scenario's initial state at t = 0 (its records made again: allocates)."""
        P = pack(self.scenario, self._built)
        # the loop's records with the torque given for a controller, and no last tick
        self._ctrl = P.ctrl._replace(kind=EXTERNAL)
        self._settings = P.settings._replace(n_ticks=np.iinfo(np.int64).max)
        self._ref, self._meas = P.chunk(0, 1)
        self._P, self._tick = P, 0
        self._run = run  # the loop's dispatcher, then its compiled entry (step)
        x = P.x
        self.q, self.v, self.f_c = (x[a:b].view() for a, b in ((0, self.nq), (self.nq, self.nq + self.nv),
                                                                (self.nq + self.nv, self.nq + self.nv + self.k)))
        for a in (self.q, self.v, self.f_c):
            a.flags.writeable = False

    @property
    def t(self) -> float:
        """The time of the state (s): the periods stepped times the period."""
        return self._tick * self.period

    def step(self, tau) -> PlantStatus:
        """Apply ``tau`` (nv,), N·m, for one control period; a :class:`PlantStatus` (``OK``, or
        why the plant stopped: a non-finite torque, a divergence, a rank loss of the contact).
        The shape and dtype are checked at the first call; no array is allocated after it. A step
        that does not end OK leaves the state as it was."""
        if not self._checked:
            if not isinstance(tau, np.ndarray) or tau.dtype != np.float64 or tau.shape != (self.nv,):
                got = f"{tau.dtype} array of shape {tau.shape}" if isinstance(tau, np.ndarray) else type(tau).__name__
                raise DimensionError(f"tau is a {got}, expected a float64 array of shape ({self.nv},)",
                                     where="ftpf.rt.Plant.step", hint="allocate it once, before the loop: np.zeros(nv)")
            self._checked = True
        self._ctrl.torque[:] = tau
        P, i = self._P, self._tick
        args = (i, i + 1, P.x, self._settings, P.plant, P.cmodel, self._ctrl, self._ref, self._meas, self._logs, P.work)
        nxt, status, _, _ = self._run(*args)
        if self._run is run:  # compiled or loaded now: the records' types are fixed until reset
            self._run = entry_point(run, args)
        if status == PlantStatus.OK:
            self._tick = nxt
        return PlantStatus(status)


@dataclass(frozen=True)
class ProcessSetup:
    """What :func:`realtime_process` obtained for the calling process."""

    core: int | None  # the one core the process runs on; None: not pinned
    priority: int  # its SCHED_FIFO priority; 0: the ordinary scheduler
    memory_locked: bool  # its pages are locked in memory (mlockall), now and to come
    refused: tuple[str, ...] = ()  # what was asked and not granted, and the system's reason


#: mlockall's flags (Linux): the pages mapped now and those mapped later
_MCL_CURRENT, _MCL_FUTURE = 1, 2


def realtime_process(*, core: int | None = None, priority: int = 80, lock_memory: bool = True) -> ProcessSetup:
    """Prepare the calling process for a control loop, as a real-time controller's process is:
    pin it to ``core`` (None: leave it where it is), move it to the FIFO scheduler at
    ``priority`` (0: leave it on the ordinary one) and lock its memory. Each part the system
    refuses (no privilege, not Linux) is left as it was and named in
    :attr:`ProcessSetup.refused`; a core the process may not use or a priority out of range is a
    :class:`~ftpf.errors.RealtimeError`.

    A FIFO process that never sleeps is throttled by Linux for 50 ms of every second (the
    default ``kernel.sched_rt_runtime_us`` of 950,000): wait for each period with
    :func:`wait_until`, which sleeps through most of it."""
    where = "ftpf.rt.realtime_process"
    linux = sys.platform.startswith("linux")
    allowed = sorted(os.sched_getaffinity(0)) if linux else []
    if core is not None and linux and (isinstance(core, bool) or not isinstance(core, int) or core not in allowed):
        raise RealtimeError(f"core {core!r} is not one this process may run on", where=where,
                            hint=f"one of {allowed}, or None")
    if isinstance(priority, bool) or not isinstance(priority, int) or priority < 0:
        raise RealtimeError(f"priority {priority!r} is not a scheduler priority", where=where,
                            hint="0 (the ordinary scheduler), or a FIFO priority such as 80")
    top = os.sched_get_priority_max(os.SCHED_FIFO) if linux else 0
    if linux and priority > top:
        raise RealtimeError(f"priority {priority} is above this system's FIFO maximum", where=where, hint=f"1 to {top}")
    refused = []
    if core is not None and linux:
        os.sched_setaffinity(0, {core})
    elif core is not None:
        refused.append(f"core {core}: pinning a process needs Linux")
        core = None
    if priority:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except (AttributeError, OSError) as e:
            refused.append(f"FIFO priority {priority}: {e} (it needs root or CAP_SYS_NICE, or an rtprio limit "
                           "in /etc/security/limits.conf)")
            priority = 0
    locked = False
    if lock_memory and linux:
        locked = ctypes.CDLL(None, use_errno=True).mlockall(_MCL_CURRENT | _MCL_FUTURE) == 0
        if not locked:
            refused.append(f"locking the memory: {os.strerror(ctypes.get_errno())} (it needs root or "
                           "CAP_IPC_LOCK, or a memlock limit)")
    elif lock_memory:
        refused.append("locking the memory: it needs Linux")
    return ProcessSetup(core, priority, locked, tuple(refused))


def wait_until(deadline: float, *, spin: float = 4e-4) -> None:
    """Return at ``deadline`` (a :func:`time.perf_counter` time, s): sleep until ``spin``
    seconds before it, then spin on the clock. A sleep alone wakes up to half a millisecond late
    on a virtual machine; a spin alone keeps the core busy all the time, which a FIFO process
    may not (see :func:`realtime_process`)."""
    left = deadline - time.perf_counter() - spin
    if left > 0:
        time.sleep(left)
    while time.perf_counter() < deadline:
        pass


def bench(scenario: Scenario, *, calls: int = 100_000, safety: Safety | None = None) -> list[dict]:
    """Time :meth:`Controller.update` over ``calls`` updates fed the measurements of a closed
    loop run of ``scenario`` (``calls`` control periods of it, compiled): once with the garbage
    collector off during the loop (how a real-time loop runs) and once with it on. Each row:
    ``gc``, the update's p50 / p99 / p99.9 / max (µs), the overruns of the period and the
    bytes the updates leave allocated (tracemalloc, the allocations made within
    :meth:`Controller.update`, in a pass of its own after a warm-up of a tenth of the calls;
    negative when they freed more than they kept). A last row, ``gc`` =
    ``"reference"``, times a fixed compiled workload of the same p50 in the same way: the
    spread this machine gives any fixed piece of work (no overruns or bytes: None)."""
    import gc
    import inspect
    import tracemalloc

    from .closed_loop import simulate

    ctrl = Controller.from_scenario(scenario, safety=safety)
    duration = calls * ctrl.period
    run = simulate(with_overrides(scenario, {"simulation.duration": duration, "simulation.log_every": 1,
                                             "simulation.raise_on_failure": False}))
    n = len(run)
    rows_q, rows_v, rows_f = (np.ascontiguousarray(a) for a in (run.q, run.v, run.f_c))
    states = [(rows_q[i], rows_v[i], rows_f[i]) for i in range(n)]  # views made before the loop
    times = [float(i * ctrl.period) for i in range(calls)]
    out = np.zeros(ctrl.nv)

    q, v, f = np.zeros(ctrl.nq), np.zeros(ctrl.nv), np.zeros(ctrl.k)  # the loop's buffers, as a real loop's

    def loop(first: int, last: int):
        for i in range(first, last):
            q_i, v_i, f_i = states[i % n]
            q[:], v[:], f[:] = q_i, v_i, f_i
            ctrl.update(times[i], q, v, f, out)

    rows = []
    was = gc.isenabled()
    for gc_on in (False, True):
        ctrl.activate(run.q[0], run.v[0])
        (gc.enable if gc_on else gc.disable)()
        try:
            loop(0, calls)
        finally:
            (gc.enable if was else gc.disable)()
        st = ctrl.stats
        rows.append({"gc": "on" if gc_on else "off", "calls": calls, "p50_us": st["p50_us"], "p99_us": st["p99_us"],
                     "p999_us": st["p999_us"], "max_us": st["max_us"], "overruns": st["overruns"], "run_ticks": n})
    # the allocations apart (tracemalloc slows every allocation the timing would count):
    # after a warm-up of a tenth of the calls, what the rest leave allocated
    ctrl.activate(run.q[0], run.v[0])
    source, first = inspect.getsourcelines(Controller.update)
    lines = range(first, first + len(source))  # what update allocates, not this loop or the snapshots

    def held() -> int:
        return sum(trace.size for trace in tracemalloc.take_snapshot().traces
                   if any(frame.filename == __file__ and frame.lineno in lines for frame in trace.traceback))

    tracemalloc.start(2)
    try:
        warm = max(1, calls // 10)
        loop(0, warm)
        before = held()
        loop(warm, calls)
        allocated = held() - before
    finally:
        tracemalloc.stop()
    for row in rows:
        row["allocated_bytes"] = int(allocated)
    rows.append(_reference_row(rows[0]["p50_us"], calls))
    return rows


def _reference_row(p50_us: float, calls: int) -> dict:
    """The machine's own spread: a fixed compiled workload (:func:`~ftpf.compiled.rt_terms.reference_work`)
    sized to the update's p50 and timed as the update is, over ``calls`` calls with the
    collector off. Its p99 / p50 is what this machine makes of a piece of work that does not
    change from call to call."""
    import gc

    x = np.linspace(0.0, 1.0, 8)
    reference_work(x, 1)  # compiled or loaded outside the timing
    work = entry_point(reference_work, (x, 1))  # called as update calls its kernel: no dispatcher
    t0 = time.perf_counter_ns()
    work(x, 20_000)
    per_round = max((time.perf_counter_ns() - t0) / 20_000, 1e-3)  # ns
    n = max(1, int(round(p50_us * 1e3 / per_round)))
    took = np.empty(calls)
    was = gc.isenabled()
    gc.disable()
    try:
        for i in range(calls):
            start = time.perf_counter_ns()
            work(x, n)
            took[i] = time.perf_counter_ns() - start
    finally:
        (gc.enable if was else gc.disable)()
    p50, p99, p999 = (float(np.percentile(took, p)) / 1e3 for p in (50, 99, 99.9))
    return {"gc": "reference", "calls": calls, "p50_us": p50, "p99_us": p99, "p999_us": p999,
            "max_us": float(took.max()) / 1e3, "overruns": None, "run_ticks": None, "allocated_bytes": None}
