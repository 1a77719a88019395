"""Contact-model speed: the closed loop's cost per tick with each contact model of the plant
against the bilateral one.

Run: ``python benchmarks/bench_contact.py [--duration 20] [--repeat 3] [--substeps 1]
[--backends compiled,python]``. For each shipped scenario (the paper's B, the kit's 4-joint
planar arm, the 6-joint spatial arm) and contact model (bilateral, unilateral plastic,
compliant at 1e4 N/m, linear with 100 N·s/m and Hunt-Crossley with 10 s/m) it runs ``--duration`` s with the baseline
controller (the cheapest law, so that the plant's share shows) and prints a markdown table:
us per tick of the loop alone (compiled: the kernel's ``loop_s``; python: its plant and
controller time), the best of ``--repeat`` runs, and the ratio to the bilateral row of the same
scenario. The first compiled run in a process loads (or compiles) the kernels; it is done
before the timing.
"""

from __future__ import annotations

import argparse

import ftpf
from ftpf.scenario import with_overrides

SCENARIOS = ("paper-b", "planar-4-wall", "spatial-6-circle")
CONTACTS = {
    "bilateral": {"environment.contact": "bilateral"},
    "unilateral": {"environment.contact": "unilateral"},
    "compliant linear": {"environment.contact": "compliant", "environment.stiffness": 1e4},
    "compliant Hunt-Crossley": {"environment.contact": "compliant", "environment.compliance": "hunt_crossley",
                                "environment.stiffness": 1e4, "environment.dissipation": 10.0},
}


def per_tick_us(scenario, backend: str, repeat: int) -> tuple[float, bool]:
    best, ok = float("inf"), True
    for _ in range(repeat):
        result = ftpf.simulate(with_overrides(scenario, {"simulation.backend": backend}))
        timing = result.timing
        loop = timing["loop_s"] if backend == "compiled" else timing["plant_s"] + timing["controller_s"]
        best = min(best, loop / max(1, timing["ticks"]) * 1e6)
        ok = ok and result.success
    return best, ok


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--substeps", type=int, default=1)
    parser.add_argument("--backends", default="compiled,python")
    args = parser.parse_args(argv)
    backends = args.backends.split(",")
    ftpf.simulate(ftpf.load_scenario("paper-b", {"simulation.duration": 0.01}))  # load the kernels
    print("| scenario | contact | " + " | ".join(f"{b} us/tick | {b} / bilateral" for b in backends) + " |")
    print("|---|---|" + "---:|---:|" * len(backends))
    for name in SCENARIOS:
        base = {}
        for label, over in CONTACTS.items():
            scenario = ftpf.load_scenario(name, {"simulation.duration": args.duration, "controller.kind": "baseline",
                                                 "simulation.substeps": args.substeps, **over})
            cells = []
            for backend in backends:
                duration = args.duration if backend == "compiled" else min(args.duration, 2.0)
                us, ok = per_tick_us(with_overrides(scenario, {"simulation.duration": duration}), backend,
                                     args.repeat if backend == "compiled" else 1)
                base.setdefault(backend, us)
                cells += [f"{us:.2f}{'' if ok else ' (diverged)'}", f"{us / base[backend]:.2f}"]
            print(f"| {name} | {label} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
