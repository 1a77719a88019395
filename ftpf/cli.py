"""The ``ftpf`` command line: a thin layer over the library.

Each sub-command parses its arguments, calls one library function and prints; every
:class:`~ftpf.errors.FtpfError` becomes a one-line ``error: ...`` message and exit code 1.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

import numpy as np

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


def _run_plan(controller: str, mode: str | None) -> list[tuple[str, str, str]]:
    """(file stem, controller kind, mode) of each run ``ftpf run`` makes."""
    modes = [mode] if mode else ["paper", "corrected", "ftc"]
    plan = []
    if controller in ("adp", "all"):
        plan += [(f"adp-{m}", "adp", m) for m in modes]
    if controller in ("baseline", "all"):
        plan.append(("baseline", "baseline", "corrected"))
    return plan


def _paper_config(scenario) -> str:
    kind = scenario.environment.kind
    return "a" if kind == "paper_a" else "b" if kind.startswith("paper_b") else ""


def _cmd_run(args) -> int:
    from tqdm import tqdm

    from . import metrics
    from .closed_loop import simulate
    from .report import write_report
    from .scenario import load_scenario, parse_override, with_overrides

    overrides = dict(parse_override(text) for text in args.set)
    if args.duration is not None:
        overrides["simulation.duration"] = args.duration
    base = load_scenario(args.scenario, overrides)
    out = Path(args.out) if args.out else Path("runs") / base.name
    out.mkdir(parents=True, exist_ok=True)
    onset = min((float(f.get("onset", 0.0)) for f in base.faults), default=None)
    results = {}
    live = None
    if args.view:
        from .visualization import LiveView, start_viewer

        vis = start_viewer()
        print(f"meshcat at {vis.url()} (open it in a browser)")
    for stem, kind, mode in _run_plan(args.controller, args.mode):
        scenario = with_overrides(base, {"controller.kind": kind, "controller.mode": mode})
        ticks = int(round(scenario.simulation.duration * scenario.simulation.control_rate))
        if args.view:
            live = LiveView(vis, scenario)
        with tqdm(total=ticks, desc=f"{base.name} {stem}", unit="tick", leave=False,
                  disable=True if args.quiet else None) as bar:  # None: off when not a terminal
            result = simulate(scenario, progress=lambda done, total: bar.update(done - bar.n),
                              monitor=live)
        result.save(out / f"{stem}.npz")
        results[stem] = result
    config = _paper_config(base)
    command = "ftpf run " + " ".join(args.argv)
    write_report(out, results, scenario_name=base.name, config=config, onset=onset, command=command)
    if not args.no_plots:
        from .plotting import paper_figures

        paper_figures(results, out / "figures", config=config, scenario_name=base.name, fault_onset=onset)
    post = (onset or 0.0) + metrics.POST_FAULT_DELAY
    print(f"{base.name}: {base.simulation.duration:g} s, results in {out}/")
    print(f"{'run':<14} {'status':<26} {'max e_q after fault [rad]':<28} {'max |f_c-f_d| after':<20} "
          f"{'final W_K':<24} {'wall s':>6}")
    for stem, r in results.items():
        status = "ok" if r.success else r.message.split(":")[0]
        eq = metrics.max_joint_error(r, post)
        ef = metrics.max_force_error(r, post)
        w = metrics.final_critic_weights(r)
        print(f"{stem:<14} {status:<26} {_g(eq):<28} {_g(ef):<20} {_g(w, 4):<24} {r.wall_time:>6.1f}")
    print(f"report: {out / 'report.md'}")
    return 0


def _g(x, digits: int = 3) -> str:
    """A vector in significant digits (a fixed precision prints 4e-4 as 0)."""
    return "[" + " ".join(f"{v:.{digits}g}" for v in np.asarray(x, dtype=float)) + "]"


def _cmd_view(args) -> int:
    from .results import Result
    from .visualization import build_scene, export_html, replay, start_viewer

    result = Result.load(args.result)
    window = tuple(args.window) if args.window else None
    if args.html:
        path = export_html(result, args.html, speed=args.speed, window=window, fps=args.fps)
        print(f"wrote {path}: {result.scenario.get('name', '')}, {len(result)} samples"
              + ("" if result.success else f" ({result.message})"))
        return 0
    vis = start_viewer(open_browser=args.open)
    print(f"meshcat at {vis.url()} (open it in a browser)")
    scene = build_scene(result, vis)
    shown = replay(result, scene, speed=args.speed, window=window, fps=args.fps)
    print(f"replayed {shown} frames" + ("" if result.success else f"; {result.message}"))
    return 0


def _cmd_campaign(args) -> int:
    from .campaign import load_campaign, run_campaign
    from .campaign.report import write_report

    campaign = load_campaign(args.file)
    out = Path(args.out or Path("campaigns") / campaign.name)
    if not args.report_only:
        outcome = run_campaign(campaign, out, workers=args.workers, scheduler=args.scheduler,
                               resume=args.resume, progress=False if args.quiet else None)
        where = args.scheduler or f"a LocalCluster of {args.workers} worker(s)"
        print(f"{campaign.name}: {outcome.ran} run(s) on {where} in {outcome.wall_s:.1f} s; "
              f"{outcome.done_before + outcome.ran} of {outcome.total} in {out / 'table.csv'}")
        if outcome.lost:
            print(f"{len(outcome.lost)} run(s) lost with their workers: --resume runs them again",
                  file=sys.stderr)
    report = write_report(out, plots=not args.no_plots)
    print(f"wrote {report}")
    if args.report_only:
        return 0
    if outcome.interrupted:
        print("interrupted: every finished run is in the table; --resume runs the rest", file=sys.stderr)
        return 130
    return 0 if outcome.complete else 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ftpf",
        description="Fault-tolerant position-force control of constrained reconfigurable manipulators.")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress at INFO level")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("assemble", help="join kit modules listed in an assembly file into one URDF",
                       description="Join the modules of an assembly file (TOML) into one URDF.")
    p.add_argument("file", help="assembly file, e.g. robots/assemblies/paper_a.toml, or a shipped "
                                "assembly name (paper_a, paper_b, planar_3, planar_4, spatial_6)")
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

    p = sub.add_parser("run", help="run a scenario with the ADP controller and/or the baseline",
                       description="Run a scenario (a TOML file or a shipped name: paper-a, paper-b, planar-3-wall, "
                                   "planar-4-wall, spatial-6-circle, ur5-table-line, panda-table-line) and "
                                   "write DIR/<run>.npz (adp-paper, adp-corrected, adp-ftc, baseline), "
                                   "DIR/report.md, DIR/report.json and DIR/figures/*.png. Plain "
                                   "'ftpf run paper-a' runs ADP in paper, corrected and ftc mode and the "
                                   "baseline, every controller on the same nominal model (the fair protocol: "
                                   "--set controller.model=exact gives them the plant's).")
    p.add_argument("scenario", help="scenario file or shipped name (examples/scenarios/: paper-a, paper-b, "
                                    "planar-3-wall, planar-4-wall, spatial-6-circle, ur5-table-line, "
                                    "panda-table-line)")
    p.add_argument("--controller", choices=["adp", "baseline", "all"], default="all",
                   help="which controller(s) to run (default all)")
    p.add_argument("--mode", choices=["paper", "corrected", "ftc"], default=None,
                   help="ADP mode (default: all three)")
    p.add_argument("--duration", type=float, default=None, help="simulated time, s (overrides the file)")
    p.add_argument("--out", default=None, help="output folder (default runs/<scenario name>/)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario field by dotted key, e.g. --set controller.adp.k_eq=5 "
                        "(repeatable)")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.add_argument("--view", action="store_true",
                   help="show each run live in meshcat while it is simulated (needs a meshcat server)")
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("view", help="replay a saved run in meshcat, or export it as one HTML file",
                       description="Replay RESULT.npz (written by ftpf run) in meshcat: the robot, the "
                                   "constraint surface, the contact-force arrow, the desired tool path "
                                   "and the faulty joint marked while its fault is active. With --html, "
                                   "write a self-contained animation instead (no server, no network).")
    p.add_argument("result", help="a .npz written by ftpf run / Result.save")
    p.add_argument("--html", default=None, metavar="OUT.html", help="write a self-contained HTML animation")
    p.add_argument("--speed", type=float, default=1.0, help="playback speed, x real time (default 1)")
    p.add_argument("--window", type=float, nargs=2, metavar=("T0", "T1"), default=None,
                   help="time window to play, s (default: the whole run)")
    p.add_argument("--fps", type=float, default=30.0, help="frames per second (default 30)")
    p.add_argument("--open", action="store_true", help="open the viewer in a browser")
    p.set_defaults(func=_cmd_view)

    p = sub.add_parser("campaign", help="run a fault campaign or parameter sweep on Dask",
                       description="Run every run of a campaign file (a base scenario, axes to sweep, "
                                   "seeds; see docs/campaigns.md) as Dask tasks, appending one row of "
                                   "metrics per finished run to OUT/table.csv, then write "
                                   "OUT/summary.csv, OUT/report.md and OUT/figures/. Exit 0 when "
                                   "every run has its row (diverged runs included), 1 when some are "
                                   "missing, 130 when interrupted.")
    p.add_argument("file", help="campaign file (.toml), e.g. examples/campaigns/paper_a_faults.toml")
    p.add_argument("--workers", type=int, default=2,
                   help="worker processes of the local Dask cluster (default 2; ignored with --scheduler)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="address of a running Dask scheduler, e.g. tcp://10.0.0.5:8786")
    p.add_argument("--out", default=None, help="output folder (default campaigns/<campaign name>/)")
    p.add_argument("--resume", action="store_true",
                   help="keep the rows already in OUT/table.csv and run only the missing runs")
    p.add_argument("--report-only", action="store_true",
                   help="run nothing; redraw the summary, figures and report from the table")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_campaign)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[2:] if argv is None else argv[1:])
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
