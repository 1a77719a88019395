"""The plant's settings: the integrator, the constraint stabilisation, friction, the contact
model and the joint stops (:class:`SimulatorParams`), with their checks.

Configuration apart from implementation: this module imports neither Pinocchio nor numba, so
the scenario schema reads it without loading any kernel; :mod:`ftpf.plant.simulator` and
:mod:`ftpf.plant.contact` re-export what they use of it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import SimulationError

__all__ = ["INTEGRATORS", "CONTACTS", "COMPLIANCES", "SimulatorParams"]


INTEGRATORS = ("rk4", "euler")
CONTACTS = ("bilateral", "unilateral", "compliant")
COMPLIANCES = ("linear", "hunt_crossley")


@dataclass(frozen=True)
class SimulatorParams:
    """Settings of the plant integration.

    Attributes
    ----------
    dt : float
        Plant step, s.
    integrator : str
        ``"rk4"`` (classical Runge-Kutta on the configuration manifold) or ``"euler"``
        (semi-implicit: v first, then q with the new v).
    baumgarte_alpha, baumgarte_beta : float
        Constraint stabilisation gains, 1/s: Phi'' + 2 alpha Phi' + beta^2 Phi = 0.
    rank_tol : float
        J_Phi is rank deficient (Assumption 2 broken) when its smallest singular value is below
        ``rank_tol * max(1, largest)``.
    gravity : tuple of 3 floats or None
        Override of the model's gravity, m/s^2 (None keeps the URDF/Pinocchio default).
    effort_limit : tuple
        N·m per joint: the actuators saturate the commanded torque at +-effort_limit before
        the fault acts (empty: no saturation).
    viscous_friction, coulomb_friction : float or tuple
        Joint friction b (N·m·s/rad) and F_c (N·m), a scalar or one per joint (0: none), with
        ``friction_velocity`` v_s (rad/s) the scale of the smooth Coulomb term
        (:mod:`ftpf.plant.friction`).
    contact : str
        The environment's contact model (:mod:`ftpf.plant.contact`): ``"bilateral"`` (the paper's
        rigid constraint), ``"unilateral"`` (rigid, complementary, impacts with
        ``restitution`` in [0, 1]) or ``"compliant"`` (``compliance`` ``"linear"``: k delta +
        d delta_dot with ``stiffness`` k N/m and ``damping`` d N·s/m; ``"hunt_crossley"``: k
        delta (1 + c delta_dot) with ``dissipation`` c s/m).
    joint_stops : bool
        The model's position limits as hard stops (the unilateral law, impacts with
        ``stop_restitution``; :mod:`ftpf.plant.contact`).
    retract_at, retract_depth, retract_hold, retract_ramp, retract_back : float
        A compliant surface that retracts (:func:`ftpf.plant.contact.surface_offset`): from
        ``retract_at`` s it moves ``retract_depth`` (units of Phi; 0: never) away over
        ``retract_ramp`` s, stays ``retract_hold`` s, and returns over ``retract_back`` s.
    """

    dt: float = 1e-3
    integrator: str = "rk4"
    baumgarte_alpha: float = 20.0
    baumgarte_beta: float = 20.0
    rank_tol: float = 1e-9
    gravity: tuple | None = None
    effort_limit: tuple = ()
    viscous_friction: float | tuple = 0.0
    coulomb_friction: float | tuple = 0.0
    friction_velocity: float = 0.01
    contact: str = "bilateral"
    compliance: str = "linear"
    stiffness: float = 1e5
    damping: float = 100.0
    dissipation: float = 1.0
    restitution: float = 0.0
    joint_stops: bool = False
    stop_restitution: float = 0.0
    retract_at: float = 0.0
    retract_depth: float = 0.0
    retract_hold: float = 0.0
    retract_ramp: float = 0.02
    retract_back: float = 0.5

    def __post_init__(self):
        if not (np.isfinite(self.dt) and self.dt > 0):
            raise SimulationError(f"dt = {self.dt} s must be finite and > 0", where="SimulatorParams",
                                  hint="e.g. 1e-3")
        if self.integrator not in INTEGRATORS:
            raise SimulationError(f"unknown integrator '{self.integrator}'", where="SimulatorParams",
                                  hint=f"use one of {INTEGRATORS}")
        for name in ("baumgarte_alpha", "baumgarte_beta", "rank_tol"):
            val = getattr(self, name)
            if not (np.isfinite(val) and val >= 0):
                raise SimulationError(f"{name} = {val} must be finite and >= 0", where="SimulatorParams",
                                      hint="Baumgarte gains are rates in 1/s")
        for name in ("viscous_friction", "coulomb_friction"):
            val = np.asarray(getattr(self, name), dtype=float)
            if not (np.all(np.isfinite(val)) and np.all(val >= 0)):
                raise SimulationError(f"{name} = {getattr(self, name)} must be finite and >= 0", where="SimulatorParams",
                                      hint="N·m·s/rad (viscous) or N·m (Coulomb), a scalar or one per joint")
        if not (np.isfinite(self.friction_velocity) and self.friction_velocity > 0):
            raise SimulationError(f"friction_velocity = {self.friction_velocity} rad/s must be finite and > 0",
                                  where="SimulatorParams", hint="e.g. 0.01")
        for name, allowed in (("contact", CONTACTS), ("compliance", COMPLIANCES)):
            if getattr(self, name) not in allowed:
                raise SimulationError(f"unknown {name} '{getattr(self, name)}'", where="SimulatorParams",
                                      hint=f"use one of {allowed}")
        for name, lo, hi, unit in (("stiffness", 0.0, np.inf, "N/m"), ("damping", 0.0, np.inf, "N·s/m"),
                                   ("dissipation", 0.0, np.inf, "s/m"), ("restitution", 0.0, 1.0, ""),
                                   ("stop_restitution", 0.0, 1.0, "")):
            val = getattr(self, name)
            if not (np.isfinite(val) and lo <= val <= hi and (name != "stiffness" or val > 0)):
                raise SimulationError(f"{name} = {val} {unit} is out of range", where="SimulatorParams",
                                      hint="stiffness > 0, damping and dissipation >= 0, restitution in [0, 1]")
        for name in ("retract_at", "retract_depth", "retract_hold", "retract_ramp", "retract_back"):
            val = getattr(self, name)
            if not (np.isfinite(val) and val >= 0.0 and (name not in ("retract_ramp", "retract_back") or val > 0.0)):
                raise SimulationError(f"{name} = {val} is out of range", where="SimulatorParams",
                                      hint="retract_at, retract_depth, retract_hold >= 0; retract_ramp, retract_back > 0 s")
        if self.retract_depth > 0.0 and self.contact != "compliant":
            raise SimulationError(f"a retracting surface (retract_depth = {self.retract_depth}) on the {self.contact} "
                                  "contact model", where="SimulatorParams",
                                  hint="contact = 'compliant': the surface that retracts is a compliant one")
        lim = np.asarray(self.effort_limit, dtype=float)
        if lim.size and not np.all(lim > 0):
            raise SimulationError(f"effort_limit = {self.effort_limit} must be > 0 N·m for every joint",
                                  where="SimulatorParams", hint="leave it empty for no saturation")
