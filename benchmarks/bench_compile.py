"""Cold compile: the seconds numba spends on each ftpf kernel from an empty kernel cache, and
the size of the closed loop's machine code.

Run: ``python benchmarks/bench_compile.py [--scenario paper-a] [--controllers
paper,corrected,ftc,baseline]``. It runs itself again in a child process whose kernel cache
is a new empty folder (``NUMBA_CACHE_DIR``), so what it measures is what a fresh install pays.
The child runs each controller of ``--scenario`` for 0.01 s of simulated time, one after the
other (the controllers of ``ftpf run SCENARIO --compare``), and listens to numba's compile
events. It prints:

* a table of the wall time of each controller's first run (compile included) and of the
  same run again (warm);
* a table per kernel: how many specialisations numba compiled, and the seconds spent in
  them, inclusive (with the kernels compiled from inside) and exclusive (without);
* the machine code of the loop's entry kernel (the executable sections of its object code,
  callees linked in) and the size of that object.
"""

from __future__ import annotations

import argparse
import json
import os
import struct
import subprocess
import sys
import tempfile
import time

CONTROLLERS = ("paper", "corrected", "ftc", "baseline")


def _text_bytes(obj: bytes) -> int:
    """The bytes of the executable sections of an ELF64 object (``.text``, and ``.ltext`` of
    LLVM's large code model, which numba uses; 0 when it is not an ELF object)."""
    if obj[:4] != b"\x7fELF" or obj[4] != 2:
        return 0
    shoff, = struct.unpack_from("<Q", obj, 0x28)
    shentsize, shnum = struct.unpack_from("<HH", obj, 0x3A)
    sections = [struct.unpack_from("<IIQQQQ", obj, shoff + i * shentsize) for i in range(shnum)]
    return sum(size for _name, _type, flags, _addr, _off, size in sections if flags & 0x4)  # SHF_EXECINSTR


def child(scenario_name: str, controllers: list[str]) -> dict:
    import numba.core.event as ev

    stack, stats = [], {}

    class Listener(ev.Listener):
        def on_start(self, event):
            d = event.data.get("dispatcher") if isinstance(event.data, dict) else None
            f = getattr(d, "py_func", None)
            stack.append([f"{getattr(f, '__module__', '?')}.{getattr(f, '__qualname__', '?')}", time.perf_counter(),
                          0.0])

        def on_end(self, event):
            name, t0, inner = stack.pop()
            dt = time.perf_counter() - t0
            s = stats.setdefault(name, [0, 0.0, 0.0])
            s[0] += 1
            s[1] += dt if not any(x[0] == name for x in stack) else 0.0
            s[2] += dt - inner
            if stack:
                stack[-1][2] += dt

    ev.register("numba:compile", Listener())
    import ftpf

    runs = []
    for c in controllers:
        over = {"simulation.duration": 0.01, "simulation.backend": "compiled"}
        if c == "baseline":
            over["controller.kind"] = "baseline"
        else:
            over.update({"controller.kind": "adp", "controller.mode": c})
        scenario = ftpf.load_scenario(scenario_name, overrides=over)
        t0 = time.perf_counter()
        r = ftpf.simulate(scenario)
        cold = time.perf_counter() - t0
        t0 = time.perf_counter()
        ftpf.simulate(scenario)
        runs.append((c, cold, time.perf_counter() - t0, r.success))
    # the loop's entry: the kernel of the largest object code
    import gc

    from numba.core.dispatcher import Dispatcher

    best = None
    for obj in gc.get_objects():
        if not isinstance(obj, Dispatcher):
            continue
        mod = getattr(obj.py_func, "__module__", "")
        if not mod.startswith("ftpf."):
            continue
        for cres in obj.overloads.values():
            try:
                code = cres.library._get_compiled_object()
            except Exception:  # noqa: BLE001
                continue
            entry = (len(code), _text_bytes(code), f"{mod}.{obj.py_func.__qualname__}", len(obj.overloads))
            if best is None or entry[0] > best[0]:
                best = entry
    return {"runs": runs, "stats": stats, "largest": best}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="paper-a")
    ap.add_argument("--controllers", default=",".join(CONTROLLERS))
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    controllers = args.controllers.split(",")
    if args.child:
        print(json.dumps(child(args.scenario, controllers)))
        return 0
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        t0 = time.perf_counter()
        out = subprocess.run([sys.executable, __file__, "--child", "--scenario", args.scenario,
                              "--controllers", args.controllers], env=env, capture_output=True, text=True)
        total = time.perf_counter() - t0
    if out.returncode:
        print(out.stderr, file=sys.stderr)
        return out.returncode
    res = json.loads(out.stdout.strip().splitlines()[-1])
    print(f"## cold compile, {args.scenario}: {total:.1f} s for the child process (import, compile, runs)\n")
    print("| controller | first run s (compile included) | again s | success |")
    print("|---|---:|---:|---|")
    for c, cold, warm, ok in res["runs"]:
        print(f"| {c} | {cold:.1f} | {warm:.3f} | {ok} |")
    print("\n| kernel | specialisations | inclusive s | exclusive s |")
    print("|---|---:|---:|---:|")
    stats = sorted(res["stats"].items(), key=lambda kv: -kv[1][2])
    for name, (count, incl, excl) in stats:
        if excl >= 0.05 or incl >= 1.0:
            print(f"| {name.removeprefix('ftpf.')} | {count} | {incl:.1f} | {excl:.1f} |")
    rest = [s for s in stats if not (s[1][2] >= 0.05 or s[1][1] >= 1.0)]
    print(f"| ({len(rest)} more, each < 0.05 s) | {sum(s[1][0] for s in rest)} | | "
          f"{sum(s[1][2] for s in rest):.1f} |")
    print(f"| **all** | {sum(s[1][0] for s in stats)} | | {sum(s[1][2] for s in stats):.1f} |")
    size, text, name, sigs = res["largest"]
    print(f"\nlargest kernel object: {name.removeprefix('ftpf.')} ({sigs} signature(s)): object {size / 1e6:.2f} MB, "
          f"machine code {text / 1e3:.0f} KB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
