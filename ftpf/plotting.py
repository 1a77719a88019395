"""The paper's figure set, drawn from saved Results (matplotlib, no display).

For configuration A the paper has Figs. 4-12, for B Figs. 13-21, in this order: the actual
and estimated fault; joint tracking of the proposed controller; tracking and velocity errors
of the existing (baseline) controller; the same for the proposed one; force tracking and
force error of the baseline; the same for the proposed one; the critic weights; the control
torque of joint 1; of joint 2. :func:`paper_figures` writes one PNG per figure, numbered as in
the paper. "Proposed" curves are drawn for every ADP mode that ran (corrected solid, paper
dashed, ftc dash-dotted); a run that diverged is drawn up to its end and its legend says when it stopped. The
fault onset is marked on every time axis.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import FtpfError

__all__ = ["paper_figures", "FIGURE_NAMES", "first_figure_number"]

#: Figure stems in the paper's order (the number is added per configuration).
FIGURE_NAMES = ("fault", "tracking", "errors_baseline", "errors_adp", "force_baseline", "force_adp",
                "critic", "torque_joint1", "torque_joint2")


def first_figure_number(config: str) -> int:
    """4 for configuration A, 13 for B (the paper's numbering); 1 otherwise."""
    return {"a": 4, "b": 13}.get(config, 1)


def _pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:  # pragma: no cover - a dependency of ftpf
        raise FtpfError("matplotlib is not installed", where="ftpf.plotting",
                        hint="pip install matplotlib (or run with --no-plots)") from exc
    return plt


def _label(name: str, result) -> str:
    if result.success:
        return name
    t_end = result.t[-1] if len(result) else 0.0
    return f"{name} (diverged at t = {t_end:.3g} s)"


def _onset(ax, onset):
    if onset is not None:
        ax.axvline(onset, color="grey", lw=0.8, ls=":", label="fault onset")


def _finish(fig, ax_list, path: Path, title: str):
    for ax in ax_list:
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=7, loc="best")
    ax_list[-1].set_xlabel("t [s]")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path


def paper_figures(results: dict, out_dir, *, config: str = "a", scenario_name: str = "",
                  fault_onset: float | None = None) -> list[Path]:
    """Write the figure set; ``results`` maps run names (``"adp-corrected"``, ``"adp-paper"``,
    ``"baseline"``) to Results. Figures whose runs are missing are skipped."""
    plt = _pyplot()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    n0 = first_figure_number(config)
    adp = {k: r for k, r in results.items() if k.startswith("adp") and len(r)}
    base = results.get("baseline")
    style = {"adp-corrected": "-", "adp-paper": "--", "adp-ftc": "-."}
    estimate_style = {"adp-corrected": "k--", "adp-ftc": "g-."}
    written = []
    title = f"{scenario_name}: " if scenario_name else ""

    def path(i):
        return out / f"fig{n0 + i:02d}_{FIGURE_NAMES[i]}.png"

    any_run = next(iter(adp.values()), base)
    if any_run is None or not len(any_run):
        return written
    nv = any_run.v.shape[1]

    # 1. fault and its estimate
    if adp:
        fig, axes = plt.subplots(nv, 1, figsize=(7, 1.8 + 1.6 * nv), sharex=True, squeeze=False)
        for j, ax in enumerate(axes[:, 0]):
            first = next(iter(adp.values()))
            ax.plot(first.t, first.fault[:, j], "r-", lw=2.2, alpha=0.7, label=f"actual F_a{j + 1}")
            for name, r in adp.items():  # the paper: red actual, black dashed estimate
                ax.plot(r.t, r.fault_hat[:, j], estimate_style.get(name, "m:"), lw=1.0,
                        label=_label(f"estimate, {name}", r))
            ax.set_ylabel(f"F_a{j + 1} [N·m]")
            _onset(ax, fault_onset)
        written.append(_finish(fig, list(axes[:, 0]), path(0), title + "actual and estimated actuator fault"))

    # 2. joint tracking of the proposed controller
    if adp:
        fig, axes = plt.subplots(nv, 1, figsize=(7, 1.8 + 1.6 * nv), sharex=True, squeeze=False)
        for j, ax in enumerate(axes[:, 0]):
            first = next(iter(adp.values()))
            ax.plot(first.t, first.q_d[:, j], "r--", lw=1.2, label=f"q{j + 1}d")
            for name, r in adp.items():
                ax.plot(r.t, r.q[:, j], "b" + style.get(name, "-"), lw=0.9, label=_label(f"q{j + 1}, {name}", r))
            ax.set_ylabel(f"q{j + 1} [rad]")
            _onset(ax, fault_onset)
        written.append(_finish(fig, list(axes[:, 0]), path(1), title + "joint tracking, proposed controller"))

    # 3-4. tracking and velocity errors
    for i, runs in ((2, {"baseline": base} if base is not None and len(base) else {}), (3, adp)):
        if not runs:
            continue
        fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
        for name, r in runs.items():
            for j in range(nv):
                ls = style.get(name, "-")
                axes[0].plot(r.t, r.q[:, j] - r.q_d[:, j], ls, lw=0.8, label=_label(f"e_q{j + 1}, {name}", r))
                axes[1].plot(r.t, r.v[:, j] - r.v_d[:, j], ls, lw=0.8, label=_label(f"e_dq{j + 1}, {name}", r))
        axes[0].set_ylabel("e_q [rad]")
        axes[1].set_ylabel("e_dq [rad/s]")
        for ax in axes:
            _onset(ax, fault_onset)
        who = "existing (baseline)" if i == 2 else "proposed"
        written.append(_finish(fig, list(axes), path(i), title + f"tracking and velocity errors, {who} controller"))

    # 5-6. force tracking and force error
    for i, runs in ((4, {"baseline": base} if base is not None and len(base) else {}), (5, adp)):
        if not runs:
            continue
        fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
        first = next(iter(runs.values()))
        axes[0].plot(first.t, first.f_d[:, 0], "r--", lw=1.2, label="f_d")
        for name, r in runs.items():
            ls = style.get(name, "-")
            axes[0].plot(r.t, r.f_c[:, 0], "b" + ls, lw=0.8, label=_label(f"f_c, {name}", r))
            axes[1].plot(r.t, r.f_c[:, 0] - r.f_d[:, 0], ls, lw=0.8, label=_label(f"f_c - f_d, {name}", r))
        axes[0].set_ylabel("f [N]")
        axes[1].set_ylabel("force error [N]")
        for ax in axes:
            _onset(ax, fault_onset)
        who = "existing (baseline)" if i == 4 else "proposed"
        written.append(_finish(fig, list(axes), path(i), title + f"force tracking and error, {who} controller"))

    # 7. critic weights
    if adp:
        fig, ax = plt.subplots(1, 1, figsize=(7, 3.5))
        for name, r in adp.items():
            for w in range(r.W_K.shape[1]):
                ax.plot(r.t, r.W_K[:, w], style.get(name, "-"), lw=0.9, label=_label(f"W_K{w + 1}, {name}", r))
        ax.set_ylabel("critic weight [-]")
        _onset(ax, fault_onset)
        written.append(_finish(fig, [ax], path(6), title + "critic NN weights"))

    # 8-9. control torque per joint (first two joints, as the paper)
    for j in range(min(nv, 2)):
        if not adp:
            break
        fig, ax = plt.subplots(1, 1, figsize=(7, 3.5))
        for name, r in adp.items():
            ax.plot(r.t, r.tau[:, j], style.get(name, "-"), lw=0.8, label=_label(f"u{j + 1}, {name}", r))
        ax.set_ylabel(f"u{j + 1} [N·m]")
        finite = np.concatenate([r.tau[r.t >= 0.2, j] for r in adp.values()] or [np.zeros(1)])
        finite = finite[np.isfinite(finite)]
        if finite.size:
            span = np.max(np.abs(finite))
            ax.set_ylim(-1.1 * span - 1e-9, 1.1 * span + 1e-9)  # the start-up peak (t < 0.2 s) off-scale
        _onset(ax, fault_onset)
        written.append(_finish(fig, [ax], path(7 + j), title + f"control torque, joint {j + 1}"))
    return written
