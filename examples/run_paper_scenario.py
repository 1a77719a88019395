"""Load a shipped scenario, simulate it and print the paper's metrics.

    python examples/run_paper_scenario.py paper-b --duration 40 --mode corrected
"""

from __future__ import annotations

import argparse

import ftpf
from ftpf.analysis import metrics


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", default="paper-a", help="paper-a, paper-b or a TOML file")
    parser.add_argument("--duration", type=float, default=60.0, help="simulated time, s")
    parser.add_argument("--mode", choices=["paper", "corrected"], default="corrected")
    args = parser.parse_args(argv)
    scenario = ftpf.load_scenario(args.scenario, overrides={"simulation.duration": args.duration,
                                                            "controller.mode": args.mode})
    result = ftpf.simulate(scenario)
    print(f"{scenario.name}, ADP {args.mode}: {result.message}")
    s = metrics.summary(result)
    for window, m in s["windows"].items():
        print(f"  window {window}: RMS e_q {m['rms_joint_error']} rad, max |f_c - f_d| {m['max_force_error']}")
    print(f"  final critic weights {s['final_W_K']}, peak torque after 0.2 s {s['peak_torque']} N·m")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
