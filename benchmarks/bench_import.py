"""Start-up time: ``import ftpf`` and ``ftpf --help`` in a fresh interpreter, best and median
of ``--repeat`` runs (s). Both should stay under 0.5 s: the heavy dependencies (Pinocchio,
numba, yourdfpy, matplotlib, meshcat, Dask) are imported where they are used.

Run: ``python benchmarks/bench_import.py [--repeat 7]``."""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

CASES = {
    "import ftpf": [sys.executable, "-c", "import ftpf"],
    "ftpf --help": [sys.executable, "-m", "ftpf", "--help"],
    "python (empty)": [sys.executable, "-c", "pass"],
}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7, help="runs per case (default 7)")
    args = parser.parse_args(argv)
    print("| case | best [s] | median [s] |\n|---|---|---|")
    for name, command in CASES.items():
        times = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            subprocess.run(command, check=True, capture_output=True)
            times.append(time.perf_counter() - t0)
        print(f"| {name} | {min(times):.3f} | {statistics.median(times):.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
