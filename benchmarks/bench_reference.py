"""Building a task-space reference (ftpf.control.references.TaskSpaceReference): us per sample of
the IK solve with its differential kinematics, Python (Pinocchio, numpy SVD) against the
numba kernel (ftpf.control.ik), on the shipped task-space scenarios' robots and paths.

Run: ``python benchmarks/bench_reference.py [--duration 10] [--rate 1000]``. Each row solves
the scenario's path over ``--duration`` s on the control grid with both backends (the kernel
is loaded by one short solve first) and gives the largest difference of their q_d."""

from __future__ import annotations

import argparse
import time

import numpy as np

from ftpf.control.references import CirclePath, LinePath, TaskSpaceReference
from ftpf.run.build import _tool_position, robot_from_spec
from ftpf.scenario import load_scenario

SCENARIOS = ("planar-3-wall", "spatial-6-circle", "ur5-table-line", "panda-table-line")


def _reference(name: str, duration: float, rate: float, compiled: bool):
    s = load_scenario(name)
    spec, robot = s.reference, robot_from_spec(s.robot)
    frame = s.robot.tool_frame or None
    centre = _tool_position(robot, spec.q0, frame) + np.asarray(spec.path_offset, dtype=float)
    path = (LinePath(centre, spec.path_dir, spec.path_size, spec.path_omega) if spec.kind == "line" else
            CirclePath(centre, spec.path_dir, spec.path_dir2, spec.path_size, spec.path_omega))
    t0 = time.perf_counter()
    ref = TaskSpaceReference(robot, path, duration=duration, rate=rate, q_posture=np.array(spec.q0, dtype=float),
                             f_d=spec.f_d, frame=frame, compiled=compiled)
    return ref, time.perf_counter() - t0, robot.nv


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0, help="s of path per solve (default 10)")
    parser.add_argument("--rate", type=float, default=1000.0, help="samples per s (default 1000)")
    args = parser.parse_args(argv)
    _reference(SCENARIOS[0], 0.01, args.rate, True)  # load (or compile) the kernel
    samples = int(round(args.duration * args.rate)) + 1
    print("| scenario | nv | python us/sample | compiled us/sample | speed-up | max abs dq_d |")
    print("|---|---|---|---|---|---|")
    for name in SCENARIOS:
        py, t_py, nv = _reference(name, args.duration, args.rate, False)
        nb, t_nb, _ = _reference(name, args.duration, args.rate, True)
        dq = float(np.max(np.abs(py.grid(np.arange(samples) / args.rate)[0] -
                                 nb.grid(np.arange(samples) / args.rate)[0])))
        print(f"| {name} | {nv} | {t_py / samples * 1e6:.1f} | {t_nb / samples * 1e6:.1f} | {t_py / t_nb:.1f} | "
              f"{dq:.1e} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
