"""What ``ftpf run`` reports: ``report.md``, ``report.json`` and the console table.

On the paper's two configurations: one row per claim of Sec. IV, with the columns the paper's
value and each run made (ADP in paper, corrected and ftc mode, the baseline; every controller
on the same nominal model unless the scenario says ``controller.model = "exact"``); each cell
is a measured number (with "holds"/"fails" against the paper's value) or "diverged at t = ...".
On any other scenario there is no claim to score: the report lists the measured metrics of
each run. The windows: "after the fault" is t >= onset + 1 s (the observer's transient
excluded, metrics.POST_FAULT_DELAY); torques are taken after 0.2 s.
"""

from __future__ import annotations

import json
import math

import numpy as np

from .._io import atomic_write_text
from . import metrics

__all__ = ["PAPER_CLAIMS", "claims_table", "measured_table", "console_table", "write_report", "FAULT_TOL",
           "format_number"]

#: Tolerance (N·m) for "the estimate follows the fault": 10 % of configuration B's 5 N·m step.
FAULT_TOL = 0.5

#: The paper's numbers (Sec. IV).
PAPER_CLAIMS = {
    "a": {"W_K": [17.1, 25.7, 29.8]},
    "b": {"W_K": [15.6, 27.47, 28.65]},
}
RUN_COLUMNS = ("adp-paper", "adp-corrected", "adp-ftc", "baseline")


def format_number(x, digits: int = 3) -> str:
    """A number, or a vector as ``[a, b]``, in ``digits`` significant digits (a fixed
    precision would print 4e-4 as 0); None is "never", NaN "n/a"."""
    if x is None:
        return "never"
    if isinstance(x, (list, tuple, np.ndarray)):
        return "[" + ", ".join(format_number(v, digits) for v in x) + "]"
    if isinstance(x, (float, np.floating)) and math.isnan(x):
        return "n/a"
    return f"{x:.{digits}g}"



def _verdict(ok) -> str:
    return "" if ok is None else (" (holds)" if ok else " (fails)")


def _check(values, test):
    """``test`` applied to the finite values, None (no verdict) when there are none."""
    arr = np.asarray(values, dtype=float)
    arr = arr[np.isfinite(arr)]
    return None if arr.size == 0 else bool(test(arr))


def _cells(result, config: str, onset: float | None):
    """The five claims measured on one run: list of (text, value) per claim."""
    if result is None:
        return [("not run", None)] * 5
    end = result.t[-1] if len(result) else 0.0
    post0 = (onset if onset is not None else 0.0) + metrics.POST_FAULT_DELAY
    diverged = None if result.success else f"diverged at t = {end:.4g} s"
    cells = []
    # 1. fault estimate follows within 1 s
    joints = metrics.faulty_joints(result)
    if np.all(np.isnan(result.fault_hat)):
        cells.append(("no fault observer", None))
    elif diverged and (onset is None or end < onset):
        cells.append((diverged, None))
    elif joints:
        lock = [metrics.fault_lock_time(result, j, tol=FAULT_TOL) for j in joints]
        first = [metrics.first_within_time(result, j, tol=FAULT_TOL) for j in joints]
        ok = all(x is not None and x <= 1.0 for x in lock)
        err = [float(x) for x in np.sqrt(np.nanmean(metrics.fault_estimate_error(result)[result.t >= post0][:, joints] ** 2, axis=0))] \
            if np.any(result.t >= post0) else [float("nan")]
        cells.append((f"within {FAULT_TOL} N·m from {format_number(first)} s, stays from {format_number(lock)} s after "
                      f"onset; RMS error {format_number(err)} N·m{_verdict(ok)}", lock))
    else:
        cells.append(("no fault in this run", None))
    # 2-3. position and force errors after the fault
    if diverged and end < post0:
        cells += [(diverged, None), (diverged, None)]
    elif end < post0:
        cells += [("the run ends before this window", None)] * 2
    else:
        eq = metrics.max_joint_error(result, post0)
        ef = metrics.max_force_error(result, post0)
        suffix = f"; {diverged}" if diverged else ""
        cells.append((f"max {format_number(list(eq))} rad{_verdict(_check(eq, lambda a: a.max() < 2e-3))}{suffix}",
                      list(eq)))
        cells.append((f"max {format_number(list(ef))}{_verdict(_check(ef, lambda a: a.max() <= 2e-3))}{suffix}",
                      list(ef)))
    # 4. critic weights
    if result.W_K.shape[1] == 0:
        cells.append(("no critic", None))
    elif diverged:
        cells.append((diverged, None))
    else:
        w = metrics.final_critic_weights(result)
        paper = PAPER_CLAIMS.get(config, {}).get("W_K")
        close = None if paper is None or len(paper) != len(w) else bool(np.max(np.abs(w - paper)) <= 1.0)
        cells.append((f"final {format_number(list(w), 4)}{_verdict(close)}", list(w)))
    # 5. torques within +-5 N·m after 0.2 s
    peak = metrics.peak_torque(result, metrics.PEAK_TORQUE_START)
    suffix = f"; {diverged}" if diverged else ""
    cells.append((f"peak {format_number(list(peak))} N·m{_verdict(_check(peak, lambda a: a.max() <= 5.0))}{suffix}",
                  list(peak)))
    return cells


def claims_table(results: dict, *, config: str, onset: float | None) -> list[dict]:
    """Rows ``{"claim", "paper", <run name>: {"text", "value"}}`` for the runs in ``results``."""
    w_paper = PAPER_CLAIMS.get(config, {}).get("W_K")
    rows = [
        {"claim": "the fault estimate follows the actual fault within 1 s", "paper": "< 1 s"},
        {"claim": "position error after the fault", "paper": "< 2e-3 rad"},
        {"claim": "force error", "paper": "within ±2e-3 N"},
        {"claim": "critic weights converge", "paper": format_number(w_paper, 4) if w_paper else "n/a"},
        {"claim": "torques after 0.2 s", "paper": "within ±5 N·m"},
    ]
    for name in _runs(results):
        for row, (text, value) in zip(rows, _cells(results[name], config, onset)):
            row[name] = {"text": text, "value": value}
    return rows


def _runs(results: dict) -> list[str]:
    """The run names in report order: the paper's columns first, then any others."""
    return [n for n in RUN_COLUMNS if n in results] + [n for n in results if n not in RUN_COLUMNS]


def _post(onset: float | None) -> float:
    return (onset if onset is not None else 0.0) + metrics.POST_FAULT_DELAY


def measured_table(results: dict, *, onset: float | None) -> list[dict]:
    """Rows ``{"metric", <run name>: {"text", "value"}}``: the measured metrics of each run,
    for a scenario with no claim to score against."""
    post = _post(onset)
    window = f"t >= {post:g} s" if onset is None else f"after the fault (t >= {post:g} s)"
    rows = [{"metric": "status"},
            {"metric": f"fault estimate: stays within {FAULT_TOL} N·m from [s after onset]"},
            {"metric": "fault estimate: RMS error after the fault [N·m]"},
            {"metric": f"max joint error {window} [rad]"},
            {"metric": f"RMS joint error {window} [rad]"},
            {"metric": f"max force error |f_c - f_d| {window} [N]"},
            {"metric": f"peak torque after {metrics.PEAK_TORQUE_START:g} s [N·m]"},
            {"metric": "final critic weights W_K"},
            {"metric": "max |Phi(q)| [m or rad]"}]
    for name in _runs(results):
        r = results[name]
        s = metrics.summary(r, fault_onset=onset, windows={"post": (post, np.inf)}, fault_tol=FAULT_TOL)
        win = s["windows"]["post"]
        if np.all(np.isnan(r.fault_hat)):
            lock = rms = "no fault observer"
        elif not s["faulty_joints"]:
            lock = rms = "no fault in this run"
        else:
            lock, rms = s["lock_time"], s["rms_fault_estimate_error"]
        values = ["completed" if r.success else r.message, lock, rms, win["max_joint_error"],
                  win["rms_joint_error"], win["max_force_error"], s["peak_torque"],
                  s["final_W_K"] if s["final_W_K"] else "no critic", s["max_abs_phi"]]
        for i, (row, value) in enumerate(zip(rows, values)):
            text = value if isinstance(value, str) else format_number(value, 4 if i == 7 else 3)
            row[name] = {"text": text, "value": None if isinstance(value, str) else value}
    return rows


def console_table(results: dict, *, onset: float | None) -> str:
    """The runs as a text table of scalars (the largest over joints or constraint rows, with
    the joint it is on), one line per run, whatever the robot's size."""
    post = _post(onset)
    header = ["run", "status", f"max e_q, t >= {post:g} s [rad]", "joint",
              f"max |f_c - f_d|, t >= {post:g} s [N]", "fault lock [s]", "wall [s]"]
    lines = [header]
    for name in _runs(results):
        r = results[name]
        eq = np.asarray(metrics.max_joint_error(r, post), dtype=float)
        ef = np.asarray(metrics.max_force_error(r, post), dtype=float)
        worst = int(np.nanargmax(eq)) if eq.size and np.any(np.isfinite(eq)) else None
        locks = [metrics.fault_lock_time(r, j, tol=FAULT_TOL) for j in metrics.faulty_joints(r)] \
            if not np.all(np.isnan(r.fault_hat)) else []
        lock = "n/a" if not locks else "never" if any(x is None for x in locks) else format_number(max(locks))
        lines.append([name, "ok" if r.success else r.message.split(":")[0],
                      "n/a" if worst is None else format_number(eq[worst]),
                      "" if worst is None else str(worst),
                      format_number(float(np.nanmax(ef))) if ef.size and np.any(np.isfinite(ef)) else "n/a",
                      lock, f"{r.wall_time:.1f}"])
    widths = [max(len(row[i]) for row in lines) for i in range(len(header))]
    return "\n".join("  ".join(cell.ljust(w) if i < 2 else cell.rjust(w)
                               for i, (cell, w) in enumerate(zip(row, widths))).rstrip()
                     for row in lines)


def write_report(out_dir, results: dict, *, scenario_name: str, config: str, onset: float | None,
                 command: str, diagnose: bool = True, diagnoses: dict | None = None) -> tuple:
    """Write ``report.md`` and ``report.json`` in ``out_dir`` (atomically): the paper's claims
    against the runs on the paper's configurations (``config`` "a" or "b"), the measured
    metrics of the runs on any other scenario (``config`` ""), and (``diagnose``) each run's
    fault diagnosis (:func:`diagnosis_of`: :func:`ftpf.analysis.diagnosis.diagnose`,
    uncalibrated), taken from ``diagnoses`` (run name -> :func:`diagnosis_of`'s value) where the
    caller made it already."""
    from pathlib import Path

    out = Path(out_dir)
    runs = _runs(results)
    if config in PAPER_CLAIMS:
        rows = claims_table(results, config=config, onset=onset)
        lines = [f"# {scenario_name}: the paper's claims against measured numbers", "",
                 f"Regenerate: `{command}`", "",
                 "Windows: *after the fault* is t >= onset + 1 s; torques after 0.2 s; the fault estimate "
                 f"'follows' when |F_hat - F_a| <= {FAULT_TOL} N·m. Each cell is measured on this run; "
                 "(holds) / (fails) compares it with the paper's value.", "",
                 _model_line(results), "",
                 "| claim | paper | " + " | ".join(runs) + " |",
                 "|---|---|" + "---|" * len(runs)]
        lines += [f"| {_md(row['claim'])} | {_md(row['paper'])} | "
                  + " | ".join(_md(row[n]["text"]) for n in runs) + " |" for row in rows]
        key = "claims"
    else:
        rows = measured_table(results, onset=onset)
        lines = [f"# {scenario_name}: measured", "",
                 f"Regenerate: `{command}`", "",
                 "This scenario is not one of the paper's, so there is no claim to score: each cell is a "
                 f"metric measured on the run. Windows: *after the fault* is t >= onset + "
                 f"{metrics.POST_FAULT_DELAY:g} s; vectors have one entry per joint (or constraint row, "
                 "or faulty joint for the fault estimate).", "",
                 _model_line(results), "",
                 "| metric | " + " | ".join(runs) + " |",
                 "|---|" + "---|" * len(runs)]
        lines += [f"| {_md(row['metric'])} | " + " | ".join(_md(row[n]["text"]) for n in runs) + " |"
                  for row in rows]
        key = "measured"
    lines += ["", "## Runs", ""]
    for n in runs:
        r = results[n]
        lines.append(f"* `{n}`: {'completed' if r.success else 'stopped'}: {r.message} "
                     f"({len(r)} samples, {r.wall_time:.1f} s wall)")
    given = diagnoses or {}
    diagnoses = {n: given[n] if n in given else diagnosis_of(results[n]) for n in runs} if diagnose else {}
    if diagnoses:
        lines += ["", "## Diagnosis", "",
                  ("Each run diagnosed by `ftpf.diagnose` (the momentum residual on the nominal model, independent "
                   "of the controller: docs/diagnosis.md)."), ""]
        for n in runs:
            lines += [f"### `{n}`", "", *diagnosis_markdown(diagnoses[n]), ""]
    md = atomic_write_text(out / "report.md", "\n".join(lines) + "\n")
    summary = {n: metrics.summary(results[n], fault_onset=onset) for n in runs}
    payload = {"scenario": scenario_name, "config": config, "command": command, key: rows,
               "runs": summary}
    if diagnoses:
        payload["diagnosis"] = {n: d if isinstance(d, dict) else d.to_dict() for n, d in diagnoses.items()}
    js = atomic_write_text(out / "report.json", json.dumps(_jsonable(payload), indent=1))
    return md, js


def diagnosis_of(result):
    """The run's :class:`~ftpf.analysis.diagnosis.Diagnosis`, or ``{"error": message}`` when it
    cannot be diagnosed (a run too short to arm the detector, ...)."""
    from ..errors import FtpfError
    from .diagnosis import diagnose

    try:
        return diagnose(result)
    except FtpfError as exc:
        return {"error": str(exc)}


def diagnosis_markdown(diagnosis) -> list[str]:
    """The lines of a run's diagnosis in report.md: a table of its findings, or why there is none."""
    if isinstance(diagnosis, dict):
        return [f"Not diagnosed: {_md(diagnosis['error'])}"]
    d = diagnosis
    head = (f"Thresholds {format_number(list(d.thresholds))} N·m per joint "
            f"({'calibrated: ' + _md(d.calibration_source) if d.calibrated else _md(d.calibration_source)}); "
            f"residual noise {format_number(list(d.noise_level))} N·m; armed from {d.armed_at:g} s; "
            f"fitted body scales (true / nominal) {format_number(list(d.model_scale))}.")
    if not d.detected:
        return [head, "", "No fault detected."]
    lines = [head, "", "| joint | detected at [s] | onset [s] | kind | parameters (value ± std) | confidence |",
             "|---|---|---|---|---|---|"]
    for f in d.faults:
        par = ", ".join(f"{k} {format_number(v[0], 4)} ± {format_number(v[1], 2)}" for k, v in f.parameters.items())
        lines.append(f"| {_md(f.joint_name)} ({f.joint}) | {f.detected_at:.3f} | {f.onset:.3f} | {f.kind} | "
                     f"{_md(par)} | {f.confidence:.2f} |")
    lines += [f"* {_md(n)}" for n in d.notes] + [f"* {_md(f.joint_name)}: {_md(n)}" for f in d.faults for n in f.notes]
    return lines


def _md(text: str) -> str:
    """A table cell: its bars escaped (|f_c - f_d| would split the cell)."""
    return str(text).replace("|", "\\|")


def _model_line(results: dict) -> str:
    """What every controller knew: the model of the runs' scenario (the fair protocol)."""
    first = next(iter(results.values()), None)
    ctrl = (first.scenario if first is not None else {}).get("controller", {})
    if ctrl.get("model") == "exact":
        return "Model: every controller has the plant's exact model (controller.model = exact, an idealisation)."
    e = ctrl.get("model_mass_error", "?")
    return (f"Model: every controller has the same nominal model, the plant's with link masses and inertias "
            f"scaled by 1 + e, e = {e} (+e, -e, ... over the links: the fair protocol); the same measurements.")


def _jsonable(x):
    """Strict JSON: NaN and Inf become null."""
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    return x
