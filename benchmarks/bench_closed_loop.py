"""Closed-loop speed: controller step, closed-loop step, wall time of a 60 s run, against the
bare Pinocchio calls the plant makes.

Run: ``python benchmarks/bench_closed_loop.py [--duration 60] [--rate 1000]
[--backends compiled,python]``. For each robot
(the paper's 2-joint arm, UR5 with 6 joints, Panda with its 7 arm joints) and controller (ADP
corrected, ADP ftc, the baseline) it
runs ``--duration`` s on each backend (``compiled``: the numba kernel of ftpf.compiled;
``python``), then prints a markdown table: us per controller step (python: timed in the
loop; compiled: the kernel's law timed alone along the run's states), us per plant period
(python only), us per closed-loop tick (the whole ``simulate`` call, building and packing
included, divided by the ticks), the wall time scaled to 60 s of simulated time, the us of the
bare ``pin.forwardDynamics`` calls one tick makes (5 for RK4: 4 stages and the measurement),
and the ratio tick / bare. A run that diverges is reported as such (its per-tick costs still
count the ticks it made). Before the table, one short compiled run loads the kernel (the
first call in a process reads numba's on-disk cache, about 0.3 s; in a fresh install it
compiles, about a minute); that one-off cost is printed after the table, not spread over the
first row."""

from __future__ import annotations

import argparse
import time

import numpy as np
import pinocchio as pin

from ftpf.closed_loop import simulate
from ftpf.run.build import robot_from_spec
from ftpf.scenario import (
    ADPParams,
    BaselineParams,
    ControllerSpec,
    EnvironmentSpec,
    ReferenceSpec,
    RobotSpec,
    Scenario,
    SimulationSpec,
    paper_scenario,
)

ARMS = {
    "ur5": (RobotSpec(assembly="", example="ur5"), (0.0, -1.2, 1.5, -1.9, -1.57, 0.0)),
    "panda": (RobotSpec(assembly="", example="panda", lock=("panda_finger_joint1", "panda_finger_joint2")),
              (0.0, 0.3, 0.0, -2.0, 0.0, 2.3, 0.8)),
}


def arm_scenario(name: str, controller: str, duration: float, rate: float, mode: str = "corrected") -> Scenario:
    """Hold a pose pressing down on a table plane through the tool frame, fault on joint 1."""
    spec, q0 = ARMS[name]
    robot = robot_from_spec(spec)
    data = robot.create_data()
    pin.framesForwardKinematics(robot.model, data, np.array(q0))
    z = float(data.oMf[robot.tool_frame_id].translation[2])
    return Scenario(name=name, robot=spec, environment=EnvironmentSpec(kind="plane", normal=(0, 0, -1.0), offset=-z),
                    reference=ReferenceSpec(kind="hold", q0=q0, f_d=5.0),
                    faults=({"kind": "step", "joint": 1, "value": 2.0, "onset": duration / 2},),
                    controller=ControllerSpec(kind=controller, mode=mode,
                                              adp=ADPParams(gain_scaling="inertia"),
                                              baseline=BaselineParams(gain_scaling="inertia")),
                    simulation=SimulationSpec(duration=duration, control_rate=rate))


def bare_pinocchio_us(result_q, model, constraint, calls_per_tick: int) -> float:
    """us of ``calls_per_tick`` bare forwardDynamics calls at a state of the run."""
    data = model.createData()
    q = result_q[len(result_q) // 2]
    v = np.zeros(model.nv)
    val = constraint.evaluate(model.createData(), q, v)
    tau = np.zeros(model.nv)
    n = 2000
    t0 = time.perf_counter()
    for _ in range(n):
        pin.forwardDynamics(model, data, q, v, tau, val.J, val.Jdot_v)
    return (time.perf_counter() - t0) / n * 1e6 * calls_per_tick


def row(label: str, scenario: Scenario, backend: str) -> str:
    from ftpf.run.build import build
    from ftpf.scenario import with_overrides

    scenario = with_overrides(scenario, {"simulation.backend": backend})
    t0 = time.perf_counter()
    result = simulate(scenario)  # build, pack and loop: what a user waits for
    total = time.perf_counter() - t0
    ticks = max(1, len(result))
    built = build(scenario)
    if backend == "compiled":
        from ftpf.compiled.backend import controller_step_seconds

        ctrl = controller_step_seconds(scenario, built, result) * 1e6
        plant = float("nan")
    else:
        ctrl = result.timing["controller_s"] / ticks * 1e6
        plant = result.timing["plant_s"] / ticks * 1e6
    tick = total / ticks * 1e6
    bare = bare_pinocchio_us(result.q, built.robot.model, built.constraint, 5)
    wall60 = tick * 1e-6 * 60.0 * scenario.simulation.control_rate
    status = "ok" if result.success else result.message.split(":")[0]
    return (f"| {label} | {backend} | {built.robot.nv} | {ctrl:.1f} | {plant:.1f} | {tick:.1f} | {wall60:.2f} | "
            f"{bare:.1f} | {tick / bare:.1f} | {status} |")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="simulated s per run (default 60)")
    parser.add_argument("--rate", type=float, default=1000.0, help="control rate, Hz (default 1000)")
    parser.add_argument("--backends", default="compiled,python",
                        help="comma-separated backends to time (default compiled,python)")
    args = parser.parse_args(argv)
    warm = None
    if "compiled" in args.backends.split(","):
        from ftpf.scenario import with_overrides

        t0 = time.perf_counter()
        simulate(with_overrides(paper_scenario("a", duration=0.01), {"simulation.backend": "compiled"}))
        warm = time.perf_counter() - t0
    print("| run | backend | nv | ctrl us | plant us | tick us | 60 s wall s | bare us | ratio | status |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, make in [(f"paper-{c}", lambda ctrl, mode, c=c: paper_scenario(c, controller=ctrl, mode=mode,
                                                                            duration=args.duration))
                       for c in ("a", "b")] + \
                      [(arm, lambda ctrl, mode, arm=arm: arm_scenario(arm, ctrl, args.duration, args.rate, mode))
                       for arm in ARMS]:
        for controller, mode, label in (("adp", "corrected", "adp"), ("adp", "ftc", "adp-ftc"),
                                        ("baseline", "corrected", "baseline")):
            for backend in args.backends.split(","):
                print(row(f"{name} {label}", make(controller, mode), backend), flush=True)
    if warm is not None:
        print(f"\nfirst compiled call in this process (kernel load, once): {warm:.2f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
