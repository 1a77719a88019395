"""Turn ftpf's corrections off one at a time on configuration B and see which ones matter.

Each run starts from the corrected mode with one switch set back to the paper's choice.

    python examples/compare_corrections.py --duration 10
"""

from __future__ import annotations

import argparse

import numpy as np

import ftpf
from ftpf.analysis import metrics

PAPER_CHOICE = {"contact_sign": "literal", "observer_gain": "paper", "g_hat": "adapt",
                "force_integral": "joint", "critic_band": False}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0, help="simulated time, s")
    args = parser.parse_args(argv)
    base = ftpf.load_scenario("paper-b", overrides={"simulation.duration": args.duration})
    print(f"{'switch back to the paper':<26} {'status':<34} {'RMS e_q [rad]':<22}")
    for switch, value in [(None, None), *PAPER_CHOICE.items()]:
        scenario = base if switch is None else ftpf.with_overrides(
            base, {"controller.switches": {switch: value}})
        result = ftpf.simulate(scenario)
        rms = metrics.rms_joint_error(result, min(1.0, args.duration / 2))
        label = "none (corrected mode)" if switch is None else f"{switch} = {value}"
        print(f"{label:<26} {result.message[:33]:<34} {np.array2string(rms, precision=4):<22}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
