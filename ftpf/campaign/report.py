"""What a campaign's table says: a summary per axis value, figures and ``report.md``.

Everything is computed from ``table.csv`` (and ``campaign.json``) alone, so it can be redrawn
at any time, also for an unfinished campaign (``ftpf campaign FILE --report-only``):

* ``summary.csv``: for every axis and every value of it, over the rows with that value: runs,
  success rate, median and max of the post-fault max joint error and force error (pre-fault
  for runs without a fault), median fault-lock time and the share of runs whose estimate
  locks;
* ``figures/heatmap.png``: the median of the campaign's metric over two axes;
* ``figures/boxplot_fault_kind.png``: the metric per fault kind, one box per controller;
* ``report.md``: counts by status, the summary tables, the figures and the failed runs.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from pathlib import Path

import numpy as np

from .._io import atomic_write_text
from ..errors import CampaignError
from .table import TABLE, read_table

__all__ = ["summarize", "write_report", "numeric"]

SUMMARY_COLUMNS = ("axis", "value", "runs", "success_rate", "joint_error_median", "joint_error_max",
                   "force_error_median", "force_error_max", "lock_time_median", "locked_rate")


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
    """One line per (axis, value): see the module docstring. Diverged and failed runs count in
    the success rate; their errors count in the max only when they were measured."""
    axes = [*axes, *(c for c in ("controller", "fault_kind") if c not in axes)]
    out = []
    for axis in axes:
        values = list(dict.fromkeys(row.get(axis, "") for row in rows))
        for value in values:
            group = [row for row in rows if row.get(axis, "") == value]
            ok = [row for row in group if row["status"] == "ok"]
            # runs with a fault and a fault estimate (the baseline has none)
            locks = [numeric(row, "fault_lock_time") for row in ok
                     if row["fault_kind"] != "none" and not math.isnan(numeric(row, "fault_rms_error"))]
            out.append({
                "axis": axis, "value": value, "runs": len(group),
                "success_rate": len(ok) / len(group),
                "joint_error_median": _stat([_error(r, "joint") for r in ok], np.median),
                "joint_error_max": _stat([_error(r, "joint") for r in group], np.max),
                "force_error_median": _stat([_error(r, "force") for r in ok], np.median),
                "force_error_max": _stat([_error(r, "force") for r in group], np.max),
                "lock_time_median": _stat(locks, np.median),
                "locked_rate": (sum(not math.isnan(v) for v in locks) / len(locks)) if locks else math.nan,
            })
    return out


def _fmt(value) -> str:
    if isinstance(value, float):
        return "–" if math.isnan(value) else f"{value:.3g}"
    return str(value)


def _savefig(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp, dpi=110)
    os.replace(tmp, path)
    return path


def _heatmap(rows, axes, metric, path: Path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ax_x, ax_y = axes
    xs = list(dict.fromkeys(r[ax_x] for r in rows))
    ys = list(dict.fromkeys(r[ax_y] for r in rows))
    grid = np.full((len(ys), len(xs)), np.nan)
    for i, y in enumerate(ys):
        for j, x in enumerate(xs):
            grid[i, j] = _stat([numeric(r, metric) for r in rows if r[ax_x] == x and r[ax_y] == y
                                and r["status"] == "ok"], np.median)
    fig, ax = plt.subplots(figsize=(max(5.0, 2.5 + 0.9 * len(xs)), max(3.0, 1.5 + 0.45 * len(ys))))
    im = ax.imshow(np.ma.masked_invalid(grid), aspect="auto", cmap="viridis")
    ax.set_xticks(range(len(xs)), [x[:22] for x in xs], rotation=30, ha="right", fontsize=7)
    ax.set_yticks(range(len(ys)), [y[:22] for y in ys], fontsize=7)
    ax.set_xlabel(ax_x)
    ax.set_ylabel(ax_y)
    for i in range(len(ys)):
        for j in range(len(xs)):
            ax.text(j, i, _fmt(float(grid[i, j])), ha="center", va="center", fontsize=6, color="w")
    fig.colorbar(im, ax=ax).set_label(f"median {metric}", fontsize=8)
    ax.set_title("median over the other axes, successful runs", fontsize=8)
    fig.tight_layout()
    _savefig(fig, path)
    plt.close(fig)
    return path


def _boxplot(rows, metric, path: Path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    kinds = list(dict.fromkeys(r["fault_kind"] for r in rows))
    controllers = list(dict.fromkeys(r["controller"] for r in rows))
    fig, ax = plt.subplots(figsize=(max(4.5, 1.5 + 1.1 * len(kinds)), 3.5))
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
    ax.set_xticks(range(len(kinds)), kinds, rotation=20, ha="right", fontsize=8)
    ax.set_ylabel(metric)
    ax.set_title("successful runs per fault kind", fontsize=9)
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    _savefig(fig, path)
    plt.close(fig)
    return path


def write_report(out, *, plots: bool = True) -> Path:
    """Write ``summary.csv``, the figures and ``report.md`` from the table in ``out``."""
    out = Path(out)
    meta_path = out / "campaign.json"
    if not meta_path.is_file() or not (out / TABLE).is_file():
        raise CampaignError("no campaign table here", where=str(out),
                            hint="run `ftpf campaign FILE --out DIR` first")
    meta = json.loads(meta_path.read_text())
    ids = set(meta["runs"])
    rows = [r for r in read_table(out / TABLE) if r["run_id"] in ids]
    axes = list(meta["axes"])
    table = summarize(rows, axes)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=SUMMARY_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows({k: _fmt(v) if isinstance(v, float) else v for k, v in line.items()} for line in table)
    atomic_write_text(out / "summary.csv", buf.getvalue())

    figures = []
    if plots and rows:
        metric = meta.get("metric", "joint_max_post")
        heat = meta.get("heatmap") or []
        if len(heat) == 2:
            figures.append(_heatmap(rows, heat, metric, out / "figures" / "heatmap.png"))
        figures.append(_boxplot(rows, metric, out / "figures" / "boxplot_fault_kind.png"))

    status = {s: sum(r["status"] == s for r in rows) for s in ("ok", "diverged", "error")}
    lines = [f"# Campaign {meta['name']}", ""]
    if meta.get("description"):
        lines += [meta["description"], ""]
    lines += [f"Source: `{meta['source']}`; {len(rows)} of {len(ids)} runs in the table "
              f"({status['ok']} ok, {status['diverged']} diverged, {status['error']} error)"
              + ("." if len(rows) == len(ids) else "; `--resume` runs the rest."), "",
              "Errors are the max over joints (rad) and contact rows of the post-fault window "
              f"[onset + {meta['post_delay']:g} s, end] (pre-fault [{meta['settle']:g} s, end] for runs "
              "without a fault); the lock time "
              "is the time after onset from which the fault estimate stays within 0.5 N·m "
              "(locked rate: share of successful faulty runs where it does).", ""]
    head = ["value", "runs", "success", "e_q median", "e_q max", "e_f median", "e_f max",
            "lock median [s]", "locked"]
    for axis in dict.fromkeys(line["axis"] for line in table):
        lines += [f"## By {axis}", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for line in (x for x in table if x["axis"] == axis):
            lines.append("| " + " | ".join([line["value"], str(line["runs"]), f"{line['success_rate']:.0%}",
                                            *(_fmt(line[c]) for c in SUMMARY_COLUMNS[4:9]),
                                            "–" if math.isnan(line["locked_rate"])
                                            else f"{line['locked_rate']:.0%}"]) + " |")
        lines.append("")
    for fig in figures:
        lines += [f"![{fig.stem}](figures/{fig.name})", ""]
    failed = [r for r in rows if r["status"] != "ok"]
    if failed:
        lines += ["## Runs that did not complete", "", "| run | status | message |", "|---|---|---|"]
        lines += [f"| {r['run_id']} | {r['status']} | {r['message'].replace('|', '/')} |" for r in failed[:50]]
        if len(failed) > 50:
            lines.append(f"| … | | {len(failed) - 50} more in table.csv |")
        lines.append("")
    return atomic_write_text(out / "report.md", "\n".join(lines))
