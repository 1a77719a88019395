"""The real-time update's two call paths, in one process: ``ftpf.rt.Controller.update`` given
the same buffers every call (the compiled entry, as a real loop does) against new arrays every
call (numba's dispatcher types each argument first).

Run: ``python benchmarks/bench_rt_update.py [--calls N] [--rounds R] [SCENARIO ...]``
(default paper-a and panda-table-line, ftc mode). Prints, per scenario and round, the update's
p50 / p99 / p99.9 in µs for each path, the garbage collector off, the paths alternating so
that both see the same machine.
"""

from __future__ import annotations

import argparse
import gc

import numpy as np

import ftpf
from ftpf import rt


def _round(ctrl, run, calls, same_buffers):
    n = len(run)
    q, v, f, out = np.zeros(ctrl.nq), np.zeros(ctrl.nv), np.zeros(ctrl.k), np.zeros(ctrl.nv)
    rows = [(np.ascontiguousarray(run.q[i]), np.ascontiguousarray(run.v[i]), np.ascontiguousarray(run.f_c[i]))
            for i in range(n)]
    times = [float(i * ctrl.period) for i in range(calls)]
    ctrl.activate(run.q[0], run.v[0])
    gc.disable()
    try:
        for i in range(calls):
            q_i, v_i, f_i = rows[i % n]
            if same_buffers:
                q[:], v[:], f[:] = q_i, v_i, f_i
                ctrl.update(times[i], q, v, f, out)
            else:
                ctrl.update(times[i], q_i, v_i, f_i, out)
    finally:
        gc.enable()
    st = ctrl.stats
    return st["p50_us"], st["p99_us"], st["p999_us"]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenarios", nargs="*", default=["paper-a", "panda-table-line"])
    parser.add_argument("--calls", type=int, default=50_000)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args(argv)
    print("| scenario | round | entry (same buffers) p50 / p99 / p99.9 µs | dispatcher (new arrays) p50 / p99 / p99.9 µs |")
    print("|---|---:|---:|---:|")
    for name in args.scenarios:
        scenario = ftpf.load_scenario(name, {"controller.mode": "ftc"})
        ctrl = rt.Controller.from_scenario(scenario)
        run = ftpf.simulate(ftpf.with_overrides(scenario, {"simulation.duration": args.calls * ctrl.period}))
        for r in range(args.rounds):
            entry = _round(ctrl, run, args.calls, True)
            dispatcher = _round(ctrl, run, args.calls, False)
            print(f"| {name} | {r + 1} | {' / '.join(f'{x:.1f}' for x in entry)} | "
                  f"{' / '.join(f'{x:.1f}' for x in dispatcher)} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
