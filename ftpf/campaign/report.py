"""What a campaign's table says: a summary per controller and axis value, figures and ``report.md``.

Everything is computed from ``table.csv`` (and ``campaign.json``) alone, so it can be redrawn
at any time, also for an unfinished campaign (``ftpf campaign FILE --report-only``). Every
statistic is per controller (the table's ``controller`` column: the kind and, for ADP, the
mode, e.g. ``adp-ftc``, ``adp-corrected``, ``baseline``), whether or not the campaign sweeps
the controller: rows of different controllers are never pooled.

* ``summary.csv``: for every axis, every value of it and every controller, over the rows
  with that value and controller: runs, success rate, median and max of the post-fault max
  joint error (rad) and force error (N; pre-fault for runs without a fault), median
  fault-lock time (s) and the share of runs whose estimate locks (6 significant digits, an
  empty cell for a statistic with no run to take it over);
* ``figures/heatmap_CONTROLLER.png``: the median of the campaign's metric over two axes, one
  figure per controller (a single ``figures/heatmap.png`` when the heat map's axes already
  separate the controllers, e.g. an axis ``controller``);
* ``figures/boxplot_fault_kind.png``: the metric per fault kind, one box per controller;
* ``table.npz``: the table as numpy arrays (:func:`~ftpf.campaign.table.load_table`);
* ``figures/diagnosis_CONTROLLER.png`` (a campaign with ``diagnose = true``): the ROC curve,
  the detection delay per fault kind and the kind confusion matrix;
* ``report.md``: counts by status, the summary tables, the figures and the failed runs.

Figures carry full tick labels (long ones wrapped), units on every value axis and colour bar,
and the metric and controller in their title; they are written atomically (a temporary file
in the same folder, then a rename), so an interrupted report never leaves a broken PNG.
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
from pathlib import Path

import numpy as np

from .._io import atomic_write, atomic_write_text
from ..errors import CampaignError
from .spec import METRIC_UNITS
from .table import TABLE, _cell, read_table, write_npz

__all__ = ["summarize", "write_report", "numeric", "diagnosis_section", "SUMMARY_COLUMNS", "AXIS_UNITS"]

SUMMARY_COLUMNS = ("axis", "value", "controller", "runs", "success_rate", "joint_error_median", "joint_error_max",
                   "force_error_median", "force_error_max", "lock_time_median", "locked_rate")

#: Units of the swept scenario keys that have one, for the figures' axis labels (the other
#: axes are categories: fault tables, controllers, scenarios).
AXIS_UNITS = {
    "faults.onset": "s", "faults.end": "s", "faults.value": "N·m", "faults.bias": "N·m", "faults.rate": "N·m/s",
    "faults.limit": "N·m", "faults.amplitude": "N·m", "faults.omega": "rad/s", "faults.phase": "rad",
    "faults.on_time": "s", "faults.off_time": "s", "faults.kappa": "1", "faults.joint": "0-based index",
    "noise.q": "rad", "noise.v": "rad/s", "noise.f_c": "N", "noise.initial_offset": "rad", "noise.mass_error": "1",
    "filter.q": "Hz", "filter.v": "Hz", "filter.f_c": "Hz",
    "simulation.duration": "s", "simulation.control_rate": "Hz", "simulation.max_torque": "N·m",
    "reference.f_d": "N", "reference.initial_offset": "rad", "reference.path_size": "m",
    "reference.path_omega": "rad/s", "controller.model_mass_error": "1",
    "controller.adp.k_deq": "s", "controller.adp.k_eq": "1",
}


def numeric(row: dict, column: str) -> float:
    """A table cell as a float (NaN when empty)."""
    try:
        return float(row.get(column) or "nan")
    except ValueError:
        return math.nan


def _error(row: dict, kind: str) -> float:
    """The post-fault max error of a row, or its pre-fault one when it has no post window."""
    post = numeric(row, f"{kind}_max_post")
    return post if not math.isnan(post) else numeric(row, f"{kind}_max_pre")


def _stat(values, fn) -> float:
    arr = np.asarray([v for v in values if not math.isnan(v)], dtype=float)
    return float(fn(arr)) if arr.size else math.nan


def summarize(rows: list[dict], axes: list[str]) -> list[dict]:
    """One line per (axis, value, controller), in that order (the controllers of one value
    next to each other): see the module docstring. The axes are ``axes`` and then
    ``controller`` and ``fault_kind``. Diverged and failed runs count in the success rate;
    their errors count in the max only when they were measured."""
    axes = [*axes, *(c for c in ("controller", "fault_kind") if c not in axes)]
    controllers = list(dict.fromkeys(row.get("controller", "") for row in rows))
    out = []
    for axis in axes:
        values = list(dict.fromkeys(row.get(axis, "") for row in rows))
        for value in values:
            for controller in controllers:
                group = [row for row in rows if row.get(axis, "") == value and row.get("controller", "") == controller]
                if not group:
                    continue
                ok = [row for row in group if row["status"] == "ok"]
                # runs with a fault and a fault estimate (the baseline has none)
                locks = [numeric(row, "fault_lock_time") for row in ok
                         if row["fault_kind"] != "none" and not math.isnan(numeric(row, "fault_rms_error"))]
                out.append({
                    "axis": axis, "value": value, "controller": controller, "runs": len(group),
                    "success_rate": len(ok) / len(group),
                    "joint_error_median": _stat([_error(r, "joint") for r in ok], np.median),
                    "joint_error_max": _stat([_error(r, "joint") for r in group], np.max),
                    "force_error_median": _stat([_error(r, "force") for r in ok], np.median),
                    "force_error_max": _stat([_error(r, "force") for r in group], np.max),
                    "lock_time_median": _stat(locks, np.median),
                    "locked_rate": (sum(not math.isnan(v) for v in locks) / len(locks)) if locks else math.nan,
                })
    return out


def _fmt(value, spec: str = ".3g") -> str:
    """A cell of report.md: a float in ``spec`` ("–" for NaN: nothing to report), else str."""
    if isinstance(value, float):
        return "–" if math.isnan(value) else format(value, spec)
    return str(value)


# ---------------------------------------------------------------------------- figures
def _savefig(fig, path: Path) -> Path:
    """Save atomically: a temporary file in the same folder, synced, then renamed."""
    return atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=110))


def _wrap(text: str, width: int = 20) -> str:
    """``text`` on lines of about ``width`` characters, broken after '(', ',', '+', '_' or a
    space (a long label is never cut: joining the lines gives it back)."""
    lines, line = [], ""
    for token in re.findall(r"[^(,+_ ]+[(,+_ ]?|[(,+_ ]", text):
        if line and len(line) + len(token) > width:
            lines.append(line)
            line = ""
        line += token
    return "\n".join([*lines, line])


#: The text of a heat-map cell without a successful run.
NO_RUN = "no ok run"


def _unit(metric: str) -> str:
    return METRIC_UNITS.get(metric, "")


def _with_unit(name: str, unit: str) -> str:
    return f"{name} [{unit}]" if unit else name


def _axis_label(key: str) -> str:
    return _with_unit(key, AXIS_UNITS.get(key, ""))


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text) or "none"


def _heatmaps(rows, axes, metric, folder: Path) -> list[Path]:
    """The heat maps of ``metric`` over the two axes: one per controller, or one in all when
    every cell holds the rows of a single controller."""
    ax_x, ax_y = axes
    xs = list(dict.fromkeys(r.get(ax_x, "") for r in rows))
    ys = list(dict.fromkeys(r.get(ax_y, "") for r in rows))
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    per_cell = {}
    for r in rows:
        per_cell.setdefault((r.get(ax_x, ""), r.get(ax_y, "")), set()).add(r["controller"])
    if len(controllers) > 1 and all(len(c) == 1 for c in per_cell.values()):
        groups = [(", ".join(controllers), rows, folder / "heatmap.png")]
    else:
        groups = [(c, [r for r in rows if r["controller"] == c], folder / f"heatmap_{_slug(c)}.png")
                  for c in controllers]
    return [_heatmap(group, ax_x, ax_y, xs, ys, metric, controller, path) for controller, group, path in groups]


def _heatmap(rows, ax_x, ax_y, xs, ys, metric, controller, path: Path) -> Path:
    plt = _pyplot()
    grid = np.full((len(ys), len(xs)), np.nan)
    for i, y in enumerate(ys):
        for j, x in enumerate(xs):
            grid[i, j] = _stat([numeric(r, metric) for r in rows if r.get(ax_x, "") == x and r.get(ax_y, "") == y
                                and r["status"] == "ok"], np.median)
    x_labels = [_wrap(x, 18) for x in xs]
    y_labels = [_wrap(y, 28) for y in ys]
    x_chars = max((len(line) for lab in x_labels for line in lab.split("\n")), default=1)
    x_lines = max((lab.count("\n") + 1 for lab in x_labels), default=1)
    y_lines = max((lab.count("\n") + 1 for lab in y_labels), default=1)
    col_w = max(0.8, 0.06 * x_chars + 0.15)
    row_h = max(0.4, 0.14 * y_lines + 0.12)
    fig, ax = plt.subplots(figsize=(max(5.5, 3.0 + col_w * len(xs)), max(3.2, 2.0 + 0.14 * x_lines + row_h * len(ys))))
    masked = np.ma.masked_invalid(grid)
    im = ax.imshow(masked, aspect="auto", cmap="viridis")
    ax.set_xticks(range(len(xs)), x_labels, fontsize=7)
    ax.set_yticks(range(len(ys)), y_labels, fontsize=7)
    ax.set_xlabel(_axis_label(ax_x), fontsize=8)
    ax.set_ylabel(_axis_label(ax_y), fontsize=8)
    lo, hi = (float(masked.min()), float(masked.max())) if masked.count() else (0.0, 1.0)
    for i in range(len(ys)):
        for j in range(len(xs)):
            value = float(grid[i, j])
            if math.isnan(value):  # a blank cell: no successful run there
                ax.text(j, i, NO_RUN, ha="center", va="center", fontsize=6, color="0.35")
                continue
            bright = hi > lo and (value - lo) / (hi - lo) > 0.6
            ax.text(j, i, _fmt(value), ha="center", va="center", fontsize=6, color="k" if bright else "w")
    unit = _unit(metric)
    cbar = fig.colorbar(im, ax=ax)
    cbar.set_label(_with_unit(f"median {metric}", unit), fontsize=8)
    cbar.ax.tick_params(labelsize=7)
    ax.set_title(f"{controller}: median {_with_unit(metric, unit)}\nover the other axes and the seeds, "
                 "successful runs", fontsize=9)
    fig.tight_layout()
    _savefig(fig, path)
    plt.close(fig)
    return path


def _boxplot(rows, metric, path: Path) -> Path:
    plt = _pyplot()
    kinds = list(dict.fromkeys(r["fault_kind"] for r in rows))
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    labels = [_wrap(k, 14) for k in kinds]
    chars = max((len(line) for lab in labels for line in lab.split("\n")), default=1)
    fig, ax = plt.subplots(figsize=(max(5.0, 1.8 + max(1.1, 0.07 * chars + 0.3) * len(kinds)), 4.0))
    width = 0.8 / len(controllers)
    for c, ctrl in enumerate(controllers):
        data = [[v for v in (numeric(r, metric) for r in rows if r["fault_kind"] == kind
                             and r["controller"] == ctrl and r["status"] == "ok") if not math.isnan(v)]
                for kind in kinds]
        pos = [k + (c - (len(controllers) - 1) / 2) * width for k in range(len(kinds))]
        keep = [i for i, d in enumerate(data) if d]
        if keep:
            bp = ax.boxplot([data[i] for i in keep], positions=[pos[i] for i in keep], widths=width * 0.9,
                            patch_artist=True, manage_ticks=False)
            for patch in bp["boxes"]:
                patch.set_facecolor(f"C{c}")
        ax.plot([], [], "s", color=f"C{c}", label=ctrl)
    ax.set_xticks(range(len(kinds)), labels, fontsize=7)
    ax.set_xlabel("fault kind", fontsize=8)
    drawn = [v for r in rows if r["status"] == "ok" for v in [numeric(r, metric)] if not math.isnan(v)]
    log = bool(drawn) and min(drawn) > 0 and max(drawn) / min(drawn) > 100  # controllers decades apart
    if log:
        ax.set_yscale("log")
    ax.set_ylabel(_with_unit(metric, _unit(metric)) + (", log scale" if log else ""), fontsize=8)
    ax.set_title(f"{metric} per fault kind and controller ({', '.join(controllers)})\nsuccessful runs",
                 fontsize=9, wrap=True)
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=7, title="controller", title_fontsize=7)
    fig.tight_layout()
    _savefig(fig, path)
    plt.close(fig)
    return path


# ---------------------------------------------------------------------------- report
def write_report(out, *, plots: bool = True) -> Path:
    """Write ``summary.csv``, ``table.npz``, the figures and ``report.md`` from the table in ``out``."""
    out = Path(out)
    meta_path = out / "campaign.json"
    if not meta_path.is_file() or not (out / TABLE).is_file():
        raise CampaignError("no campaign table here", where=str(out),
                            hint="run `ftpf campaign FILE --out DIR` first")
    meta = json.loads(meta_path.read_text())
    write_npz(out / TABLE)
    ids = set(meta["runs"])
    rows = [r for r in read_table(out / TABLE) if r["run_id"] in ids]
    axes = list(meta["axes"])
    table = summarize(rows, axes)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=SUMMARY_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows({k: _cell(v) for k, v in line.items()} for line in table)  # NaN: an empty cell
    atomic_write_text(out / "summary.csv", buf.getvalue())

    figures = []
    if plots and rows:
        metric = meta.get("metric", "joint_max_post")
        heat = meta.get("heatmap") or []
        folder = out / "figures"
        if len(heat) == 2:
            figures += _heatmaps(rows, heat, metric, folder)
        figures.append(_boxplot(rows, metric, folder / "boxplot_fault_kind.png"))
        for old in folder.glob("heatmap*.png"):  # the heat maps of controllers no longer in the table
            if old not in figures:
                old.unlink()

    status = {s: sum(r["status"] == s for r in rows) for s in ("ok", "diverged", "error")}
    lines = [f"# Campaign {meta['name']}", ""]
    if meta.get("description"):
        lines += [meta["description"], ""]
    lines += [f"Source: `{meta['source']}`; {len(rows)} of {len(ids)} runs in the table "
              f"({status['ok']} ok, {status['diverged']} diverged, {status['error']} error)"
              + ("." if len(rows) == len(ids) else "; `--resume` runs the rest."), "",
              "Every line is one controller's runs (never pooled across controllers). Errors are the max "
              "over joints (e_q, rad) and contact rows (e_f, N: the constraint multiplier's units) of the "
              f"post-fault window [onset + {meta['post_delay']:g} s, end] (pre-fault [{meta['settle']:g} s, end] "
              "for runs without a fault); medians over the successful runs, maxima over every run "
              "measured. The lock time is the time after onset from which the fault estimate stays within "
              "0.5 N·m (locked rate: share of successful faulty runs where it does).", ""]
    stats = ["runs", "success", "e_q median [rad]", "e_q max [rad]", "e_f median [N]", "e_f max [N]",
             "lock median [s]", "locked"]
    for axis in dict.fromkeys(line["axis"] for line in table):
        head = ["controller", *stats] if axis == "controller" else ["value", "controller", *stats]
        lines += [f"## By {axis}", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for line in (x for x in table if x["axis"] == axis):
            first = [line["controller"]] if axis == "controller" else [line["value"].replace("|", "/"),
                                                                        line["controller"]]
            lines.append("| " + " | ".join([*first, str(line["runs"]), f"{line['success_rate']:.0%}",
                                            *(_fmt(line[c]) for c in SUMMARY_COLUMNS[5:10]),
                                            _fmt(float(line["locked_rate"]), ".0%")]) + " |")
        lines.append("")
    for fig in figures:
        lines += [f"![{fig.stem}](figures/{fig.name})", ""]
    failed = [r for r in rows if r["status"] != "ok"]
    if failed:
        lines += ["## Runs that did not complete", "", "| run | controller | status | message |", "|---|---|---|---|"]
        lines += [f"| {r['run_id']} | {r['controller']} | {r['status']} | {r['message'].replace('|', '/')} |"
                  for r in failed[:50]]
        if len(failed) > 50:
            lines.append(f"| … | | | {len(failed) - 50} more in table.csv |")
        lines.append("")
    if rows and "diag_kind" in rows[0]:
        diag_figures = {c: _diagnosis_figure(rows, c, out / "figures" / f"diagnosis_{_slug(c)}.png")
                        for c in dict.fromkeys(r["controller"] for r in rows)} if plots else {}
        lines += diagnosis_section(rows, diag_figures, calibration=meta.get("calibration", ""))
    return atomic_write_text(out / "report.md", "\n".join(lines))


def _share(k: int, n: int) -> str:
    return f"{k}/{n}" if n else "–"


#: the threshold scales of the ROC's points in report.md
ROC_SCALES = (0.5, 1.0, 2.0, 4.0)


def _auc(pos, neg) -> float:
    """The area under the ROC: P(a faulty window's score > a fault-free window's), ties half."""
    pos, neg = np.asarray(pos, dtype=float), np.asarray(neg, dtype=float)
    if not pos.size or not neg.size:
        return math.nan
    greater = (pos[:, None] > neg[None, :]).mean()
    ties = (pos[:, None] == neg[None, :]).mean()
    return float(greater + 0.5 * ties)


def _diagnosed(rows: list[dict], controller: str) -> tuple[list[dict], list[dict]]:
    """(the controller's diagnosed runs, those of them with a fault)."""
    mine = [r for r in rows if r["controller"] == controller and r["diag_kind"] != "not diagnosed"]
    return mine, [r for r in mine if r["diag_kind"] != "none"]


def _roc_scores(mine: list[dict], faulty: list[dict]) -> tuple[np.ndarray, np.ndarray]:
    """(positives, negatives): the detector's largest |r_f| / level after the onset of each
    faulty run, and before the onset of each run armed before it."""
    neg = [numeric(r, "diag_score_pre") for r in mine if numeric(r, "diag_armed_pre") > 0]
    pos = [numeric(r, "diag_score_post") for r in faulty]
    return (np.array([x for x in pos if math.isfinite(x)]), np.array([x for x in neg if math.isfinite(x)]))


def _confusion(faulty: list[dict]) -> tuple[list[str], list[str], np.ndarray]:
    """(the faults' kinds, the kinds found and "missed", counts (len(true), len(found)))."""
    # deferred: the diagnosis (Pinocchio) loads only for a campaign that diagnoses
    from ..analysis.diagnosis import KINDS, SPEC_KIND

    found = [*KINDS, "missed"]
    true = list(dict.fromkeys(SPEC_KIND.get(r["fault_kind"], r["fault_kind"]) for r in faulty))
    counts = np.array([[sum(SPEC_KIND.get(r["fault_kind"], r["fault_kind"]) == t and r["diag_kind"] == k
                            for r in faulty) for k in found] for t in true], dtype=int).reshape(len(true), len(found))
    return true, found, counts


def _diagnosis_figure(rows: list[dict], controller: str, path: Path) -> Path:
    """The controller's diagnosis in one figure: the ROC of the detector's scores (the
    detector's own level marked), the detection delay per fault kind, and the kind confusion."""
    # deferred: the diagnosis (Pinocchio) loads only for a campaign that diagnoses
    from ..analysis.diagnosis import SPEC_KIND

    plt = _pyplot()
    mine, faulty = _diagnosed(rows, controller)
    pos, neg = _roc_scores(mine, faulty)
    fig, (roc, delay, conf) = plt.subplots(1, 3, figsize=(13.0, 4.2))
    if pos.size and neg.size:
        cuts = np.concatenate([[np.inf], np.sort(np.concatenate([pos, neg]))[::-1], [-np.inf]])
        roc.step([np.mean(neg > c) for c in cuts], [np.mean(pos > c) for c in cuts], where="post", color="C0")
        roc.plot([np.mean(neg > 1.0)], [np.mean(pos > 1.0)], "o", color="C3", label="the detector's level")
        roc.legend(fontsize=7, loc="lower right")
    roc.plot([0, 1], [0, 1], ":", color="grey", lw=0.8)
    roc.set(xlim=(-0.02, 1.02), ylim=(-0.02, 1.02), xlabel="false-positive rate", ylabel="true-positive rate")
    roc.set_title(f"ROC, AUC {_auc(pos, neg):.3f} ({pos.size} faulty, {neg.size} fault-free windows)", fontsize=9)
    kinds = list(dict.fromkeys(SPEC_KIND.get(r["fault_kind"], r["fault_kind"]) for r in faulty))
    data = [[numeric(r, "diag_delay") for r in faulty if SPEC_KIND.get(r["fault_kind"], r["fault_kind"]) == k
             and numeric(r, "diag_detected") == 1] for k in kinds]
    keep = [i for i, d in enumerate(data) if d]
    if keep:
        delay.boxplot([data[i] for i in keep], positions=keep, widths=0.6, manage_ticks=False)
    delay.set_xticks(range(len(kinds)), [_wrap(k, 12) for k in kinds], fontsize=7, rotation=30)
    delay.set(ylabel="detection delay [s]")
    delay.set_title("delay from the onset, detected runs", fontsize=9)
    true, found, counts = _confusion(faulty)
    conf.imshow(counts if counts.size else np.zeros((1, len(found))), cmap="Blues", aspect="auto")
    for i in range(counts.shape[0]):
        for j in range(counts.shape[1]):
            conf.text(j, i, str(counts[i, j]), ha="center", va="center", fontsize=8)
    conf.set_xticks(range(len(found)), [_wrap(k, 12) for k in found], fontsize=7, rotation=30)
    conf.set_yticks(range(len(true)), true, fontsize=7)
    conf.set(xlabel="kind found", ylabel="the fault's kind")
    conf.set_title("kind confusion", fontsize=9)
    for ax in (roc, delay):
        ax.grid(True, lw=0.3)
    fig.suptitle(f"diagnosis: {controller}", fontsize=10)
    fig.tight_layout()
    _savefig(fig, path)
    plt.close(fig)
    return path


def diagnosis_section(rows: list[dict], figures: dict | None = None, calibration: str = "") -> list[str]:
    """The lines of report.md's *Diagnosis* section (a campaign with ``diagnose = true``), per
    controller: false alarms per hour of armed time before the onsets (and in fault-free runs),
    per fault kind and joint the detections, misses, delay p50 / p95, isolation, kind and size,
    the kind confusion matrix and the ROC of the detector's scores (AUC and points at a few
    threshold scales), and the controller's figure of ``figures`` (controller -> path);
    ``calibration`` the file of the thresholds ("": uncalibrated)."""
    # deferred: the diagnosis (Pinocchio) loads only for a campaign that diagnoses
    from ..analysis.diagnosis import SPEC_KIND

    thresholds = (f"the thresholds of the calibration `{Path(calibration).name}`" if calibration
                  else "uncalibrated thresholds")
    intro = (f"`ftpf.diagnose` on every run ({thresholds}: docs/diagnosis.md). A false alarm is a finding "
             "more than 0.05 s before the onset (or any in a run without a fault), per hour of armed time before "
             "the onsets; a detection is the first finding from the onset on; isolation: its joint is the faulty one; "
             "kind: its kind is the fault's (bias and step are constant); size: the relative error of value, rate, "
             "amplitude or kappa (a lock: the held angle's error, rad). The ROC's scores are the detector's largest "
             "|r_f| / level before the onset (negatives) and after it (positives).")
    lines = ["## Diagnosis", "", intro, ""]
    why = "too short to arm" + (", or of another robot than the calibration's" if calibration else "")
    for controller in dict.fromkeys(r["controller"] for r in rows):
        mine, faulty = _diagnosed(rows, controller)
        skipped = sum(r["controller"] == controller and r["diag_kind"] == "not diagnosed" for r in rows)
        alarms = sum(numeric(r, "diag_false_alarm") == 1 for r in mine)
        hours = sum(x for x in (numeric(r, "diag_armed_pre") for r in mine) if math.isfinite(x)) / 3600.0
        rate = f"{alarms / hours:.3g}" if hours > 0 else "n/a"
        lines += [f"### {controller}", "",
                  f"False alarms: {alarms} in {hours * 60:.3g} min armed before the onsets ({rate} per hour)"
                  + (f"; {skipped} runs not diagnosed ({why})" if skipped else "") + ".", "",
                  ("| fault kind | joint | runs | detected | missed | delay p50 [s] | delay p95 [s] | isolated | "
                   "kind right | size error p50 | size error p95 |"), "|" + "---|" * 11]
        groups = {}
        for r in faulty:
            groups.setdefault((r["fault_kind"], r["fault_joint"]), []).append(r)
        for (kind, joint), group in groups.items():
            det = [r for r in group if numeric(r, "diag_detected") == 1]
            delays = [numeric(r, "diag_delay") for r in det]
            sizes = [x for x in (numeric(r, "diag_size_error") for r in det) if math.isfinite(x)]
            iso = sum(r["diag_joint"] == r["fault_joint"] for r in det)
            right = sum(r["diag_kind"] == SPEC_KIND.get(kind, kind) for r in det)
            lines.append(f"| {kind.replace('|', '/')} | {joint} | {len(group)} | {len(det)} | {len(group) - len(det)} | "
                         f"{_fmt(_stat(delays, np.median))} | {_fmt(_stat(delays, lambda a: np.percentile(a, 95)))} | "
                         f"{_share(iso, len(det))} | {_share(right, len(det))} | {_fmt(_stat(sizes, np.median))} | "
                         f"{_fmt(_stat(sizes, lambda a: np.percentile(a, 95)))} |")
        true, found, counts = _confusion(faulty)
        if true:
            lines += ["", "Kind confusion (rows: the fault's kind, columns: the kind found):", "",
                      "| fault \\ found | " + " | ".join(found) + " |", "|" + "---|" * (len(found) + 1)]
            lines += [f"| {t} | " + " | ".join(str(c) for c in counts[i]) + " |" for i, t in enumerate(true)]
        pos, neg = _roc_scores(mine, faulty)
        if neg.size and pos.size:
            points = ", ".join(f"x{x:g}: TPR {np.mean(pos > x):.0%}, FPR {np.mean(neg > x):.0%}" for x in ROC_SCALES)
            lines += ["", (f"ROC over {len(pos)} faulty and {len(neg)} fault-free windows: AUC {_auc(pos, neg):.3f}; "
                           f"thresholds scaled by {points}.")]
        if figures and controller in figures:
            lines += ["", f"![diagnosis {controller}](figures/{figures[controller].name})"]
        lines.append("")
    return lines
