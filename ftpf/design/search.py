"""Running a design: enumerate (or search), filter, simulate the fault campaign, rank, report.

:func:`run_design` is what ``ftpf design TASK.toml`` calls. The simulations are one campaign
(:mod:`ftpf.campaign`, ``sampling = "list"``) in ``OUT/runs/``: every surviving chain (its
scenario file in ``OUT/candidates/``) x every controller x (no fault, then every fault of the
set), run on Dask by :func:`~ftpf.campaign.run_campaign` exactly as ``ftpf campaign`` runs, so a
killed design resumes (``resume=True``: only the missing runs) and ``scheduler`` runs it on a
running cluster. ``OUT/design.json`` keeps the task's hash and the filters' verdicts: a resume
reuses them, and refuses a folder of another task.

``search.method = "optuna"`` replaces the enumeration by a seeded TPE search (optuna's
ask-and-tell): each batch of ``search.batch`` asked chains is screened and its survivors
appended to the same campaign, so a resumed search replays the same trials from the table.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path

from .._io import atomic_write_text, output_folder
from ..errors import DesignError
from .enumerate import Candidate, chain_id, enumerate_chains
from .filters import REASONS, Screening, candidate_scenario, screen
from .rank import fault_list, loss, rank
from .task import DesignTask, load_task
from .tomlfile import dumps

__all__ = ["DesignOutcome", "run_design", "campaign_points", "SCREENING_FILE", "RUNS_DIR"]

logger = logging.getLogger(__name__)

SCREENING_FILE = "design.json"
RUNS_DIR = "runs"
CANDIDATES_DIR = "candidates"


@dataclass
class DesignOutcome:
    """What :func:`run_design` did and found."""

    out: Path
    task: DesignTask
    enumerated: int = 0                     # chains the grammar gives (enumeration), or trials asked (optuna)
    rejected: dict = field(default_factory=dict)  # reason -> count, REASONS order
    screenings: dict = field(default_factory=dict)  # chain_id -> Screening (every chain screened)
    survivors: list = field(default_factory=list)   # chain_ids simulated
    scores: list = field(default_factory=list)      # ChainScore, best first per controller
    runs: int = 0                           # campaign runs in all
    ran: int = 0                            # runs this call ran
    wall_s: float = 0.0                     # s, of the campaign(s)
    complete: bool = True
    interrupted: bool = False
    trials: list = field(default_factory=list)  # optuna: (trial number, chain_id, loss)
    report: Path | None = None


def _task_hash(task: DesignTask) -> str:
    data = dataclasses.asdict(dataclasses.replace(task, source="", top=0, description=""))
    return hashlib.sha1(json.dumps(data, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _screening_record(s: Screening) -> dict:
    c = s.candidate
    return {"modules": list(c.modules), "joints": c.joints, "length": c.length, "status": s.status,
            "message": s.message, "q0": list(s.q0), "torque_ratio": s.torque_ratio,
            "min_singular": s.min_singular, "mass": s.mass if math.isfinite(s.mass) else c.mass,
            "postures": s.postures}


def _screening_from(cid: str, rec: dict) -> Screening:
    c = Candidate(cid, tuple(rec["modules"]), int(rec["joints"]), float(rec["length"]), float(rec["mass"]))
    return Screening(c, rec["status"], rec["message"], tuple(rec["q0"]), float(rec["torque_ratio"]),
                     float(rec["min_singular"]), float(rec["mass"]), int(rec["postures"]))


def _read_state(out: Path, task: DesignTask, resume: bool) -> dict:
    path = out / SCREENING_FILE
    if not path.is_file():
        return {}
    try:
        state = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise DesignError(f"cannot read {SCREENING_FILE} ({exc})", where=str(out),
                          hint="give another --out folder") from None
    if not resume:
        raise DesignError("the folder already holds a design", where=str(out),
                          hint="add --resume to run only the missing runs, or give another --out")
    if state.get("task_hash") != _task_hash(task):
        raise DesignError("the folder holds the search of another task (its task hash differs)", where=str(out),
                          hint="give another --out folder for a changed task")
    return state


def _write_state(out: Path, task: DesignTask, outcome: DesignOutcome) -> None:
    atomic_write_text(out / SCREENING_FILE, json.dumps({
        "task_hash": _task_hash(task), "name": task.name, "source": task.source, "method": task.search.method,
        "enumerated": outcome.enumerated, "rejected": outcome.rejected, "trials": outcome.trials,
        "screenings": {cid: _screening_record(s) for cid, s in outcome.screenings.items()}}, indent=1))


def campaign_points(task: DesignTask, survivors: list) -> list:
    """The campaign's points: every survivor x controller x (no fault, then each fault of its set)."""
    points = []
    for scr in survivors:
        faults = [[]] + [[f] for f in fault_list(task, scr.candidate.joints)]
        for ctrl in task.controllers:
            for f in faults:
                points.append({"scenario": f"../{CANDIDATES_DIR}/{scr.candidate.chain_id}.toml",
                               "controller": dict(ctrl), "faults": f})
    return points


def _write_candidate(out: Path, task: DesignTask, scr: Screening) -> None:
    data = candidate_scenario(task, scr.candidate, scr.q0)
    header = (f"design '{task.name}': chain {scr.candidate.chain_id}, {scr.candidate.label}\n"
              f"posture q0 solved for start = {list(task.start)} m; written by ftpf design")
    atomic_write_text(out / CANDIDATES_DIR / f"{scr.candidate.chain_id}.toml", dumps(data, header=header))


def _simulate(task: DesignTask, out: Path, survivors: list, outcome: DesignOutcome, *, workers, scheduler,
              progress, limit=None):
    from ..campaign import load_campaign, read_table, run_campaign

    for scr in survivors:
        _write_candidate(out, task, scr)
    runs_dir = output_folder(out / RUNS_DIR)
    points = campaign_points(task, survivors)
    camp = {"name": f"{task.name}-design", "description": f"the fault campaign of design '{task.name}'",
            "sampling": "list", "seeds": [0], "settle": task.settle, "post_delay": task.post_delay,
            "points": points, "report": {"heatmap": [], "metric": "joint_max_post"}}
    path = runs_dir / "campaign.toml"
    atomic_write_text(path, dumps(camp, header=f"written by ftpf design for '{task.name}'; "
                                                f"ftpf campaign {path.name} --out . --resume runs it too"))
    if not points:
        return []
    result = run_campaign(load_campaign(path), runs_dir, workers=workers, scheduler=scheduler,
                          resume=(runs_dir / "table.csv").exists(), progress=progress, limit=limit)
    outcome.runs, outcome.ran = result.total, outcome.ran + result.ran
    outcome.wall_s += result.wall_s
    outcome.complete = outcome.complete and result.complete
    outcome.interrupted = outcome.interrupted or result.interrupted
    return read_table(runs_dir / "table.csv")


def _screen_all(task, candidates, state_screens, outcome):
    for c in candidates:
        if c.chain_id in outcome.screenings:
            continue
        rec = state_screens.get(c.chain_id)
        outcome.screenings[c.chain_id] = _screening_from(c.chain_id, rec) if rec else screen(task, c)


def _count(outcome: DesignOutcome, before: dict) -> None:
    """The rejections per reason: ``before`` (those sorted out before assembly) and the filters'."""
    counts = {r: 0 for r in REASONS}
    counts.update(before)
    for s in outcome.screenings.values():
        if not s.ok:
            counts[s.status] += 1
    outcome.rejected = counts


def run_design(task: DesignTask | str | Path, out, *, workers: int = 2, scheduler: str | None = None,
               resume: bool = False, progress=None, plots: bool = True, html: bool = True,
               limit: int | None = None) -> DesignOutcome:
    """Run a design task into the folder ``out`` (see the module docstring and docs/design.md).

    Parameters
    ----------
    task : DesignTask or path
    out : path
        The output folder; without ``resume`` it must not hold a design yet.
    workers, scheduler, progress
        As :func:`~ftpf.campaign.run_campaign` takes them.
    resume : bool
        Reuse the filters' verdicts and the campaign rows already in ``out``.
    plots, html : bool
        Draw the figures; write the meshcat HTML of the best chain under its worst fault.
    limit : int, optional
        Run at most this many missing campaign runs (then stop, as if interrupted).
    """
    from ..campaign import write_npz

    if not isinstance(task, DesignTask):
        task = load_task(task)
    out = output_folder(out)
    state = _read_state(out, task, resume)
    outcome = DesignOutcome(out=out, task=task)
    outcome.trials = [tuple(t) for t in state.get("trials", [])]
    if task.search.method == "optuna":
        rows = _optuna(task, out, outcome, state.get("screenings", {}), workers=workers, scheduler=scheduler,
                       progress=progress)
    else:
        enumeration = enumerate_chains(task)
        outcome.enumerated = enumeration.enumerated
        _check_fault_joints(task, enumeration.candidates)
        _screen_all(task, enumeration.candidates, state.get("screenings", {}), outcome)
        _count(outcome, enumeration.rejected)
        _write_state(out, task, outcome)
        survivors = [s for s in outcome.screenings.values() if s.ok]
        outcome.survivors = [s.candidate.chain_id for s in survivors]
        rows = _simulate(task, out, survivors, outcome, workers=workers, scheduler=scheduler, progress=progress,
                         limit=limit)
    _write_state(out, task, outcome)
    outcome.scores = rank(task, rows, outcome.screenings)
    if (out / RUNS_DIR / "table.csv").is_file():
        write_npz(out / RUNS_DIR / "table.csv")
    from .report import write_design_report

    outcome.report = write_design_report(outcome, plots=plots, html=html)
    return outcome


def _check_fault_joints(task: DesignTask, candidates: list) -> None:
    if not task.faults.joints or not candidates:
        return
    most = max(c.joints for c in candidates)
    beyond = sorted(j for j in task.faults.joints if j >= most)
    if beyond:
        raise DesignError(f"faults.joints names joint(s) {beyond}, but the chains have at most {most} joints "
                          f"(0-based indices 0..{most - 1})", where=task.source or "design task",
                          hint="name joints the chains have, or raise chain.joints")


# ---------------------------------------------------------------------------- optuna
def _optuna(task: DesignTask, out: Path, outcome: DesignOutcome, state_screens: dict, *, workers, scheduler,
            progress):
    """The seeded TPE search (see the module docstring): returns the campaign rows."""
    try:
        import optuna
    except ImportError:
        raise DesignError("search.method = 'optuna' needs optuna", where=task.source or "design task",
                          hint="pip install 'ftpf[design]' (or pip install optuna)") from None
    from ..model.kit import load_kit
    from .enumerate import _connectors_mate, _signature, allowed_modules, module_geometry

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    kit = load_kit(task.module_dirs)
    by_kind = allowed_modules(task, kit)
    for kind in ("base", "joint", "link", "tool"):
        if not by_kind[kind]:
            raise DesignError(f"the kit offers no {kind} module for the chains", where=task.source or "design task",
                              hint="add one to kit.modules")
    geometry = {n: module_geometry(kit, n) for names in by_kind.values() for n in names}
    lo, hi = task.chain.links_per_joint
    import itertools

    link_seqs = [" ".join(seq) for k in range(lo, hi + 1) for seq in itertools.product(by_kind["link"], repeat=k)]
    sampler = optuna.samplers.TPESampler(seed=task.search.seed, n_startup_trials=min(10, task.search.trials))
    study = optuna.create_study(direction="minimize", sampler=sampler)
    seen_sig: dict = {}
    enumerated = {"connector": 0, "too_long": 0, "duplicate": 0}
    rows: list = []
    done = 0
    while done < task.search.trials:
        batch = [study.ask() for _ in range(min(task.search.batch, task.search.trials - done))]
        chains = []
        for trial in batch:
            n = trial.suggest_int("joints", task.chain.joints[0], task.chain.joints[1])
            modules = [trial.suggest_categorical("base", by_kind["base"])]
            for i in range(n):
                modules.append(trial.suggest_categorical(f"joint{i}", by_kind["joint"]))
                modules.extend(trial.suggest_categorical(f"links{i}", link_seqs).split())
            modules.append(trial.suggest_categorical("tool", by_kind["tool"]))
            modules = tuple(m for m in modules if m)
            cid = chain_id(modules)
            reason = ""
            if not _connectors_mate(kit, modules):
                reason = "connector"
            elif sum(geometry[m].length for m in modules) > task.chain.max_length + 1e-12:
                reason = "too_long"
            else:
                sig = _signature(modules, geometry)
                cid = seen_sig.setdefault(sig, cid)  # a duplicate is scored as the chain it duplicates
            chains.append((trial, cid, modules, n, reason))
        for trial, cid, modules, n, reason in chains:
            if reason:
                enumerated[reason] += 1
                continue
            if cid not in outcome.screenings:
                length = sum(geometry[m].length for m in modules)
                mass = sum(geometry[m].mass for m in modules if geometry[m].kind != "base")
                _screen_all(task, [Candidate(cid, modules, n, float(length), float(mass))], state_screens, outcome)
        survivors = [s for s in outcome.screenings.values() if s.ok]
        outcome.survivors = [s.candidate.chain_id for s in survivors]
        _write_state(out, task, outcome)
        rows = _simulate(task, out, survivors, outcome, workers=workers, scheduler=scheduler, progress=progress)
        scores = {s.chain_id: s for s in rank(task, rows, outcome.screenings)
                  if s.controller == _controller_label(task.controllers[0])}
        for trial, cid, modules, n, reason in chains:
            value = loss(scores.get(cid), task) if not reason else loss(None, task)
            study.tell(trial, value)
            outcome.trials.append((trial.number, cid, value))
        done += len(batch)
        if outcome.interrupted:
            break
        _count(outcome, enumerated)
    outcome.enumerated = done
    _count(outcome, enumerated)
    return rows


def _controller_label(table: dict) -> str:
    kind = table.get("kind", "adp")
    return kind + (f"-{table.get('mode', 'corrected')}" if kind == "adp" else "")
