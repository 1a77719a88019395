"""The closed loop: ``simulate(scenario) -> Result``.

Digital control (docs/corrections.md#digital-loop): at each tick t_k = k / control_rate the
controller gets the measurements q, v, f_c (the force measured at that instant, under the torque held since the
previous tick) and the reference; it returns the torque u, held (zero-order hold) over the
next period while the plant takes ``substeps`` steps. The controller never sees the
simulator; with ``[noise]`` set it sees noisy measurements (ftpf.run.noise), with ``[filter]``
low-pass filtered ones (ftpf.run.filtering); the log keeps the true states. A run that diverges
(a non-finite torque or state, |u| or |v| above its bound, a plant error) stops, keeps its
data up to that point and says when and why in ``message``; it raises only with
``simulation.raise_on_failure``.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np

from .errors import FtpfError, ScenarioError, SimulationError
from .model.dynamics import manifold_error
from .model.robot import Robot
from .plant.simulator import Simulator
from .results import Result
from .run import violations as validity
from .run.build import build, check_recorded_robot, note_surprises
from .run.digital import ControlGrid, delayed_tick, divergence
from .run.log import log_sizes, new_log, run_result
from .scenario import Scenario
from .scenario.compose import compose
from .scenario.schema import absolute_paths, is_robot_file

__all__ = ["simulate"]

log = logging.getLogger(__name__)


class _DefaultScenario:
    """simulate()'s default: ``Scenario()`` (a sentinel, so that an explicit None is an error)."""

    def __repr__(self) -> str:
        return "Scenario()"


_DEFAULT = _DefaultScenario()


def simulate(scenario=_DEFAULT, /, *, robot=None, environment=None, reference=None, faults=None, controller=None,
             noise=None, filter=None, sensor=None, name=None, progress=None, monitor=None, **simulation) -> Result:
    """Run one scenario, given as a :class:`~ftpf.scenario.Scenario` or as the objects
    themselves (:func:`ftpf.scenario.compose.compose`).

    Parameters
    ----------
    scenario : Scenario or Robot, optional
        The scenario (default: ``Scenario()``, the paper's configuration A, corrected ADP); or
        the robot (a :class:`~ftpf.model.robot.Robot`, a name or a path), the rest given by keyword.
    robot, environment, reference, faults, controller, noise, filter, sensor, name
        Each replaces its part of the scenario: a Robot (from a file, example-robot-data,
        ``ftpf.assemble`` or a URDF string: the run records how to build it again, and refuses
        one that record would not build, e.g. a ``pin.Model`` edited in place) or a name; a constraint object
        (``ftpf.Plane(robot, ...)``, ``ftpf.Sphere``, ``ftpf.Cylinder``, the paper's) or an
        ``EnvironmentSpec``; a ``ReferenceSpec``; a list of ``ftpf.make_fault(...)``;
        ``ftpf.ADP(...)``, ``ftpf.Baseline(...)`` or a ``ControllerSpec``; ``NoiseSpec``,
        ``FilterSpec``, ``SensorSpec`` (the force sensor) (or a dict of a section's keys for any of them).
    **simulation
        ``[simulation]`` keys, e.g. ``duration=20.0``, ``control_rate=500.0``.
    progress : callable or bool, optional
        ``progress(done_ticks, total_ticks)``, called every 1 % of the run; True: a progress
        bar on stderr.
    monitor : callable, optional
        ``monitor(t, q, f_c, fault)`` called at ``monitor.rate`` Hz of simulated time (default
        30), e.g. a live viewer (:class:`ftpf.viz.LiveView`).

    Returns
    -------
    Result
    """
    if scenario is None:
        raise ScenarioError("no scenario: the first argument is None", where="ftpf.simulate",
                            hint="ftpf.simulate() runs the default scenario (the paper's configuration A); "
                                 "pass a Scenario, or a robot with environment=..., reference=...")
    scenario = None if scenario is _DEFAULT else scenario
    if scenario is not None and not isinstance(scenario, Scenario):  # ftpf.simulate(robot, environment=...)
        if robot is not None:
            raise ScenarioError("a robot is given twice (first argument and robot=)", where="ftpf.simulate",
                                hint="ftpf.simulate(robot, environment=..., ...) or ftpf.simulate(scenario)")
        scenario, robot = None, scenario
    parts = dict(robot=robot, environment=environment, reference=reference, faults=faults, controller=controller,
                 noise=noise, filter=filter, sensor=sensor, name=name)
    if simulation or any(v is not None for v in parts.values()):
        scenario = compose(scenario, **parts, **simulation)
    if isinstance(robot, Robot):  # the run records the robot by its source: that source must build it
        check_recorded_robot(robot, scenario)
    if progress is True:
        return _with_bar(scenario or Scenario(), monitor)
    if progress is False:
        progress = None
    scenario = absolute_paths(scenario or Scenario(), Path.cwd())  # the saved run names its robot file wherever
    validity.check_policies(scenario.simulation)
    built = build(scenario)
    note_surprises(scenario)
    sim_spec = scenario.simulation
    if _use_compiled(scenario, built):
        # deferred: each backend loads (its kernels, or MuJoCo) only when a run takes it
        from .compiled.backend import simulate_compiled

        watch = validity.Watch.of(scenario.simulation, built.robot.model)
        result = simulate_compiled(scenario, built, watch, progress=progress, monitor=monitor)
        return _finish(result, scenario, built, watch)
    robot, controller, ref = built.robot, built.controller, built.reference
    if sim_spec.engine == "mujoco":
        # deferred: each backend loads (its kernels, or MuJoCo) only when a run takes it
        from .plant.mujoco_engine import MujocoSimulator

        sim = MujocoSimulator(robot, constraint=built.constraint, faults=built.faults, params=built.sim_params)
    else:
        sim = Simulator(robot, constraint=built.constraint, faults=built.faults, params=built.sim_params)
    grid = ControlGrid.of(sim_spec, built.substeps)
    Tc, n_ticks = grid.Tc, grid.n_ticks
    log_ = new_log(grid, log_sizes(robot.nq, robot.nv, built.constraint.k, controller.n_critic))
    watch = validity.Watch.of(sim_spec, robot.model)  # every tick, before the log's decimation
    rec = sim.reset(built.q0, built.v0)
    data = controller.create_data(built.q0, built.v0)
    noise, filt, sensor = built.noise, built.filter, built.sensor
    filt_data = filt.create_data() if filt is not None else None
    sensor_data = sensor.create_data() if sensor is not None else None
    delay, taken = int(sim_spec.measurement_delay), []  # the measurements of the last `delay` + 1 ticks
    success, message = True, f"completed {sim_spec.duration:g} s"
    every = max(1, n_ticks // 100)
    every_monitor = max(1, int(round(sim_spec.control_rate / getattr(monitor, "rate", 30.0))))
    t_wall = time.perf_counter()
    t_ctrl = t_plant = 0.0
    i = 0
    for i in range(n_ticks + 1):
        t = i * Tc
        r = ref.evaluate(t)
        try:
            c0 = time.perf_counter()
            f_s = rec.f_c if sensor is None else sensor.read(sensor_data, i, t, rec.f_c)  # the force sensor's reading
            q_m, v_m, f_m = (rec.q, rec.v, f_s) if noise is None else noise(rec.q, rec.v, f_s)
            if delay:  # the measurement taken `delay` ticks ago reaches the controller now
                taken.append((q_m, v_m, f_m))
                q_m, v_m, f_m = taken[delayed_tick(i, delay) - max(0, i - delay)]
                if i >= delay:
                    taken.pop(0)
            if filt is not None:
                q_m, v_m, f_m = filt.step(filt_data, q_m, v_m, f_m)
            u = controller.step(data, t, q_m, v_m, f_m, r, dt=Tc)
            t_ctrl += time.perf_counter() - c0
        except (FtpfError, np.linalg.LinAlgError, FloatingPointError) as exc:
            success, message = False, f"diverged at t = {t:.4f} s: the controller failed ({exc})"
            break
        row = grid.log_row(i)  # every tick writes its row; the next multiple of log_every overwrites it
        log_["t"][row], log_["q"][row], log_["v"][row] = t, rec.q, rec.v
        log_["q_d"][row], log_["v_d"][row], log_["f_c"][row], log_["f_d"][row] = r.q_d, r.v_d, rec.f_c, r.f_d
        log_["fault"][row], log_["phi"][row] = built.faults.torque(t, sim.saturate(u)), rec.phi
        log_["tau"][row] = u
        log_["fault_hat"][row] = controller.fault_estimate(data)
        log_["W_K"][row] = controller.critic_weights(data)
        stop = watch.see(i, (t,), rec.q[None], u[None], rec.f_c[None])
        reason = divergence(u, rec.v, sim_spec)
        if reason:  # says more than a stop at the same tick
            success, message = False, f"diverged at t = {t:.4f} s: {reason}"
            i += 1
            break
        if stop:
            success, message = False, validity.stopped_message(t, stop[1])
            i += 1
            break
        if i == n_ticks:
            i += 1
            break
        try:
            p0 = time.perf_counter()
            rec = sim.hold(u, Tc, grid.substeps)
            t_plant += time.perf_counter() - p0
        except SimulationError as exc:
            success, message = False, f"diverged at t = {t:.4f} s: {exc}"
            i += 1
            break
        if progress is not None and i % every == 0:
            progress(i, n_ticks)
        if monitor is not None and i % every_monitor == 0:
            monitor(t, rec.q, rec.f_c, log_["fault"][row])
    wall = time.perf_counter() - t_wall
    result = run_result(scenario, sim.params, log_, grid.log_row(i - 1) + 1 if i else 0, success=success,
                        message=message, notes=sim.notes, events=sim.contact_events,
                        counts=getattr(sim, "contact_counts", None), wall_time=wall,
                        timing={"backend": "python", "controller_s": t_ctrl, "plant_s": t_plant, "ticks": i},
                        identified=_identified(controller, data.state))
    return _finish(result, scenario, built, watch)


def _with_bar(scenario: Scenario, monitor) -> Result:
    """The run with a tqdm bar on stderr (shown also where stderr is not a terminal)."""
    from tqdm import tqdm

    ticks = int(round(scenario.simulation.duration * scenario.simulation.control_rate))
    with tqdm(total=ticks, desc=scenario.name, unit="tick", leave=False) as bar:
        return simulate(scenario, progress=lambda done, total: bar.update(done - bar.n), monitor=monitor)


BACKENDS = ("auto", "python", "compiled")


def _use_compiled(scenario: Scenario, built) -> bool:
    """Whether to run the numba kernel: ``compiled`` requires it (a clear error when the
    scenario or the installation cannot), ``auto`` takes it where it can."""
    choice = scenario.simulation.backend
    if choice not in BACKENDS:
        raise ScenarioError(f"simulation.backend = '{choice}'", where="scenario [simulation]",
                            hint=f"use one of {BACKENDS}")
    if choice == "python":
        return False
    if scenario.simulation.engine != "pinocchio":
        if choice == "compiled":
            raise ScenarioError(f"the compiled backend runs ftpf's own plant, not simulation.engine = "
                                f"'{scenario.simulation.engine}'", where="scenario [simulation]",
                                hint="set simulation.backend = 'auto' or 'python'")
        return False
    try:
        # deferred: each backend loads (its kernels, or MuJoCo) only when a run takes it
        from .compiled.backend import unsupported
    except ImportError as exc:
        if choice == "compiled":
            raise ScenarioError(f"the compiled backend needs numba ({exc})", where="scenario [simulation]",
                                hint="pip install numba, or set simulation.backend = 'python'") from None
        return False
    reason = unsupported(scenario, built)
    if reason and choice == "compiled":
        raise ScenarioError(f"the compiled backend cannot run this scenario: {reason}",
                            where="scenario [simulation]", hint="set simulation.backend = 'auto' or 'python'")
    return not reason


def _identified(controller, state) -> dict:
    """What the controller identified (``ADPController.identified``; {} for the others)."""
    fn = getattr(controller, "identified", None)
    return fn(state) if fn is not None else {}


def _finish(result: Result, scenario: Scenario, built, watch) -> Result:
    """The run's result with what the loop's :class:`~ftpf.run.violations.Watch` noted, the
    plant's timing choices, the manifold error and the user's robot."""
    model = built.robot.model
    result.timing["substeps"] = built.substeps  # the plant steps per tick it took (simulation.substeps = 0: chosen)
    if built.sim_params.contact == "compliant":  # and the compliant laws' damping (-1: from the damping ratio)
        result.timing["damping"], result.timing["dissipation"] = built.sim_params.damping, built.sim_params.dissipation
    result = watch.finish(result)
    if model.nq != model.nv:  # the joint error lives on the manifold: the run has the model, the Result not
        result.e_q_manifold = manifold_error(model, result.q_d, result.q)
    spec = scenario.robot
    if spec.urdf or is_robot_file(spec.assembly) or spec.module_dirs:  # a user's files: the run keeps its robot
        result.robot_urdf = built.robot.to_urdf()  # (shipped assemblies, the shipped kit, examples go by name)
    if not result.success:
        log.warning("%s: %s", scenario.name, result.message)
        if scenario.simulation.raise_on_failure:
            raise SimulationError(result.message, where=f"scenario '{scenario.name}'",
                                  hint="the data up to the failure is lost when raising; "
                                       "set simulation.raise_on_failure = false to keep it")
    return result

