"""References: desired joint trajectory q_d(t), v_d, a_d and desired contact force f_d(t).

A reference is constant once built and evaluated as ``ref.evaluate(t) -> RefSample``. The
paper's two (Sec. IV):

* :class:`PaperReferenceA`: q1d = sin 2t + 0.2 cos t, q2d = pi/3 (the elbow angle the wheel
  Phi_A fixes), f_d = 5;
* :class:`PaperReferenceB`: q1d = cos t + 0.5 sin 2t and q2d from the wall, in relative angles
  (docs/corrections.md#relative-angles): q2d = arccos((wall - l1 cos q1d) / l2) - q1d, f_d = 10 N; with
  ``relative=False`` the literal joint-space reading q2d = arccos((wall - l1 cos q1d) / l2).

Both satisfy Phi(q_d) = 0, J v_d = 0 and J a_d + Jdot v_d = 0 for their constraint.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ScenarioError

__all__ = ["RefSample", "Reference", "PaperReferenceA", "PaperReferenceB", "HoldReference",
           "PathSample", "LinePath", "CirclePath", "TaskSpaceReference",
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

    def grid(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(q_d (T, nq), v_d (T, nv), a_d (T, nv), f_d (T, k)) at every time of ``times``: the
        samples :meth:`evaluate` gives, for the compiled loop (subclasses vectorise it)."""
        samples = [self.evaluate(float(t)) for t in times]
        return (np.array([r.q_d for r in samples]), np.array([r.v_d for r in samples]),
                np.array([r.a_d for r in samples]), np.array([r.f_d for r in samples]).reshape(len(times), self.k))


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

    def _pack_grid(self, q1, q2):
        T = np.shape(q1[0])[0]
        out = [np.zeros((T, self.nv)) for _ in range(3)]
        for arr, x1, x2 in zip(out, q1, q2):
            arr[:, self.i], arr[:, self.j] = x1, x2
        return (*out, np.full((T, 1), self.f_d))


class PaperReferenceA(_PaperReference):
    """Configuration A: q1d = sin 2t + 0.2 cos t, q2d = ``elbow`` (pi/3), f_d = 5."""

    def __init__(self, nv: int = 2, *, f_d: float = 5.0, elbow: float = np.pi / 3, joints=(0, 1)):
        super().__init__(nv, f_d, joints)
        self.elbow = float(elbow)

    def evaluate(self, t: float) -> RefSample:
        return self._pack(_q1_a(t), (self.elbow, 0.0, 0.0))

    def grid(self, times):
        times = np.asarray(times, dtype=float)
        return self._pack_grid(_q1_a(times), (self.elbow, 0.0, 0.0))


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
        bad = np.abs(c) >= 1.0
        if np.any(bad):  # s may be an array of samples (grid)
            k = int(np.argmax(bad)) if np.ndim(bad) else 0
            s_bad, c_bad = np.ravel(s)[k], np.ravel(c)[k]
            raise ScenarioError(f"q1 = {s_bad:.4f} rad puts the wall x = {self.wall} out of reach "
                                f"(cos of the link-2 angle would be {c_bad:.4f})", where="PaperReferenceB",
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

    def grid(self, times):
        q1 = _q1_b(np.asarray(times, dtype=float))
        return self._pack_grid(q1, self.elbow_from(*q1))


class HoldReference(Reference):
    """Hold a configuration q_d (on the constraint) while pressing with f_d: v_d = a_d = 0."""

    def __init__(self, q_d, nv: int, *, f_d, k: int = 1):
        self.q_d = np.array(q_d, dtype=float)
        self.nq, self.nv, self.k = self.q_d.size, nv, k
        self.f_d = np.broadcast_to(np.asarray(f_d, dtype=float), (k,)).copy()

    def evaluate(self, t: float) -> RefSample:
        return RefSample(self.q_d.copy(), np.zeros(self.nv), np.zeros(self.nv), self.f_d.copy())

    def grid(self, times):
        T = len(times)
        return (np.tile(self.q_d, (T, 1)), np.zeros((T, self.nv)), np.zeros((T, self.nv)), np.tile(self.f_d, (T, 1)))


@dataclass(frozen=True)
class PathSample:
    """A desired tool position p (3,) and its first two time derivatives, m, m/s, m/s^2."""

    p: np.ndarray
    dp: np.ndarray
    ddp: np.ndarray


def path_samples(path, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """p, dp, ddp (T, 3) of ``path`` at ``times`` (T,): by its ``samples`` method when it has
    one (no object per sample), else one call per time."""
    times = np.asarray(times, dtype=float)
    if hasattr(path, "samples"):
        return tuple(np.ascontiguousarray(x, dtype=float) for x in path.samples(times))
    P, dP, ddP = (np.empty((len(times), 3)) for _ in range(3))
    for i, t in enumerate(times):
        s = path(float(t))
        P[i], dP[i], ddP[i] = s.p, s.dp, s.ddp
    return P, dP, ddP


class LinePath:
    """p(t) = centre + amplitude sin(omega t) u: a back-and-forth line through ``centre`` along
    the unit direction ``u`` (m, rad/s). On a plane when ``centre`` is and ``u`` is tangent."""

    def __init__(self, centre, direction, amplitude: float, omega: float):
        self.c = np.asarray(centre, dtype=float)
        u = np.asarray(direction, dtype=float)
        self.u = u / np.linalg.norm(u)
        self.A, self.w = float(amplitude), float(omega)

    def __call__(self, t: float) -> PathSample:
        P, dP, ddP = self.samples(np.array([float(t)]))
        return PathSample(P[0], dP[0], ddP[0])

    def samples(self, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """p, dp, ddp (T, 3) at ``times`` (T,), s."""
        wt = self.w * np.asarray(times, dtype=float)[:, None]
        s, c = np.sin(wt), np.cos(wt)
        return self.c + self.A * s * self.u, self.A * self.w * c * self.u, -self.A * self.w**2 * s * self.u


class CirclePath:
    """p(t) = centre + r (cos(omega t) e1 + sin(omega t) e2), e1, e2 orthonormal (m, rad/s)."""

    def __init__(self, centre, e1, e2, radius: float, omega: float):
        self.c = np.asarray(centre, dtype=float)
        self.e1 = np.asarray(e1, dtype=float) / np.linalg.norm(e1)
        e2 = np.asarray(e2, dtype=float)
        e2 = e2 - (e2 @ self.e1) * self.e1
        self.e2 = e2 / np.linalg.norm(e2)
        self.r, self.w = float(radius), float(omega)

    def __call__(self, t: float) -> PathSample:
        P, dP, ddP = self.samples(np.array([float(t)]))
        return PathSample(P[0], dP[0], ddP[0])

    def samples(self, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """p, dp, ddp (T, 3) at ``times`` (T,), s."""
        wt = self.w * np.asarray(times, dtype=float)[:, None]
        c, s = np.cos(wt), np.sin(wt)
        rw = self.r * self.w
        return (self.c + self.r * (c * self.e1 + s * self.e2), rw * (-s * self.e1 + c * self.e2),
                -rw * self.w * (c * self.e1 + s * self.e2))


#: IK convergence: position residual, m.
IK_TOL = 1e-12
#: Smallest singular value of the task Jacobian (relative) before the path counts as singular.
IK_SINGULAR = 1e-6
#: Singular values below this (relative to the largest) are directions the arm cannot move
#: (a planar arm's out-of-plane row): left out of the pseudo-inverse.
IK_RANK = 1e-9


def _singular_error(t: float, smin: float, q) -> ScenarioError:
    return ScenarioError(f"the reference passes through a singular configuration at t = {t:.4g} s "
                         f"(smallest task singular value {smin:.2e})",
                         where=f"task-space reference, q = {np.array2string(np.asarray(q), precision=3)}",
                         hint="move the path away from the workspace boundary or change the posture")


def _unreachable_error(target, t: float, dist: float, max_iter: int) -> ScenarioError:
    return ScenarioError(f"the path point {np.array2string(np.asarray(target), precision=4)} m at t = {t:.4g} s "
                         f"is not reachable (tool {dist:.3e} m away after {max_iter} steps)",
                         where="task-space reference", hint="shrink the path or move it closer to the base")


def _ik_unsupported(robot) -> str:
    """Why the IK kernel cannot solve for ``robot`` ('' when it can)."""
    # deferred: the IK kernel loads only for a task-space reference
    from ..model.chain import unsupported_joint

    return unsupported_joint(robot.model, continuous=True)


class TaskSpaceReference(Reference):
    """q_d(t), v_d, a_d from a tool path by inverse kinematics (docs/assemblies.md), consistent with the
    constraint: Phi(q_d) = 0, J v_d = 0, J a_d + Jdot v_d = 0 to round-off when the path lies
    on the surface.

    The task is the tool position (its rows the arm can move: a planar arm has two); the
    remaining freedom goes to a null-space posture ``q_posture``: q_d(t) is the IK solution
    reached by Gauss-Newton steps with a null-space pull towards the posture (``null_gain``
    of the projected step N (q_posture - q); the default 1 is the full step, which converges
    in two or three steps per sample where 0.5 took about twelve, to the same solution within
    the 1e-10 tolerance), continued along the path from the linear extrapolation of the last
    two samples. v_d and a_d are the differential-kinematics solutions ``J+ (dp)`` and
    ``J+ (ddp - Jdot v_d)`` plus the null-space part of the numerical derivative of q_d (so v_d
    follows dq_d/dt while J v_d = dp holds exactly). The whole path is solved on the control
    grid at construction by one kernel (:func:`ftpf.control.ik.solve_path`, on the chain model:
    1-DoF revolute, prismatic and continuous joints), with the Jacobians of the IK's last step
    reused for v_d and a_d: an unreachable point or a singular configuration fails before the
    run, saying where on the path, and :meth:`evaluate` and :meth:`grid` only look the samples
    up. The reference keeps q_d (nq), v_d and a_d (nv) per control tick and nothing else (the
    path's samples live only during the solve).

    ``path`` is a :class:`LinePath`, a :class:`CirclePath` or any callable ``path(t) ->
    PathSample``; one with a ``samples(times)`` method gives the whole grid at once.
    """

    def __init__(self, robot, path, *, duration: float, rate: float, q_posture, f_d, k: int = 1,
                 frame: str | None = None, null_gain: float = 1.0, max_iter: int = 100):
        self.robot, self.model = robot, robot.model
        self.nq, self.nv, self.k = robot.nq, robot.nv, k
        self.fid = robot.frame_id(frame or robot.tool_frame)
        self.path, self.rate = path, float(rate)
        self.f_d = np.broadcast_to(np.asarray(f_d, dtype=float), (k,)).copy()
        self.q_post = np.ascontiguousarray(q_posture, dtype=float)
        if self.q_post.shape != (self.nq,):
            raise ScenarioError(f"posture has {self.q_post.size} values, the robot has nq = {self.nq}",
                                where="task-space reference", hint="one angle per joint, rad")
        reason = _ik_unsupported(robot)
        if reason:
            raise ScenarioError(f"the IK of a task-space reference cannot solve for this robot: {reason}",
                                where="task-space reference", hint="use a joint-space reference (hold, paper_a, "
                                                                   "paper_b)")
        n = int(round(duration * rate)) + 1
        self._q = np.empty((n, self.nq))
        self._v = np.empty((n, self.nv))
        self._a = np.empty((n, self.nv))
        P, dP, ddP = path_samples(path, np.arange(n) / self.rate)
        self._solve(P, dP, ddP, null_gain, max_iter)

    def _solve(self, P, dP, ddP, null_gain, max_iter):
        # deferred: the IK kernel loads its kernels only for a task-space reference
        from ..model.chain import chain_arrays, chain_data
        from .ik import OK, SINGULAR, solve_path

        status, i, value = solve_path(chain_arrays(self.model, self.fid), chain_data(self.model.nv), P, dP, ddP,
                                      self.q_post, float(null_gain), int(max_iter), IK_TOL, self.rate, IK_RANK,
                                      IK_SINGULAR, self._q, self._v, self._a)
        if status == SINGULAR:
            raise _singular_error(i / self.rate, value, self._q[i])
        if status != OK:
            raise _unreachable_error(P[i], i / self.rate, value, max_iter)

    def _index(self, times) -> np.ndarray:
        t = np.atleast_1d(np.asarray(times, dtype=float))
        i = np.rint(t * self.rate).astype(np.int64)
        bad = (np.abs(i / self.rate - t) > 1e-9) | (i < 0) | (i >= len(self._q))
        if np.any(bad):
            raise ScenarioError(f"t = {t[np.argmax(bad)]} s is not on the reference's grid of {self.rate:g} Hz "
                                f"over [0, {(len(self._q) - 1) / self.rate:g}] s", where="task-space reference",
                                hint="evaluate at control ticks")
        return i

    def evaluate(self, t: float) -> RefSample:
        i = self._index(t)[0]
        return RefSample(self._q[i].copy(), self._v[i].copy(), self._a[i].copy(), self.f_d.copy())

    def grid(self, times):
        i = self._index(times)
        return self._q[i], self._v[i], self._a[i], np.broadcast_to(self.f_d, (len(i), self.k)).copy()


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
                             joint: int = 0, solve=None, model=None):
    """The paper-style initial state: q(0) = q_d(0) with ``joint`` (a velocity index) offset
    by ``offset`` rad along the constraint, v(0) the projection of v_d(0) onto the null space
    of J_Phi.

    ``solve(q) -> q`` puts a configuration back on the constraint (e.g. re-solving the elbow
    for the wall); None keeps q as offset (A: the offset joint does not enter Phi_A).
    ``model`` (a ``pin.Model``) applies the offset on the configuration manifold, as
    ``pin.integrate``: needed when nq != nv (a continuous joint's (cos, sin) stays on the unit
    circle); None adds it to ``q[joint]``.
    """
    r0 = reference.evaluate(0.0)
    q = r0.q_d.copy()
    if model is None:
        q[joint] += offset
    else:
        import pinocchio as pin

        dq = np.zeros(model.nv)
        dq[joint] = offset
        q = pin.integrate(model, q, dq)
    if solve is not None:
        q = solve(q)
    J = constraint.evaluate(data, q, np.zeros(reference.nv)).J
    v = r0.v_d - np.linalg.pinv(J) @ (J @ r0.v_d)
    return q, v
