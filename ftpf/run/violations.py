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
kept), ``"ignore"`` does nothing. The check reads the logged arrays, so both backends of the
closed loop give the same answer. With decimated logging (``simulation.log_every = N``) it
reads the logged ticks only: a violation shorter than N ticks can pass unseen, and a stop
comes at the first logged violating tick; the message says that the log was decimated.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..errors import ScenarioError
from ..model.dynamics import UNBOUNDED, effort_limit  # noqa: F401 - part of this module's API
from ..results import ARRAY_NAMES

__all__ = ["POLICIES", "check_policies", "effort_limit", "joint_limit_violation", "effort_violation",
           "tensile_contact", "apply"]

POLICIES = ("note", "stop", "ignore")
def check_policies(spec) -> None:
    """Raise :class:`ScenarioError` unless the policies of ``spec`` (a SimulationSpec) are known."""
    for name in ("joint_limits", "effort_limits", "tensile_contact"):
        value = getattr(spec, name)
        allowed = POLICIES + ("saturate",) if name == "effort_limits" else POLICIES
        if value not in allowed:
            raise ScenarioError(f"simulation.{name} = {value!r}", where="scenario [simulation]",
                                hint=f"use one of {allowed}")


def effort_violation(t: np.ndarray, tau: np.ndarray, limit: np.ndarray, saturated: bool = False):
    """(first tick, what happened there, a summary of the run) where a commanded torque tau
    (T, nv) exceeds +-limit; None if it never does. ``saturated``: the plant clipped it (said
    so in the sentences)."""
    if tau.size == 0 or not np.isfinite(limit).any():
        return None
    out = np.abs(np.nan_to_num(tau, nan=0.0)) > limit
    bad = out.any(axis=1)
    if not bad.any():
        return None
    i = int(np.argmax(bad))
    j = int(np.argmax(out[i]))
    count = int(bad.sum())
    verb, what = ("was saturated at", "saturated") if saturated else ("exceeded", "beyond the limits")
    first = f"the torque command of joint {j} {verb} its effort limit {limit[j]:.4g} N·m (u = {tau[i, j]:.4g})"
    return i, first, f"{first} at t = {t[i]:.4g} s; {count} tick{'s' * (count > 1)} {what}"


def joint_limit_violation(t: np.ndarray, q: np.ndarray, lower: np.ndarray, upper: np.ndarray):
    """(first tick, what happened there, a summary of the run) where q (T, nq) at times t
    leaves [lower, upper]; None if it never does. Bounds beyond :data:`~ftpf.model.dynamics.UNBOUNDED` are no limit."""
    bounded = np.isfinite(lower) & np.isfinite(upper) & (np.abs(lower) < UNBOUNDED) & (np.abs(upper) < UNBOUNDED)
    if q.size == 0 or not bounded.any():
        return None
    out = ((q < lower) | (q > upper)) & bounded
    bad = out.any(axis=1)
    if not bad.any():
        return None
    i = int(np.argmax(bad))
    j = int(np.argmax(out[i]))
    first = f"joint {j} left its position limits [{lower[j]:.4g}, {upper[j]:.4g}] rad (q = {q[i, j]:.4g})"
    count = int(bad.sum())
    return i, first, f"{first} at t = {t[i]:.4g} s; {count} tick{'s' * (count > 1)} out of the limits"


def tensile_contact(t: np.ndarray, f_c: np.ndarray):
    """(first tick, what happened there, a summary of the run) where a contact force f_c (T, k)
    at times t is negative (the robot pulls on the surface); None if it never is. Tick 0 (under
    zero torque, before the first command) and NaN (a stopped run's last row) are skipped."""
    if f_c.size == 0:
        return None
    neg = (np.nan_to_num(f_c, nan=0.0) < 0.0).any(axis=1)
    neg[0] = False
    if not neg.any():
        return None
    i = int(np.argmax(neg))
    last = int(len(neg) - 1 - np.argmax(neg[::-1]))
    why = "a unilateral contact would have separated"
    first = f"the contact became tensile (f_c = {np.nanmin(f_c[i]):.3g} < 0: {why})"
    count = int(neg.sum())
    return i, first, (f"the contact was tensile (f_c < 0: {why}) on {count} tick{'s' * (count > 1)} between "
                      f"t = {t[i]:.4g} s and {t[last]:.4g} s, min f_c = {np.nanmin(f_c[1:]):.3g}")


def apply(result, spec, model):
    """The result with the policies of ``spec`` applied (see the module docstring)."""
    checks = []
    if spec.joint_limits != "ignore":
        found = joint_limit_violation(result.t, result.q, model.lowerPositionLimit, model.upperPositionLimit)
        if found:
            checks.append((spec.joint_limits, found))
    if spec.effort_limits != "ignore":
        saturated = spec.effort_limits == "saturate"
        found = effort_violation(result.t, result.tau, effort_limit(model), saturated)
        if found:
            checks.append(("note" if saturated else spec.effort_limits, found))
    if spec.tensile_contact != "ignore":
        found = tensile_contact(result.t, result.f_c)
        if found:
            checks.append((spec.tensile_contact, found))
    stops = [found[:2] for policy, found in checks if policy == "stop"]
    if stops:
        i, sentence = min(stops)
        if result.success or i + 1 < len(result):  # before a failure the run had anyway
            arrays = {name: getattr(result, name)[:i + 1] for name in ARRAY_NAMES}
            return replace(result, **arrays, success=False,
                           message=f"stopped at t = {float(result.t[i]):.4f} s: {sentence}")
    notes = [found[2] for policy, found in checks if policy == "note"]
    if spec.log_every > 1:
        notes.append(f"logged one tick in {spec.log_every} (the validity checks read the logged ticks only)")
    if notes:
        return replace(result, message="; ".join([result.message] + notes))
    return result
