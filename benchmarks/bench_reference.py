"""Building a task-space reference (ftpf.control.references.TaskSpaceReference): us per sample of
the IK solve with its differential kinematics (the kernel ftpf.control.ik.solve_path), on the
shipped task-space scenarios' robots and paths.

Run: ``python benchmarks/bench_reference.py [--duration 10] [--rate 1000]``. Each row solves
the scenario's path over ``--duration`` s on the control grid (the kernel is loaded by one
short solve first)."""

from __future__ import annotations

import argparse
import time

import numpy as np

from ftpf.control.references import CirclePath, LinePath, TaskSpaceReference
from ftpf.run.build import _tool_position, posture_configuration, robot_from_spec
from ftpf.scenario import load_scenario

SCENARIOS = ("planar-3-wall", "spatial-6-circle", "ur5-table-line", "panda-table-line")


def _reference(name: str, duration: float, rate: float):
    s = load_scenario(name)
    spec, robot = s.reference, robot_from_spec(s.robot)
    frame = s.robot.tool_frame or None
    posture = posture_configuration(robot, spec.q0)
    centre = _tool_position(robot, posture, frame) + np.asarray(spec.path_offset, dtype=float)
    path = (LinePath(centre, spec.path_dir, spec.path_size, spec.path_omega) if spec.kind == "line" else
            CirclePath(centre, spec.path_dir, spec.path_dir2, spec.path_size, spec.path_omega))
    t0 = time.perf_counter()
    ref = TaskSpaceReference(robot, path, duration=duration, rate=rate, q_posture=posture, f_d=spec.f_d, frame=frame)
    return ref, time.perf_counter() - t0, robot.nv


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0, help="s of path per solve (default 10)")
    parser.add_argument("--rate", type=float, default=1000.0, help="samples per s (default 1000)")
    args = parser.parse_args(argv)
    _reference(SCENARIOS[0], 0.01, args.rate)  # load (or compile) the kernel
    samples = int(round(args.duration * args.rate)) + 1
    print("| scenario | nv | us/sample |")
    print("|---|---|---|")
    for name in SCENARIOS:
        _, t, nv = _reference(name, args.duration, args.rate)
        print(f"| {name} | {nv} | {t / samples * 1e6:.1f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
