"""Campaign throughput on Dask: runs per second of the paper-a fault campaign with 1 and with 2
workers, and the speed-up.

Run: ``python benchmarks/bench_campaign.py [--runs 40] [--duration 2] [--seeds 1] [--workers 1 2]``.
It takes ``--runs`` settings sampled at random (seeded; 0: all 84) from the 84 settings of
``examples/campaigns/paper_a_faults.toml`` (every fault kind including lock, both joints, three
onsets, ADP and baseline), each with ``--seeds`` noise seeds, shortened to ``--duration`` s
(the onsets scaled with it), and runs the same set on a LocalCluster of each worker count (the
1,000-run target: ``--runs 0 --seeds 12 --duration 20 --workers 2``, 1,008 runs). It
prints the cluster start-up time, the wall time from the first submission to the last row,
runs per second and the speed-up over one worker. Each worker count writes its own table in a
temporary folder, so the measurements do not share state.
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
from pathlib import Path

from ftpf.campaign import Axis, expand, load_campaign, read_table, run_campaign

CAMPAIGN = Path(__file__).resolve().parents[1] / "examples" / "campaigns" / "paper_a_faults.toml"


def shortened(runs: int, duration: float, seeds: int = 1):
    c = load_campaign(CAMPAIGN)
    full = dict(c.fixed)["simulation.duration"]
    scale = duration / full
    axes = tuple(Axis(a.key, values=tuple(v * scale for v in a.values)) if a.key == "faults.onset" else a
                 for a in c.axes)
    fixed = tuple((k, duration if k == "simulation.duration" else v) for k, v in c.fixed)
    sampled = dict(sampling="random", samples=runs, sampling_seed=1) if runs > 0 else {}
    return dataclasses.replace(c, fixed=fixed, axes=axes, seeds=tuple(range(seeds)), settle=c.settle * scale,
                               post_delay=c.post_delay * scale, **sampled)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=40, help="settings sampled per measurement (default 40; 0: all)")
    parser.add_argument("--duration", type=float, default=2.0, help="simulated s per run (default 2)")
    parser.add_argument("--seeds", type=int, default=1, help="noise seeds per setting (default 1)")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2], help="worker counts (default 1 2)")
    args = parser.parse_args(argv)
    campaign = shortened(args.runs, args.duration, args.seeds)
    n = len(expand(campaign))
    print(f"paper-a fault campaign: {n} runs of {args.duration:g} s sampled from {CAMPAIGN.name}")
    print("| workers | start-up s | wall s | runs/s | speed-up | ok | diverged | error |")
    print("|---|---|---|---|---|---|---|---|")
    base = None
    for workers in args.workers:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            outcome = run_campaign(campaign, Path(tmp) / "out", workers=workers, progress=False)
            total = time.perf_counter() - t0
            rows = read_table(Path(tmp) / "out" / "table.csv")
        rate = outcome.ran / outcome.wall_s
        base = base or rate
        status = {s: sum(r["status"] == s for r in rows) for s in ("ok", "diverged", "error")}
        print(f"| {workers} | {total - outcome.wall_s:.1f} | {outcome.wall_s:.1f} | {rate:.2f} | "
              f"{rate / base:.2f} | {status['ok']} | {status['diverged']} | {status['error']} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
