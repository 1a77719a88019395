"""Plant speed: microseconds per simulator step against the bare Pinocchio calls it makes.

Run: ``python benchmarks/bench_plant.py [--steps N]``. Prints one row per robot and
integrator: us per plant step, us of the bare pin.forwardDynamics calls of one step
(4 for RK4 + 1 for the record, 1 + 1 for Euler), and the overhead ratio.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pinocchio as pin

import ftpf
from ftpf.plant.constraints import Plane, paper_constraint_b
from ftpf.plant.simulator import Simulator, SimulatorParams


def _setup(name):
    if name == "paper_b":
        robot = ftpf.load_assembly("paper_b")
        return robot, paper_constraint_b(robot), np.array([0.0, np.pi / 2])
    robot = ftpf.Robot.from_example(name) if name in ("ur5", "panda") else ftpf.load_assembly(name)
    q = robot.random_configuration(np.random.default_rng(0))
    data = robot.create_data()
    pin.framesForwardKinematics(robot.model, data, q)
    z = float(data.oMf[robot.tool_frame_id].translation[2])
    return robot, Plane(robot, normal=[0, 0, 1], offset=z), q


def bench(name, integrator, steps):
    robot, constraint, q0 = _setup(name)
    sim = Simulator(robot, constraint=constraint, params=SimulatorParams(dt=1e-3, integrator=integrator))
    sim.reset(q0, np.zeros(robot.nv))
    g = pin.computeGeneralizedGravity(robot.model, robot.create_data(), q0).copy()
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.step(g)
    per_step = (time.perf_counter() - t0) / steps * 1e6
    model, data = robot.model, robot.create_data()
    val = constraint.evaluate(data, q0, np.zeros(robot.nv))
    calls = (5 if integrator == "rk4" else 2) * steps
    t0 = time.perf_counter()
    for _ in range(calls):
        pin.forwardDynamics(model, data, q0, np.zeros(robot.nv), g, val.J, val.Jdot_v)
    bare = (time.perf_counter() - t0) / steps * 1e6
    return robot.nv, per_step, bare


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000)
    args = parser.parse_args(argv)
    print(f"{'robot':<10} {'nv':>3} {'integrator':<10} {'us/step':>9} {'bare pin us':>12} {'ratio':>6}")
    for name in ("paper_b", "spatial_6", "ur5", "panda"):
        for integrator in ("rk4", "euler"):
            nv, per, bare = bench(name, integrator, args.steps)
            print(f"{name:<10} {nv:>3} {integrator:<10} {per:>9.1f} {bare:>12.1f} {per / bare:>6.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
