"""The ``ftpf`` command line: a thin layer over the library.

Each sub-command parses its arguments, calls one library function and prints; every
:class:`~ftpf.errors.FtpfError` becomes a one-line ``error: ...`` message and exit code 1.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from .errors import FtpfError

__all__ = ["main", "build_parser", "load_robot"]


def load_robot(path: str, *, tool_frame: str | None = None):
    """A Robot from an assembly file (.toml or a shipped assembly name), a URDF file, or
    ``example:NAME`` for example-robot-data."""
    from .assembly import load_assembly
    from .robot import Robot

    if path.startswith("example:"):
        return Robot.from_example(path.split(":", 1)[1], tool_frame=tool_frame)
    p = Path(path)
    if p.suffix == ".urdf" or (p.is_file() and p.suffix != ".toml"):
        return Robot.from_urdf(p, tool_frame=tool_frame)
    return load_assembly(path)


def _cmd_assemble(args) -> int:
    from .assembly import load_assembly

    robot = load_assembly(args.file)
    if args.output:
        robot.to_urdf(args.output)
        print(f"wrote {args.output}: {robot.name}, nq = {robot.nq}, nv = {robot.nv}, "
              f"joints {robot.joint_names}, tool frame '{robot.tool_frame}'")
    else:
        sys.stdout.write(robot.to_urdf())
    return 0


def _cmd_check(args) -> int:
    from .checks import check_dynamics, format_checks

    robot = load_robot(args.path)
    print(f"{robot.name}: valid model, nq = {robot.nq}, nv = {robot.nv}, tool frame "
          f"'{robot.tool_frame}', moving mass {sum(i.mass for i in robot.model.inertias[1:]):.4g} kg")
    results = check_dynamics(robot, samples=args.samples, seed=args.seed)
    print(format_checks(results))
    ok = all(r.passed for r in results)
    print("all checks hold" if ok else "some checks FAILED")
    return 0 if ok else 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ftpf",
        description="Fault-tolerant position-force control of constrained reconfigurable manipulators.")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress at INFO level")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("assemble", help="join kit modules listed in an assembly file into one URDF",
                       description="Join the modules of an assembly file (TOML) into one URDF.")
    p.add_argument("file", help="assembly file, e.g. robots/assemblies/paper_a.toml, or a shipped "
                                "assembly name (paper_a, paper_b, planar_3, spatial_6)")
    p.add_argument("-o", "--output", help="write the URDF here (default: print it)")
    p.set_defaults(func=_cmd_assemble)

    p = sub.add_parser("check", help="validate a robot and check its dynamics properties",
                       description="Validate a robot (URDF file, assembly file or example:NAME) and "
                                   "check M symmetric positive definite, RNEA = M a + C v + G, "
                                   "Mdot - 2C skew-symmetric and ABA = RNEA^-1 at random states. "
                                   "Exit 0 when all hold, 1 otherwise.")
    p.add_argument("path", help="a .urdf file, an assembly .toml (or shipped name), or example:NAME")
    p.add_argument("--samples", type=int, default=5, help="random states to check (default 5)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random states (default 0)")
    p.set_defaults(func=_cmd_check)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(args.func(args))
    except FtpfError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
