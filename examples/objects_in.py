"""Objects in, Result out: a UR5 presses a table while its shoulder fails, built from objects.

The robot, the surface, the reference, the fault and the controller are the Python objects a
user already holds (no scenario file): ``ftpf.simulate`` turns them into the scenario it runs
and records, so the saved run replays (``ftpf view``) and re-runs like a file-made one.

    python examples/objects_in.py --duration 2
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

import ftpf


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=2.0, help="simulated time, s")
    args = parser.parse_args(argv)
    robot = ftpf.Robot.from_example("ur5")
    q0 = np.array([0.0, -1.2, 1.5, -1.9, -1.57, 0.0])  # rad, the tool above the table
    tool_z = robot.frame_placement(q0).translation[2]
    table = ftpf.Plane(robot, normal=[0.0, 0.0, -1.0], offset=-tool_z)  # the table's plane through the tool
    result = ftpf.simulate(
        robot,
        environment=table,
        reference=ftpf.ReferenceSpec(kind="hold", q0=tuple(q0), f_d=5.0),  # hold q0, press with 5 N
        faults=[ftpf.make_fault("step", joint="shoulder_lift_joint", value=5.0, onset=args.duration / 2)],
        controller=ftpf.ADP(mode="corrected", gain_scaling="inertia"),
        duration=args.duration,
    )
    with tempfile.TemporaryDirectory() as folder:
        path = result.save(Path(folder) / "ur5-objects.npz")
        again = ftpf.Result.load(path)
    print(f"{result.scenario['name']}: {result.message}")
    print(f"  robot {result.scenario['robot']['example']}, {len(result)} samples, "
          f"max |e_q| = {np.max(np.abs(result.e_q)):.3g} rad, final f_c = {result.f_c[-1, 0]:.3g} N "
          f"(f_d = {result.f_d[-1, 0]:g}); reloaded: {len(again) == len(result)}")
    return 0 if result.success else 1


if __name__ == "__main__":
    raise SystemExit(main())
