"""Ranking the chains by how well they survive the fault set.

:func:`rank` reads the design's campaign table (one row per chain x controller x fault, plus
one fault-free run of each chain x controller) and gives one :class:`ChainScore` per chain and
controller: the worst and the median post-fault joint and force error over the fault set, the
share of faults survived (the run completed and both errors are within ``[bounds]``), the
static torque margin, the mass and the joint count, and the fault-free errors.

The ranking is lexicographic: the share survived (more first), then the worst normalised error
``max(worst joint error / bounds.joint_error, worst force error / bounds.force_error)`` (lower
first), then the mass and the joint count. :func:`pareto_front` is the non-dominated set over
(worst normalised error, mass, joint count), and :func:`loss` the scalar the optuna search
minimises, which orders chains exactly as the ranking's first two keys do.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .task import DesignTask

__all__ = ["ChainScore", "rank", "pareto_front", "loss", "nominal_order", "fault_list", "SCORE_COLUMNS", "FILTERED_LOSS"]

#: the loss of a chain the filters rejected (above every simulated chain's, which is < 101)
FILTERED_LOSS = 200.0


@dataclass
class ChainScore:
    """The fault-tolerance score of one chain under one controller."""

    chain_id: str
    controller: str
    modules: tuple
    joints: int
    mass: float                     # kg, moving mass
    length: float                   # m, stretched out
    torque_margin: float            # share of the tightest effort limit the static torque leaves free
    faults: int = 0                 # faults in the set (runs expected)
    runs: int = 0                   # faulted runs in the table
    survived: int = 0
    worst_joint: float = math.nan   # rad, max over the faults of the post-fault max |e_q| (inf: a run stopped)
    median_joint: float = math.nan  # rad
    worst_force: float = math.nan   # N
    median_force: float = math.nan  # N
    worst_fault: str = ""           # the fault with the largest normalised error
    nominal_joint: float = math.nan  # rad, the fault-free run's max |e_q| after settle
    nominal_force: float = math.nan  # N
    nominal_status: str = "missing"
    per_fault: dict = field(default_factory=dict)  # fault label -> (status, joint error, force error)
    rank: int = 0                   # 1 = best by fault tolerance
    nominal_rank: int = 0           # 1 = best by the fault-free error
    pareto: bool = False

    @property
    def share(self) -> float:
        return self.survived / self.faults if self.faults else math.nan

    @property
    def complete(self) -> bool:
        return self.runs == self.faults and self.nominal_status != "missing"

    def norm_worst(self, task: DesignTask) -> float:
        return max(self.worst_joint / task.bounds.joint_error, self.worst_force / task.bounds.force_error)

    def norm_nominal(self, task: DesignTask) -> float:
        if self.nominal_status != "ok":
            return math.inf
        return max(self.nominal_joint / task.bounds.joint_error, self.nominal_force / task.bounds.force_error)


SCORE_COLUMNS = ("rank", "chain_id", "controller", "joints", "mass", "length", "torque_margin", "faults", "survived",
                 "survived_share", "worst_joint_error", "median_joint_error", "worst_force_error",
                 "median_force_error", "worst_normalised", "worst_fault", "nominal_joint_error",
                 "nominal_force_error", "nominal_rank", "pareto", "modules")


def _num(row: dict, col: str) -> float:
    try:
        return float(row.get(col) or "nan")
    except ValueError:
        return math.nan


def _sort_key(s: ChainScore, task: DesignTask):
    share = s.share if math.isfinite(s.share) else -1.0
    return (-share, s.norm_worst(task), s.mass, s.joints, s.chain_id)


def loss(score: ChainScore | None, task: DesignTask) -> float:
    """The optuna objective: (1 - share survived) x 100 + w / (1 + w), w the worst normalised
    error (1 for a stopped run); :data:`FILTERED_LOSS` for a chain the filters rejected. A share
    step (at least 1 / the fault count) outweighs any error difference, so sorting by the loss
    is sorting by the ranking's first two keys."""
    if score is None:
        return FILTERED_LOSS
    w = score.norm_worst(task)
    part = 1.0 if not math.isfinite(w) else w / (1.0 + w)
    return (1.0 - score.share) * 100.0 + part


def rank(task: DesignTask, rows: list, screenings: dict) -> list:
    """Scores of every simulated chain x controller, best first (``rank``, ``nominal_rank`` and
    ``pareto`` filled in per controller). ``rows``: the campaign table's rows (dicts of
    strings); ``screenings``: chain_id -> :class:`~ftpf.design.filters.Screening`."""
    scores: dict = {}
    for row in rows:
        cid, ctrl = row.get("scenario", ""), row.get("controller", "")
        scr = screenings.get(cid)
        if scr is None:
            continue
        key = (cid, ctrl)
        if key not in scores:
            c = scr.candidate
            scores[key] = ChainScore(cid, ctrl, c.modules, c.joints, scr.mass, c.length, scr.torque_margin,
                                     faults=len(fault_list(task, c.joints)))
        s = scores[key]
        status = row.get("status", "")
        if row.get("fault_kind") == "none":
            s.nominal_status = status
            s.nominal_joint, s.nominal_force = _num(row, "joint_max_pre"), _num(row, "force_max_pre")
            continue
        j, f = _num(row, "joint_max_post"), _num(row, "force_max_post")
        if status != "ok" or not (math.isfinite(j) and math.isfinite(f)):
            j, f = math.inf, math.inf
        s.per_fault[row.get("faults", "")] = (status, j, f)
    for s in scores.values():
        s.runs = len(s.per_fault)
        if not s.per_fault:
            continue
        js = np.array([v[1] for v in s.per_fault.values()])
        fs = np.array([v[2] for v in s.per_fault.values()])
        s.survived = int(sum(v[0] == "ok" and v[1] <= task.bounds.joint_error and v[2] <= task.bounds.force_error
                             for v in s.per_fault.values()))
        s.worst_joint, s.worst_force = float(np.max(js)), float(np.max(fs))
        s.median_joint, s.median_force = float(np.median(js)), float(np.median(fs))
        norm = {k: max(v[1] / task.bounds.joint_error, v[2] / task.bounds.force_error) for k, v in s.per_fault.items()}
        s.worst_fault = max(norm, key=lambda k: (norm[k], k))
    out = []
    for ctrl in sorted({k[1] for k in scores}):
        group = [s for k, s in scores.items() if k[1] == ctrl]
        group.sort(key=lambda s: _sort_key(s, task))
        for i, s in enumerate(group, 1):
            s.rank = i
        for i, s in enumerate(nominal_order(group, task), 1):
            s.nominal_rank = i
        for s in pareto_front(group, task):
            s.pareto = True
        out.extend(group)
    return out


def nominal_order(scores: list, task: DesignTask) -> list:
    """The chains ordered by their fault-free error alone (the ranking a design without faults makes)."""
    return sorted(scores, key=lambda s: (s.norm_nominal(task), s.mass, s.joints, s.chain_id))


def _objectives(s: ChainScore, task: DesignTask) -> tuple:
    return (s.norm_worst(task), s.mass, float(s.joints))


def pareto_front(scores: list, task: DesignTask) -> list:
    """The non-dominated chains over (worst normalised error, mass, joint count), all minimised:
    no other chain is as good in all three and better in one."""
    objs = [_objectives(s, task) for s in scores]
    front = []
    for i, a in enumerate(objs):
        dominated = any(all(b[k] <= a[k] for k in range(3)) and any(b[k] < a[k] for k in range(3))
                        for j, b in enumerate(objs) if j != i)
        if not dominated:
            front.append(scores[i])
    return front


def fault_list(task: DesignTask, joints: int) -> list:
    """The fault tables of a chain with ``joints`` joints: every kind on every faulted joint
    (``faults.joints``, or all of them), each at ``faults.onset``."""
    faulted = task.faults.joints or tuple(range(joints))
    return [{**kind, "joint": j, "onset": task.faults.onset} for j in faulted if j < joints
            for kind in task.faults.kinds]
