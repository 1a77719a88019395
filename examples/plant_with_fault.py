"""Press the paper's arm B on the wall x = 1 with a constant torque while joint 1 fails.

No controller yet: the commanded torque is constant, so this shows the plant alone -- the
contact force f_c the arm exerts on the wall, the constraint error and the fault.

    python examples/plant_with_fault.py --duration 2
"""

from __future__ import annotations

import argparse

import numpy as np

import ftpf


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=2.0, help="simulated time, s")
    args = parser.parse_args(argv)
    robot = ftpf.load_assembly("paper_b")
    faults = ftpf.FaultSet(ftpf.paper_fault_b(onset=args.duration / 2), robot.nv)
    sim = ftpf.Simulator(robot, constraint=ftpf.paper_constraint_b(robot), faults=faults)
    sim.reset(np.array([0.0, np.pi / 2]), np.zeros(robot.nv))
    u = np.array([1.0, 0.5])
    worst_phi = 0.0
    print(f"{'t [s]':>7} {'q1 [rad]':>9} {'q2 [rad]':>9} {'f_c [N]':>9} {'F_a1 [Nm]':>9}")
    steps = round(args.duration / sim.params.dt)
    for i in range(steps):
        rec = sim.step(u)
        worst_phi = max(worst_phi, abs(rec.phi[0]))
        if (i + 1) % max(1, steps // 8) == 0:
            print(f"{rec.t:7.3f} {rec.q[0]:9.4f} {rec.q[1]:9.4f} {rec.f_c[0]:9.4f} {rec.fault[0]:9.4f}")
    print(f"max |Phi| = {worst_phi:.2e} m")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
