"""Contact models of the plant's environment: the one implementation of their laws, which both
closed-loop backends call (the linear algebra around them is each plant's own).

The environment is a scalar Phi(q) with the sign convention of docs/conventions.md: the
surface's material lies where Phi > 0, so the penetration is delta = Phi(q) and its rate
delta_dot = J_Phi v; f_c >= 0 is the force the robot exerts along +grad Phi and the
generalized force of the surface on the robot is -J_Phi^T f_c. Three models
(``environment.contact``):

``bilateral``
    The paper's rigid constraint Phi(q) = 0 (KKT with Baumgarte stabilisation): the surface
    holds the tool on it and pulls as readily as it pushes (f_c < 0 is the robot pulling).
``unilateral``
    Rigid and complementary, 0 <= f_c ⟂ Phi <= 0. In contact the constraint is the bilateral
    one; when its multiplier would be tensile (f_c < 0, evaluated at the start of a plant step
    under the held torque) the contact separates and the tool flies free (f_c = 0). In flight
    a plant step that ends with Phi >= 0 while approaching (J v > 0) is an impact: the
    velocity jumps by v+ = v- - M^-1 J^T Lambda, with Lambda from J M^-1 J^T Lambda = J v-
    scaled so that J v+ = -e J v- (Newton's restitution e, ``environment.restitution``; 0 is
    plastic) while the other active rows (joint locks) keep J v+ = 0. An impact slower than
    :data:`BOUNCE_VELOCITY`, or of a row already penetrated at the step's start, is plastic
    (:func:`restitution_at`). Lambda_0 > 0 is the
    impulse (N·s for a normalised Phi) the robot exerts on the surface, logged with its time.
    A plastic impact, or one slower than :data:`BOUNCE_VELOCITY`, ends in contact; a bounce
    flies on. The kinetic energy an impact takes is (1 - e^2) (J v-)^2 / (2 J M^-1 J^T)
    (one row).
``compliant``
    No constraint: a normal force from the penetration, f_c = max(0, f(delta, delta_dot)) for
    delta > 0 and 0 otherwise, with ``environment.compliance``

    * ``linear`` (Kelvin-Voigt): f = k delta + d delta_dot (k ``stiffness`` N/m, d
      ``damping`` N·s/m); clipped at 0, so the surface never pulls while the tool leaves it;
    * ``hunt_crossley``: f = k delta (1 + c delta_dot) (c ``dissipation``, s/m, Drake's
      parameterisation of Hunt and Crossley's law with exponent 1: the damping grows with the
      penetration, so the force starts at 0 on impact instead of jumping to d delta_dot).

    At rest under a force f the penetration is f / k. The controllers still assume the rigid
    surface: a model mismatch on purpose.

    **A surface that retracts** (``environment.retract_depth``, compliant only): from
    ``retract_at`` the surface moves away along -grad Phi by ``retract_depth`` (units of Phi)
    over ``retract_ramp`` s, stays there ``retract_hold`` s, and returns over ``retract_back``
    s (:func:`surface_offset`). The penetration is then delta = Phi(q) - s(t) and its rate
    J v - s'(t). A tool that presses on it loses contact, and meets it again as it returns.

For a joint-space Phi (the paper's Phi_A, Phi_B) "N/m" reads N per unit of Phi.

**Joint stops** (``simulation.joint_stops``): each 1-DoF joint's position limits of the model
(URDF ``lower``/``upper``; beyond 1e10 rad, as a continuous joint's, none) are hard stops with
the unilateral law: Phi = q_j - upper (or lower - q_j) <= 0, a stop row while the joint rests
on it and pushes (its multiplier compressive), released when it would pull, an impact with
``simulation.stop_restitution`` when the joint reaches it moving outwards. Impacts of the
surface and of stops in the same plant step are one velocity jump over all the rows.
"""

from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple

from .._kernels.jit import kernel
from .._kernels.linalg import chol_solve_to, cholesky_to, dot
from .config import COMPLIANCES, CONTACTS  # noqa: F401 - this module's API

__all__ = ["ContactKind", "ContactLaw", "CONTACTS", "COMPLIANCES", "BOUNCE_VELOCITY", "EVENT_KINDS",
           "MAX_EVENTS", "contact_law", "compliant_force", "surface_offset", "penetration", "restitution_at", "velocity_jump", "contact_summary"]


class ContactKind(IntEnum):
    BILATERAL = 0
    UNILATERAL = 1
    COMPLIANT = 2


#: m/s (unit of Phi per s, rad/s for a joint stop): an impact approaching slower than this is
#: plastic, so that a bouncing tool comes to rest in finitely many impacts (a discrete plant
#: cannot resolve bounces slower than what the push adds in a step, |a_n| h: 0.05 m/s covers
#: 50 m/s^2 at a 1 kHz plant; PhysX's bounce threshold is 0.2 m/s)
BOUNCE_VELOCITY = 0.05


#: what can happen to a contact (the compiled plant logs the index): the surface's separation,
#: impact, compliant touch-down; a joint stop's impact, release, and a stop the active rows
#: already hold (it adds no row; logged once per joint)
EVENT_KINDS = ("separation", "impact", "contact", "stop", "release", "blocked")
#: the most events a result lists (all are counted)
MAX_EVENTS = 64


class ContactLaw(NamedTuple):
    """The contact model as the kernels read it (every scalar a float but ``kind``)."""

    kind: int              # a ContactKind
    hunt_crossley: bool    # compliant: Hunt-Crossley instead of the linear spring-damper
    stiffness: float       # N/m
    damping: float         # N·s/m (linear)
    dissipation: float     # s/m (Hunt-Crossley)
    restitution: float     # unilateral impacts, in [0, 1]
    retract_at: float      # s, the compliant surface starts to retract
    retract_depth: float   # units of Phi (0: it never moves)
    retract_hold: float    # s, it stays retracted
    retract_ramp: float    # s, it moves away over this
    retract_back: float    # s, and comes back over this


def contact_law(kind: str = "bilateral", compliance: str = "linear", stiffness: float = 1e5, damping: float = 0.0,
                dissipation: float = 0.0, restitution: float = 0.0, retract=(0.0, 0.0, 0.0, 1.0, 1.0)) -> ContactLaw:
    """The :class:`ContactLaw` of the named model (``CONTACTS``, ``COMPLIANCES``); ``retract`` is
    (at, depth, hold, ramp, back) of a retracting compliant surface."""
    at, depth, hold, ramp, back = (float(x) for x in retract)
    return ContactLaw(int(ContactKind[kind.upper()]), compliance == "hunt_crossley", float(stiffness),
                      float(damping), float(dissipation), float(restitution), at, depth, hold, ramp, back)


@kernel
def surface_offset(law, t):
    """(s, s') at time t: how far the compliant surface has retracted (units of Phi, along
    -grad Phi) and its rate. A linear ramp out over ``retract_ramp`` from ``retract_at``, the
    hold, a linear ramp back over ``retract_back``; (0, 0) without a retraction."""
    depth, ramp = law.retract_depth, law.retract_ramp
    if depth == 0.0:
        return 0.0, 0.0
    x = t - law.retract_at
    if x < 0.0:
        return 0.0, 0.0
    if x < ramp:
        return depth * x / ramp, depth / ramp
    x -= ramp
    if x < law.retract_hold:
        return depth, 0.0
    x -= law.retract_hold
    back = law.retract_back
    if x < back:
        return depth * (1.0 - x / back), -depth / back
    return 0.0, 0.0


@kernel
def penetration(law, t, phi, Jv):
    """(delta, delta_dot) of the compliant surface at time t: Phi(q) - s(t) and J v - s'(t),
    with s the retraction (:func:`surface_offset`); Phi and J v themselves without one."""
    s, s_dot = surface_offset(law, t)
    return phi - s, Jv - s_dot


@kernel
def compliant_force(law, delta, delta_dot):
    """The compliant model's normal force f_c >= 0 at penetration ``delta`` and its rate."""
    if delta <= 0.0:
        return 0.0
    if law.hunt_crossley:
        f = law.stiffness * delta * (1.0 + law.dissipation * delta_dot)
    else:
        f = law.stiffness * delta + law.damping * delta_dot
    return max(f, 0.0)


@kernel
def restitution_at(e, approach, phi_before):
    """The restitution of an impact approaching at J v = ``approach`` > 0 of a row whose Phi
    was ``phi_before`` at the start of the plant step: ``e``; 0 below :data:`BOUNCE_VELOCITY`
    or when the row was already penetrated at the step's start (phi_before >= 0: a re-impact
    of a row chattering under a push, whose bounces a discrete plant cannot resolve; plastic,
    so the row is held and its Baumgarte term undoes the penetration)."""
    return e if (approach > BOUNCE_VELOCITY and phi_before < 0.0) else 0.0


@kernel
def velocity_jump(J, MinvJ, rhs, A, LA, lam, v):
    """The impulsive velocity change over the m rows of J (m, n), in place: v <- v - M^-1 J^T
    Lambda with J M^-1 J^T Lambda = rhs (m,), the caller's J v- scaled by 1 + e on an impacting
    row (so that J v+ = -e J v-) and by 1 on a held one (J v+ = 0: a lock's onset, an active
    row during an impact); M^-1 J^T by rows in MinvJ (m, n). Lambda, the impulses, into lam
    (m,); A and LA (m, m) are scratch. Both plants' impacts and lock projections."""
    m = J.shape[0]
    for r in range(m):
        for s in range(m):
            A[r, s] = dot(J[r], MinvJ[s])
    cholesky_to(A, LA)
    chol_solve_to(LA, rhs, lam)
    for r in range(m):
        for c in range(v.shape[0]):
            v[c] -= MinvJ[r, c] * lam[r]


def _plural(n: int, word: str) -> str:
    return f"{n} {word}{'s' * (n != 1)}"


def contact_summary(model: str, stops: bool, events, counts=None) -> tuple[dict, str]:
    """What a run's contact and joint stops did, for ``Result.contact`` and a sentence for its
    message: the model, the numbers of separations, impacts and stop impacts, the surface's
    total impulse (N·s) and the first :data:`MAX_EVENTS` events ``[t, kind, impulse, joint]``
    (joint -1 for the surface; ``events`` in time order, ``counts``: (separations, impacts,
    stop impacts, total impulse) when ``events`` holds only the first ones). Empty for the
    bilateral contact without stops."""
    if model == "bilateral" and not stops:
        return {}, ""
    events = [[float(t), str(kind), float(p), int(j)] for t, kind, p, j in events]
    if counts is None:
        counts = (sum(e[1] == "separation" for e in events), sum(e[1] == "impact" for e in events),
                  sum(e[1] == "stop" for e in events), sum(e[2] for e in events if e[1] == "impact"))
    separations, impacts, stop_impacts, impulse = int(counts[0]), int(counts[1]), int(counts[2]), float(counts[3])
    summary = {"model": model, "separations": separations, "impacts": impacts, "impulse": impulse,
               "stop_impacts": stop_impacts, "events": events[:MAX_EVENTS]}
    notes = []
    if model != "bilateral":
        first = next((e[0] for e in events if e[1] == "separation"), None)
        note = f"{model} contact: {_plural(separations, 'separation')}"
        if first is not None:
            note += f" (the first at t = {first:.4g} s)"
        if model == "unilateral":
            note += f", {_plural(impacts, 'impact')} ({impulse:.3g} N·s in all)"
        notes.append(note)
    if stops:
        first = next((e for e in events if e[1] == "stop"), None)
        note = f"joint stops: {_plural(stop_impacts, 'impact')}"
        if first is not None:
            note += f" (the first of joint {first[3]} at t = {first[0]:.4g} s)"
        blocked = sorted({e[3] for e in events if e[1] == "blocked"})
        if blocked:
            note += f"; the stops of joints {blocked} added no row (the active constraints hold them)"
        notes.append(note)
    return summary, "; ".join(notes)
