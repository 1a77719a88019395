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
    plastic) while the other active rows (joint locks) keep J v+ = 0. Lambda_0 > 0 is the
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

For a joint-space Phi (the paper's Phi_A, Phi_B) "N/m" reads N per unit of Phi.
"""

from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple

from .compiled.jit import inline_kernel

__all__ = ["ContactKind", "ContactLaw", "CONTACTS", "COMPLIANCES", "BOUNCE_VELOCITY", "EVENT_KINDS",
           "MAX_EVENTS", "contact_law", "compliant_force", "restitution_at", "contact_summary"]


class ContactKind(IntEnum):
    BILATERAL = 0
    UNILATERAL = 1
    COMPLIANT = 2


CONTACTS = ("bilateral", "unilateral", "compliant")
COMPLIANCES = ("linear", "hunt_crossley")
#: m/s (unit of Phi per s): an impact approaching slower than this is plastic, so that a
#: bouncing tool comes to rest in finitely many impacts
BOUNCE_VELOCITY = 1e-3


#: what can happen to a contact (the compiled plant logs the index)
EVENT_KINDS = ("separation", "impact", "contact")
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


def contact_law(kind: str = "bilateral", compliance: str = "linear", stiffness: float = 1e5, damping: float = 0.0,
                dissipation: float = 0.0, restitution: float = 0.0) -> ContactLaw:
    """The :class:`ContactLaw` of the named model (``CONTACTS``, ``COMPLIANCES``)."""
    return ContactLaw(int(ContactKind[kind.upper()]), compliance == "hunt_crossley", float(stiffness),
                      float(damping), float(dissipation), float(restitution))


@inline_kernel
def compliant_force(law, delta, delta_dot):
    """The compliant model's normal force f_c >= 0 at penetration ``delta`` and its rate."""
    if delta <= 0.0:
        return 0.0
    if law.hunt_crossley:
        f = law.stiffness * delta * (1.0 + law.dissipation * delta_dot)
    else:
        f = law.stiffness * delta + law.damping * delta_dot
    return max(f, 0.0)


@inline_kernel
def restitution_at(law, approach):
    """The restitution of an impact approaching at J v = ``approach`` > 0: the law's, or 0
    below :data:`BOUNCE_VELOCITY`."""
    return law.restitution if approach > BOUNCE_VELOCITY else 0.0


def contact_summary(model: str, events, counts=None) -> tuple[dict, str]:
    """What a run's contact did, for ``Result.contact`` and a sentence for its message: the
    model, the numbers of separations and impacts, the total impulse (N·s) and the first
    :data:`MAX_EVENTS` events ``[t, kind, impulse]`` (``events`` in time order; ``counts``:
    (separations, impacts, total impulse) when ``events`` holds only the first ones). Empty
    for the bilateral contact."""
    if model == "bilateral":
        return {}, ""
    events = [[float(t), str(kind), float(p)] for t, kind, p in events]
    if counts is None:
        counts = (sum(e[1] == "separation" for e in events), sum(e[1] == "impact" for e in events),
                  sum(e[2] for e in events))
    separations, impacts, impulse = int(counts[0]), int(counts[1]), float(counts[2])
    summary = {"model": model, "separations": separations, "impacts": impacts, "impulse": impulse,
               "events": events[:MAX_EVENTS]}
    first = next((e[0] for e in events if e[1] == "separation"), None)
    note = f"{model} contact: {separations} separation{'s' * (separations != 1)}"
    if first is not None:
        note += f" (the first at t = {first:.4g} s)"
    if model == "unilateral":
        note += f", {impacts} impact{'s' * (impacts != 1)} ({impulse:.3g} N·s in all)"
    return summary, note
