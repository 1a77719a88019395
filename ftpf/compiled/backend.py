"""Packing a built scenario into the arrays of the compiled loop, and running it.

:func:`unsupported` says why a scenario cannot take the compiled path ('' when it can):
the robot has a joint other than a 1-DoF revolute one, the controller is neither the ADP
law nor the baseline, a fault is a lock, or the constraint is not one of the scalar kinds the
kernel knows.
:func:`simulate_compiled` returns the same :class:`~ftpf.results.Result` as the Python loop.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..results import Result
from ..scenario import scenario_to_dict
from ..simulator import Simulator
from . import loop as K
from .chain import chain_arrays, unsupported_joint

_FAULT_KINDS = {"bias": K.F_CONST, "step": K.F_CONST, "ramp": K.F_RAMP, "sinusoid": K.F_SINUSOID,
                "intermittent": K.F_INTERMITTENT, "loss_of_effectiveness": K.F_LOE}


def _constraint_arrays(scenario, built):
    from ..constraints import Cylinder, Plane, Sphere

    env, c = scenario.environment, built.constraint
    cP, ci = np.eye(3), np.array([0, 1], dtype=np.int64)
    if env.kind == "paper_a":
        return K.C_PAPER_A, np.array([env.l1, env.l2, env.offset, 0.0]), cP, ci
    if env.kind in ("paper_b", "paper_b_literal"):
        kind = K.C_PAPER_B if env.kind == "paper_b" else K.C_PAPER_B_LITERAL
        return kind, np.array([env.l1, env.l2, env.wall, 0.0]), cP, ci
    if isinstance(c, Plane):
        return K.C_PLANE, np.array([*c.normal, c.offset]), cP, ci
    if isinstance(c, (Sphere, Cylinder)):
        kind = K.C_RADIAL_SQUARED if c.form == "squared" else K.C_RADIAL_DISTANCE
        return kind, np.array([*c.center, c.radius]), np.array(c._P, dtype=float), ci
    return None


def unsupported(scenario, built) -> str:
    """Why the compiled loop cannot run this scenario ('' when it can)."""
    from ..baselines import RobustHybridController
    from ..controllers import ADPController

    if not isinstance(built.controller, (ADPController, RobustHybridController)):
        return f"the compiled loop does not know the controller '{scenario.controller.kind}'"
    for model in (built.robot.model, built.controller.model):
        reason = unsupported_joint(model)
        if reason:
            return reason
    if any(s.kind not in _FAULT_KINDS for s in built.faults.specs):
        return "a lock fault changes the constraint set during the run"
    if built.constraint.k != 1 or _constraint_arrays(scenario, built) is None:
        return f"the environment '{scenario.environment.kind}' is not a scalar kind the kernel knows"
    return ""


def _fault_arrays(faults):
    specs = faults.specs
    fk = np.array([_FAULT_KINDS[s.kind] for s in specs], dtype=np.int64)
    fj = np.array([s.joint for s in specs], dtype=np.int64)
    ff = np.zeros((len(specs), 6))
    for r, s in enumerate(specs):
        ff[r, 0] = s.onset
        ff[r, 1] = math.inf if s.end is None else s.end
        if s.kind in ("bias", "step"):
            ff[r, 2] = s.value
        elif s.kind == "ramp":
            ff[r, 2:4] = s.rate, (-1.0 if s.limit is None else s.limit)
        elif s.kind == "sinusoid":
            ff[r, 2:6] = s.amplitude, s.omega, s.phase, s.offset
        elif s.kind == "intermittent":
            ff[r, 2:5] = s.value, s.on_time, s.off_time
        else:
            ff[r, 2] = s.kappa
    return fk, fj, ff


def _baseline_arrays(ctrl):
    p = ctrl.params
    fp = np.array([p.Lambda, p.K_s, p.k_r, p.phi, p.k_i, p.m_ref], dtype=float)
    ip = np.zeros(9, dtype=np.int64)
    ip[7], ip[8] = p.gain_scaling == "inertia", 1
    none = np.zeros(ctrl.nv)
    return fp, ip, none, none, none, np.zeros(1)


def _controller_arrays(ctrl):
    if ctrl.kind == "baseline":
        return _baseline_arrays(ctrl)
    p, sw, fu = ctrl.params, ctrl.params.switches, ctrl.fusion
    fp = np.array([p.R, p.Q, p.rho, p.alpha_K, p.p_min, p.p_max, p.alpha1, p.alpha2, p.alpha_F, p.gamma_F,
                   p.width, p.alpha_f, p.alpha_g, p.g_min, p.g_max, p.m_ref], dtype=float)
    ip = np.array([fu.force_integral == "scalar", fu.contact_sign == "physical", sw.observer_gain == "inertia",
                   sw.observer_model == "rigid", {"adapt": 0, "frozen": 1, "projected": 2}[sw.g_hat],
                   bool(sw.critic_band), bool(sw.fault_ff), p.gain_scaling == "inertia", 0], dtype=np.int64)
    return fp, ip, np.array(fu.k_deq), np.array(fu.k_eq), np.array(fu.k_tau), np.array(ctrl.identifier.centres)


def _message(status, t_tick, t_stage, value, q, u, v, spec) -> str:
    """The Python loop's message for the kernel's status, from the same builders (q, u, v: the
    last logged tick)."""
    from ..closed_loop import _divergence
    from ..simulator import nonfinite_acceleration_error, nonfinite_state_error, rank_loss_error

    if status in (K.DIVERGED_TORQUE, K.DIVERGED_VELOCITY, K.NONFINITE_TORQUE, K.NONFINITE_VELOCITY):
        return f"diverged at t = {t_tick:.4f} s: {_divergence(u, v, spec)}"
    if status == K.RANK_LOSS:
        exc = rank_loss_error(value, t_stage, q)
    elif status == K.NONFINITE_ACCEL:
        exc = nonfinite_acceleration_error(t_stage, q)
    else:
        exc = nonfinite_state_error(t_stage)
    return f"diverged at t = {t_tick:.4f} s: {exc}"


@dataclass
class Packed:
    """A built scenario as the kernel's arrays (see :func:`ftpf.compiled.loop.run`)."""

    n_ticks: int
    Tc: float
    model: tuple    # the plant's chain model (ftpf.compiled.chain.chain_arrays)
    cmodel: tuple   # the controller's
    cons: tuple     # (kind, cf, cP, ci)
    faults: tuple   # (fk, fj, ff)
    ref: tuple      # (q_d, v_d, a_d, f_d), (T, ...) each
    noise: np.ndarray
    filt: tuple     # (coefficients (2 nv + k,), last outputs): ftpf.filtering; empty without a filter
    effort: np.ndarray  # the actuators' saturation, N·m per joint; empty without
    state: tuple    # (I, x1, x2, F_hat, Wf, Wg, W, eigenvectors of P(W)), the controller's initial state
    gains: tuple    # (kd, ke, kt, centres, fp, ip)
    x: np.ndarray   # the plant record (q, v, f_c, phi, t)


def pack(scenario, built) -> Packed:
    """The kernel's arrays for a built scenario (the reference sampled on the control grid,
    the noise drawn from the run's stream)."""
    spec = scenario.simulation
    robot, ctrl, ref = built.robot, built.controller, built.reference
    sim = Simulator(robot, constraint=built.constraint, faults=built.faults, params=built.sim_params)
    rec = sim.reset(built.q0, built.v0)  # the Python checks of the initial state, and its record
    Tc = 1.0 / spec.control_rate
    n_ticks = int(round(spec.duration * spec.control_rate))
    nv, k = robot.nv, built.constraint.k
    T = n_ticks + 1
    refs = tuple(np.ascontiguousarray(a, dtype=float) for a in ref.grid(np.arange(T) * Tc))
    if built.noise is not None:
        z = built.noise.rng.standard_normal((T, 2 * nv + k))
        noise = z * np.concatenate([built.noise.std_q, built.noise.std_v, built.noise.std_f])
    else:
        noise = np.zeros((0, 2 * nv + k))
    f = built.filter
    fa = np.concatenate([f.a_q, f.a_v, f.a_f]) if f is not None else np.zeros(0)
    frame = getattr(built.constraint, "frame_id", robot.tool_frame_id)
    d = ctrl.create_data(built.q0, built.v0)
    if ctrl.kind == "baseline":  # the force integral; no observer (F_hat NaN), no critic
        empty = np.zeros((nv, 0))
        state = (d.I.astype(float).copy(), built.q0.copy(), built.v0.copy(), np.full(nv, np.nan), empty, empty.copy(),
                 np.zeros(0), np.eye(nv))
    else:
        state = (d.fusion.I.astype(float).copy(), d.observer.x1.copy(), d.observer.x2.copy(),
                 d.observer.F_hat.copy(), d.identifier.Wf.copy(), d.identifier.Wg.copy(), d.critic.W.copy(),
                 np.eye(nv))
    fp, ip, kd, ke, kt, centres = _controller_arrays(ctrl)
    return Packed(n_ticks=n_ticks, Tc=Tc, model=chain_arrays(sim.model, frame),
                  cmodel=chain_arrays(ctrl.model, frame), cons=_constraint_arrays(scenario, built),
                  faults=_fault_arrays(built.faults), ref=refs, noise=noise, filt=(fa, np.zeros(2 * nv + k)),
                  effort=np.array(built.sim_params.effort_limit, dtype=float), state=state,
                  gains=(kd, ke, kt, centres, fp, ip),
                  x=np.concatenate([rec.q, rec.v, rec.f_c[:1], rec.phi[:1], [rec.t]]))


def simulate_compiled(scenario, built, *, progress=None, monitor=None) -> Result:
    """The closed loop of :func:`ftpf.closed_loop.simulate` in the compiled kernel."""
    spec = scenario.simulation
    t_wall = time.perf_counter()
    P = pack(scenario, built)
    nv, k, N = built.robot.nv, built.constraint.k, built.controller.n_critic
    n_ticks, Tc, T = P.n_ticks, P.Tc, P.n_ticks + 1
    logs = {"q": np.full((T, nv), np.nan), "v": np.full((T, nv), np.nan), "tau": np.full((T, nv), np.nan),
            "f_c": np.full((T, k), np.nan), "fault": np.full((T, nv), np.nan),
            "fault_hat": np.full((T, nv), np.nan), "W_K": np.full((T, N), np.nan), "phi": np.full((T, k), np.nan)}
    p = built.sim_params
    chunk = T
    if progress is not None:
        chunk = max(1, n_ticks // 100)
    if monitor is not None:
        chunk = min(chunk, max(1, int(round(spec.control_rate / getattr(monitor, "rate", 30.0)))))
    i, status, t_fail, value = 0, K.OK, 0.0, 0.0
    t_loop = time.perf_counter()
    while i < T and status == K.OK:
        i1 = min(T, i + chunk)
        i, status, t_fail, value = K.run(
            i, i1, n_ticks, Tc, spec.substeps, p.integrator == "euler", P.x, P.model, P.cmodel, *P.cons,
            *P.faults, p.baumgarte_alpha, p.baumgarte_beta, p.rank_tol, *P.ref, P.noise, *P.filt, P.state,
            *P.gains, P.effort, spec.max_torque, spec.max_velocity, logs["q"], logs["v"], logs["tau"], logs["f_c"],
            logs["fault"], logs["fault_hat"], logs["W_K"], logs["phi"])
        if status == K.OK and i < T:
            if progress is not None:
                progress(i - 1, n_ticks)
            if monitor is not None:
                monitor((i - 1) * Tc, P.x[:nv].copy(), P.x[2 * nv:2 * nv + k].copy(), logs["fault"][i - 1])
    t_end = time.perf_counter()
    success = status == K.OK
    message = f"completed {spec.duration:g} s" if success else _message(
        status, (i - 1) * Tc, t_fail, value, logs["q"][i - 1], logs["tau"][i - 1], logs["v"][i - 1], spec)
    arrays = {name: a[:i] for name, a in logs.items()}
    arrays.update(t=np.arange(i) * Tc, q_d=P.ref[0][:i], v_d=P.ref[1][:i], f_d=P.ref[3][:i])
    return Result(**arrays, success=success, message=message, scenario=scenario_to_dict(scenario),
                  wall_time=t_end - t_wall, timing={"backend": "compiled", "loop_s": t_end - t_loop,
                                                    "setup_s": t_loop - t_wall, "ticks": i})


def controller_step_seconds(scenario, built, result) -> float:
    """Seconds per compiled controller step, timed along the states of ``result`` (a run
    of ``scenario``): the kernel's law alone, as the benchmark reports it."""
    P = pack(scenario, built)
    n = len(result)
    args = (result.q, result.v, result.f_c, *P.ref, P.Tc, P.cmodel, *P.cons, *P.gains)
    K.time_controller(2, tuple(a.copy() for a in P.state), *args)  # compile outside the timing
    t0 = time.perf_counter()
    K.time_controller(n, P.state, *args)
    return (time.perf_counter() - t0) / max(1, n)
