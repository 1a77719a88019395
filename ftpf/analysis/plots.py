"""The paper's figure set, drawn from saved Results (matplotlib, no display).

For configuration A the paper has Figs. 4-12, for B Figs. 13-21, in this order: the actual
and estimated fault; joint tracking of the proposed controller; tracking and velocity errors
of the existing (baseline) controller; the same for the proposed one; force tracking and
force error of the baseline; the same for the proposed one; the critic weights; the control
torque of joint 1; of joint 2. :func:`paper_figures` writes one PNG per figure, numbered as in
the paper on the paper's two configurations (``figNN_<name>.png``) and by name elsewhere
(``<name>.png``, a torque figure for every joint, or for the faulty and the worst tracked
ones of a large robot), and :func:`overview_figure` the set on one page (``overview.png``).
"Proposed" curves are drawn for every ADP mode that ran (corrected solid, paper dashed, ftc
dash-dotted). The actual fault, q_d and f_d are the scenario's, drawn from the longest run; a
run that diverged is drawn up to its end, its legend says when it stopped, and it never sets
an axis: axes are scaled from the completed runs after :data:`SETTLE` (the start-up transient
is off-scale). The fault onset is marked on every time axis. A line of more than
:data:`MAX_POINTS` samples is drawn thinned to its envelope (:func:`thin`; the saved run keeps
every sample), and legends sit in a fixed corner (:data:`LEGEND_LOC`).
"""

from __future__ import annotations

from functools import partial
from pathlib import Path

import numpy as np

from .. import _fork
from .._io import atomic_write, output_folder
from ..errors import FtpfError
from . import metrics

__all__ = ["paper_figures", "figure_jobs", "overview_figure", "thin", "FIGURE_NAMES", "first_figure_number", "SETTLE",
           "MAX_POINTS"]

#: Figure stems in the paper's order (the number is added per configuration).
FIGURE_NAMES = ("fault", "tracking", "errors_baseline", "errors_adp", "force_baseline", "force_adp",
                "critic", "torque_joint0", "torque_joint1")


def first_figure_number(config: str) -> int:
    """4 for configuration A, 13 for B (the paper's numbering); 1 otherwise."""
    return {"a": 4, "b": 13}.get(config, 1)


def _pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:  # pragma: no cover - a dependency of ftpf
        raise FtpfError("matplotlib is not installed", where="ftpf.analysis.plots",
                        hint="pip install matplotlib (or run with --no-plots)") from exc
    return plt


def _label(name: str, result) -> str:
    if result.success:
        return name
    t_end = result.t[-1] if len(result) else 0.0
    return f"{name} (diverged at t = {t_end:.3g} s)"


#: the most points a line is drawn with (the saved runs keep every sample): a 60 s run at
#: 1 kHz has 60 001, and matplotlib's cost is per point
MAX_POINTS = 4000
#: where legends go: a fixed corner (matplotlib's "best" searches the lines' points for the
#: emptiest place, 4.8 s of a paper-a figure set at 60 001 points a line)
LEGEND_LOC = "upper right"


def thin(t, y, max_points: int = MAX_POINTS):
    """(t, y) decimated to at most about ``max_points`` points for drawing, keeping the
    envelope: the series is cut into max_points / 2 buckets and each keeps its minimum and its
    maximum, in time order, so a spike or a divergence stays visible at any zoom a page shows
    (NaN, a gap, is kept where a bucket holds nothing else). Shorter series are returned as
    they are."""
    t, y = np.asarray(t), np.asarray(y)
    n = y.shape[0]
    if n <= max_points or y.ndim != 1 or t.shape != y.shape:
        return t, y
    size = -(-n // (max_points // 2))
    full = n // size * size
    blocks = y[:full].reshape(-1, size)
    nan = np.isnan(blocks)
    base = np.arange(blocks.shape[0]) * size
    keep = np.concatenate([base + np.argmin(np.where(nan, np.inf, blocks), axis=1),
                           base + np.argmax(np.where(nan, -np.inf, blocks), axis=1),
                           np.arange(full, n), [0, n - 1]])
    idx = np.unique(keep)
    return t[idx], y[idx]


def _line(ax, t, y, *args, **kwargs):
    """``ax.plot(t, y, ...)`` with the series thinned (:func:`thin`)."""
    y = np.broadcast_to(y, np.shape(t)) if np.ndim(y) == 0 else y
    return ax.plot(*thin(t, y), *args, **kwargs)


def _onset(ax, onset):
    if onset is not None:
        ax.axvline(onset, color="grey", lw=0.8, ls=":", label="fault onset")


def _finish(fig, ax_list, path: Path, title: str):
    for ax in ax_list:
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=7, loc=LEGEND_LOC)
    ax_list[-1].set_xlabel("t [s]")
    fig.suptitle(title, fontsize=10)
    return _save(fig, path, dpi=110)


#: the margins around the axes of every figure, inches: room for the tick labels and the axis
#: label on the left, the time axis below and the title above
MARGINS = {"left": 0.9, "right": 0.15, "bottom": 0.5, "top": 0.45}


def _layout(fig):
    """Place the axes with the fixed :data:`MARGINS` (the tick labels are short: matplotlib
    moves a common power of ten above the axis). ``tight_layout`` measures every label by
    drawing the figure once more, which was a third of the time of the figure set."""
    w, h = fig.get_size_inches()
    fig.subplots_adjust(left=MARGINS["left"] / w, right=1 - MARGINS["right"] / w, bottom=MARGINS["bottom"] / h,
                        top=1 - MARGINS["top"] / h, hspace=0.12, wspace=0.25)


def _save(fig, path, dpi: int) -> Path:
    """Save and close ``fig`` as a PNG, atomically (a kill never leaves a half-written file)."""
    import matplotlib.pyplot as plt

    _layout(fig)
    path = atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=dpi))
    plt.close(fig)
    return path


#: Axes are scaled from this time on (s): the start-up transient (the ADP start pulls on the
#: surface, -104 N on paper B in the first 10 ms) is drawn but off-scale.
SETTLE = 0.5
#: Joints given their own torque figure beyond the paper's two, for a large robot: the faulty
#: ones, then the worst tracked, up to this many.
MAX_JOINT_FIGURES = 4


def _reference_run(results: dict):
    """The run whose fault, references and f_d the figures draw: they are the scenario's, the
    same in every run of the set, so the longest (a completed one first) shows them whole; a
    run that diverged at once would show none of them."""
    runs = [r for r in results.values() if r is not None and len(r)]
    return max(runs, key=lambda r: (r.success, len(r))) if runs else None


def _limits(ax, arrays, pad: float = 0.08, log: bool = False):
    """Set ax's y-limits from ``arrays`` ((t, y) pairs of the runs that completed) after
    SETTLE: a diverged run is drawn but never sets an axis, nor does the start-up transient.
    ``log``: a logarithmic axis over the positive values (magnitudes that span decades), from
    the lowest run's 10th percentile (the dips of an error through zero are off-scale)."""
    vals = [y[(t >= SETTLE) & np.isfinite(y) & ((y > 0) if log else True)] for t, y in arrays]
    vals = [v for v in vals if v.size]
    if log:
        ax.set_yscale("log")
    if not vals:
        return
    hi = max(float(v.max()) for v in vals)
    if log:
        ax.set_ylim(min(float(np.percentile(v, 10)) for v in vals) / 2.0, hi * 2.0)
        return
    lo = min(float(v.min()) for v in vals)
    span = hi - lo
    margin = pad * span if span > 0 else max(abs(hi), 1e-9) * pad + 1e-12
    ax.set_ylim(lo - margin, hi + margin)


def _scaled(results: dict) -> dict:
    """The runs that set axes: those that completed (all, when none did)."""
    done = {k: r for k, r in results.items() if r.success}
    return done or results


def _plot_joints(ref, nv: int) -> list[int]:
    """The joints that get their own figure: all for nv <= MAX_JOINT_FIGURES, else the faulty
    ones and the worst tracked of the others."""
    if nv <= MAX_JOINT_FIGURES:
        return list(range(nv))
    faulty = [j for j in range(nv) if np.any(ref.fault[:, j] != 0)]
    err = np.nanmax(np.abs(ref.q - ref.q_d), axis=0) if ref.q.shape == ref.q_d.shape else np.zeros(nv)
    others = [int(j) for j in np.argsort(-err) if j not in faulty]
    return sorted((faulty + others)[:max(MAX_JOINT_FIGURES, len(faulty))])


def paper_figures(results: dict, out_dir, *, config: str = "a", scenario_name: str = "",
                  fault_onset: float | None = None) -> list[Path]:
    """Write the figure set of :func:`figure_jobs` and return the paths, drawn on forked
    processes where the machine has several cores (:func:`ftpf._fork.fork_map`)."""
    return _fork.fork_map(figure_jobs(results, out_dir, config=config, scenario_name=scenario_name,
                                      fault_onset=fault_onset))


def figure_jobs(results: dict, out_dir, *, config: str = "a", scenario_name: str = "",
                fault_onset: float | None = None) -> list:
    """The figure set as jobs: a function of no argument per figure, which draws it, writes it
    and returns its path (the caller runs them, alone or besides other work). ``results`` maps
    run names (``"adp-corrected"``, ``"adp-paper"``, ``"adp-ftc"``, ``"baseline"``) to Results
    of one scenario. Figures whose runs are missing
    are skipped. The actual fault, q_d and f_d are drawn from the longest run (they are the
    scenario's); axes are scaled from the completed runs after SETTLE; files carry the paper's
    figure numbers on the paper's configurations (``config`` "a" or "b") only; ``overview.png``
    is the set on one page."""
    plt = _pyplot()
    out = Path(out_dir)
    output_folder(out)
    paper = config in ("a", "b")
    n0 = first_figure_number(config)
    results = {k: r for k, r in results.items() if r is not None and len(r)}
    adp = {k: r for k, r in results.items() if k.startswith("adp")}
    base = results.get("baseline")
    style = {"adp-corrected": "-", "adp-paper": "--", "adp-ftc": "-."}
    estimate_style = {"adp-corrected": "k--", "adp-ftc": "g-."}
    title = f"{scenario_name}: " if scenario_name else ""
    ref = _reference_run(results)
    if ref is None:
        return []
    nv = ref.v.shape[1]

    def path(i, stem=None):
        stem = stem or FIGURE_NAMES[i]
        return out / (f"fig{n0 + i:02d}_{stem}.png" if paper else f"{stem}.png")

    jobs = []  # one function per figure, drawing it and returning its path

    # 1. fault and its estimate
    def fault():
        fig, axes = plt.subplots(nv, 1, figsize=(7, 1.8 + 1.6 * nv), sharex=True, squeeze=False)
        for j, ax in enumerate(axes[:, 0]):
            _line(ax, ref.t, ref.fault[:, j], "r-", lw=2.2, alpha=0.7, label=f"actual F_a{j}")
            for name, r in adp.items():  # the paper: red actual, black dashed estimate
                _line(ax, r.t, r.fault_hat[:, j], estimate_style.get(name, "m:"), lw=1.0,
                      label=_label(f"estimate, {name}", r))
            _limits(ax, [(ref.t, ref.fault[:, j])] + [(r.t, r.fault_hat[:, j]) for r in _scaled(adp).values()])
            ax.set_ylabel(f"F_a{j} [N·m]")
            _onset(ax, fault_onset)
        return _finish(fig, list(axes[:, 0]), path(0), title + "actual and estimated actuator fault")

    # 2. joint tracking of the proposed controller
    def tracking():
        fig, axes = plt.subplots(nv, 1, figsize=(7, 1.8 + 1.6 * nv), sharex=True, squeeze=False)
        for j, ax in enumerate(axes[:, 0]):
            _line(ax, ref.t, ref.q_d[:, j], "r--", lw=1.2, label=f"q{j}d")
            for name, r in adp.items():
                _line(ax, r.t, r.q[:, j], "b" + style.get(name, "-"), lw=0.9, label=_label(f"q{j}, {name}", r))
            _limits(ax, [(ref.t, ref.q_d[:, j])] + [(r.t, r.q[:, j]) for r in _scaled(adp).values()])
            ax.set_ylabel(f"q{j} [rad]")
            _onset(ax, fault_onset)
        return _finish(fig, list(axes[:, 0]), path(1), title + "joint tracking, proposed controller")

    if adp:
        jobs += [fault, tracking]

    # 3-4. tracking and velocity errors
    def errors(i, runs):
        fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
        for name, r in runs.items():
            e_q = r.e_q  # on the configuration manifold (right when nq != nv)
            for j in range(nv):
                ls = style.get(name, "-")
                _line(axes[0], r.t, e_q[:, j], ls, lw=0.8, label=_label(f"e_q{j}, {name}", r))
                _line(axes[1], r.t, r.v[:, j] - r.v_d[:, j], ls, lw=0.8, label=_label(f"e_dq{j}, {name}", r))
        scaled = _scaled(runs).values()
        _limits(axes[0], [(r.t, r.e_q[:, j]) for r in scaled for j in range(nv)])
        _limits(axes[1], [(r.t, r.v[:, j] - r.v_d[:, j]) for r in scaled for j in range(nv)])
        axes[0].set_ylabel("e_q [rad]")
        axes[1].set_ylabel("e_dq [rad/s]")
        for ax in axes:
            _onset(ax, fault_onset)
        who = "existing (baseline)" if i == 2 else "proposed"
        return _finish(fig, list(axes), path(i), title + f"tracking and velocity errors, {who} controller")

    # 5-6. force tracking and force error
    def force(i, runs):
        fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
        _line(axes[0], ref.t, ref.f_d[:, 0], "r--", lw=1.2, label="f_d")
        for name, r in runs.items():
            ls = style.get(name, "-")
            _line(axes[0], r.t, r.f_c[:, 0], "b" + ls, lw=0.8, label=_label(f"f_c, {name}", r))
            _line(axes[1], r.t, r.f_c[:, 0] - r.f_d[:, 0], ls, lw=0.8, label=_label(f"f_c - f_d, {name}", r))
        scaled = _scaled(runs).values()
        _limits(axes[0], [(ref.t, ref.f_d[:, 0])] + [(r.t, r.f_c[:, 0]) for r in scaled])
        _limits(axes[1], [(r.t, r.f_c[:, 0] - r.f_d[:, 0]) for r in scaled])
        axes[0].set_ylabel("f [N]")
        axes[1].set_ylabel("force error [N]")
        for ax in axes:
            _onset(ax, fault_onset)
        who = "existing (baseline)" if i == 4 else "proposed"
        return _finish(fig, list(axes), path(i), title + f"force tracking and error, {who} controller "
                       f"(scaled from t = {SETTLE:g} s)")

    baseline_runs = {"baseline": base} if base is not None else {}
    for draw, first in ((errors, 2), (force, 4)):
        for i, runs in ((first, baseline_runs), (first + 1, adp)):
            if runs:
                jobs.append(partial(draw, i, runs))

    # 7. critic weights
    def critic():
        fig, ax = plt.subplots(1, 1, figsize=(7, 3.5))
        for name, r in adp.items():
            for w in range(r.W_K.shape[1]):
                _line(ax, r.t, r.W_K[:, w], style.get(name, "-"), lw=0.9, label=_label(f"W_K{w}, {name}", r))
        _limits(ax, [(r.t, r.W_K[:, w]) for r in _scaled(adp).values() for w in range(r.W_K.shape[1])])
        ax.set_ylabel("critic weight [-]")
        _onset(ax, fault_onset)
        return _finish(fig, [ax], path(6), title + "critic NN weights")

    if adp and any(r.W_K.shape[1] for r in adp.values()):
        jobs.append(critic)

    # 8-. control torque per joint (the paper's two; every joint, or the faulty and worst ones)
    everyone = {**adp, **baseline_runs}

    def torque(j):
        fig, ax = plt.subplots(1, 1, figsize=(7, 3.5))
        for name, r in everyone.items():
            _line(ax, r.t, r.tau[:, j], style.get(name, ":"), lw=0.8, label=_label(f"u{j}, {name}", r))
        _limits(ax, [(r.t, r.tau[:, j]) for r in _scaled(everyone).values()])
        ax.set_ylabel(f"u{j} [N·m]")
        _onset(ax, fault_onset)
        stem = f"torque_joint{j}"
        return _finish(fig, [ax], path(7 + j, stem) if paper else path(0, stem),
                       title + f"control torque, joint {j}")

    jobs += [partial(torque, j) for j in (range(min(nv, 2)) if paper else _plot_joints(ref, nv))]
    jobs.append(partial(overview_figure, results, out / "overview.png", scenario_name=scenario_name,
                        fault_onset=fault_onset))
    return jobs


def overview_figure(results: dict, path=None, *, scenario_name: str = "", fault_onset: float | None = None):
    """One page per run set: the worst joint error and the worst force error (logarithmic
    axes: the controllers differ by decades), the fault and its estimate and the torque of the
    (first) faulty joint, every run on each panel; axes scaled from the completed runs after
    SETTLE. Saved as a PNG at ``path`` (returned), or, without one, the matplotlib Figure."""
    plt = _pyplot()
    results = {k: r for k, r in results.items() if r is not None and len(r)}
    ref = _reference_run(results)
    style = {"adp-corrected": "-", "adp-paper": "--", "adp-ftc": "-.", "baseline": ":"}
    faulty = [j for j in range(ref.v.shape[1]) if np.any(ref.fault[:, j] != 0)]
    jf = faulty[0] if faulty else 0
    fig, axes = plt.subplots(2, 2, figsize=(11, 6.5), sharex=True)
    (a_eq, a_f), (a_F, a_u) = axes
    scaled = _scaled(results)
    e_q = {name: np.max(np.abs(metrics.joint_error(r)), axis=1) for name, r in results.items()}
    e_f = {name: np.max(np.abs(metrics.force_error(r)), axis=1, initial=0.0) for name, r in results.items()}
    for name, r in results.items():
        ls = style.get(name, "-")
        _line(a_eq, r.t, e_q[name], ls, lw=0.9, label=_label(name, r))
        _line(a_f, r.t, e_f[name], ls, lw=0.9, label=_label(name, r))
        if not np.all(np.isnan(r.fault_hat[:, jf])):
            _line(a_F, r.t, r.fault_hat[:, jf], ls, lw=0.9, label=_label(f"estimate, {name}", r))
        _line(a_u, r.t, r.tau[:, jf], ls, lw=0.9, label=_label(name, r))
    _line(a_F, ref.t, ref.fault[:, jf], "r-", lw=2.0, alpha=0.6, label=f"actual F_a{jf}")
    _limits(a_eq, [(r.t, e_q[name]) for name, r in scaled.items()], log=True)
    _limits(a_f, [(r.t, e_f[name]) for name, r in scaled.items()], log=True)
    _limits(a_F, [(ref.t, ref.fault[:, jf])] + [(r.t, r.fault_hat[:, jf]) for r in scaled.values()
                                                 if not np.all(np.isnan(r.fault_hat[:, jf]))])
    _limits(a_u, [(r.t, r.tau[:, jf]) for r in scaled.values()])
    a_eq.set_ylabel("max over joints |q - q_d| [rad]")
    a_f.set_ylabel("max over rows |f_c - f_d| [N]")
    a_F.set_ylabel(f"F_a{jf} [N·m]")
    a_u.set_ylabel(f"u{jf} [N·m]")
    for ax in axes.ravel():
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=7, loc=LEGEND_LOC)
        _onset(ax, fault_onset)
    for ax in axes[1]:
        ax.set_xlabel("t [s]")
    fig.suptitle((f"{scenario_name}: " if scenario_name else "") + "overview (axes from the completed runs, "
                 f"after t = {SETTLE:g} s)", fontsize=10)
    if path is None:
        _layout(fig)
        return fig
    return _save(fig, path, dpi=100)
