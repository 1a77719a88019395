"""The outputs of a design, written atomically into its folder.

* ``table.csv`` / ``table.npz``: one row per simulated chain and controller (``SCORE_COLUMNS``),
  best first; ``rejected.csv``: every chain the filters rejected, with the reason;
* ``report.md``: the counts (enumerated, rejected per reason, simulated), the ranked table, the
  Pareto front, how the ranking differs from a ranking by the fault-free error, the figures;
* ``figures/pareto.png`` (worst normalised error against mass, by joint count, the front
  joined) and ``figures/errors_per_fault.png`` (the normalised error of each fault for the top
  chains);
* ``top/NN-CHAIN.assembly.toml`` (an assembly file) and ``top/NN-CHAIN.toml`` (a scenario of
  it doing the task under its worst fault, for ``ftpf run``), for the ``top`` best chains;
* ``best_worst_fault.html``: the meshcat animation of the best chain under its worst fault.
"""

from __future__ import annotations

import csv
import io
import logging
import math
from pathlib import Path

import numpy as np

from .._io import atomic_write, atomic_write_text, output_folder
from ..errors import FtpfError
from .filters import REASONS, candidate_scenario
from .rank import SCORE_COLUMNS, ChainScore, fault_list
from .tomlfile import dumps

__all__ = ["write_design_report", "score_row", "TABLE", "NPZ", "REJECTED", "HTML"]

logger = logging.getLogger(__name__)

TABLE, NPZ, REJECTED, HTML = "table.csv", "table.npz", "rejected.csv", "best_worst_fault.html"
#: rows of the ranked table report.md shows per controller (the full table is table.csv)
REPORT_ROWS = 20


def _g(x: float) -> str:
    return "" if isinstance(x, float) and math.isnan(x) else ("inf" if x == math.inf else f"{x:.4g}")


def score_row(s: ChainScore, task) -> dict:
    return {"rank": s.rank, "chain_id": s.chain_id, "controller": s.controller, "joints": s.joints,
            "mass": s.mass, "length": s.length, "torque_margin": s.torque_margin, "faults": s.faults,
            "survived": s.survived, "survived_share": s.share, "worst_joint_error": s.worst_joint,
            "median_joint_error": s.median_joint, "worst_force_error": s.worst_force,
            "median_force_error": s.median_force, "worst_normalised": s.norm_worst(task),
            "worst_fault": s.worst_fault, "nominal_joint_error": s.nominal_joint,
            "nominal_force_error": s.nominal_force, "nominal_rank": s.nominal_rank, "pareto": int(s.pareto),
            "modules": " ".join(s.modules)}


def _csv(rows: list, columns) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(columns), lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{v:.6g}" if isinstance(v, float) and math.isfinite(v) else
                        "inf" if v == math.inf else "" if isinstance(v, float) else v) for k, v in r.items()})
    return buf.getvalue()


def _npz(out: Path, rows: list) -> None:
    text = {"chain_id", "controller", "worst_fault", "modules"}
    arrays = {c: (np.array([r[c] for r in rows], dtype=str) if c in text else
                  np.array([float(r[c]) for r in rows], dtype=float)) for c in SCORE_COLUMNS}
    atomic_write(out / NPZ, lambda fh: np.savez(fh, **arrays))


def _fault_name(label: str) -> str:
    """``step(value=2,joint=0,onset=2)`` -> ``step j0``."""
    kind = label.split("(", 1)[0]
    joint = label.split("joint=", 1)[1].split(",")[0].rstrip(")") if "joint=" in label else "?"
    short = {"loss_of_effectiveness": "LoE"}.get(kind, kind)
    return f"{short} j{joint}"


def _save_figure(fig, path: Path) -> None:
    atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=110, bbox_inches="tight"))


def _figures(outcome, group: list, task) -> list:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figs = output_folder(outcome.out / "figures")
    written = []
    fig, ax = plt.subplots(figsize=(7, 4.5))
    cap = max([s.norm_worst(task) for s in group if math.isfinite(s.norm_worst(task))] + [1.0]) * 3
    for n in sorted({s.joints for s in group}):
        pts = [s for s in group if s.joints == n]
        ax.scatter([s.mass for s in pts], [min(s.norm_worst(task), cap) for s in pts], label=f"{n} joints", s=28)
    front = sorted([s for s in group if s.pareto], key=lambda s: s.mass)
    ax.plot([s.mass for s in front], [min(s.norm_worst(task), cap) for s in front], "k--", lw=1,
            label="Pareto front (error, mass, joints)")
    for s in front:
        ax.annotate(s.chain_id, (s.mass, min(s.norm_worst(task), cap)), fontsize=7, xytext=(3, 3),
                    textcoords="offset points")
    ax.axhline(1.0, color="grey", lw=0.8)
    ax.set_yscale("log")
    ax.set_xlabel("moving mass [kg]")
    ax.set_ylabel("worst post-fault error / bound [1] (stopped runs at the top)")
    ax.set_title(f"{task.name}: {group[0].controller}, {len(group)} chains simulated")
    ax.legend(fontsize=8)
    _save_figure(fig, figs / "pareto.png")
    plt.close(fig)
    written.append(figs / "pareto.png")

    top = group[:task.top]
    labels = []
    for s in top:
        for k in s.per_fault:
            if k not in labels:
                labels.append(k)
    fig, ax = plt.subplots(figsize=(max(7, 0.5 * len(labels)), 4.5))
    width = 0.8 / max(1, len(top))
    for i, s in enumerate(top):
        vals = [min(max(s.per_fault[k][1] / task.bounds.joint_error, s.per_fault[k][2] / task.bounds.force_error), cap)
                if k in s.per_fault else np.nan for k in labels]
        ax.bar(np.arange(len(labels)) + i * width, vals, width, label=f"#{s.rank} {s.chain_id} ({s.joints} joints)")
    ax.axhline(1.0, color="grey", lw=0.8)
    ax.set_yscale("log")
    ax.set_xticks(np.arange(len(labels)) + 0.4 - width / 2, [_fault_name(k) for k in labels], rotation=60, fontsize=8)
    ax.set_ylabel("post-fault error / bound [1]")
    ax.set_title(f"{task.name}: error per fault of the top {len(top)} chains ({group[0].controller})")
    ax.legend(fontsize=7)
    _save_figure(fig, figs / "errors_per_fault.png")
    plt.close(fig)
    written.append(figs / "errors_per_fault.png")
    return written


def _top_files(outcome, group: list, task) -> list:
    top_dir = output_folder(outcome.out / "top")
    written = []
    for s in group[:task.top]:
        scr = outcome.screenings[s.chain_id]
        stem = f"{s.rank:02d}-{s.chain_id}"
        assembly = {"name": stem, "description": f"design '{task.name}' rank {s.rank} ({s.controller}): "
                    f"survives {s.survived}/{s.faults} faults", "modules": list(s.modules)}
        if task.module_dirs:
            assembly["module_dirs"] = list(task.module_dirs)
        atomic_write_text(top_dir / f"{stem}.assembly.toml", dumps(assembly, header="written by ftpf design"))
        data = candidate_scenario(task, scr.candidate, scr.q0)
        data["name"] = stem
        data["robot"] = {"assembly": f"{stem}.assembly.toml"}
        data["controller"] = {**data.get("controller", {}), **_controller_table(s.controller, task)}
        worst = _worst_fault_table(s, task)
        if worst:
            data["faults"] = [worst]
        text = dumps(data, header=f"design '{task.name}' rank {s.rank}: {' '.join(s.modules)}\n"
                                  f"under its worst fault; run: ftpf run {stem}.toml")
        atomic_write_text(top_dir / f"{stem}.toml", text)
        written.append(top_dir / f"{stem}.toml")
    return written


def _controller_table(label: str, task) -> dict:
    for table in task.controllers:
        kind = table.get("kind", "adp")
        if (kind + (f"-{table.get('mode', 'corrected')}" if kind == "adp" else "")) == label:
            return dict(table)
    return {}


def _worst_fault_table(s: ChainScore, task) -> dict | None:
    from ..campaign import label

    for f in fault_list(task, s.joints):
        if label([f]) == s.worst_fault:
            return f
    return None


def _html(outcome, best: ChainScore, task) -> str:
    """The meshcat animation of the best chain under its worst fault: the path or why there is none."""
    try:
        from .. import viz
        from ..closed_loop import simulate
        from ..scenario import load_scenario

        scenario = load_scenario(outcome.out / "top" / f"{best.rank:02d}-{best.chain_id}.toml")
        result = simulate(scenario)
        viz.export_html(result, outcome.out / HTML)
        return f"[{HTML}]({HTML}): chain {best.chain_id} under {_fault_name(best.worst_fault)}"
    except (FtpfError, ImportError) as exc:
        logger.warning(f"no meshcat HTML: {exc}")
        return f"no meshcat HTML: {exc}"


def _kendall(a: list, b: list) -> float:
    n, c, d = len(a), 0, 0
    for i in range(n):
        for j in range(i + 1, n):
            x = (a[i] - a[j]) * (b[i] - b[j])
            c += x > 0
            d += x < 0
    return (c - d) / (c + d) if c + d else math.nan


def _difference(group: list, task) -> list:
    """Lines saying where the fault-tolerance ranking and the fault-free one disagree."""
    if len(group) < 2:
        return ["Fewer than two chains were simulated: there is no ranking to compare."]
    best_ft = group[0]
    best_nom = min(group, key=lambda s: s.nominal_rank)
    tau = _kendall([s.rank for s in group], [s.nominal_rank for s in group])
    lines = [f"Kendall's tau between the two rankings over the {len(group)} chains: {tau:.3f} "
             "(1: the same order)."]
    if best_ft is best_nom:
        lines.append(f"Both rank {best_ft.chain_id} first.")
        flips = [(a, b) for a in group[:task.top] for b in group if a.rank < b.rank and a.nominal_rank > b.nominal_rank]
        if flips:
            a, b = flips[0]
            lines.append(f"They differ below it: {a.chain_id} (`{' '.join(a.modules)}`) ranks {a.rank} by fault "
                         f"tolerance and {a.nominal_rank} by the fault-free error; {b.chain_id} "
                         f"(`{' '.join(b.modules)}`) ranks {b.rank} and {b.nominal_rank}.")
        return lines
    lines.append(
        f"**They differ.** The lowest fault-free error is {best_nom.chain_id} (`{' '.join(best_nom.modules)}`, "
        f"{best_nom.joints} joints): e_q {_g(best_nom.nominal_joint)} rad, force {_g(best_nom.nominal_force)} N "
        f"without a fault, but it survives {best_nom.survived}/{best_nom.faults} faults (worst "
        f"{_fault_name(best_nom.worst_fault)}: e_q {_g(best_nom.worst_joint)} rad, force {_g(best_nom.worst_force)} N) "
        f"and ranks {best_nom.rank} by fault tolerance. The most fault-tolerant is {best_ft.chain_id} "
        f"(`{' '.join(best_ft.modules)}`, {best_ft.joints} joints): survives {best_ft.survived}/{best_ft.faults} "
        f"(worst {_fault_name(best_ft.worst_fault)}: e_q {_g(best_ft.worst_joint)} rad, force "
        f"{_g(best_ft.worst_force)} N), fault-free e_q {_g(best_ft.nominal_joint)} rad, rank "
        f"{best_ft.nominal_rank} by the fault-free error.")
    return lines


def write_design_report(outcome, *, plots: bool = True, html: bool = True) -> Path:
    """Write every output of a design (module docstring) and return the path of ``report.md``."""
    task, out = outcome.task, outcome.out
    rows = [score_row(s, task) for s in outcome.scores]
    atomic_write_text(out / TABLE, _csv(rows, SCORE_COLUMNS))
    _npz(out, rows)
    rejected = [{"chain_id": cid, "reason": s.status, "message": s.message, "modules": " ".join(s.candidate.modules)}
                for cid, s in outcome.screenings.items() if not s.ok]
    atomic_write_text(out / REJECTED, _csv(rejected, ("chain_id", "reason", "message", "modules")))

    lines = [f"# Design: {task.name}", ""]
    if task.description:
        lines += [task.description, ""]
    lines += [f"Task: {task.source or '(in memory)'}; the tool at start = {list(task.start)} m, a "
              f"{task.reference.get('kind', 'line')} of {task.reference.get('path_size', 0.1)} m along "
              f"{task.reference.get('path_dir', [0, 1, 0])} on `{task.environment}`, "
              f"f_d = {task.reference.get('f_d', 5.0)}, {task.duration:g} s, faults from {task.faults.onset:g} s. "
              f"Survived: the run completes with max |e_q| <= {task.bounds.joint_error:g} rad and max |f_c - f_d| <= "
              f"{task.bounds.force_error:g} N from {task.faults.onset + task.post_delay:g} s on.", "",
              "## Chains", ""]
    method = task.search.method
    simulated = len(outcome.survivors)
    lines += [f"| step | chains |", "|---|---|",
              f"| {'enumerated' if method == 'enumerate' else 'asked by optuna (trials)'} | {outcome.enumerated} |"]
    lines += [f"| rejected: {r} | {outcome.rejected.get(r, 0)} |" for r in REASONS]
    lines += [f"| simulated | {simulated} |", "",
              f"Campaign: {outcome.runs} runs in `runs/` ({simulated} chains x {len(task.controllers)} controller(s) x "
              f"(no fault + each fault)); this call ran {outcome.ran} in {outcome.wall_s:.1f} s"
              + ("" if outcome.complete else "; **incomplete** (`--resume` runs the rest)") + ".", ""]
    if not outcome.scores:
        why = ("every chain was rejected before simulation (counts above; `rejected.csv` says why for each)"
               if outcome.screenings or outcome.enumerated else "no chain was enumerated")
        lines += ["## Ranking", "", f"No chain to rank: {why}.", ""]
        path = atomic_write_text(out / "report.md", "\n".join(lines) + "\n")
        return path
    controllers = sorted({s.controller for s in outcome.scores})
    for ctrl in controllers:
        group = [s for s in outcome.scores if s.controller == ctrl]
        lines += [f"## Ranking: {ctrl}", "",
                  "Lexicographic: share of faults survived, then the worst normalised error "
                  "max(e_q / bound, e_f / bound), then mass and joints. Errors in rad and N; "
                  "margin: share of the tightest effort limit the static torque leaves free.", "",
                  "| rank | chain | joints | modules | mass [kg] | margin | survived | worst e_q | median e_q | "
                  "worst e_f | median e_f | worst fault | fault-free e_q | fault-free e_f | fault-free rank | Pareto |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for s in group[:REPORT_ROWS]:
            mods = " ".join(m for m in s.modules[1:-1])
            lines.append(f"| {s.rank} | {s.chain_id} | {s.joints} | {mods} | {_g(s.mass)} | {_g(s.torque_margin)} | "
                         f"{s.survived}/{s.faults} | {_g(s.worst_joint)} | {_g(s.median_joint)} | {_g(s.worst_force)} | "
                         f"{_g(s.median_force)} | {_fault_name(s.worst_fault)} | {_g(s.nominal_joint)} | "
                         f"{_g(s.nominal_force)} | {s.nominal_rank} | {'yes' if s.pareto else ''} |")
        if len(group) > REPORT_ROWS:
            lines.append(f"\n{len(group) - REPORT_ROWS} more chains in `table.csv`.")
        front = [s for s in group if s.pareto]
        lines += ["", f"Pareto front over (worst normalised error, mass, joints): "
                  + ", ".join(f"{s.chain_id} (rank {s.rank})" for s in front) + ".", "",
                  "### Against a ranking by the fault-free error", ""] + _difference(group, task) + [""]
    group = [s for s in outcome.scores if s.controller == controllers[0]]
    if plots:
        try:
            figs = _figures(outcome, group, task)
            lines += ["## Figures", ""] + [f"![{p.stem}](figures/{p.name})" for p in figs] + [""]
        except ImportError as exc:
            lines += [f"No figures: {exc} (pip install matplotlib).", ""]
    tops = _top_files(outcome, group, task)
    lines += ["## Top chains", "", "Each `top/NN-CHAIN.toml` runs the chain under its worst fault "
              "(`ftpf run top/NN-CHAIN.toml`); `top/NN-CHAIN.assembly.toml` is its assembly.", ""]
    lines += [f"* [{p.name}](top/{p.name})" for p in tops] + [""]
    if html:
        lines += ["## The best chain under its worst fault", "", _html(outcome, group[0], task), ""]
    return atomic_write_text(out / "report.md", "\n".join(lines) + "\n")
