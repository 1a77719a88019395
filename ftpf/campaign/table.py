"""The results table of a campaign: ``table.csv``, one row per finished run, and ``table.npz``.

Its columns (:func:`_columns`): the run's description (``ROW_COLUMNS``, :func:`_describe`),
one per axis, the metrics (``METRIC_COLUMNS``, computed from a run's result by
:func:`_row_metrics`) and ``TAIL_COLUMNS``. :class:`_Table` appends one synced line per run
(cells formatted by :func:`_cell`; standard CSV quoting, so a cell with a comma or a quote is
quoted, and a line break in a message becomes a space: one line per run), :func:`read_table`
reads the rows back as dicts of strings, dropping an unfinished last line.

``numpy.genfromtxt`` cannot read the CSV (it splits at every comma, quoted or not, and fault
labels and messages contain commas); ``numpy.loadtxt(path, delimiter=",", quotechar='"',
skiprows=1, dtype=str)`` can. The numpy-native table is ``table.npz`` (:func:`write_npz`, one
array per column: numbers as float with NaN for an empty cell, text as str arrays), and
:func:`load_table` gives the same dict of arrays from either file.
"""

from __future__ import annotations

import csv
import io
import logging
import math
import os
from pathlib import Path

import numpy as np

from .._io import atomic_write, atomic_write_text
from ..analysis.metrics import fault_estimate_error, force_overshoot, summary
from .spec import METRIC_COLUMNS, CampaignSpec, Run, _fail, label

__all__ = ["TABLE", "NPZ", "ROW_COLUMNS", "TAIL_COLUMNS", "TEXT_COLUMNS", "NUMBER_COLUMNS", "DIAGNOSIS_COLUMNS",
           "read_table", "load_table", "write_npz", "diagnosis_metrics"]

TABLE = "table.csv"
NPZ = "table.npz"
ROW_COLUMNS = ("run_id", "index", "status", "message", "scenario", "controller", "fault_kind",
               "seed")
TAIL_COLUMNS = ("wall_s", "worker")
#: Columns that are always text (str arrays) and always numbers (float arrays) in
#: :func:`load_table`; an axis column is numbers when every non-empty cell is one.
#: The diagnosis columns of a campaign with ``diagnose = true`` (:func:`diagnosis_metrics`)
DIAGNOSIS_COLUMNS = ("fault_joint", "diag_detected", "diag_false_alarm", "diag_armed_pre", "diag_delay",
                     "diag_joint", "diag_kind", "diag_size_error", "diag_score_pre", "diag_score_post")
TEXT_COLUMNS = ("run_id", "status", "message", "scenario", "controller", "fault_kind", "worker", "diag_kind")
NUMBER_COLUMNS = ("index", "seed", *METRIC_COLUMNS, "wall_s",
                  *(c for c in DIAGNOSIS_COLUMNS if c != "diag_kind"))


# ---------------------------------------------------------------------------- a row's metrics
def _max(values) -> float:
    arr = np.asarray(values, dtype=float)
    return float(np.max(arr)) if arr.size and not np.all(np.isnan(arr)) else math.nan


def _period(result) -> float:
    """The logged samples' period, s (0 with fewer than two)."""
    return float(result.t[1] - result.t[0]) if len(result) > 1 else 0.0


def _row_metrics(result, scenario, settle: float, post_delay: float) -> dict:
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
    row["force_overshoot"] = _max(force_overshoot(result, settle))  # NaN without a contact row
    row["peak_torque"] = _max(s["peak_torque"])
    row["max_abs_phi"] = float(s["max_abs_phi"])
    row["separations"] = int(result.contact.get("separations", 0))
    row["impacts"] = int(result.contact.get("impacts", 0))
    after = result.t >= settle  # the time the tool does not push on the surface (f_c <= 0) after settling
    row["no_push_time"] = float(np.count_nonzero(np.any(result.f_c[after] <= 0.0, axis=1))) * _period(result)
    row["sim_time"] = float(s["duration"])
    return row


#: s: a finding this long before the first onset (or in a run without a fault) is a false alarm
EARLY = 0.05
#: the field of each fault kind that sizes it (a lock: its held angle, an absolute error in rad)
SIZE_FIELD = {"bias": "value", "step": "value", "ramp": "rate", "sinusoid": "amplitude", "intermittent": "value",
              "loss_of_effectiveness": "kappa", "lock": "angle"}


def diagnosis_metrics(result, scenario, calibration=None) -> dict:
    """A run's diagnosis columns (:data:`DIAGNOSIS_COLUMNS`), from ``ftpf.diagnose`` (with the
    thresholds of ``calibration``, a calibration's dict, or uncalibrated when None):
    the true faulty joint; whether the first finding from the onset on was made (1/0), its delay
    (s), joint, kind and size error (relative; a lock's angle in rad); a false alarm (1/0: a
    finding before the onset, or any in a run without a fault) and the armed seconds before the
    onset it was looked for in; the detector's largest ratio |r_f| / level before and after the
    onset (the scores of the campaign's ROC). A run the diagnosis refuses (too short to arm, or
    of a robot the calibration was not made on) has ``diag_kind`` = "not diagnosed" and empty
    numbers."""
    from ..analysis.diagnosis import SPEC_KIND, calibration_from_dict, detector_scores, diagnose_run
    from ..errors import FtpfError

    row = {c: math.nan for c in DIAGNOSIS_COLUMNS}
    faults = [f for f in scenario.faults if isinstance(f, dict)]
    onset = min((float(f.get("onset", 0.0)) for f in faults), default=None)
    try:
        cal = calibration_from_dict(calibration, "the campaign's calibration") if calibration else None
        d, first_pass, levels = diagnose_run(result, calibration=cal)
    except FtpfError as exc:
        row["diag_kind"] = "not diagnosed"
        logging.getLogger(__name__).info(f"not diagnosed: {exc}")
        return row
    names = list(d.joint_names)
    true_joint = None
    if faults:
        j = faults[0].get("joint")
        true_joint = names.index(j) if isinstance(j, str) and j in names else j if isinstance(j, int) else None
        row["fault_joint"] = math.nan if true_joint is None else float(true_joint)
    end = float(result.t[-1])
    t_on = onset if onset is not None else math.inf
    row["diag_armed_pre"] = max(0.0, min(t_on, end) - d.armed_at)
    row["diag_false_alarm"] = float(any(f.detected_at < t_on - EARLY for f in d.faults))
    pre, post = detector_scores(first_pass, levels, t_on)
    row["diag_score_pre"], row["diag_score_post"] = pre, post
    if onset is None:
        row["diag_kind"] = "none"
        return row
    first = next((f for f in d.faults if f.detected_at >= onset - EARLY), None)
    row["diag_detected"] = float(first is not None)
    if first is None:
        row["diag_kind"] = "missed"
        return row
    row["diag_delay"] = first.detected_at - onset
    row["diag_joint"] = float(first.joint)
    row["diag_kind"] = first.kind
    kind = str(faults[0].get("kind", ""))
    key = SIZE_FIELD.get(kind)
    if first.kind == SPEC_KIND.get(kind) and key in first.parameters:
        value = first.parameters[key][0]
        if kind == "lock" and true_joint is not None and result.q.shape[1] == result.v.shape[1]:
            k = min(int(np.searchsorted(result.t, onset + 0.01)), len(result.t) - 1)
            row["diag_size_error"] = abs(value - float(result.q[k, true_joint]))
        elif kind != "lock" and faults[0].get(key):
            row["diag_size_error"] = abs(value / float(faults[0][key]) - 1.0)
    return row


# ---------------------------------------------------------------------------- the table
def _columns(campaign: CampaignSpec) -> list[str]:
    axis_cols = [a.key for a in campaign.axes if a.key not in ROW_COLUMNS]
    diag = list(DIAGNOSIS_COLUMNS) if campaign.diagnose else []
    return [*ROW_COLUMNS, *axis_cols, *METRIC_COLUMNS, *diag, *TAIL_COLUMNS]


def _describe(run: Run, scenario) -> dict:
    kinds = "+".join(f["kind"] for f in scenario.faults) or "none"
    cells = {"scenario": scenario.name, "controller": scenario.controller.kind + (
        f"-{scenario.controller.mode}" if scenario.controller.kind == "adp" else ""),
        "fault_kind": kinds, "seed": run.seed}
    for key, value in run.overrides:
        if key not in ROW_COLUMNS:
            cells[key] = label(value)
    return cells


def _read(path: Path) -> tuple[list[str], list[dict]]:
    """The header and the rows of a table file (an unfinished last line dropped)."""
    text = path.read_bytes().decode()
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    reader = csv.DictReader(io.StringIO(text, newline=""))
    rows = list(reader)
    return list(reader.fieldnames or []), rows


def read_table(path) -> list[dict]:
    """The rows of a campaign table as dicts of strings (an unfinished last line, from a
    campaign killed while writing it, is dropped)."""
    path = Path(path)
    if not path.is_file():
        return []
    return _read(path)[1]


def _number(cell: str) -> float:
    try:
        return float(cell) if cell else math.nan
    except ValueError:
        return math.nan


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def _arrays(header: list[str], rows: list[dict]) -> dict:
    """One numpy array per column: ``NUMBER_COLUMNS`` and all-number axis columns as float
    (NaN for an empty cell), the others as str."""
    arrays = {}
    for column in header:
        cells = [row.get(column) or "" for row in rows]
        filled = [c for c in cells if c]
        numbers = column in NUMBER_COLUMNS or (column not in TEXT_COLUMNS and filled
                                               and all(_is_number(c) for c in filled))
        arrays[column] = (np.array([_number(c) for c in cells], dtype=float) if numbers
                          else np.array(cells, dtype=str))
    return arrays


def _load_npz(path: Path) -> dict:
    with np.load(path, allow_pickle=False) as data:
        return {name: data[name] for name in data.files}


def load_table(path) -> dict:
    """A campaign table as numpy arrays: ``{column: array}`` in the table's column order, one
    entry per row; number columns (``NUMBER_COLUMNS``, and axis columns whose cells are all
    numbers) as float arrays with NaN for an empty cell, the others as str arrays.

    ``path`` is a campaign's output folder, its ``table.npz`` or its ``table.csv``. From a
    folder, ``table.npz`` is read when it is there and not older than ``table.csv`` (a
    campaign rewrites it when it ends, and ``write_report`` does too), else ``table.csv`` is
    parsed (a running or interrupted campaign's rows so far).

    Examples
    --------
    >>> t = load_table("campaigns/paper-a-faults")                   # doctest: +SKIP
    >>> ok = t["status"] == "ok"                                     # doctest: +SKIP
    >>> np.median(t["joint_max_post"][ok & (t["controller"] == "baseline")])  # doctest: +SKIP
    """
    path = Path(path)
    if path.is_dir():
        table, npz = path / TABLE, path / NPZ
        if npz.is_file() and (not table.is_file() or npz.stat().st_mtime_ns >= table.stat().st_mtime_ns):
            return _load_npz(npz)
        path = table
    elif path.suffix == ".npz" and path.is_file():
        return _load_npz(path)
    if not path.is_file():
        _fail("no campaign table here", str(path), "give a campaign's output folder, its table.npz or table.csv")
    return _arrays(*_read(path))


def write_npz(table_path) -> Path:
    """Write ``table.npz`` beside ``table_path`` (a ``table.csv``) from its rows, atomically:
    a temporary file in the same folder, synced, then renamed over the old one."""
    table_path = Path(table_path)
    arrays = _arrays(*_read(table_path))
    return atomic_write(table_path.with_name(NPZ), lambda fh: np.savez(fh, **arrays))  # a file object: no suffix added


class _Table:
    """Append-only CSV: one synced line per finished run."""

    def __init__(self, path: Path, columns: list[str]):
        self.path, self.columns = path, columns
        raw = path.read_bytes() if path.is_file() else b""
        if b"\n" not in raw:  # no table, or one killed before its header was whole: no row is lost
            head = io.StringIO()
            csv.writer(head, lineterminator="\n").writerow(columns)
            atomic_write_text(path, head.getvalue())  # a kill now leaves no table or a whole header
        else:
            header = next(csv.reader([raw.decode().split("\n", 1)[0]]))
            if header != columns:
                _fail(f"the table's columns {header} are not this campaign's", str(path),
                      "the campaign's axes changed: use another --out folder")
            if not raw.endswith(b"\n"):  # drop a half-written last line (bytes, not characters)
                with open(path, "r+b") as fh:
                    fh.truncate(raw.rfind(b"\n") + 1)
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
    if isinstance(value, str) and ("\n" in value or "\r" in value):  # one line per run
        return " ".join(value.splitlines())
    return value
