"""Packing a built scenario into the records of the compiled loop, and running it.

:func:`unsupported` says why a scenario cannot take the compiled path ('' when it can):
the robot has a joint other than a 1-DoF revolute, prismatic or continuous one, the
controller is neither the ADP law nor the baseline (a user's own controller object runs on
the Python backend), a lock holds a continuous joint, or the environment is not one of the
scalar kinds the kernel knows. The plant's constraint stack is the environment's row plus a
row per held lock, as in ``ftpf.plant.simulator``.
:func:`simulate_compiled` returns the same :class:`~ftpf.results.Result` as the Python loop.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .._kernels.dispatch import compile_aside, is_ready
from ..model.chain import chain_arrays, unsupported_joint
from ..plant.contact import EVENT_KINDS
from ..plant.events import lock_state, stop_state
from ..plant.simulator import Simulator, redundant_lock_note
from ..results import Result
from ..run.digital import CHUNK, ControlGrid, delay_buffers, divergence
from ..run.log import log_sizes, new_log, run_result
from ..run.violations import stopped_message
from .controller_terms import ADP, ControllerRecord, controller_step, record, terms_work
from .loop import (
    Logs,
    LoopSettings,
    Measurement,
    Plant,
    Reference,
    loop_work,
    run,
    time_controller,
)
from .plant_terms import Status

#: not a status of the kernel: a ``"stop"`` policy of ``ftpf.run.violations`` ended the run
STOPPED = -1


def unsupported(scenario, built) -> str:
    """Why the compiled loop cannot run this scenario ('' when it can)."""
    # deferred: the Python controllers and plant are needed only for their types and messages
    from ..control.adp import ADPController
    from ..control.baseline import RobustHybridController

    if not isinstance(built.controller, (ADPController, RobustHybridController)):
        return f"the compiled loop does not know the controller '{scenario.controller.kind}'"
    for model in (built.robot.model, built.controller.model):
        reason = unsupported_joint(model, continuous=True)
        if reason:
            return reason
    model = built.robot.model
    for s in built.faults.specs:
        jm = model.joints[model.getJointId(built.robot.joint_of_dof(s.joint))]
        if s.kind == "lock" and jm.nq != jm.nv:
            return f"a lock of joint {s.joint}, whose nq = {jm.nq} != nv = {jm.nv} (only joints with one angle lock)"
    if getattr(built.constraint, "record", None) is None:
        return f"the environment '{scenario.environment.kind}' is not a scalar kind the kernel knows"
    return ""


def _message(status, t_tick, t_stage, value, q, u, v, spec) -> str:
    """The Python loop's message for the kernel's status, from the same builders (q, u, v: the
    last logged tick)."""
    # deferred: the Python controllers and plant are needed only for their types and messages
    from ..plant.simulator import (
        nonfinite_acceleration_error,
        nonfinite_state_error,
        rank_loss_error,
    )

    if status in (Status.DIVERGED_TORQUE, Status.DIVERGED_VELOCITY, Status.NONFINITE_TORQUE,
                  Status.NONFINITE_VELOCITY):
        return f"diverged at t = {t_tick:.4f} s: {divergence(u, v, spec)}"
    if status == Status.RANK_LOSS:
        exc = rank_loss_error(value, t_stage, q)
    elif status == Status.NONFINITE_ACCEL:
        exc = nonfinite_acceleration_error(t_stage, q)
    else:
        exc = nonfinite_state_error(t_stage)
    return f"diverged at t = {t_tick:.4f} s: {exc}"


@dataclass
class Packed:
    """A built scenario as the kernel's records (see :func:`ftpf.compiled.loop.run`); the
    reference and the noise of a chunk of ticks come from :meth:`chunk`."""

    settings: LoopSettings
    plant: Plant
    cmodel: tuple                       # the controller's chain model
    ctrl: ControllerRecord              # the controller
    meas: Measurement                   # its noise is set per chunk
    work: tuple                         # the loop's work arrays (ftpf.compiled.loop.loop_work)
    x: np.ndarray                       # the plant record (q, v, f_c, phi, t)
    grid: ControlGrid
    reference: object                   # ftpf.control.references.Reference
    noise: object                       # ftpf.run.noise.MeasurementNoise or None

    def references(self, i0: int, i1: int) -> Reference:
        """The reference on ticks i0 .. i1 - 1, time first."""
        return Reference(*(np.ascontiguousarray(a, dtype=float)
                           for a in self.reference.grid(np.arange(i0, i1) * self.grid.Tc)))

    def chunk(self, i0: int, i1: int) -> tuple[Reference, Measurement]:
        """The reference on ticks i0 .. i1 - 1 and the measurement record with their noise
        (drawn from the run's stream in tick order, as the Python loop draws it)."""
        refs = self.references(i0, i1)
        if self.noise is None:
            return refs, self.meas
        return refs, self.meas._replace(noise=self.noise.draws(i1 - i0))


def pack(scenario, built) -> Packed:
    """The kernel's records for a built scenario."""
    spec = scenario.simulation
    robot, ctrl, ref = built.robot, built.controller, built.reference
    sim = Simulator(robot, constraint=built.constraint, faults=built.faults, params=built.sim_params)
    rec = sim.reset(built.q0, built.v0)  # the Python checks of the initial state, and its record
    grid = ControlGrid.of(spec, built.substeps)
    nv, k = robot.nv, built.constraint.k
    noise = np.zeros((0, 2 * nv + k))  # no noise; with noise, each chunk has its rows
    f = built.filter
    fa = np.concatenate([f.a_q, f.a_v, f.a_f]) if f is not None else np.zeros(0)
    frame = getattr(built.constraint, "frame_id", robot.tool_frame_id)
    p = built.sim_params
    settings = LoopSettings(grid.n_ticks, grid.Tc, grid.substeps, p.integrator == "euler",
                            float(p.baumgarte_alpha), float(p.baumgarte_beta), float(p.rank_tol),
                            float(spec.max_torque), float(spec.max_velocity))
    env = built.constraint.record
    contact = sim.contact_state  # after the reset's separation test (the same record, ftpf.plant.events)
    lower, upper, _ = sim.stop_limits
    plant = Plant(chain_arrays(sim.model, frame), env, built.faults.table,
                  np.array(p.effort_limit, dtype=float), lock_state(nv), sim.friction, sim.contact, contact,
                  stop_state(lower, upper, p.stop_restitution))
    sensor = built.sensor
    if sensor is not None:  # the force sensor's constants and its state (ftpf.run.sensor)
        state = sensor.create_data()
        sensed = (sensor.a, sensor.bias, sensor.drift, state.y, state.line)
    else:
        sensed = (np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0), np.zeros((1, 0)))
    meas = Measurement(*sensed, noise, fa, np.zeros(robot.nq), np.zeros(nv), np.zeros(k),
                       *delay_buffers(spec.measurement_delay, robot.nq, nv, k))
    return Packed(settings=settings, plant=plant, cmodel=chain_arrays(ctrl.model, frame), work=loop_work(plant, ctrl.model),
                  ctrl=record(ctrl, built.q0, built.v0), meas=meas,
                  x=np.concatenate([rec.q, rec.v, rec.f_c[:1], rec.phi[:1], [rec.t]]), grid=grid, reference=ref,
                  noise=built.noise)


def simulate_compiled(scenario, built, watch, *, progress=None, monitor=None) -> Result:
    """The closed loop of :func:`ftpf.closed_loop.simulate` in the compiled kernel, run in
    chunks of at most :data:`CHUNK` ticks (fewer to call ``progress`` every 1 % or ``monitor``
    at its rate); ``watch`` (a :class:`~ftpf.run.violations.Watch`) checks every tick of a
    chunk, and a ``"stop"`` it finds ends the run at that tick; each chunk's logged rows are
    kept (``simulation.log_every``)."""
    spec = scenario.simulation
    t_wall = time.perf_counter()
    P = pack(scenario, built)
    grid = P.grid
    nq, nv, k = built.robot.nq, built.robot.nv, built.constraint.k
    n_ticks, Tc = P.settings.n_ticks, P.settings.Tc
    T = n_ticks + 1
    sizes = log_sizes(nq, nv, k, built.controller.n_critic)
    out = new_log(grid, sizes)
    chunk = min(T, CHUNK)
    if progress is not None:
        chunk = min(chunk, max(1, n_ticks // 100))
    if monitor is not None:
        chunk = min(chunk, max(1, int(round(spec.control_rate / getattr(monitor, "rate", 30.0)))))
    logs = Logs(*(np.full((chunk, sizes[name]), np.nan) for name in Logs._fields))
    i, status, t_fail, value = 0, Status.OK, 0.0, 0.0
    aside = _controller_aside(P, logs)
    t_loop = time.perf_counter()
    while i < T and status == Status.OK:
        i0, i1 = i, min(T, i + chunk)
        ref, meas = P.chunk(i0, i1)
        try:
            i, status, t_fail, value = run(i0, i1, P.x, P.settings, P.plant, P.cmodel, P.ctrl, ref, meas, logs, P.work)
        finally:
            if aside is not None:  # the loop is compiled: what the other process did is in the cache
                aside.stop()
                aside = None
        m = i - i0
        stop = watch.see(i0, np.arange(i0, i) * Tc, logs.q[:m], logs.tau[:m], logs.f_c[:m])
        if stop and (status == Status.OK or stop[0] < i - 1):  # a divergence at the same tick says more
            i, status, stopped = stop[0] + 1, STOPPED, stop
        ticks = np.arange(i0, i)
        keep = grid.logged(ticks)
        rows, kept = grid.log_row(ticks[keep]), keep.nonzero()[0]
        for name in Logs._fields:
            out[name][rows] = getattr(logs, name)[kept]
        out["q_d"][rows], out["v_d"][rows], out["f_d"][rows] = ref.q_d[kept], ref.v_d[kept], ref.f_d[kept]
        out["t"][rows] = ticks[keep] * Tc
        if status == Status.OK and i < T:
            if progress is not None:
                progress(i - 1, n_ticks)
            if monitor is not None:
                last = kept[-1]
                monitor((i - 1) * Tc, P.x[:nq].copy(), P.x[nq + nv:nq + nv + k].copy(), logs.fault[last])
    t_end = time.perf_counter()
    success = status == Status.OK
    used = grid.log_row(i - 1) + 1 if i else 0
    if status == STOPPED:
        message = stopped_message(stopped[0] * Tc, stopped[1])
    else:
        message = f"completed {spec.duration:g} s" if success else _message(
            status, (i - 1) * Tc, t_fail, value, out["q"][used - 1], out["tau"][used - 1], out["v"][used - 1], spec)
    locks = P.plant.locks
    events = min(int(locks.count[1]), locks.event_t.shape[0])
    notes = [redundant_lock_note(int(j), float(t)) for j, t in zip(locks.event_joint[:events], locks.event_t[:events])]
    c = P.plant.contact
    logged = min(int(c.count[2]), c.event_t.shape[0])
    return run_result(scenario, built.sim_params, out, used, success=success, message=message, notes=notes,
                      events=[(c.event_t[e], EVENT_KINDS[c.event_kind[e]], c.event_impulse[e], c.event_joint[e])
                              for e in range(logged)], counts=(c.count[0], c.count[1], c.count[3], c.impulse[0]),
                      wall_time=t_end - t_wall, timing={"backend": "compiled", "loop_s": t_end - t_loop,
                                                        "setup_s": t_loop - t_wall, "ticks": i},
                      identified=built.controller.identified(P.ctrl.adp.data) if P.ctrl.kind == ADP else {})


def _controller_aside(P: Packed, logs: Logs):
    """On a cold kernel cache (the loop not compiled yet): the controller's kernels (both laws
    and their inputs) compile in a forked process (:func:`~ftpf._kernels.dispatch.compile_aside`)
    while this one compiles the plant's, which the loop's typing reaches first; None when the
    loop is ready or nothing was started."""
    if is_ready(run, (0, 1, P.x, P.settings, P.plant, P.cmodel, P.ctrl, P.references(0, 1), P.meas, logs, P.work)):
        return None
    vec = np.zeros(1)  # the arrays' types only: u, q, v, f_c and the references' rows
    return compile_aside(controller_step, (P.ctrl, P.cmodel, P.plant.env, P.work.terms, *(vec,) * 8, P.settings.Tc))


def controller_step_seconds(scenario, built, result) -> float:
    """Seconds per compiled controller step, timed along the states of ``result`` (a run
    of ``scenario``): the kernel's law alone, as the benchmark reports it."""
    n = len(result)
    ref = Reference(*(np.ascontiguousarray(a, dtype=float) for a in built.reference.grid(result.t)))

    def timed(count):
        P = pack(scenario, built)  # a fresh controller state each time
        args = (P.cmodel, P.plant.env, P.ctrl, result.q, result.v, result.f_c, ref, P.settings.Tc,
                terms_work(built.controller.model), np.zeros(built.robot.nv))
        t0 = time.perf_counter()
        time_controller(count, *args)
        return time.perf_counter() - t0

    timed(2)  # compile outside the timing
    return timed(n) / max(1, n)
