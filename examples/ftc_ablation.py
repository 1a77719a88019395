"""The ftc mode's ablation on the paper's two configurations: the mode, then each of its
ingredients removed alone, the critic frozen (at the paper's W0 and at its fixed point W*),
the exact-model idealisation, and the baseline, each with and without measurement noise.
It regenerates the ablation table of docs/ftc.md:

    python examples/ftc_ablation.py                 # 60 s runs, fault at 30 s (about 1 min)
    python examples/ftc_ablation.py --duration 33   # shorter

Columns (the windows of the claims table): max |e_q| and max |f_c - f_d| from 1 s after the
onset; when the fault estimate enters 0.5 N·m of the fault for good (s after onset); its RMS
error after the onset + 1 s; max |f_c - f_d| after the fault with measurement noise
(q 1e-5 rad, v 1e-3 rad/s, f_c 0.01). Every run: the same nominal model (masses x1.2 / x0.8)
unless the row says exact.
"""

from __future__ import annotations

import argparse

import numpy as np

from ftpf.analysis import metrics
from ftpf.closed_loop import simulate
from ftpf.scenario import load_scenario

NOISE = {"noise.q": 1e-5, "noise.v": 1e-3, "noise.f_c": 0.01}


def variants(config: str, duration: float) -> list[tuple[str, dict]]:
    """(row label, overrides) of the ablation."""
    s = load_scenario(config, {"controller.mode": "ftc"})
    f, k_deq = s.controller.ftc, s.controller.adp.k_deq
    w_star = float(np.sqrt(f.Q * f.R) / k_deq)
    sw = "controller.switches."
    rows = [
        ("ftc", {}),
        ("− motion feedforward", {sw + "motion_ff": "none"}),
        ("nominal instead of learned feedforward", {sw + "motion_ff": "nominal"}),
        ("− model-error identifier (raw F̂, nominal ff)", {sw + "motion_ff": "nominal", sw + "model_error": "none"}),
        ("− contact feedforward", {sw + "contact_ff": False}),
        ("− fault compensation", {sw + "fault_ff": False}),
        ("− fresh force sample", {sw + "fresh_force": False}),
        ("− feedback projection", {sw + "feedback_projection": False}),
        ("+ observer velocity (x̂₂ in the motion feedback)", {sw + "observer_velocity": True}),
        ("critic frozen at W*", {"controller.adp.W0": [w_star, 0.0, w_star], "controller.ftc.alpha_K": 0.0}),
        ("critic frozen at the paper's W0", {"controller.ftc.alpha_K": 0.0}),
        ("paper's critic cost (34)", {sw + "critic_cost": "paper", "controller.ftc.alpha_K": 0.027}),
        ("exact model (idealisation)", {"controller.model": "exact"}),
        ("corrected mode", {"controller.mode": "corrected"}),
        ("baseline", {"controller.kind": "baseline"}),
    ]
    return [(label, {"controller.mode": "ftc", "simulation.duration": duration, **over}) for label, over in rows]


def measure(config: str, over: dict) -> list[str]:
    scenario = load_scenario(config, over)
    onset = min(float(f["onset"]) for f in scenario.faults)
    post = onset + metrics.POST_FAULT_DELAY
    r = simulate(scenario)
    noisy = simulate(load_scenario(config, {**over, **NOISE}))
    if not r.success:
        return [r.message.split(":")[0]] + [""] * 4
    eq = np.max(metrics.max_joint_error(r, post))  # NaN when the window is empty (a short run)
    ef = np.max(metrics.max_force_error(r, post))
    ef_noise = np.max(metrics.max_force_error(noisy, post)) if noisy.success else float("nan")
    joints = metrics.faulty_joints(r)
    if np.all(np.isnan(r.fault_hat)):
        lock, rms = "no observer", ""
    elif not joints or not np.any(r.t >= post):
        lock, rms = "no fault in the run", ""
    else:
        locks = [metrics.fault_lock_time(r, j, tol=0.5) for j in joints]
        lock = "never" if any(x is None for x in locks) else f"{max(locks):.3g}"
        err = metrics.fault_estimate_error(r)[r.t >= post][:, joints]
        rms = f"{np.sqrt(np.mean(err ** 2)):.3g}"
    return [f"{eq:.2g}", f"{ef:.2g}", lock, rms, f"{ef_noise:.2g}"]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=60.0, help="s (the fault is at 30 s)")
    parser.add_argument("--configs", nargs="+", default=["paper-a", "paper-b"])
    args = parser.parse_args(argv)
    print("| config | variant | max e_q post [rad] | max force err post | fault lock [s] | RMS F̂ err [N·m] "
          "| max force err post, noise |")
    print("|---|---|---|---|---|---|---|")
    for config in args.configs:
        for label, over in variants(config, args.duration):
            print(f"| {config[-1].upper()} | {label} | " + " | ".join(measure(config, over)) + " |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
