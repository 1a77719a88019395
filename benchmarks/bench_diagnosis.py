"""How well ``ftpf.diagnose`` does against its targets (docs/diagnosis.md), measured on simulated runs.

Run: ``python benchmarks/bench_diagnosis.py [--scenarios paper-a paper-b planar-4-wall]
[--seeds 3] [--clean-seeds 10] [--duration 20] [--clean-duration 60] [--json out.json]``.

For each scenario, with the measurement noise, random initial offset and model error of
``examples/campaigns/paper_a_faults.toml`` (q 1e-4 rad, v 1e-3 rad/s, f_c 0.02, offset 0.01 rad,
the fair protocol's +-20 % masses plus a seeded 5 %), and for the corrected ADP controller and
the baseline:

1. fault-free runs of ``--clean-duration`` s, seeds 0 .. clean-seeds - 1: the first half
   calibrates the thresholds (1 false alarm per hour), the second half counts false alarms
   (each run with a finding is one; per hour of armed time), with the calibration and without;
2. ``--sizes campaign``: every fault kind of the campaign file (bias 2 N·m, step 4 N·m, ramp 0.5 N·m/s to 4 N·m,
   sinusoid 3 N·m at 1 rad/s, intermittent 3 N·m 1 s on / 1 s off, loss of effectiveness
   kappa 0.5, lock) on every joint, onset drawn in [0.25, 0.75] x the duration, ``--seeds`` seeds, ``--duration``
   s: detection, delay, isolation (the first finding's joint), kind (from the default 10 s
   window and from 2 s after the onset) and the size's relative error (value, rate, amplitude,
   kappa; a lock: the held angle's error in rad); ``--sizes small``: the targets' smallest faults
   (step 1 N·m, ramp 0.25 N·m/s to 1 N·m, sinusoid 1 N·m at 1 rad/s, intermittent 1 N·m, kappa 0.2).

The delays of ramps (they start at 0 N·m) and of losses of effectiveness (kappa u: as large as
the joint's command) are counted apart from the others'.

A faulty run where the controller lost the arm (it diverged, or ``|q - q_d|`` passed ``LOST``
= 1 rad after the onset: the fault overwhelmed it) is counted as ``lost``, with how often its
first finding still named the joint; ``--held-only`` leaves such runs out of the tables.

It prints one table per scenario and the totals against the targets; ``--json`` keeps every case.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import numpy as np

import ftpf
from ftpf.analysis.diagnosis import SPEC_KIND, calibrate, diagnose
from ftpf.scenario import load_scenario

NOISE = {"noise.q": 1e-4, "noise.v": 1e-3, "noise.f_c": 0.02, "noise.initial_offset": 0.01, "noise.mass_error": 0.05}
FAULTS = [{"kind": "bias", "value": 2.0}, {"kind": "step", "value": 4.0}, {"kind": "ramp", "rate": 0.5, "limit": 4.0},
          {"kind": "sinusoid", "amplitude": 3.0, "omega": 1.0},
          {"kind": "intermittent", "value": 3.0, "on_time": 1.0, "off_time": 1.0},
          {"kind": "loss_of_effectiveness", "kappa": 0.5}, {"kind": "lock"}]
#: the targets' smallest faults: 1 N·m (a ramp reaching 1 N·m), kappa 0.2
SMALL = [{"kind": "step", "value": 1.0}, {"kind": "ramp", "rate": 0.25, "limit": 1.0},
         {"kind": "sinusoid", "amplitude": 1.0, "omega": 1.0},
         {"kind": "intermittent", "value": 1.0, "on_time": 1.0, "off_time": 1.0},
         {"kind": "loss_of_effectiveness", "kappa": 0.2}]
FAULT_SETS = {"campaign": FAULTS, "small": SMALL}
SIZE = {"bias": "value", "step": "value", "ramp": "rate", "sinusoid": "amplitude", "intermittent": "value",
        "loss_of_effectiveness": "kappa"}
#: the kinds whose torque grows from 0 (a ramp) or follows the command (kappa u): delays apart
GROWING = ("ramp", "loss_of_effectiveness")
#: rad: a run whose tracking error after the onset passes this has lost the arm (the fault
#: overwhelmed the controller), and its later residual is the arm's thrashing
LOST = 1.0
CONTROLLERS = {"adp": {"controller.kind": "adp", "controller.mode": "corrected"}, "baseline": {"controller.kind": "baseline"}}


def simulate(name, faults, controller, *, duration, seed):
    overrides = {**NOISE, **CONTROLLERS[controller], "simulation.duration": duration, "simulation.seed": seed,
                 "faults": faults}
    return ftpf.simulate(load_scenario(name, overrides))


def pct(values, q):
    return float(np.percentile(values, q)) if len(values) else float("nan")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenarios", nargs="+", default=["paper-a", "paper-b", "planar-4-wall"])
    ap.add_argument("--controllers", nargs="+", default=list(CONTROLLERS))
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--clean-seeds", type=int, default=10)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--clean-duration", type=float, default=60.0)
    ap.add_argument("--test-seeds", type=int, default=0,
                    help="fault-free seeds per controller that count false alarms (default: the second half of "
                         "--clean-seeds; the first half calibrates)")
    ap.add_argument("--sizes", nargs="*", default=["campaign"], choices=sorted(FAULT_SETS),
                    help="campaign: the campaign file's faults; small: the targets' smallest (1 N·m, kappa 0.2); none: fault-free runs only")
    ap.add_argument("--held-only", action="store_true",
                    help=f"the tables without the runs where the controller lost the arm (diverged, or |q - q_d| > "
                         f"{LOST:g} rad after the onset); they are counted apart either way")
    ap.add_argument("--json", default="")
    args = ap.parse_args(argv)
    cases, summary = [], {}
    for name in args.scenarios:
        t_start = time.time()
        half = max(1, args.clean_seeds // 2)
        train = [simulate(name, [], c, duration=args.clean_duration, seed=s) for c in args.controllers
                 for s in range(half)]
        cal = calibrate(train)
        nv = train[0].v.shape[1]
        del train
        fa = {"calibrated": 0, "uncalibrated": 0}
        hours, tested = 0.0, 0
        test_seeds = range(half, half + (args.test_seeds or args.clean_seeds - half))
        for c in args.controllers:
            for s in test_seeds:  # one run at a time: hours of fault-free runs do not fit in memory
                r = simulate(name, [], c, duration=args.clean_duration, seed=s)
                hours += (r.t[-1] - cal.settings.armed_at) / 3600.0
                fa["calibrated"] += diagnose(r, calibration=cal).detected
                fa["uncalibrated"] += diagnose(r).detected
                tested += 1
        rng = np.random.default_rng(27)
        two = dataclasses.replace(cal.settings, kind_window=2.0)
        for spec, size in ((f, n) for n in args.sizes for f in FAULT_SETS[n]):
            for joint in range(nv):
                for controller in args.controllers:
                    for seed in range(args.seeds):
                        onset = float(np.round(rng.uniform(0.25, 0.75) * args.duration, 3))
                        fault = dict(spec, joint=joint, onset=onset)
                        r = simulate(name, [fault], controller, duration=args.duration, seed=100 + seed)
                        t0 = time.time()
                        d = diagnose(r, calibration=cal)
                        wall = time.time() - t0
                        d2 = diagnose(r, calibration=cal, settings=two)
                        redundant = "adds no constraint row" in r.message
                        first = next((f for f in d.faults if f.detected_at >= onset - 0.05), None)
                        early = any(f.detected_at < onset - 0.05 for f in d.faults)
                        first2 = next((f for f in d2.faults if f.detected_at >= onset - 0.05), None)
                        after = r.t >= onset
                        err = np.abs(r.q - r.q_d)[after]
                        lost = not r.success or not np.all(np.isfinite(err)) or float(np.max(err, initial=0.0)) > LOST
                        case = {"scenario": name, "controller": controller, "kind": spec["kind"], "joint": joint,
                                "sizes": size, "lost": lost,
                                "seed": seed, "onset": onset, "redundant_lock": redundant, "early_alarm": early,
                                "detected": first is not None, "wall": wall, "success": r.success,
                                "findings": len(d.faults)}
                        if first is not None:
                            case.update(delay=first.detected_at - onset, joint_found=first.joint,
                                        isolated=first.joint == joint, kind_found=first.kind,
                                        kind_right=first.kind == SPEC_KIND[spec["kind"]],
                                        kind_right_2s=first2 is not None and first2.kind == SPEC_KIND[spec["kind"]],
                                        onset_error=first.onset - onset)
                            if spec["kind"] == "lock":
                                k = int(np.searchsorted(r.t, onset + 0.01))
                                if first.kind == "lock" and "angle" in first.parameters:
                                    case["size_error"] = abs(first.parameters["angle"][0] - r.q[k, joint])
                            else:
                                key = SIZE[spec["kind"]]
                                if key in first.parameters:
                                    case["size_error"] = abs(first.parameters[key][0] / spec[key] - 1.0)
                        cases.append(case)
        everything = [c for c in cases if c["scenario"] == name and not c["redundant_lock"]]
        mine = [c for c in everything if not (args.held_only and c["lost"])]
        det = [c for c in mine if c["detected"]]
        # a ramp starts at 0 N·m and a loss of effectiveness is kappa u, as large as the joint's command:
        # their delays are counted apart
        delays = [c["delay"] for c in det if c["kind"] not in GROWING]
        ramp_delays = [c["delay"] for c in det if c["kind"] == "ramp"]
        loe_delays = [c["delay"] for c in det if c["kind"] == "loss_of_effectiveness"]
        sized = [c for c in det if c.get("kind_right") and "size_error" in c and c["kind"] != "lock"]
        locks = [c for c in det if c.get("kind_right") and "size_error" in c and c["kind"] == "lock"]
        summary[name] = {
            "nv": nv, "calibration_hours": cal.hours, "thresholds": list(cal.thresholds),
            "false_alarms_calibrated": fa["calibrated"], "false_alarms_uncalibrated": fa["uncalibrated"],
            "clean_runs": tested, "clean_hours": hours,
            "cases": len(mine), "lost": sum(c["lost"] for c in everything),
            "lost_first_finding_right": sum(c["lost"] and c.get("isolated", False) for c in everything),
            "redundant_locks": sum(c["redundant_lock"] for c in cases if c["scenario"] == name),
            "early_alarms": sum(c["early_alarm"] for c in mine),
            "detection_rate": len(det) / max(len(mine), 1),
            "delay_p50": pct(delays, 50), "delay_p95": pct(delays, 95),
            "ramp_delay_p50": pct(ramp_delays, 50), "ramp_delay_p95": pct(ramp_delays, 95),
            "loe_delay_p50": pct(loe_delays, 50), "loe_delay_p95": pct(loe_delays, 95),
            "isolation": sum(c["isolated"] for c in det) / max(len(det), 1),
            "kind": sum(c["kind_right"] for c in det) / max(len(det), 1),
            "kind_2s": sum(c["kind_right_2s"] for c in det) / max(len(det), 1),
            "size_within_10pct": sum(c["size_error"] <= 0.1 for c in sized) / max(len(sized), 1),
            "size_error_p50": pct([c["size_error"] for c in sized], 50),
            "size_error_p95": pct([c["size_error"] for c in sized], 95),
            "lock_angle_error_max": max((c["size_error"] for c in locks), default=float("nan")),
            "diagnosis_wall_p50": pct([c["wall"] for c in mine], 50),
            "minutes": (time.time() - t_start) / 60,
        }
        s = summary[name]
        print(f"## {name} (nv = {nv}): {s['cases']} faulty runs ({s['redundant_locks']} redundant locks left out), "
              f"{s['clean_runs']} fault-free runs ({s['clean_hours'] * 60:.1f} min armed), "
              f"calibrated on {cal.hours * 60:.1f} min; {s['minutes']:.1f} min", flush=True)
        for key, value in s.items():
            print(f"  {key}: {value}", flush=True)
        by_kind = {}
        for c in mine:
            k = by_kind.setdefault(f"{c['sizes']} {c['kind']}", [0, 0, 0, 0, 0])
            k[0] += 1
            k[1] += c["detected"]
            k[2] += c.get("isolated", False)
            k[3] += c.get("kind_right", False)
            k[4] += c.get("kind_right_2s", False)
        print("  kind | runs | detected | isolated | kind right | kind right at 2 s")
        for kind, (n, dd, iso, kr, kr2) in by_kind.items():
            print(f"  {kind} | {n} | {dd} | {iso} | {kr} | {kr2}")
        for size in args.sizes:
            these = [c for c in mine if c["sizes"] == size and c["detected"]]
            d_ = [c["delay"] for c in these if c["kind"] not in GROWING]
            z_ = [c["size_error"] for c in these if c.get("kind_right") and "size_error" in c and c["kind"] != "lock"]
            print(f"  {size}: delay p50 {pct(d_, 50):.4f} p95 {pct(d_, 95):.4f} s (ramps and kappa apart); size error p50 "
                  f"{pct(z_, 50):.2e} p95 {pct(z_, 95):.2e}, max {max(z_, default=float('nan')):.2e}", flush=True)
        wrong = [(c["kind"], c.get("kind_found"), c["joint"], c["controller"]) for c in mine
                 if c["detected"] and not c.get("kind_right")]
        if wrong:
            print("  kinds wrong:", wrong)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"summary": summary, "cases": cases}, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
