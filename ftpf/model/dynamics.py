"""Ground-truth rigid-body dynamics of a robot through Pinocchio, eq. (1)-(2).

``M(q) a + C(q, v) v + G(q) = tau`` with M from CRBA (full symmetric), C from
``computeCoriolisMatrix``, G from ``computeGeneralizedGravity``; the paper's state-space form
(2) ``dx2/dt = f(x) + g(x) tau`` has ``f = -M^-1 (C v + G)`` and ``g = M^-1``. Every function
is ``fn(model, data, q, v, ...)`` on a caller-owned ``pin.Data`` and checks sizes at the
boundary (``q`` has ``model.nq`` entries, ``v`` has ``model.nv``).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..errors import ScenarioError
from ..settings.shapes import as_vector

__all__ = ["effort_limit", "joint_stop_limits", "UNBOUNDED", "manifold_error", "nominal_model", "symmetric_from_upper", "mass_matrix", "coriolis_matrix", "gravity", "nonlinear_effects", "drift", "input_matrix",
           "kinetic_energy"]


def _q(model, q):
    return as_vector(q, model.nq, "q")


def _v(model, v):
    return as_vector(v, model.nv, "v")


def symmetric_from_upper(A: np.ndarray) -> np.ndarray:
    """The symmetric matrix whose upper triangle is A's (CRBA and computeMinverse fill only
    the upper part); of each matrix of a stack (..., n, n). No input checks: for hot paths
    that already hold a valid matrix."""
    return np.triu(A) + np.swapaxes(np.triu(A, 1), -1, -2)


def mass_matrix(model: pin.Model, data: pin.Data, q) -> np.ndarray:
    """Joint-space inertia M(q), shape (nv, nv), full and symmetric (CRBA fills the upper part)."""
    return symmetric_from_upper(pin.crba(model, data, _q(model, q)))


def coriolis_matrix(model: pin.Model, data: pin.Data, q, v) -> np.ndarray:
    """Coriolis/centrifugal matrix C(q, v), shape (nv, nv), with Mdot - 2C skew-symmetric."""
    return pin.computeCoriolisMatrix(model, data, _q(model, q), _v(model, v)).copy()


def gravity(model: pin.Model, data: pin.Data, q) -> np.ndarray:
    """Generalized gravity G(q), shape (nv,), N·m (N for prismatic joints)."""
    return pin.computeGeneralizedGravity(model, data, _q(model, q)).copy()


def nonlinear_effects(model: pin.Model, data: pin.Data, q, v) -> np.ndarray:
    """h(q, v) = C(q, v) v + G(q), shape (nv,)."""
    return pin.nonLinearEffects(model, data, _q(model, q), _v(model, v)).copy()


def drift(model: pin.Model, data: pin.Data, q, v) -> np.ndarray:
    """f(x) = -M^-1 (C v + G) of eq. (2): the acceleration under zero torque, shape (nv,)."""
    return pin.aba(model, data, _q(model, q), _v(model, v), np.zeros(model.nv)).copy()


def input_matrix(model: pin.Model, data: pin.Data, q) -> np.ndarray:
    """g(x) = M^-1 of eq. (2), shape (nv, nv), symmetric."""
    return symmetric_from_upper(pin.computeMinverse(model, data, _q(model, q)))


def kinetic_energy(model: pin.Model, data: pin.Data, q, v) -> float:
    """T = v^T M v / 2, J."""
    v = _v(model, v)
    return 0.5 * float(v @ mass_matrix(model, data, q) @ v)


def nominal_model(model: pin.Model, mass_error) -> pin.Model:
    """A copy of ``model`` with each moving body's mass and rotational inertia scaled by
    ``1 + mass_error[i % len]`` (a scalar e = 0.2 gives the alternating pattern +e, -e, ...)."""
    errs = np.atleast_1d(np.asarray(mass_error, dtype=float))
    if errs.size == 1:
        errs = np.array([errs[0], -errs[0]])
    if not np.all(np.isfinite(errs)) or np.any(errs <= -1.0):
        raise ScenarioError(f"mass error {mass_error!r} must be finite and > -1", where="nominal model",
                            hint="0.2 means +20 % on the first link, -20 % on the next, ...")
    nominal = pin.Model(model)
    for j in range(1, nominal.njoints):
        s = 1.0 + errs[(j - 1) % errs.size]
        I = nominal.inertias[j]
        nominal.inertias[j] = pin.Inertia(I.mass * s, I.lever.copy(), I.inertia * s)
    return nominal


#: An effort limit beyond this (N·m or N) is no limit (Pinocchio's default is the largest float).
NO_EFFORT_LIMIT = 1e10


def effort_limit(model: pin.Model) -> np.ndarray:
    """(nv,) the model's effort limit per joint, N·m; inf where it gives none: 0 (what URDF
    ``effort="0"`` reads as), negative, not finite or above :data:`NO_EFFORT_LIMIT`. The one
    reading of the limits: the plant's saturation, the effort checks and the ftc mode's clipped
    fault compensation all use it."""
    lim = np.asarray(model.effortLimit, dtype=float).reshape(-1).copy()
    lim[~((lim > 0) & (lim < NO_EFFORT_LIMIT))] = np.inf
    return lim


#: a limit beyond this (rad) is no limit (URDF continuous joints, Pinocchio's +-max float)
UNBOUNDED = 1e10


def joint_stop_limits(robot, on: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lower, upper, iq), each (nv,): the position limits (rad or m) of each 1-DoF joint
    (nq = nv) of the robot's model, -inf / +inf where there is none (beyond 1e10, a joint of
    several coordinates, or every joint unless ``on``), and the joint's q index (-1 for a
    joint of several coordinates)."""
    model = robot.model
    lower, upper = np.full(robot.nv, -np.inf), np.full(robot.nv, np.inf)
    iq = np.full(robot.nv, -1, dtype=np.int64)
    for jm in model.joints[1:]:
        if jm.nq != jm.nv:
            continue
        for c in range(jm.nv):
            i = jm.idx_q + c
            iq[jm.idx_v + c] = i
            lo, hi = model.lowerPositionLimit[i], model.upperPositionLimit[i]
            if on and np.isfinite(lo) and abs(lo) < UNBOUNDED:
                lower[jm.idx_v + c] = lo
            if on and np.isfinite(hi) and abs(hi) < UNBOUNDED:
                upper[jm.idx_v + c] = hi
    return lower, upper, iq


def manifold_error(model: pin.Model, q_d: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(T, nv) the joint error q - q_d on the configuration manifold, ``pin.difference(model,
    q_d, q)`` per sample of the (T, nq) arrays (the plain difference when nq = nv)."""
    q, q_d = np.atleast_2d(q), np.atleast_2d(q_d)
    if model.nq == model.nv:
        return q - q_d
    return np.array([pin.difference(model, a, b) for a, b in zip(q_d, q)]).reshape(len(q), model.nv)
