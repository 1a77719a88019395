"""References: desired joint trajectory q_d(t), v_d, a_d and desired contact force f_d(t).

A reference is constant once built and evaluated as ``ref.evaluate(t) -> RefSample``. The
paper's two (Sec. IV):

* :class:`PaperReferenceA`: q1d = sin 2t + 0.2 cos t, q2d = pi/3 (the elbow angle the wheel
  Phi_A fixes), f_d = 5;
* :class:`PaperReferenceB`: q1d = cos t + 0.5 sin 2t and q2d from the wall, in relative angles
  (SPEC 10 item 14): q2d = arccos((wall - l1 cos q1d) / l2) - q1d, f_d = 10 N; with
  ``relative=False`` the literal joint-space reading q2d = arccos((wall - l1 cos q1d) / l2).

Both satisfy Phi(q_d) = 0, J v_d = 0 and J a_d + Jdot v_d = 0 for their constraint.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ScenarioError

__all__ = ["RefSample", "Reference", "PaperReferenceA", "PaperReferenceB", "HoldReference",
           "consistent_initial_state", "project_onto_constraint"]


@dataclass(frozen=True)
class RefSample:
    """The reference at one instant: q_d (nq,), v_d (nv,), a_d (nv,), f_d (k,)."""

    q_d: np.ndarray
    v_d: np.ndarray
    a_d: np.ndarray
    f_d: np.ndarray


class Reference:
    """Base of references: ``nq``, ``nv``, ``k`` and ``evaluate(t)``."""

    nq: int
    nv: int
    k: int

    def evaluate(self, t: float) -> RefSample:
        raise NotImplementedError


def _q1_a(t):
    return (np.sin(2 * t) + 0.2 * np.cos(t), 2 * np.cos(2 * t) - 0.2 * np.sin(t),
            -4 * np.sin(2 * t) - 0.2 * np.cos(t))


def _q1_b(t):
    return (np.cos(t) + 0.5 * np.sin(2 * t), -np.sin(t) + np.cos(2 * t),
            -np.cos(t) - 2 * np.sin(2 * t))


class _PaperReference(Reference):
    def __init__(self, nv: int, f_d: float, joints):
        if nv < 2:
            raise ScenarioError(f"the paper's references need 2 joints, the robot has {nv}",
                                where="reference", hint="use a task-space reference for other arms")
        self.nq = self.nv = nv
        self.k = 1
        self.f_d = float(f_d)
        self.i, self.j = joints
        self._fd = np.array([self.f_d])

    def _pack(self, q1, q2):
        q, v, a = np.zeros(self.nv), np.zeros(self.nv), np.zeros(self.nv)
        q[self.i], v[self.i], a[self.i] = q1
        q[self.j], v[self.j], a[self.j] = q2
        return RefSample(q, v, a, self._fd.copy())


class PaperReferenceA(_PaperReference):
    """Configuration A: q1d = sin 2t + 0.2 cos t, q2d = ``elbow`` (pi/3), f_d = 5."""

    def __init__(self, nv: int = 2, *, f_d: float = 5.0, elbow: float = np.pi / 3, joints=(0, 1)):
        super().__init__(nv, f_d, joints)
        self.elbow = float(elbow)

    def evaluate(self, t: float) -> RefSample:
        return self._pack(_q1_a(t), (self.elbow, 0.0, 0.0))


class PaperReferenceB(_PaperReference):
    """Configuration B: q1d = cos t + 0.5 sin 2t, q2d on the wall x = ``wall``, f_d = 10 N."""

    def __init__(self, nv: int = 2, *, f_d: float = 10.0, l1: float = 1.0, l2: float = 1.0,
                 wall: float = 1.0, relative: bool = True, joints=(0, 1)):
        super().__init__(nv, f_d, joints)
        self.l1, self.l2, self.wall, self.relative = float(l1), float(l2), float(wall), relative

    def elbow_from(self, s: float, sd: float = 0.0, sdd: float = 0.0):
        """(q2, q2dot, q2ddot) that keep the tip on the wall for q1 = s (and its derivatives)."""
        l1, l2 = self.l1, self.l2
        c = (self.wall - l1 * np.cos(s)) / l2
        if abs(c) >= 1.0:
            raise ScenarioError(f"q1 = {s:.4f} rad puts the wall x = {self.wall} out of reach "
                                f"(cos of the link-2 angle would be {c:.4f})", where="PaperReferenceB",
                                hint="the wall must be within l1 + l2 of the base along the path")
        cd = l1 * np.sin(s) * sd / l2
        cdd = l1 * (np.cos(s) * sd**2 + np.sin(s) * sdd) / l2
        r = np.sqrt(1.0 - c * c)
        th, thd, thdd = np.arccos(c), -cd / r, -cdd / r - cd**2 * c / r**3
        if self.relative:
            return th - s, thd - sd, thdd - sdd
        return th, thd, thdd

    def evaluate(self, t: float) -> RefSample:
        q1 = _q1_b(t)
        return self._pack(q1, self.elbow_from(*q1))


class HoldReference(Reference):
    """Hold a configuration q_d (on the constraint) while pressing with f_d: v_d = a_d = 0."""

    def __init__(self, q_d, nv: int, *, f_d, k: int = 1):
        self.q_d = np.array(q_d, dtype=float)
        self.nq, self.nv, self.k = self.q_d.size, nv, k
        self.f_d = np.broadcast_to(np.asarray(f_d, dtype=float), (k,)).copy()

    def evaluate(self, t: float) -> RefSample:
        return RefSample(self.q_d.copy(), np.zeros(self.nv), np.zeros(self.nv), self.f_d.copy())


def project_onto_constraint(constraint, data, model, q, *, tol: float = 1e-12, max_iter: int = 50):
    """The configuration nearest to ``q`` (Gauss-Newton, minimum-norm steps) with Phi = 0."""
    import pinocchio as pin

    zero = np.zeros(model.nv)
    for _ in range(max_iter):
        val = constraint.evaluate(data, q, zero)
        if np.max(np.abs(val.phi)) < tol:
            return q
        q = pin.integrate(model, q, -np.linalg.pinv(val.J) @ val.phi)
    raise ScenarioError(f"could not put q = {np.array2string(q, precision=4)} on the constraint "
                        f"(|Phi| = {np.max(np.abs(val.phi)):.2e} after {max_iter} steps)",
                        where="initial state", hint="start closer to the surface")


def consistent_initial_state(reference: Reference, constraint, data, *, offset: float = 0.05,
                             joint: int = 0, solve=None):
    """The paper-style initial state: q(0) = q_d(0) with ``joint`` offset by ``offset`` rad
    along the constraint, v(0) the projection of v_d(0) onto the null space of J_Phi.

    ``solve(q) -> q`` puts a configuration back on the constraint (e.g. re-solving the elbow
    for the wall); None keeps q as offset (A: the offset joint does not enter Phi_A).
    """
    r0 = reference.evaluate(0.0)
    q = r0.q_d.copy()
    q[joint] += offset
    if solve is not None:
        q = solve(q)
    J = constraint.evaluate(data, q, np.zeros(reference.nv)).J
    v = r0.v_d - np.linalg.pinv(J) @ (J @ r0.v_d)
    return q, v
