"""The results table of a campaign: ``table.csv``, one row per finished run.

Its columns (:func:`_columns`): the run's description (``ROW_COLUMNS``, :func:`_describe`),
one per axis, the metrics (``METRIC_COLUMNS``, computed from a run's result by
:func:`_row_metrics`) and ``TAIL_COLUMNS``. :class:`_Table` appends one synced line per run
(cells formatted by :func:`_cell`), :func:`read_table` reads the rows back, dropping an
unfinished last line.
"""

from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path

import numpy as np

from .spec import METRIC_COLUMNS, CampaignSpec, Run, _fail, label

__all__ = ["TABLE", "ROW_COLUMNS", "TAIL_COLUMNS", "read_table"]

TABLE = "table.csv"
ROW_COLUMNS = ("run_id", "index", "status", "message", "scenario", "controller", "fault_kind",
               "seed")
TAIL_COLUMNS = ("wall_s", "worker")


# ---------------------------------------------------------------------------- a row's metrics
def _max(values) -> float:
    arr = np.asarray(values, dtype=float)
    return float(np.max(arr)) if arr.size and not np.all(np.isnan(arr)) else math.nan


def _row_metrics(result, scenario, settle: float, post_delay: float) -> dict:
    from ..metrics import fault_estimate_error, summary

    onsets = [float(f.get("onset", 0.0)) for f in scenario.faults]
    onset = min(onsets) if onsets else None
    if onset is None:
        windows = {"pre": (settle, math.inf)}
    else:
        windows = {"pre": (settle, max(onset, settle)), "post": (onset + post_delay, math.inf)}
    s = summary(result, fault_onset=onset, windows=windows)
    row = {}
    for w in ("pre", "post"):
        m = s["windows"].get(w)
        for col, name in (("joint_rms", "rms_joint_error"), ("joint_max", "max_joint_error"),
                          ("force_rms", "rms_force_error"), ("force_max", "max_force_error")):
            row[f"{col}_{w}"] = _max(m[name]) if m and m["samples"] else math.nan
    if onset is not None:  # the estimate error over the campaign's post-fault window
        post = result.t >= onset + post_delay
        err = fault_estimate_error(result)[post][:, s["faulty_joints"]]
        row["fault_rms_error"] = _max(np.sqrt(np.mean(err ** 2, axis=0))) if err.size else math.nan
    locks = s["lock_time"]
    row["fault_lock_time"] = (math.nan if not locks or any(v is None for v in locks)
                              else max(float(v) for v in locks))
    row["peak_torque"] = _max(s["peak_torque"])
    row["max_abs_phi"] = float(s["max_abs_phi"])
    row["sim_time"] = float(s["duration"])
    return row


# ---------------------------------------------------------------------------- the table
def _columns(campaign: CampaignSpec) -> list[str]:
    axis_cols = [a.key for a in campaign.axes if a.key not in ROW_COLUMNS]
    return [*ROW_COLUMNS, *axis_cols, *METRIC_COLUMNS, *TAIL_COLUMNS]


def _describe(run: Run, scenario) -> dict:
    kinds = "+".join(f["kind"] for f in scenario.faults) or "none"
    cells = {"scenario": scenario.name, "controller": scenario.controller.kind + (
        f"-{scenario.controller.mode}" if scenario.controller.kind == "adp" else ""),
        "fault_kind": kinds, "seed": run.seed}
    for key, value in run.overrides:
        if key not in ROW_COLUMNS:
            cells[key] = label(value)
    return cells


def read_table(path) -> list[dict]:
    """The rows of a campaign table (an unfinished last line, from a campaign killed while
    writing it, is dropped)."""
    path = Path(path)
    if not path.is_file():
        return []
    text = path.read_bytes().decode()
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    return list(csv.DictReader(io.StringIO(text, newline="")))


class _Table:
    """Append-only CSV: one synced line per finished run."""

    def __init__(self, path: Path, columns: list[str]):
        self.path, self.columns = path, columns
        if path.exists():
            raw = path.read_bytes()
            header = next(csv.reader([raw.decode().split("\n", 1)[0]])) if raw else []
            if header != columns:
                _fail(f"the table's columns {header} are not this campaign's", str(path),
                      "the campaign's axes changed: use another --out folder")
            if not raw.endswith(b"\n"):  # drop a half-written last line (bytes, not characters)
                with open(path, "r+b") as fh:
                    fh.truncate(raw.rfind(b"\n") + 1)
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            with open(path, "w", newline="") as fh:
                csv.writer(fh, lineterminator="\n").writerow(columns)
        self.fh = open(path, "a", newline="")
        self.writer = csv.DictWriter(self.fh, fieldnames=columns, extrasaction="ignore", lineterminator="\n")

    def append(self, row: dict) -> None:
        self.writer.writerow({c: _cell(row.get(c, "")) for c in self.columns})
        self.fh.flush()
        os.fsync(self.fh.fileno())

    def close(self) -> None:
        self.fh.close()


def _cell(value):
    if isinstance(value, float):
        return "" if math.isnan(value) else f"{value:.6g}"
    return value
