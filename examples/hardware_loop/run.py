"""A real-time loop across two processes: the "robot" and the controller.

The robot is ftpf's plant (``ftpf.rt.Plant``: the true arm with its fault, against its
environment, on the compiled loop's plant step). It runs in real time at the control rate in
one process. The controller is
``ftpf.rt`` and runs in another process. Each period the robot sends its measured state (q, v,
f_c) to the controller as a UDP datagram on 127.0.0.1, waits for the torque until the end of
the period, and applies it for one period. On a late or missing packet it holds the last
torque, as a real drive would. Each process runs on its own core under the FIFO scheduler,
its memory locked (``ftpf.rt.realtime_process``; ``--no-realtime``: not), and waits with
``ftpf.rt.wait_until`` (a sleep, then a spin). The run then reports:

* the deadlines the robot missed (a period that ended late);
* the late or missing torque packets;
* the update times the controller measured;
* the tracking and force errors after the fault, against the offline closed loop
  (``ftpf.simulate``) of the same scenario.

    python examples/hardware_loop/run.py --scenario paper-b --duration 20

Both processes listen on 127.0.0.1 only.
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import json
import os
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import ftpf

#: the bytes of a packet's header: its tick (int64), then float64 values
HEADER = struct.Struct("<q")
#: the robot waits for the torque until this fraction of the period has passed
REPLY_BY = 0.9
STOP = -1
#: the controller is back on the socket this fraction of a period before the next packet is due
EARLY = 0.1
#: steps of the plant and updates of the controller run before the clock starts
WARM_UP = 200


def _scenario(args):
    """The scenario, its faults moved to ``--onset`` (default: half the run) so that they fire."""
    base = ftpf.load_scenario(args.scenario, {"simulation.duration": args.duration})
    onset = args.duration / 2 if args.onset is None else args.onset
    return ftpf.with_overrides(base, {"faults": [dict(f, onset=onset) for f in base.faults]})


def robot(args) -> int:
    """The robot's process: the plant in real time; prints its port, then its summary (JSON)."""
    from ftpf import rt

    scenario = _scenario(args)
    plant = rt.Plant.from_scenario(scenario)
    nq, nv, k = plant.nq, plant.nv, plant.k
    Tc = plant.period
    n = int(round(scenario.simulation.duration / Tc)) + 1
    u = np.zeros(nv)
    for _ in range(WARM_UP):  # the kernel loaded and run before the clock starts
        plant.step(u)
    plant.reset()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    print(sock.getsockname()[1], flush=True)
    reply = bytearray(HEADER.size + 8 * nv)
    _, peer = sock.recvfrom_into(reply)  # the controller's hello
    state = bytearray(HEADER.size + 8 * (1 + nq + nv + k))
    values = np.frombuffer(state, dtype=np.float64, offset=HEADER.size)
    tau_in = np.frombuffer(reply, dtype=np.float64, offset=HEADER.size)
    # written now, so that no page of them is first touched inside the clocked loop
    log = {name: np.full((n, w), np.nan) for name, w in (("q", nq), ("v", nv), ("f_c", k), ("tau", nv))}
    latency = np.full(n, np.nan)
    missing = late_deadlines = stale = 0
    setup = _realtime(args, core=1)
    gc.disable()
    start = time.perf_counter() + 0.1
    for i in range(n):
        deadline = start + i * Tc
        if not args.lockstep:
            rt.wait_until(deadline, spin=args.spin * 1e-6)  # the period's start, to the microsecond
        HEADER.pack_into(state, 0, i)
        values[0] = i * Tc
        values[1:1 + nq], values[1 + nq:1 + nq + nv], values[1 + nq + nv:] = plant.q, plant.v, plant.f_c
        sock.sendto(state, peer)
        got, reply_by = False, np.inf if args.lockstep else deadline + REPLY_BY * Tc
        while not got and time.perf_counter() < reply_by:  # poll: waking from a sleep costs a VM ~0.5 ms
            try:
                sock.recv_into(reply, 0, socket.MSG_DONTWAIT)
            except BlockingIOError:
                continue
            got = HEADER.unpack_from(reply, 0)[0] == i
            stale += not got  # an answer to an earlier tick, come too late
        latency[i] = time.perf_counter() - deadline  # the torque's arrival (or the give-up), from the period's start
        if got:
            u[:] = tau_in
        else:
            missing += 1  # hold the last torque, as a drive does
        log["q"][i], log["v"][i], log["f_c"][i], log["tau"][i] = plant.q, plant.v, plant.f_c, u
        plant.step(u)
        if not args.lockstep and time.perf_counter() > deadline + Tc:
            late_deadlines += 1
    gc.enable()
    HEADER.pack_into(state, 0, STOP)
    sock.sendto(state, peer)
    out = Path(args.log)
    np.savez(out, t=np.arange(n) * Tc, latency=latency, **log)
    p50, p99, top = np.percentile(latency, [50, 99, 100]) * 1e6
    print(json.dumps({"ticks": n, "missing_packets": missing, "stale_packets": stale,
                      "missed_deadlines": late_deadlines, "reply_p50_us": p50, "reply_p99_us": p99,
                      "reply_max_us": top, "setup": setup}), flush=True)
    return 0


def controller(args) -> int:
    """The controller's process: ftpf.rt on the robot's packets; prints its stats (JSON)."""
    from ftpf import rt

    scenario = _scenario(args)
    ctrl = rt.Controller.from_scenario(scenario, safety=rt.Safety.off() if args.no_safety else None)
    nq, nv, k = ctrl.nq, ctrl.nv, ctrl.k
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.connect(("127.0.0.1", args.port))
    state = bytearray(HEADER.size + 8 * (1 + nq + nv + k))
    values = np.frombuffer(state, dtype=np.float64, offset=HEADER.size)
    q, v, f_c = values[1:1 + nq], values[1 + nq:1 + nq + nv], values[1 + nq + nv:]
    reply = bytearray(HEADER.size + 8 * nv)
    tau = np.frombuffer(reply, dtype=np.float64, offset=HEADER.size)
    q0, v0 = ctrl.initial_state  # where the robot starts
    f0 = np.zeros(k)
    ctrl.activate(q0, v0)
    for i in range(WARM_UP):  # every kernel loaded and run once before the clock starts
        ctrl.update(i * ctrl.period, q0, v0, f0, tau)
    ctrl.activate(q0, v0)
    setup = _realtime(args, core=0)
    sock.send(reply)  # hello: the robot's clock starts
    gc.disable()
    got, skipped = None, 0
    while True:
        fresh = 0
        while True:  # every packet waiting, the newest kept: a state come late is not worth a torque
            try:  # poll, as the robot does: waking from a sleep costs a VM about half a millisecond
                sock.recv_into(state, 0, socket.MSG_DONTWAIT)
            except BlockingIOError:
                break
            fresh += 1
        if not fresh:
            if got is not None and not args.lockstep:  # sleep until shortly before the next packet is due
                rt.wait_until(got + (1 - EARLY) * ctrl.period, spin=args.spin * 1e-6)
                got = None
            continue
        got, skipped = time.perf_counter(), skipped + fresh - 1
        tick = HEADER.unpack_from(state, 0)[0]
        if tick == STOP:
            break
        ctrl.update(float(values[0]), q, v, f_c, tau)
        HEADER.pack_into(reply, 0, tick)
        sock.send(reply)
    gc.enable()
    stats = ctrl.stats
    out = {key: stats[key] for key in ("calls", "p50_us", "p99_us", "max_us", "overruns")}
    print(json.dumps(dict(out, setup=setup, skipped_states=skipped)), flush=True)
    return 0


def _realtime(args, core: int) -> dict:
    """This process on its own core (when there are two), under the FIFO scheduler, its memory
    locked, unless ``--no-realtime``: what was granted, as a dict."""
    from ftpf import rt

    if args.no_realtime or args.lockstep:
        return {}
    cores = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    setup = rt.realtime_process(core=cores[core] if len(cores) >= 2 else None, priority=args.priority)
    return dataclasses.asdict(setup)


def _errors(t, q, q_d, f_c, f_d, onset):
    after = t >= onset
    return float(np.max(np.abs(q - q_d)[after])), float(np.max(np.abs(f_c - f_d)[after]))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper-b", help="a scenario file or shipped name (default paper-b)")
    parser.add_argument("--duration", type=float, default=20.0, help="simulated (and wall) time, s")
    parser.add_argument("--onset", type=float, default=None, help="the faults' onset, s (default: half the run)")
    parser.add_argument("--lockstep", action="store_true",
                        help="no clock: the robot waits for every torque (checks the exchange, not the timing)")
    parser.add_argument("--no-safety", action="store_true", help="the controller without its safety layer")
    parser.add_argument("--no-realtime", action="store_true",
                        help="leave both processes on the ordinary scheduler, unpinned, their memory unlocked")
    parser.add_argument("--priority", type=int, default=80, help="the FIFO priority of both processes (default 80)")
    parser.add_argument("--spin", type=float, default=400.0,
                        help="each process sleeps until this long before its next event, then spins, us (default 400)")
    parser.add_argument("--role", choices=["robot", "controller"], help=argparse.SUPPRESS)
    parser.add_argument("--port", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--log", default="hardware_loop.npz", help="where the robot's log goes (npz)")
    args = parser.parse_args(argv)
    if args.role == "robot":
        return robot(args)
    if args.role == "controller":
        return controller(args)
    me = [sys.executable, str(Path(__file__).resolve()), "--scenario", args.scenario, "--duration", str(args.duration),
          "--log", str(Path(args.log).resolve())] + ([] if args.onset is None else ["--onset", str(args.onset)])
    me += ["--priority", str(args.priority), "--spin", str(args.spin)] + ["--no-realtime"] * args.no_realtime
    me += ["--lockstep"] * args.lockstep + ["--no-safety"] * args.no_safety
    bot = subprocess.Popen(me + ["--role", "robot"], stdout=subprocess.PIPE, text=True)
    port = int(bot.stdout.readline())
    ctl = subprocess.Popen(me + ["--role", "controller", "--port", str(port)], stdout=subprocess.PIPE, text=True)
    ctl_out, _ = ctl.communicate(timeout=120 + 4 * args.duration)
    bot_out, _ = bot.communicate(timeout=60)
    if bot.returncode or ctl.returncode:
        print(f"the robot exited with {bot.returncode}, the controller with {ctl.returncode}")
        return 1
    robot_stats, ctrl_stats = json.loads(bot_out.splitlines()[-1]), json.loads(ctl_out.splitlines()[-1])
    scenario = _scenario(args)
    offline = ftpf.simulate(scenario)
    log = np.load(args.log)
    onset = min((f["onset"] for f in scenario.faults), default=0.0)
    n = min(len(offline), len(log["t"]))
    real = _errors(log["t"][:n], log["q"][:n], offline.q_d[:n], log["f_c"][:n], offline.f_d[:n], onset)
    ref = _errors(offline.t[:n], offline.q[:n], offline.q_d[:n], offline.f_c[:n], offline.f_d[:n], onset)
    ticks = robot_stats["ticks"]
    print(f"{scenario.name}: {ticks} ticks at {scenario.simulation.control_rate:g} Hz over two processes")
    print(f"missed deadlines {robot_stats['missed_deadlines']} ({100 * robot_stats['missed_deadlines'] / ticks:.3f} %), "
          f"missing torque packets {robot_stats['missing_packets']} "
          f"({100 * robot_stats['missing_packets'] / ticks:.3f} %), late {robot_stats['stale_packets']}, "
          f"states the controller skipped for a newer one {ctrl_stats['skipped_states']}")
    print(f"torque arrival after the period's start: p50 {robot_stats['reply_p50_us']:.0f} us, "
          f"p99 {robot_stats['reply_p99_us']:.0f} us, max {robot_stats['reply_max_us']:.0f} us")
    for side, stats in (("robot", robot_stats), ("controller", ctrl_stats)):
        if stats.get("setup"):
            got = stats["setup"]
            print(f"{side}: core {got['core']}, FIFO priority {got['priority']}, memory locked {got['memory_locked']}"
                  + "".join(f"; refused {r}" for r in got["refused"]))
    print(f"update: p50 {ctrl_stats['p50_us']:.1f} us, p99 {ctrl_stats['p99_us']:.1f} us, "
          f"max {ctrl_stats['max_us']:.1f} us, {ctrl_stats['overruns']} overruns")
    print("| after the fault | two processes | offline closed loop | ratio |")
    print("|---|---:|---:|---:|")
    for name, a, b in (("max |q - q_d| [rad]", real[0], ref[0]), ("max |f_c - f_d| [N]", real[1], ref[1])):
        print(f"| {name} | {a:.3g} | {b:.3g} | {a / b if b else float('inf'):.2f} |")
    summary = {"robot": robot_stats, "controller": ctrl_stats, "errors": {"real": real, "offline": ref},
               "max_q_difference": float(np.max(np.abs(log["q"][:n] - offline.q[:n])))}
    Path(args.log).with_suffix(".json").write_text(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
