"""The ``ftpf`` command line: a thin layer over the library.

Each sub-command parses its arguments, calls one library function and prints; every
:class:`~ftpf.errors.FtpfError` becomes a one-line ``error: ...`` message and exit code 1.
Each sub-command imports the library it runs inside its function, so that ``ftpf --help`` and
the parsing of a wrong flag load neither numpy nor the kernels (0.1 s).
"""

from __future__ import annotations

import argparse
import logging
import shlex
import time
import sys
from functools import partial
from pathlib import Path

from . import _fork, _net
from ._io import output_folder
from .errors import FtpfError, VisualizationError

__all__ = ["main", "build_parser", "load_robot"]


def load_robot(path: str, *, tool_frame: str | None = None):
    """A Robot from an assembly file (.toml or a shipped assembly name), a URDF file, or
    ``example:NAME`` for example-robot-data."""
    from .model.assembly import load_assembly
    from .model.robot import Robot

    if path.startswith("example:"):
        return Robot.from_example(path.split(":", 1)[1], tool_frame=tool_frame)
    p = Path(path)
    if p.suffix == ".urdf" or (p.is_file() and p.suffix != ".toml"):
        return Robot.from_urdf(p, tool_frame=tool_frame)
    return load_assembly(path)


def _cmd_assemble(args) -> int:
    from .model.assembly import load_assembly

    robot = load_assembly(args.file)
    if args.output:
        robot.to_urdf(args.output)
        print(f"wrote {args.output}: {robot.name}, nq = {robot.nq}, nv = {robot.nv}, "
              f"joints {robot.joint_names}, tool frame '{robot.tool_frame}'")
    else:
        sys.stdout.write(robot.to_urdf())
    return 0


def _cmd_check(args) -> int:
    from .model.properties import check_dynamics, format_checks

    robot = load_robot(args.path)
    print(f"{robot.name}: valid model, nq = {robot.nq}, nv = {robot.nv}, tool frame "
          f"'{robot.tool_frame}', moving mass {sum(i.mass for i in robot.model.inertias[1:]):.4g} kg")
    results = check_dynamics(robot, samples=args.samples, seed=args.seed)
    print(format_checks(results))
    ok = all(r.passed for r in results)
    print("all checks hold" if ok else "some checks FAILED")
    return 0 if ok else 1


def _stem(kind: str, mode: str) -> str:
    return "baseline" if kind == "baseline" else f"adp-{mode}"


def _run_plan(scenario, controller: str | None, mode: str | None) -> list[tuple[str, str, str]]:
    """(file stem, controller kind, mode) of each run ``ftpf run`` makes: the file's controller,
    unless ``--controller`` / ``--mode`` / ``--compare`` ask for others."""
    kind, file_mode = scenario.controller.kind, scenario.controller.mode
    if controller is None:
        if mode is None:
            return [(_stem(kind, file_mode), kind, file_mode)]
        controller = "adp"
    modes = [mode] if mode else ["paper", "corrected", "ftc"]
    plan = []
    if controller in ("adp", "all"):
        plan += [(_stem("adp", m), "adp", m) for m in modes]
    if controller in ("baseline", "all"):
        plan.append(("baseline", "baseline", file_mode))
    return plan


def _start_live_viewer(viewer, host: str, loopback: bool, **kw):
    """A meshcat server on ``host`` (see :func:`ftpf._net.listen_host`) and the words of its address line
    (a warning on stderr when it is reachable from the network)."""
    vis = viewer.start_viewer(host=host, **kw)
    if loopback:
        return vis, f"meshcat at {vis.url()} (this machine only)"
    port = vis.url().rsplit(":", 1)[1].split("/")[0]
    _net.warn_reachable("the meshcat server", f"[{host}]:{port}" if ":" in host else f"{host}:{port}")
    return vis, f"meshcat at {vis.url()}"


def _paper_config(scenario) -> str:
    kind = scenario.environment.kind
    return "a" if kind == "paper_a" else "b" if kind.startswith("paper_b") else ""


def _cmd_run(args) -> int:
    from .analysis.report import console_table, diagnosis_of, write_report
    from .scenario import load_scenario, parse_override

    if args.host is not None and not args.view:
        raise VisualizationError("--host is the address of the live view's server, and there is none without "
                                 "--view", where="ftpf run", hint="add --view, or drop --host")
    if args.view:  # checked before anything runs
        host, loopback = _net.listen_host(_net.LOOPBACK if args.host is None else args.host, "--host",
                                          VisualizationError)
    overrides = dict(parse_override(text) for text in args.set)
    if args.duration is not None:
        overrides["simulation.duration"] = args.duration
    if str(args.scenario).endswith(".npz"):  # re-run a saved run, from any folder
        from .results import Result
        from .scenario import from_result, with_overrides

        base = from_result(Result.load(args.scenario))
        base = with_overrides(base, overrides) if overrides else base
    else:
        base = load_scenario(args.scenario, overrides)
    plan = _run_plan(base, "all" if args.compare else args.controller, args.mode)
    file_stem = _stem(base.controller.kind, base.controller.mode)
    if [stem for stem, _, _ in plan] != [file_stem]:
        print(f"note: the file's controller is {file_stem}; running {', '.join(s for s, _, _ in plan)}")
    out = Path(args.out) if args.out else Path("runs") / base.name
    output_folder(out)
    onset = min((float(f.get("onset", 0.0)) for f in base.faults), default=None)
    results, vis = {}, None
    try:
        if args.view:
            from . import viz as viewer

            vis, line = _start_live_viewer(viewer, host, loopback)
            print(f"{line}; waiting for a browser to open it", flush=True)
            viewer.wait_for_browser(vis)
        _simulate_plan(args, base, plan, out, results, vis)
        config = _paper_config(base)
        # the runs' diagnoses (the longest jobs, first) and the figures, side by side on the cores
        names = list(results)
        jobs = [partial(diagnosis_of, results[n]) for n in names]
        if not args.no_plots:
            from .analysis.plots import figure_jobs

            jobs += figure_jobs(results, out / "figures", config=config, scenario_name=base.name, fault_onset=onset)
        done = _fork.fork_map(jobs, return_exceptions=True)
        failed = [x for x in done if isinstance(x, BaseException)]
        diagnoses = {n: {"error": f"{type(d).__name__}: {d}"} if isinstance(d, BaseException) else d
                     for n, d in zip(names, done)}
        write_report(out, results, scenario_name=base.name, config=config, onset=onset, command=args.command_line,
                     diagnoses=diagnoses)
        if failed:  # the runs and the report are written; then the first job's own error
            raise failed[0]
        print(f"{base.name}: {base.simulation.duration:g} s, results in {out}/")
        print(console_table(results, onset=onset))
        print(f"report: {out / 'report.md'}")
        if vis is not None:
            print("still serving the live view, Ctrl-C to stop", flush=True)
            viewer.serve_forever(vis)
    finally:
        if vis is not None:
            viewer.stop_viewer(vis)
    return 0


def _simulate_plan(args, base, plan, out, results: dict, vis) -> None:
    """Run each (stem, kind, mode) of the plan, saving each run as it ends, live in ``vis``
    when given."""
    from tqdm import tqdm

    from .closed_loop import simulate
    from .scenario import with_overrides

    live = None
    for stem, kind, mode in plan:
        scenario = with_overrides(base, {"controller.kind": kind, "controller.mode": mode})
        ticks = int(round(scenario.simulation.duration * scenario.simulation.control_rate))
        if vis is not None:
            from .viz import LiveView

            live = LiveView(vis, scenario)
        with tqdm(total=ticks, desc=f"{base.name} {stem}", unit="tick", leave=False,
                  disable=True if args.quiet else None) as bar:  # None: off when not a terminal
            result = simulate(scenario, progress=lambda done, total: bar.update(done - bar.n),
                              monitor=live)
        result.save(out / f"{stem}.npz")
        results[stem] = result


def _cmd_view(args) -> int:
    from . import viz as viewer
    from .results import Result

    if args.host is not None and args.html:
        raise VisualizationError("--html starts no server for --host to apply to", where="ftpf view",
                                 hint="drop --host (or drop --html for a live view on HOST)")
    host, loopback = _net.listen_host(_net.LOOPBACK if args.host is None else args.host, "--host",
                                          VisualizationError)
    result = Result.load(args.result)
    window = tuple(args.window) if args.window else None
    if args.html:
        path = viewer.export_html(result, args.html, speed=args.speed, window=window, fps=args.fps, at=args.at)
        print(f"wrote {path}: {result.scenario.get('name', '')}, {len(result)} samples"
              + ("" if result.success else f" ({result.message})"))
        return 0
    if args.at is not None:
        window = (args.at, args.at)
    vis, line = _start_live_viewer(viewer, host, loopback, open_browser=args.open)
    try:
        print(line, flush=True)
        scene = viewer.build_scene(result, vis)
        print("waiting for a browser to open it (Ctrl-C to stop)", flush=True)
        viewer.wait_for_browser(vis)
        shown = viewer.replay(result, scene, speed=args.speed, window=window, fps=args.fps)
        print(f"replayed {shown} frames" + ("" if result.success else f"; {result.message}")
              + "; still serving, Ctrl-C to stop", flush=True)
        viewer.serve_forever(vis)
    except KeyboardInterrupt:
        print("stopped the meshcat server", file=sys.stderr)
        return 130
    finally:
        viewer.stop_viewer(vis)
    return 0  # pragma: no cover - serve_forever returns only by an exception


def _cmd_campaign(args) -> int:
    from .campaign import load_campaign, run_campaign
    from .campaign.report import write_report

    dashboard, loopback = None, True
    if args.dashboard_address is not None:
        dashboard, loopback = _net.dashboard_address(args.dashboard_address)
    campaign = load_campaign(args.file)
    out = Path(args.out or Path("campaigns") / campaign.name)
    if not args.report_only:
        if not loopback and not args.scheduler:  # with --scheduler, run_campaign refuses it
            host, port = dashboard.rsplit(":", 1)
            _net.warn_reachable("the Dask dashboard", dashboard if port != "0" else f"{host} (on a free port)")
        outcome = run_campaign(campaign, out, workers=args.workers, scheduler=args.scheduler,
                               dashboard_address=dashboard, resume=args.resume,
                               progress=False if args.quiet else None)
        where = args.scheduler or f"a LocalCluster of {args.workers} worker(s)"
        print(f"{campaign.name}: {outcome.ran} run(s) on {where} in {outcome.wall_s:.1f} s "
              f"({outcome.diverged} diverged, {outcome.errors} error); "
              f"{outcome.done_before + outcome.ran} of {outcome.total} in {out / 'table.csv'} and table.npz")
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


def _cmd_design(args) -> int:
    from .design import load_task, run_design

    task = load_task(args.file)
    out = Path(args.out or Path("designs") / task.name)
    outcome = run_design(task, out, workers=args.workers, scheduler=args.scheduler, resume=args.resume,
                         progress=False if args.quiet else None, plots=not args.no_plots, html=not args.no_html)
    rejected = ", ".join(f"{k} {v}" for k, v in outcome.rejected.items() if v) or "none"
    print(f"{task.name}: {outcome.enumerated} chain(s) {'enumerated' if task.search.method == 'enumerate' else 'tried'}, "
          f"rejected before simulation: {rejected}; {len(outcome.survivors)} simulated in {outcome.runs} run(s) "
          f"({outcome.ran} this call, {outcome.wall_s:.1f} s)")
    for s in outcome.scores[:3]:
        print(f"  #{s.rank} {s.chain_id} ({s.controller}): survives {s.survived}/{s.faults}, worst e_q "
              f"{s.worst_joint:.3g} rad, worst force error {s.worst_force:.3g} N, {s.mass:.3g} kg, {s.joints} joints")
    print(f"wrote {outcome.report}")
    if outcome.interrupted:
        print("interrupted: every finished run is in the table; --resume runs the rest", file=sys.stderr)
        return 130
    return 0 if outcome.complete else 1


def _result_files(paths) -> list[Path]:
    """The .npz files of ``paths``: files as given, folders searched (a campaign folder keeps its
    runs in results/ when save_results = true)."""
    from .analysis.diagnosis import DiagnosisError

    files = []
    for text in paths:
        p = Path(text)
        if p.is_dir():
            found = sorted(p.rglob("*.npz"))
            found = [f for f in found if f.name != "table.npz"]  # a campaign's table, not a run
            if not found:
                raise DiagnosisError("no run files (.npz) in this folder", where=str(p),
                                     hint="a campaign keeps its runs with save_results = true (OUT/results/); "
                                          "or give the .npz files of ftpf run")
            files += found
        else:
            files.append(p)
    return files


def _cmd_diagnose(args) -> int:
    import json

    from .analysis.diagnosis import (
        DiagnosisError,
        DiagnosisSettings,
        calibrate,
        diagnose,
        is_fault_free,
    )
    from .results import Result


    files = _result_files(args.runs)
    if args.calibrate:
        if args.calibration:
            raise DiagnosisError("--calibrate makes a calibration, --calibration uses one", where="ftpf diagnose",
                                 hint="give one of them")
        results = [(f, Result.load(f)) for f in files]
        clean = [(f, r) for f, r in results if is_fault_free(r)]
        if not clean:
            raise DiagnosisError(f"none of the {len(results)} runs is fault-free", where="ftpf diagnose --calibrate",
                                 hint="a calibration needs runs without faults (faults = [] in the scenario)")
        settings = DiagnosisSettings(false_alarm_rate=args.false_alarm_rate)
        cal = calibrate([r for _, r in clean], settings=settings, sources=[str(f) for f, _ in clean])
        out = Path(args.output) if args.output else (Path(args.runs[0]) if Path(args.runs[0]).is_dir()
                                                      else Path(".")) / "diagnosis-calibration.json"
        cal.save(out)
        skipped = len(results) - len(clean)
        print(f"calibrated on {len(clean)} fault-free runs ({cal.hours * 60:.3g} min armed)"
              + (f", {skipped} runs with faults left out" if skipped else "")
              + f": robot '{cal.robot['name']}' (nv = {cal.robot['nv']}), {cal.false_alarm_rate:g} false alarm(s) "
                "per hour")
        print("thresholds [N·m]: " + ", ".join(f"{n} {h:.3g}" for n, h in zip(cal.robot["joints"], cal.thresholds)))
        print(f"wrote {out}")
        return 0
    if args.output:
        raise DiagnosisError("--output names the calibration file of --calibrate", where="ftpf diagnose",
                             hint="without --calibrate the diagnosis is printed (--json for JSON)")
    payload = {}
    for f in files:
        d = diagnose(Result.load(f), calibration=args.calibration)
        payload[str(f)] = d.to_dict()
        if not args.json:
            if len(files) > 1:
                print(f"== {f}")
            print(d.table())
    if args.json:
        print(json.dumps(payload[str(files[0])] if len(files) == 1 else payload, indent=1))
    return 0


def _cmd_keys(args) -> int:
    from .scenario.keys import keys_markdown

    print(keys_markdown(args.section), end="")
    return 0


def _cmd_cache(args) -> int:
    import shutil

    from ._io import cache_home
    from ._kernels.cache import cache_dir, kernel_folders, prune_kernel_folders  # not jit: no kernel source

    current = Path(cache_dir()) if cache_dir() else None
    if args.clear:
        removed = prune_kernel_folders(None if args.all else current, keep=0)
        if args.all:
            for name in ("robots", "assemblies"):
                if (cache_home() / name).is_dir():
                    shutil.rmtree(cache_home() / name, ignore_errors=True)
                    removed.append(cache_home() / name)
        print(f"removed {len(removed)} folder(s)" + "".join(f"\n  {p}" for p in removed))
        return 0
    folders = kernel_folders()
    for path in folders:
        size = sum(f.stat().st_size for f in path.rglob("*") if f.is_file()) / 1e6
        used = time.strftime("%Y-%m-%d %H:%M", time.localtime(path.stat().st_mtime))
        mark = "  (these sources)" if current is not None and path.resolve() == current.resolve() else ""
        print(f"{path}  {size:.1f} MB  used {used}{mark}")
    if not folders:
        print(f"no kernel folders under {current.parent if current else cache_home()}")
    return 0


def _cmd_bench_rt(args) -> int:
    from . import rt
    from .scenario import load_scenario, parse_override

    scenario = load_scenario(args.scenario, dict(parse_override(text) for text in args.set))
    rows = rt.bench(scenario, calls=args.calls)
    print(f"ftpf.rt.Controller.update, {scenario.name} ({scenario.controller.kind}, {scenario.controller.mode}), "
          f"{args.calls} calls fed a closed-loop run's measurements")
    print("| gc | p50 µs | p99 µs | p99.9 µs | max µs | overruns | bytes allocated |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        extra = ("", "") if r["overruns"] is None else (r["overruns"], r["allocated_bytes"])
        print(f"| {r['gc']} | {r['p50_us']:.1f} | {r['p99_us']:.1f} | {r['p999_us']:.1f} | {r['max_us']:.1f} | "
              f"{extra[0]} | {extra[1]} |")
    ref, upd = rows[-1], rows[0]
    print(f"reference: a fixed compiled workload of the update's p50, timed the same way with the collector off; "
          f"its p99 is {ref['p99_us'] / ref['p50_us']:.1f}x its p50 on this machine, the update's "
          f"{upd['p99_us'] / upd['p50_us']:.1f}x")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ftpf",
        description="Fault-tolerant position-force control of constrained reconfigurable manipulators.")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress at INFO level")
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("assemble", help="join kit modules listed in an assembly file into one URDF",
                       description="Join the modules of an assembly file (TOML) into one URDF.")
    p.add_argument("file", help="assembly file, e.g. robots/assemblies/paper_a.toml, or a shipped "
                                "assembly name (paper_a, paper_b, planar_3, planar_4, spatial_6)")
    p.add_argument("-o", "--output", help="write the URDF here (default: print it)")
    p.set_defaults(func=_cmd_assemble)

    p = sub.add_parser("diagnose", help="detect, isolate, classify and size the faults of saved runs",
                       description="Diagnose saved runs independently of their controller: the momentum "
                                   "residual on the run's nominal model, a threshold per joint, the joint, kind, "
                                   "onset and size of each fault found (docs/diagnosis.md). With --calibrate, "
                                   "set the thresholds from fault-free runs instead (for --false-alarm-rate false "
                                   "alarms per hour) and write them as JSON for --calibration.")
    p.add_argument("runs", nargs="+", help="run files (.npz of ftpf run) or folders of them (a campaign folder)")
    p.add_argument("--json", action="store_true", help="print the diagnosis as JSON")
    p.add_argument("--calibration", metavar="FILE", help="the thresholds of ftpf diagnose --calibrate (the same robot)")
    p.add_argument("--calibrate", action="store_true",
                   help="make a calibration from the fault-free runs given (runs with faults are left out)")
    p.add_argument("--false-alarm-rate", type=float, default=1.0, metavar="PER_HOUR",
                   help="with --calibrate: the target false alarms per hour, all joints together (default 1)")
    p.add_argument("-o", "--output", metavar="FILE",
                   help="with --calibrate: where to write it (default: diagnosis-calibration.json in the folder "
                        "given, or here)")
    p.set_defaults(func=_cmd_diagnose)

    p = sub.add_parser("keys", help="list every scenario key with its default, range and unit",
                       description="Print the reference of every scenario key (Markdown: a table per "
                                   "section with the default, the allowed range, the unit and meaning), "
                                   "generated from the schema; docs/scenario-keys.md is its output.")
    p.add_argument("section", nargs="?", default="",
                   help="only the sections whose dotted name starts with this, e.g. controller.adp")
    p.set_defaults(func=_cmd_keys)

    p = sub.add_parser("cache", help="list the compiled kernels' folders, or clear them",
                       description="List the folders of compiled kernels (one per version of ftpf's kernel "
                                   "sources, the most recently used first, with their size), or remove them. A new "
                                   "version keeps the three most recently used besides its own and removes older ones.")
    p.add_argument("--clear", action="store_true", help="remove every kernel folder but the one of these sources")
    p.add_argument("--all", action="store_true", help="with --clear: remove that one too, and the cached robots")
    p.set_defaults(func=_cmd_cache)

    p = sub.add_parser("bench-rt", help="time the real-time controller's update (p50, p99, p99.9, max)",
                       description="Time ftpf.rt.Controller.update over --calls updates fed the measurements of "
                                   "a closed-loop run of the scenario, with the garbage collector off during the "
                                   "loop and on, and print p50, p99, p99.9 and max (µs), the overruns of the "
                                   "control period and the bytes still allocated after a warm-up (tracemalloc); then "
                                   "the same percentiles of a fixed compiled workload of the update's p50, the "
                                   "spread this machine gives any fixed piece of work.")
    p.add_argument("scenario", help="scenario file or shipped name (paper-a, paper-b, panda-table-line, ...)")
    p.add_argument("--calls", type=_positive_int, default=100_000, help="updates to time (default 100000)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario field by dotted key, e.g. --set controller.mode=ftc (repeatable)")
    p.set_defaults(func=_cmd_bench_rt)

    p = sub.add_parser("check", help="validate a robot and check its dynamics properties",
                       description="Validate a robot (URDF file, assembly file or example:NAME) and "
                                   "check M symmetric positive definite, RNEA = M a + C v + G, "
                                   "Mdot - 2C skew-symmetric and ABA = RNEA^-1 at random states. "
                                   "Exit 0 when all hold, 1 otherwise.")
    p.add_argument("path", help="a .urdf file, an assembly .toml (or shipped name), or example:NAME")
    p.add_argument("--samples", type=_positive_int, default=5, help="random states to check (default 5)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random states (default 0)")
    p.set_defaults(func=_cmd_check)

    p = sub.add_parser("run", help="run a scenario with its controller, or compare the controllers",
                       description="Run a scenario (a TOML file or a shipped name: paper-a, paper-b, planar-3-wall, "
                                   "planar-4-wall, spatial-6-circle, ur5-table-line, panda-table-line) with "
                                   "the controller its file names and write DIR/<run>.npz (adp-<mode> or "
                                   "baseline), DIR/report.md, DIR/report.json and DIR/figures/*.png. "
                                   "--compare runs the set instead: ADP in paper, corrected and ftc mode and "
                                   "the baseline, every controller on the same nominal model (the fair "
                                   "protocol: --set controller.model=exact gives them the plant's). On the "
                                   "paper's two configurations the report scores each run against the "
                                   "paper's claims; on any other scenario it lists the measured metrics.")
    p.add_argument("scenario", help="scenario file or shipped name (examples/scenarios/: paper-a, paper-b, "
                                    "planar-3-wall, planar-4-wall, spatial-6-circle, ur5-table-line, "
                                    "panda-table-line), or a saved run (.npz) to run again, from any folder")
    p.add_argument("--compare", action="store_true",
                   help="run the set: ADP paper, corrected and ftc and the baseline (= --controller all)")
    p.add_argument("--controller", choices=["adp", "baseline", "all"], default=None,
                   help="which controller(s) to run (default: the file's; adp runs the three modes "
                        "unless --mode is given)")
    p.add_argument("--mode", choices=["paper", "corrected", "ftc"], default=None,
                   help="ADP mode (default: the file's, or all three with --controller adp/all)")
    p.add_argument("--duration", type=float, default=None, help="simulated time, s (overrides the file)")
    p.add_argument("--out", default=None, help="output folder (default runs/<scenario name>/)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario field by dotted key, e.g. --set controller.adp.k_eq=5 "
                        "(repeatable)")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.add_argument("--view", action="store_true",
                   help="show each run live in meshcat while it is simulated: starts a meshcat server on "
                        "127.0.0.1 (or --host), waits for a browser to open its URL, keeps serving after "
                        "the runs until Ctrl-C")
    p.add_argument("--host", default=None, metavar="HOST",
                   help="with --view: the address the meshcat server's web page listens on (default "
                        "127.0.0.1: this machine only; 0.0.0.0: every interface); an address other than "
                        "a loopback one makes it reachable from the network, and a warning says so")
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("view", help="replay a saved run in meshcat, or export it as one HTML file",
                       description="Replay RESULT.npz (written by ftpf run) in meshcat: the robot, the "
                                   "constraint surface the run used, the tool, the contact-force arrow, the "
                                   "desired tool path, the faulty joint marked while its fault is active and a "
                                   "readout of t, f_c and the fault. The server listens on 127.0.0.1 only "
                                   "unless --host names another address; "
                                   "the replay starts once a browser has the page open and the server keeps "
                                   "serving until Ctrl-C (exit 130). With --html, write a self-contained "
                                   "animation instead (no server, no network; OUT.html#t=SECONDS opens it "
                                   "paused at that time).")
    p.add_argument("result", help="a .npz written by ftpf run / Result.save")
    p.add_argument("--html", default=None, metavar="OUT.html", help="write a self-contained HTML animation")
    p.add_argument("--speed", type=_positive_float, default=1.0, help="playback speed, x real time (default 1)")
    p.add_argument("--window", type=float, nargs=2, metavar=("T0", "T1"), default=None,
                   help="time window to play, s (default: the whole run)")
    p.add_argument("--fps", type=_positive_float, default=30.0, help="frames per second (default 30)")
    p.add_argument("--at", type=float, default=None, metavar="T",
                   help="show the instant T, s: the HTML opens paused there; live, only that frame is shown")
    p.add_argument("--open", action="store_true", help="open the viewer in a browser (and wait for it)")
    p.add_argument("--host", default=None, metavar="HOST",
                   help="the address the meshcat server's web page listens on (default 127.0.0.1: this "
                        "machine only; 0.0.0.0: every interface); an address other than a loopback one "
                        "makes it reachable from the network, and a warning says so")
    p.set_defaults(func=_cmd_view)

    p = sub.add_parser("campaign", help="run a fault campaign or parameter sweep on Dask",
                       description="Run every run of a campaign file (a base scenario, axes to sweep, "
                                   "seeds; see docs/campaigns.md) as Dask tasks, appending one row of "
                                   "metrics per finished run to OUT/table.csv, then write "
                                   "OUT/table.npz (the table as numpy arrays), OUT/summary.csv (per "
                                   "controller), OUT/report.md and OUT/figures/. It prints the Dask "
                                   "dashboard's URL (a local cluster's scheduler and workers listen on "
                                   "127.0.0.1, and its dashboard too unless --dashboard-address says "
                                   "otherwise) and its "
                                   "progress on stderr: a bar on a terminal, a line every 5% of the "
                                   "runs otherwise. Exit 0 when "
                                   "every run has its row (diverged runs included), 1 when some are "
                                   "missing, 130 when interrupted.")
    p.add_argument("file", help="campaign file (.toml), e.g. examples/campaigns/paper_a_faults.toml")
    p.add_argument("--workers", type=int, default=2,
                   help="worker processes of the local Dask cluster (default 2; ignored with --scheduler)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="address of a running Dask scheduler, e.g. tcp://10.0.0.5:8786, or tls://10.0.0.5:8786 "
                        "with Dask's TLS settings (distributed.comm.tls.*: docs/campaigns.md)")
    p.add_argument("--dashboard-address", default=None, metavar="HOST:PORT",
                   help="where the local cluster's Dask dashboard listens (default 127.0.0.1:0: this machine "
                        "only, a free port; PORT alone: on 127.0.0.1); an address other than a loopback one "
                        "makes it reachable from the network, and a warning says so. Not with --scheduler")
    p.add_argument("--out", default=None, help="output folder (default campaigns/<campaign name>/)")
    p.add_argument("--resume", action="store_true",
                   help="keep the rows already in OUT/table.csv and run only the missing runs")
    p.add_argument("--report-only", action="store_true",
                   help="run nothing; rewrite table.npz and redraw the summary, figures and report "
                        "from table.csv")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.add_argument("-q", "--quiet", action="store_true",
                   help="no progress bar or lines, no start and dashboard lines")
    p.set_defaults(func=_cmd_campaign)

    p = sub.add_parser("design", help="rank module chains for a task by how well they survive each actuator fault",
                       description="Enumerate the kit chains a design task allows (docs/design.md), reject the "
                                   "infeasible ones before any simulation (IK on the constraint along the path, "
                                   "singular paths, static torque beyond the effort limits, duplicates), run the "
                                   "survivors' fault campaign on Dask (OUT/runs/, resumable like ftpf campaign) and "
                                   "write OUT/table.csv, table.npz, report.md, figures/, top/ and the meshcat HTML "
                                   "of the best chain under its worst fault. Exit 0 when every run has its row, 1 "
                                   "when some are missing, 130 when interrupted.")
    p.add_argument("file", help="design task file (.toml), e.g. examples/design/wall_polish.toml")
    p.add_argument("--workers", type=int, default=2,
                   help="worker processes of the local Dask cluster (default 2; ignored with --scheduler)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="address of a running Dask scheduler, e.g. tcp://10.0.0.5:8786 (as ftpf campaign)")
    p.add_argument("--out", default=None, help="output folder (default designs/<task name>/)")
    p.add_argument("--resume", action="store_true",
                   help="reuse the filters' verdicts and the runs already in OUT and run only the missing runs")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.add_argument("--no-html", action="store_true", help="skip the meshcat HTML of the best chain")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar or lines")
    p.set_defaults(func=_cmd_design)
    for p in sub.choices.values():
        # the global flag again on every sub-command, so that it works anywhere on the line
        # (SUPPRESS: when absent there, the value given before the sub-command stands)
        p.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS,
                       help="log progress at INFO level")
    return parser


def _positive(kind):
    """An argparse type: a finite number of ``kind`` (int or float) above 0."""
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {'an integer' if kind is int else 'a number'}") from None
        if not (value > 0 and value < float("inf")):
            raise argparse.ArgumentTypeError(f"{text} is not a positive {'integer' if kind is int else 'number'}")
        return value
    return parse


_positive_int, _positive_float = _positive(int), _positive(float)


def _version() -> str:
    from . import __version__

    return __version__


def main(argv=None) -> int:
    parser = build_parser()
    words = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(words)
    args.command_line = "ftpf " + shlex.join(words)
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
