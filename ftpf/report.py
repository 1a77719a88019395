"""The paper's claims against measured numbers: ``report.md`` and ``report.json``.

One row per claim of Sec. IV, with the columns the paper's value, ADP in paper mode, ADP
corrected, ADP ftc and the baseline (every controller on the same nominal model unless the
scenario says ``controller.model = "exact"``); each cell is a measured number (with "holds"/"fails" against the
paper's value) or "diverged at t = ...". The windows: "after the fault" is t >= onset + 1 s
(the observer's transient excluded, metrics.POST_FAULT_DELAY); torques are taken after 0.2 s.
"""

from __future__ import annotations

import json
import math

import numpy as np

from . import metrics
from ._io import atomic_write_text

__all__ = ["PAPER_CLAIMS", "claims_table", "write_report", "FAULT_TOL"]

#: Tolerance (N·m) for "the estimate follows the fault": 10 % of configuration B's 5 N·m step.
FAULT_TOL = 0.5

#: The paper's numbers (Sec. IV).
PAPER_CLAIMS = {
    "a": {"W_K": [17.1, 25.7, 29.8]},
    "b": {"W_K": [15.6, 27.47, 28.65]},
}
RUN_COLUMNS = ("adp-paper", "adp-corrected", "adp-ftc", "baseline")


def _fmt(x, digits=3) -> str:
    if x is None:
        return "never"
    if isinstance(x, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_fmt(v, digits) for v in x) + "]"
    if isinstance(x, float) and math.isnan(x):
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
        cells.append((f"within {FAULT_TOL} N·m from {_fmt(first)} s, stays from {_fmt(lock)} s after "
                      f"onset; RMS error {_fmt(err)} N·m{_verdict(ok)}", lock))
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
        cells.append((f"max {_fmt(list(eq))} rad{_verdict(_check(eq, lambda a: a.max() < 2e-3))}{suffix}",
                      list(eq)))
        cells.append((f"max {_fmt(list(ef))}{_verdict(_check(ef, lambda a: a.max() <= 2e-3))}{suffix}",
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
        cells.append((f"final {_fmt(list(w), 4)}{_verdict(close)}", list(w)))
    # 5. torques within +-5 N·m after 0.2 s
    peak = metrics.peak_torque(result, metrics.PEAK_TORQUE_START)
    suffix = f"; {diverged}" if diverged else ""
    cells.append((f"peak {_fmt(list(peak))} N·m{_verdict(_check(peak, lambda a: a.max() <= 5.0))}{suffix}",
                  list(peak)))
    return cells


def claims_table(results: dict, *, config: str, onset: float | None) -> list[dict]:
    """Rows ``{"claim", "paper", <run name>: {"text", "value"}}`` for the runs in ``results``."""
    w_paper = PAPER_CLAIMS.get(config, {}).get("W_K")
    rows = [
        {"claim": "the fault estimate follows the actual fault within 1 s", "paper": "< 1 s"},
        {"claim": "position error after the fault", "paper": "< 2e-3 rad"},
        {"claim": "force error", "paper": "within ±2e-3 N"},
        {"claim": "critic weights converge", "paper": _fmt(w_paper, 4) if w_paper else "n/a"},
        {"claim": "torques after 0.2 s", "paper": "within ±5 N·m"},
    ]
    for name in RUN_COLUMNS:
        if name not in results:
            continue
        for row, (text, value) in zip(rows, _cells(results[name], config, onset)):
            row[name] = {"text": text, "value": value}
    return rows


def write_report(out_dir, results: dict, *, scenario_name: str, config: str, onset: float | None,
                 command: str) -> tuple:
    """Write ``report.md`` and ``report.json`` in ``out_dir`` (atomically)."""
    from pathlib import Path

    out = Path(out_dir)
    rows = claims_table(results, config=config, onset=onset)
    runs = [n for n in RUN_COLUMNS if n in results]
    lines = [f"# {scenario_name}: the paper's claims against measured numbers", "",
             f"Regenerate: `{command}`", "",
             "Windows: *after the fault* is t >= onset + 1 s; torques after 0.2 s; the fault estimate "
             f"'follows' when |F_hat - F_a| <= {FAULT_TOL} N·m. Each cell is measured on this run; "
             "(holds) / (fails) compares it with the paper's value.", "",
             _model_line(results), "",
             "| claim | paper | " + " | ".join(runs) + " |",
             "|---|---|" + "---|" * len(runs)]
    for row in rows:
        lines.append(f"| {row['claim']} | {row['paper']} | "
                     + " | ".join(row[n]["text"] for n in runs) + " |")
    lines += ["", "## Runs", ""]
    for n in runs:
        r = results[n]
        lines.append(f"* `{n}`: {'completed' if r.success else 'stopped'}: {r.message} "
                     f"({len(r)} samples, {r.wall_time:.1f} s wall)")
    md = atomic_write_text(out / "report.md", "\n".join(lines) + "\n")
    summary = {n: metrics.summary(results[n], fault_onset=onset) for n in runs}
    payload = {"scenario": scenario_name, "config": config, "command": command, "claims": rows,
               "runs": summary}
    js = atomic_write_text(out / "report.json", json.dumps(_jsonable(payload), indent=1))
    return md, js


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
