"""Physical validity of a finished run: what the rigid, bilateral plant lets happen that a
real arm would not.

* **Joint limits.** The plant does not enforce the model's position limits (Panda's, say).
  A run whose q leaves them is flagged.
* **Actuator effort limits.** The commanded torque beyond the model's effort limits (URDF
  ``effort``; 0 or above :data:`~ftpf.model.dynamics.NO_EFFORT_LIMIT` is no limit). With ``"saturate"`` the plant
  applies the clipped torque (``SimulatorParams.effort_limit``, before the fault acts) and the
  message says how often it did.
* **Tensile contact.** The contact is bilateral: the plant holds the tool on the surface
  whatever the sign of the force. With the convention of ``docs/conventions.md`` (f_c > 0
  pushes towards Phi > 0, the environment's side), f_c < 0 means the robot pulls on the
  surface, where a real contact would separate. The first sample is not checked: it is
  measured under zero torque, before the controller's first command.

``simulation.joint_limits``, ``simulation.effort_limits`` and ``simulation.tensile_contact``
choose what a violation does:
``"note"`` (default) appends a sentence to the run's message and keeps the run, ``"stop"``
ends the run at the first violating tick (``success`` false, the data up to that tick
kept, that tick's row last), ``"ignore"`` does nothing. Both backends of the closed loop feed
a :class:`Watch` every tick they make, before the log is decimated, so they give the same
answer, and with ``simulation.log_every = N`` a violation between two logged samples is seen
and stops the run at its own tick.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..errors import ScenarioError
from ..model.dynamics import UNBOUNDED, effort_limit  # noqa: F401 - part of this module's API
from ..results import ARRAY_NAMES

__all__ = ["POLICIES", "Watch", "stopped_message", "check_policies", "effort_limit", "joint_limit_violation",
           "effort_violation", "tensile_contact", "apply"]

POLICIES = ("note", "stop", "ignore")


def check_policies(spec) -> None:
    """Raise :class:`ScenarioError` unless the policies of ``spec`` (a SimulationSpec) are known."""
    for name in ("joint_limits", "effort_limits", "tensile_contact"):
        value = getattr(spec, name)
        allowed = POLICIES + ("saturate",) if name == "effort_limits" else POLICIES
        if value not in allowed:
            raise ScenarioError(f"simulation.{name} = {value!r}", where="scenario [simulation]",
                                hint=f"use one of {allowed}")


class _Found:
    """What one check saw over the ticks so far: the first violating tick (its time and
    sentence), how many ticks violated, the last one's time and the extreme value."""

    def __init__(self):
        self.tick, self.t, self.first = -1, 0.0, ""
        self.count, self.last_t, self.extreme = 0, 0.0, np.inf

    def see(self, i0, t, bad, first_of):
        """Count the violating rows ``bad`` (a boolean vector over the chunk's ticks i0, ...);
        ``first_of(row)`` says what happened at a row (called for the run's first only)."""
        if not bad.any():
            return
        rows = bad.nonzero()[0]
        if self.count == 0:
            self.tick, self.t, self.first = i0 + int(rows[0]), float(t[rows[0]]), first_of(int(rows[0]))
        self.count += rows.size
        self.last_t = float(t[rows[-1]])


class Watch:
    """The validity checks of a run on every tick, fed by the loop in chunks of consecutive
    ticks as it makes them (:meth:`see`), so that a decimated log (``simulation.log_every``)
    hides no violation; :func:`apply` runs one over a finished run's arrays. ``lower``,
    ``upper``: the position limits (beyond :data:`~ftpf.model.dynamics.UNBOUNDED`: none),
    ``limit``: the effort limits (inf: none), and each check's policy (:data:`POLICIES`;
    ``effort_limits`` also ``"saturate"``)."""

    def __init__(self, lower, upper, limit, *, joint_limits="note", effort_limits="note", tensile_contact="note",
                 log_every=1):
        self.bounded = np.isfinite(lower) & np.isfinite(upper) & (np.abs(lower) < UNBOUNDED) & (np.abs(upper) < UNBOUNDED)
        self.lower, self.upper, self.limit = lower, upper, limit
        self.policies = {"joint_limits": joint_limits, "effort_limits": effort_limits,
                         "tensile_contact": tensile_contact}
        self.log_every = log_every
        self.joints = joint_limits != "ignore" and bool(self.bounded.any())
        self.efforts = effort_limits != "ignore" and bool(np.isfinite(limit).any())
        self.tensile = tensile_contact != "ignore"
        self.found = {name: _Found() for name in self.policies}

    @classmethod
    def of(cls, spec, model) -> Watch:
        """The checks of a run of ``model`` (a ``pin.Model``) under ``spec`` (a SimulationSpec)."""
        return cls(model.lowerPositionLimit, model.upperPositionLimit, effort_limit(model),
                   joint_limits=spec.joint_limits, effort_limits=spec.effort_limits,
                   tensile_contact=spec.tensile_contact, log_every=spec.log_every)

    def _policy(self, name):
        policy = self.policies[name]
        return "note" if policy == "saturate" else policy

    def see(self, i0: int, t, q, tau, f_c):
        """Check ticks i0, i0 + 1, ... (rows of t (m,), q (m, nq), tau (m, nv), f_c (m, k));
        the first tick where a ``"stop"`` policy's check fails, and what happened there, or
        None."""
        stops = []
        if self.joints:
            out = ((q < self.lower) | (q > self.upper)) & self.bounded
            f = self.found["joint_limits"]
            before = f.count
            f.see(i0, t, out.any(axis=1), lambda r: self._joint_sentence(q[r], out[r]))
            if f.count > before and f.tick >= i0 and self._policy("joint_limits") == "stop":
                stops.append((f.tick, f.first))
        if self.efforts:
            out = np.abs(np.nan_to_num(tau, nan=0.0)) > self.limit
            f = self.found["effort_limits"]
            before = f.count
            f.see(i0, t, out.any(axis=1), lambda r: self._effort_sentence(tau[r], out[r]))
            if f.count > before and f.tick >= i0 and self._policy("effort_limits") == "stop":
                stops.append((f.tick, f.first))
        if self.tensile and f_c.size:
            fc = np.nan_to_num(f_c, nan=0.0)
            neg = (fc < 0.0).any(axis=1)
            if i0 == 0:
                neg[0] = False  # tick 0: measured under zero torque, before the first command
            f = self.found["tensile_contact"]
            before = f.count
            f.see(i0, t, neg, lambda r: (f"the contact became tensile (f_c = {np.nanmin(f_c[r]):.3g} < 0: "
                                         "a unilateral contact would have separated)"))
            if neg.any():
                f.extreme = min(f.extreme, float(fc[neg].min()))
            if f.count > before and f.tick >= i0 and self._policy("tensile_contact") == "stop":
                stops.append((f.tick, f.first))
        return min(stops) if stops else None

    def _joint_sentence(self, q, out):
        j = int(np.argmax(out))
        return (f"joint {j} left its position limits [{self.lower[j]:.4g}, {self.upper[j]:.4g}] rad "
                f"(q = {q[j]:.4g})")

    def _effort_sentence(self, tau, out):
        j = int(np.argmax(out))
        verb = "was saturated at" if self.policies["effort_limits"] == "saturate" else "exceeded"
        return f"the torque command of joint {j} {verb} its effort limit {self.limit[j]:.4g} N·m (u = {tau[j]:.4g})"

    def summaries(self) -> dict:
        """The sentence of each check that found something (by the setting's name)."""
        out = {}
        for name, f in self.found.items():
            if f.count == 0:
                continue
            ticks = f"{f.count} tick{'s' * (f.count > 1)}"
            if name == "joint_limits":
                out[name] = f"{f.first} at t = {f.t:.4g} s; {ticks} out of the limits"
            elif name == "effort_limits":
                what = "saturated" if self.policies["effort_limits"] == "saturate" else "beyond the limits"
                out[name] = f"{f.first} at t = {f.t:.4g} s; {ticks} {what}"
            else:
                out[name] = (f"the contact was tensile (f_c < 0: a unilateral contact would have separated) on "
                             f"{ticks} between t = {f.t:.4g} s and {f.last_t:.4g} s, min f_c = {f.extreme:.3g}")
        return out

    def finish(self, result):
        """The run's result with the notes of the checks whose policy is ``"note"`` (the loop
        has already stopped a run at a ``"stop"``)."""
        found = self.summaries()
        notes = [sentence for name, sentence in found.items() if self._policy(name) == "note"]
        if self.log_every > 1 and notes:
            notes.append(f"logged one tick in {self.log_every}; the checks saw every tick")
        if notes:
            return replace(result, message="; ".join([result.message] + notes))
        return result


def stopped_message(t: float, sentence: str) -> str:
    """The message of a run a ``"stop"`` policy ended at time t."""
    return f"stopped at t = {t:.4f} s: {sentence}"


def _only(name, t, lower, upper, limit, q=None, tau=None, f_c=None, **policy):
    """(first tick, what happened there, a summary of the run) of the one check ``name`` over
    whole arrays; None if it found nothing."""
    others = {n: "ignore" for n in ("joint_limits", "effort_limits", "tensile_contact") if n != name}
    w = Watch(lower, upper, limit, **{**others, **policy})
    m = len(t)
    none = np.empty((m, 0))
    w.see(0, t, none if q is None else q, none if tau is None else tau, none if f_c is None else f_c)
    f = w.found[name]
    return None if f.count == 0 else (f.tick, f.first, w.summaries()[name])


def joint_limit_violation(t: np.ndarray, q: np.ndarray, lower: np.ndarray, upper: np.ndarray):
    """(first tick, what happened there, a summary of the run) where q (T, nq) at times t
    leaves [lower, upper]; None if it never does. Bounds beyond :data:`~ftpf.model.dynamics.UNBOUNDED` are no limit."""
    if q.size == 0:
        return None
    return _only("joint_limits", t, lower, upper, np.full(0, np.inf), q=q)


def effort_violation(t: np.ndarray, tau: np.ndarray, limit: np.ndarray, saturated: bool = False):
    """(first tick, what happened there, a summary of the run) where a commanded torque tau
    (T, nv) exceeds +-limit; None if it never does. ``saturated``: the plant clipped it (said
    so in the sentences)."""
    if tau.size == 0:
        return None
    free = np.zeros(0)
    return _only("effort_limits", t, free, free, limit, tau=tau, effort_limits="saturate" if saturated else "note")


def tensile_contact(t: np.ndarray, f_c: np.ndarray):
    """(first tick, what happened there, a summary of the run) where a contact force f_c (T, k)
    at times t is negative (the robot pulls on the surface); None if it never is. Tick 0 (under
    zero torque, before the first command) and NaN (a stopped run's last row) are skipped."""
    if f_c.size == 0:
        return None
    free = np.zeros(0)
    return _only("tensile_contact", t, free, free, free, f_c=f_c)


def apply(result, spec, model):
    """The result with the policies of ``spec`` applied to its logged arrays (see the module
    docstring): for a run made without a :class:`Watch`, or a result changed afterwards."""
    w = Watch.of(spec, model)
    stop = w.see(0, result.t, result.q, result.tau, result.f_c)
    if stop:
        i, sentence = stop
        if result.success or i + 1 < len(result):  # before a failure the run had anyway
            arrays = {name: getattr(result, name)[:i + 1] for name in ARRAY_NAMES}
            return replace(result, **arrays, success=False, message=stopped_message(float(result.t[i]), sentence))
    return w.finish(result)
