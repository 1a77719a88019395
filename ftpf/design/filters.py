"""The cheap filters: what rules a chain out before any simulation.

:func:`screen` assembles a candidate, finds postures that put its tool on the path's centre
(Gauss-Newton from ``filters.ik_starts`` seeded random starts), and for each posture solves
the whole path on the constraint with the project's IK (:class:`~ftpf.control.references.
TaskSpaceReference`, the solver every ``line`` scenario uses, on a ``filters.rate`` grid). Along
each solved path it checks, in this order, the joint limits, the smallest task singular value
(``filters.singular_tol``) and the static torque ``tau = g(q) + J_Phi^T f_d`` (gravity and the
contact force through the constraint Jacobian) against the modules' effort limits, less
``filters.torque_margin``. The posture kept is the feasible one with the lowest static torque
(relative to the limits); a chain with none is rejected for the check its best posture failed
(the one that got furthest): ``assembly``, ``unreachable``, ``joint_limits``, ``singular``,
``torque``.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from ..errors import FtpfError
from .enumerate import Candidate
from .task import DesignTask

__all__ = ["Screening", "screen", "candidate_scenario", "REASONS"]

logger = logging.getLogger(__name__)

#: why a chain is rejected before simulation, in the order the checks run
REASONS = ("connector", "too_long", "duplicate", "assembly", "unreachable", "joint_limits", "singular", "torque")
#: m, the posture IK's convergence on the tool position
POSTURE_TOL = 1e-10
#: rad, two postures closer than this (every joint, wrapped) are the same one
SAME_POSTURE = 1e-3
#: most distinct postures whose path is solved per chain
MAX_POSTURES = 4
#: most path samples the singular-value, torque and limit checks look at (evenly spread over the
#: solved grid, the first and the last among them)
CHECK_SAMPLES = 150
#: relative singular value below which a Jacobian direction is one the arm never moves (a planar arm's z)
RANK_TOL = 1e-9


@dataclass(frozen=True)
class Screening:
    """The filters' verdict on one chain."""

    candidate: Candidate
    status: str                     # "ok", or the REASONS entry that rejected it
    message: str = ""
    q0: tuple = ()                  # rad, the posture kept (tool at the path's centre)
    torque_ratio: float = math.nan  # max over the path and joints of |tau_static| / effort limit
    min_singular: float = math.nan  # m/rad, the smallest task singular value along the path
    mass: float = math.nan          # kg, the moving mass
    postures: int = 0               # distinct postures found at the path's centre

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def torque_margin(self) -> float:
        """Share of the tightest effort limit left over by the static torque (1 - ratio)."""
        return 1.0 - self.torque_ratio


def _nest(dotted: dict) -> dict:
    out: dict = {}
    for key, value in dotted.items():
        node = out
        *parents, leaf = key.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    return out


def _merge(a: dict, b: dict) -> dict:
    out = dict(a)
    for k, v in b.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def candidate_scenario(task: DesignTask, candidate: Candidate, q0=()) -> dict:
    """The scenario dict of a chain doing the task (no fault, the first controller): what its
    scenario file holds; the campaign sets the fault and the controller of each run."""
    data = task.base_scenario()
    data["name"] = candidate.chain_id
    data["robot"] = {"modules": list(candidate.modules)}
    if task.module_dirs:
        data["robot"]["module_dirs"] = list(task.module_dirs)
    if len(q0):
        data["reference"] = {**data["reference"], "q0": [float(v) for v in q0]}
    data["controller"] = dict(task.controllers[0])
    return _merge(data, _nest(dict(task.fixed)))


def _posture_ik(robot, fid, target, q, max_iter: int = 100):
    import pinocchio as pin

    model, data = robot.model, robot.create_data()
    for _ in range(max_iter):
        pin.framesForwardKinematics(model, data, q)
        r = target - data.oMf[fid].translation
        if r @ r < POSTURE_TOL ** 2:
            return q
        J = pin.computeFrameJacobian(model, data, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
        q = pin.integrate(model, q, np.linalg.pinv(J, rcond=RANK_TOL) @ r)
    return None


def _wrap(d):
    return (d + np.pi) % (2 * np.pi) - np.pi


def _postures(robot, fid, target, task: DesignTask) -> list:
    """Distinct postures with the tool at ``target`` from seeded random starts (within the
    joint limits, at most +-pi), in the order found."""
    import pinocchio as pin

    model = robot.model
    rng = np.random.default_rng(task.filters.ik_seed)
    lo = np.maximum(model.lowerPositionLimit, -np.pi)
    hi = np.minimum(model.upperPositionLimit, np.pi)
    found = []
    for _ in range(task.filters.ik_starts):
        q = _posture_ik(robot, fid, target, pin.integrate(model, pin.neutral(model), rng.uniform(lo, hi)))
        if q is None:
            continue
        q = pin.difference(model, pin.neutral(model), q)  # as one angle per joint
        q = _wrap(q)
        if all(np.max(np.abs(_wrap(q - p))) > SAME_POSTURE for p in found):
            found.append(q)
        if len(found) >= MAX_POSTURES:
            break
    return found


def _task_rank(robot, fid) -> int:
    """The rank of the tool's position Jacobian at a generic posture (2 for a planar arm)."""
    import pinocchio as pin

    rng = np.random.default_rng(12345)
    model, data = robot.model, robot.create_data()
    q = pin.integrate(model, pin.neutral(model), rng.uniform(-1.0, 1.0, model.nv))
    J = pin.computeFrameJacobian(model, data, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
    s = np.linalg.svd(J, compute_uv=False)
    return int(np.sum(s > RANK_TOL * max(s[0], 1e-12)))


def _path(task: DesignTask, spec):
    from ..control.references import CirclePath, LinePath

    centre = np.asarray(task.start) + np.asarray(spec.path_offset, dtype=float)
    if spec.kind == "line":
        return LinePath(centre, spec.path_dir, spec.path_size, spec.path_omega)
    return CirclePath(centre, spec.path_dir, spec.path_dir2, spec.path_size, spec.path_omega)


def _check_path(task, robot, constraint, fid, rank, q_post, spec):
    """(stage reached, message, torque ratio, smallest singular value) of one posture's path."""
    import pinocchio as pin

    from ..control.references import TaskSpaceReference

    try:
        ref = TaskSpaceReference(robot, _path(task, spec), duration=task.duration, rate=task.filters.rate,
                                 q_posture=pin.integrate(robot.model, pin.neutral(robot.model), q_post),
                                 f_d=spec.f_d, k=constraint.k)
    except FtpfError as exc:
        return ("singular" if "singular" in exc.what else "unreachable"), exc.what, math.nan, math.nan
    n = int(round(task.duration * task.filters.rate))
    ticks = np.unique(np.append(np.arange(0, n + 1, max(1, n // (CHECK_SAMPLES - 1))), n))
    times = ticks / task.filters.rate
    q_d = ref.grid(times)[0]
    model, data = robot.model, robot.create_data()
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    bad = np.any((q_d < lo - 1e-9) | (q_d > hi + 1e-9), axis=1) if model.nq == model.nv else np.zeros(len(q_d), bool)
    if np.any(bad):
        k = int(np.argmax(bad))
        return "joint_limits", f"the path leaves the joint limits at t = {times[k]:.3g} s", math.nan, math.nan
    effort = np.asarray(model.effortLimit, dtype=float)
    f_d = np.broadcast_to(np.asarray(spec.f_d, dtype=float), (constraint.k,))
    ratio, where_t = 0.0, 0.0
    zero = np.zeros(model.nv)
    jacobians = np.array([pin.computeFrameJacobian(model, data, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
                          for q in q_d])
    sv = np.linalg.svd(jacobians, compute_uv=False)[:, rank - 1] if rank else np.zeros(len(q_d))
    k = int(np.argmin(sv))
    smin, where_s = float(sv[k]), float(times[k])
    for t, q in zip(times, q_d):
        tau = pin.computeGeneralizedGravity(model, data, q) + constraint.calc(data, q, zero).J.T @ f_d
        r = float(np.max(np.abs(tau) / np.where(effort > 0, effort, np.inf)))
        if r > ratio:
            ratio, where_t = r, t
    if smin < task.filters.singular_tol:
        return "singular", (f"the smallest task singular value {smin:.3g} m/rad at t = {where_s:.3g} s is below "
                            f"filters.singular_tol = {task.filters.singular_tol:g}"), ratio, smin
    if ratio > 1.0 - task.filters.torque_margin:
        return "torque", (f"the static torque reaches {ratio:.3g} x the effort limit at t = {where_t:.3g} s "
                          f"(allowed {1.0 - task.filters.torque_margin:.3g})"), ratio, smin
    return "ok", "", ratio, smin


#: how far each stage of the checks gets (a higher one is the reason a rejected chain reports)
_STAGE = {"unreachable": 0, "joint_limits": 1, "singular": 2, "torque": 3, "ok": 4}


def screen(task: DesignTask, candidate: Candidate) -> Screening:
    """Run the cheap filters on one chain (see the module docstring)."""
    from ..run.build import build_environment
    from ..scenario import scenario_from_dict

    try:
        robot, constraint = build_environment(scenario_from_dict(candidate_scenario(task, candidate)))
    except FtpfError as exc:
        return Screening(candidate, "assembly", exc.what)
    mass = float(sum(i.mass for i in robot.model.inertias[1:]))
    fid = robot.frame_id(robot.tool_frame)
    spec = scenario_from_dict(candidate_scenario(task, candidate)).reference
    target = np.asarray(task.start) + np.zeros(3)
    postures = _postures(robot, fid, target, task)
    if not postures:
        return Screening(candidate, "unreachable", f"no posture puts the tool at start = {list(task.start)} m "
                         f"({task.filters.ik_starts} IK starts)", mass=mass)
    rank = _task_rank(robot, fid)
    best, worst_fail = None, None
    for q in postures:
        stage, message, ratio, smin = _check_path(task, robot, constraint, fid, rank, q, spec)
        if stage == "ok":
            if best is None or (ratio, -smin) < (best[1], -best[2]):
                best = (q, ratio, smin)
        elif worst_fail is None or _STAGE[stage] > _STAGE[worst_fail[0]]:
            worst_fail = (stage, message, ratio, smin)
    if best is not None:
        q, ratio, smin = best
        return Screening(candidate, "ok", "", tuple(float(v) for v in q), ratio, smin, mass, len(postures))
    stage, message, ratio, smin = worst_fail
    return Screening(candidate, stage, message, (), ratio, smin, mass, len(postures))
