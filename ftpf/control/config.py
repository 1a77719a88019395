"""The controllers' settings: the gains and switches of the ADP controller and of its parts
(observer, critic, RBF identifier, the ftc mode's model-error identifier) and of the robust
hybrid baseline, with their checks and Table 1's defaults.

Configuration apart from implementation: this module imports neither Pinocchio nor numba, so
the scenario schema (:mod:`ftpf.scenario.schema`) reads it without loading any kernel. Each
implementation module re-exports its own settings (``ftpf.control.critic.CriticParams`` is
this module's), and the ``create_data`` / ``constants`` methods, which make the records the
kernels read, import their module when first called.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from ..errors import ScenarioError
from ..settings.fields import Checked, check_array, choice, count, internal, nonnegative, numbers, positive, setting

if TYPE_CHECKING:  # the records the kernels read, named in annotations only
    from .critic import CriticConstants, CriticData
    from .identifier import IdentifierConstants, IdentifierData
    from .observer import ObserverConstants, ObserverData
    from .regressor import RegressorConstants, RegressorData

__all__ = ["OBSERVER_GAINS", "OBSERVER_MODELS", "ObserverParams", "CriticParams", "G_MODES", "IdentifierParams",
           "RegressorParams", "ADPSwitches", "MOTION_FF", "CRITIC_COSTS", "MODEL_ERRORS", "MODES", "switches_for_mode",
           "GAIN_SCALINGS", "ADPParams", "BaselineParams"]


OBSERVER_GAINS = ("paper", "inertia")

OBSERVER_MODELS = ("rigid", "nn")

@dataclass(frozen=True)
class ObserverParams(Checked):
    """Gains of the observer (Table 1 defaults; gamma_F = 56 ~ alpha2^2 / 4), checked when made
    (:class:`~ftpf.settings.fields.Checked`: a ScenarioError names ``ObserverParams.<field>``).

    Attributes
    ----------
    alpha1, alpha2 : float
        Luenberger gains on q and v, 1/s.
    gain : str
        ``"paper"`` (Gamma_F = alpha_F I) or ``"inertia"`` (Gamma_F = gamma_F M M^T).
    alpha_F : float
        The paper's adaptation gain.
    gamma_F : float
        The inertia-scaled gain, 1/s^2.
    model : str
        ``"rigid"`` or ``"nn"``.
    """

    alpha1: float = positive(18.0)  # 1/s
    alpha2: float = positive(15.0)  # 1/s
    gain: str = choice("inertia", OBSERVER_GAINS)  # paper | inertia
    alpha_F: float = nonnegative(0.05)  # the paper's adaptation gain
    gamma_F: float = positive(56.0)  # 1/s^2
    model: str = choice("rigid", OBSERVER_MODELS)  # rigid | nn

    def create_data(self, q0: np.ndarray, v0: np.ndarray) -> ObserverData:
        # deferred: the implementation (numba kernels) loads when a controller is built
        from .observer import ObserverData

        return ObserverData(x1=np.array(q0, dtype=float), x2=np.array(v0, dtype=float),
                            F_hat=np.zeros(len(v0)))

    def constants(self) -> ObserverConstants:
        # deferred: the implementation (numba kernels) loads when a controller is built
        from .observer import ObserverConstants

        return ObserverConstants(float(self.alpha1), float(self.alpha2), float(self.alpha_F),
                                 float(self.gamma_F), self.gain == "inertia", self.model == "rigid")


@dataclass(frozen=True)
class CriticParams(Checked):
    """Constants of the critic (Table 1 values as defaults), checked when made
    (:class:`~ftpf.settings.fields.Checked`; W0 has n(n+1)/2 values or none).

    Attributes
    ----------
    n : int
        Number of joints (size of m_a).
    Q, R : float
        Weights of m_a^T Q m_a and u^T R u in the cost (3), times the identity (1/unit^2).
    rho : float
        Weight of the fault estimate |F_hat|^2 in the cost.
    alpha_K : float
        Learning rate of (35).
    W0 : tuple of float
        Initial weights, length n(n+1)/2 (see :func:`initial_weights`).
    projection : bool
        Keep the eigenvalues of P(W) in [p_min, p_max] by zeroing the update that would push
        them out.
    p_min, p_max : float
        The eigenvalue band.
    normalised : bool
        The normalised gradient dW/dt = -alpha_K e_K h / (h^T h + eps |m|^4) instead of (35)'s
        -alpha_K e_K h. e_K and h are both quadratic in m when dm/dt is linear in it (the
        feedback cost), so the rate is the same for a tiny m as for a large one: alpha_K in 1/s.
    eps : float
        Its regularisation (dimensionless; it bounds the step where h vanishes for m != 0).
    """

    n: int = count()  # joints
    Q: float = positive(0.19)
    R: float = positive(0.34)
    rho: float = nonnegative(0.02)
    alpha_K: float = nonnegative(0.027)
    W0: tuple = numbers(())
    projection: bool = False
    p_min: float = positive(11.5)
    p_max: float = positive(200.0)
    normalised: bool = False
    eps: float = positive(1e-3)

    def __post_init__(self):
        super().__post_init__()
        # deferred: the implementation (numba kernels) loads when a controller is built
        from .critic import basis_size, initial_weights

        if self.W0:
            check_array(self.W0, "CriticParams.W0", size=basis_size(self.n))
        W0 = initial_weights(self.n, self.W0 if len(self.W0) else None)
        object.__setattr__(self, "W0", tuple(float(w) for w in W0))

    def create_data(self) -> CriticData:
        # deferred: the implementation (numba kernels) loads when a controller is built
        from .critic import CriticData

        return CriticData(W=np.array(self.W0), V=np.eye(self.n), w=np.zeros(self.n),
                          W_eig=np.full(len(self.W0), np.nan))

    def constants(self) -> CriticConstants:
        # deferred: the implementation (numba kernels) loads when a controller is built
        from .critic import CriticConstants

        return CriticConstants(float(self.Q), float(self.R), float(self.rho), float(self.alpha_K),
                               bool(self.projection), float(self.p_min), float(self.p_max), bool(self.normalised),
                               float(self.eps))


G_MODES = ("adapt", "frozen", "projected", "unit")

@dataclass(frozen=True)
class IdentifierParams(Checked):
    """Constants of the RBF nets, checked when made (:class:`~ftpf.settings.fields.Checked`).

    Attributes
    ----------
    nv : int
    centres : tuple of float
        RBF centres c_j, rad (default [-1, 0, 1]).
    width : float
        b, rad (Table 1: 1.5).
    alpha_f, alpha_g : float
        Learning rates of (22) and (23) (Table 1: 0.48, 2.3).
    g_mode : str
        ``"adapt"``, ``"frozen"`` or ``"projected"``.
    g_min, g_max : float
        The band of g_hat_i for ``"projected"``.
    W0 : float
        Initial value of every weight (Table 1: 1).
    """

    nv: int = count()  # joints
    centres: tuple = numbers((-1.0, 0.0, 1.0))  # rad
    width: float = positive(1.5)  # rad
    alpha_f: float = nonnegative(0.48)
    alpha_g: float = nonnegative(2.3)
    g_mode: str = choice("adapt", G_MODES)  # adapt | frozen | projected | unit
    g_min: float = positive(0.5)
    g_max: float = positive(10.0)
    W0: float = setting(1.0)

    def __post_init__(self):
        super().__post_init__()
        if not self.centres:
            raise ScenarioError(f"IdentifierParams.centres = {list(self.centres)!r} must be a non-empty list",
                                where="scenario", hint="the RBF centres, e.g. [-1, 0, 1] rad")

    def create_data(self) -> IdentifierData:
        # deferred: the implementation (numba kernels) loads when a controller is built
        from .identifier import IdentifierData

        shape = (self.nv, len(self.centres))
        return IdentifierData(Wf=np.full(shape, self.W0), Wg=np.full(shape, self.W0))

    def constants(self) -> IdentifierConstants:
        # deferred: the implementation (numba kernels) loads when a controller is built
        from .identifier import GMode, IdentifierConstants

        return IdentifierConstants(np.array(self.centres), float(self.width), float(self.alpha_f),
                                   float(self.alpha_g), int(GMode[self.g_mode.upper()]), float(self.g_min),
                                   float(self.g_max))


@dataclass(frozen=True)
class RegressorParams(Checked):
    """Settings of the identifier (see the module docstring), checked when made
    (:class:`~ftpf.settings.fields.Checked`).

    Attributes
    ----------
    enabled : bool
    t_start, t_warmup : float
        s: the fit starts at t_start (the start-up transient left out); detection is armed
        from t_warmup (the fit has converged).
    threshold : float
        N·m: a residual above it is a fault.
    p0 : float
        Prior variance of each scale delta_i (1: a 100 % standard deviation).
    alpha2, gamma_F : float
        The observer's gains, which set H.
    """

    enabled: bool = True
    t_start: float = nonnegative(0.5)  # s
    t_warmup: float = nonnegative(3.0)  # s
    threshold: float = nonnegative(0.25)  # N·m
    p0: float = nonnegative(1.0)  # prior variance of each delta_i
    alpha2: float = nonnegative(60.0)  # 1/s
    gamma_F: float = nonnegative(900.0)  # 1/s^2

    def __post_init__(self):
        super().__post_init__()
        if self.t_warmup < self.t_start:
            raise ScenarioError(f"t_warmup = {self.t_warmup} s is before t_start = {self.t_start} s",
                                where="model-error identifier", hint="the fit starts, then detection is armed")

    def create_data(self, nv: int) -> RegressorData:
        # deferred: the implementation (numba kernels) loads when a controller is built
        from .regressor import RegressorData

        return RegressorData(np.zeros(nv), self.p0 * np.eye(nv), np.zeros((nv, nv)), np.zeros((nv, nv)),
                             np.array([0.0, np.nan]), np.zeros(nv))

    def constants(self) -> RegressorConstants:
        # deferred: the implementation (numba kernels) loads when a controller is built
        from .regressor import RegressorConstants

        return RegressorConstants(bool(self.enabled), float(self.t_start), float(self.t_warmup), float(self.threshold),
                                  float(self.p0), float(self.alpha2), float(self.gamma_F))


@dataclass(frozen=True)
class ADPSwitches:
    """The corrections of docs/corrections.md, one switch each (values of the ``corrected`` mode first).

    Attributes
    ----------
    contact_sign : str
        docs/corrections.md#contact-sign: ``"physical"`` (e_tau = J^T(f_c - f_d), f_c = -lambda) or ``"literal"``.
    observer_gain : str
        docs/corrections.md#observer-gain: ``"inertia"`` (Gamma_F = gamma_F M M^T) or ``"paper"`` (alpha_F I).
    g_hat : str
        docs/corrections.md#g-hat: ``"frozen"``, ``"projected"`` or ``"adapt"`` (the paper's (23)).
    force_integral : str
        docs/corrections.md#force-integral: ``"scalar"`` (J^T int(f_c - f_d)) or ``"joint"`` (int e_tau).
    critic_band : bool
        docs/corrections.md#critic-band: keep eig P(W_K) in [p_min, p_max].
    observer_model : str
        docs/corrections.md#observer-model (not a correction of the corrected mode): ``"rigid"`` or ``"nn"``.
    fault_ff : bool
        Not in the paper: compensate the estimated fault, u += F_hat (docs/corrections.md#control-law);
        with ``motion_ff = "learned"`` the isolated estimate F_hat - H[Y] delta (the model error
        is then in the feedforward). The compensation of each joint is clipped at the model's
        effort limit: no actuator fault takes more torque than the actuator gives, and a seized
        joint, whose whole torque the observer reads as a fault, would otherwise wind it up.

    The switches of the ``ftc`` mode (docs/ftc.md), each off in the paper and corrected modes:

    motion_ff : str
        ``"none"``, ``"nominal"`` (u += the inverse dynamics of the controller's nominal model at
        (q, v, a_d)) or ``"learned"`` (the same with each body's parameters scaled by the model-error
        identifier's 1 + delta_i).
    contact_ff : bool
        u += J_Phi^T f_d, the torque that holds the desired contact force.
    fresh_force : bool
        Update the force integral with this tick's force sample before the torque (the paper's
        explicit Euler uses it one tick later).
    critic_cost : str
        ``"paper"`` (34) or ``"feedback"``: the cost on the feedback torque alone,
        e_K = Q |m|^2 + R |u_fb|^2 + W^T grad_sigma(m) k_deq g_hat u_fb, with a normalised
        gradient, whose residual vanishes at P(W*) = 2 sqrt(Q R) / k_deq I (docs/ftc.md#critic).
    model_error : str
        ``"none"`` or ``"regressor"``: the identifier of ``ftpf.control.regressor`` (the model error fitted
        before the fault, frozen at detection; the fault estimate isolated from it).
    feedback_projection : bool
        Project the motion part of the feedback with P_c = I - J^T Lam J M_hat^-1, so that it
        does not act on the contact force (measurement noise on q, v then stays out of f_c).
    observer_velocity : bool
        The motion feedback reads the observer's velocity x2 (its one-tick prediction from the
        model and the last measurement: a model-based filter of the measured v) instead of v:
        less velocity noise into the contact force, but x2 lags a fault step (off in ftc;
        docs/ftc.md#the-force-loop-and-measurement-noise).

    And three for the contact as it is (``ftpf.control.contact``, docs/contact.md#the-surface-as-it-is):

    integral_schedule : bool
        (ftc) The force integral's rate scaled by ``min(1, w_hat / w_i)``, w_hat
        the contact frequency measured from the force and the penetration and w_i
        ``ADPParams.integral_corner``: the force loop then stays stable on a soft, lightly
        damped surface.
    normal_damping : bool
        (corrected) Damp the motion normal to the contact, ``u -= J^T Lam_hat b J v``
        with the rate b of ``ADPParams.normal_damping`` scheduled on the measured stiffness:
        also stable there, keeping the force loop's speed, but the velocity noise goes into
        the force.
    flight_hold : bool
        (ftc) While the measured force is below ``ADPParams.contact_lost`` times f_d (the tool
        off the surface), where the force integral would only wind up, let it decay to 0 and
        damp the approach at ``ADPParams.flight_damping``. It needs ``contact_ff``: in the
        corrected mode the integral is the whole push, and without it the tool hovers off the
        surface.
    """

    contact_sign: str = "physical"
    observer_gain: str = "inertia"
    g_hat: str = "frozen"
    force_integral: str = "scalar"
    critic_band: bool = True
    observer_model: str = "rigid"
    fault_ff: bool = False
    motion_ff: str = "none"
    contact_ff: bool = False
    fresh_force: bool = False
    critic_cost: str = "paper"
    model_error: str = "none"
    feedback_projection: bool = False
    observer_velocity: bool = False
    integral_schedule: bool = False
    normal_damping: bool = True
    flight_hold: bool = False

    def __post_init__(self):
        for name, allowed in (("motion_ff", MOTION_FF), ("critic_cost", CRITIC_COSTS), ("model_error", MODEL_ERRORS)):
            if getattr(self, name) not in allowed:
                raise ScenarioError(f"switch {name} = {getattr(self, name)!r}", where="controller.switches",
                                    hint=f"use one of {allowed}")
        if self.motion_ff == "learned" and self.model_error != "regressor":
            raise ScenarioError("switch motion_ff = 'learned' without model_error = 'regressor'",
                                where="controller.switches", hint="the learned feedforward is the identifier's model")

MOTION_FF = ("none", "nominal", "learned")
CRITIC_COSTS = ("paper", "feedback")

MODEL_ERRORS = ("none", "regressor")

MODES = {
    "corrected": ADPSwitches(),
    "paper": ADPSwitches(contact_sign="literal", observer_gain="paper", g_hat="adapt",
                         force_integral="joint", critic_band=False, normal_damping=False),
    "ftc": ADPSwitches(g_hat="unit", fault_ff=True, motion_ff="learned", contact_ff=True, fresh_force=True,
                       critic_cost="feedback", model_error="regressor", feedback_projection=True, integral_schedule=True,
                       normal_damping=False, flight_hold=True),
}

def switches_for_mode(mode: str, **overrides) -> ADPSwitches:
    """The switches of ``mode`` with any of them overridden by keyword."""
    if mode not in MODES:
        raise ScenarioError(f"unknown mode '{mode}'", where="controller", hint=f"use one of {sorted(MODES)}")
    try:
        return replace(MODES[mode], **overrides)
    except TypeError:
        allowed = sorted(ADPSwitches.__dataclass_fields__)
        raise ScenarioError(f"unknown switch in {sorted(overrides)}", where="controller",
                            hint=f"switches are {allowed}") from None


#: How a controller's gains meet the robot's inertia: as joint torques, or through M_hat(q) / m_ref.
GAIN_SCALINGS = ("none", "inertia")

@dataclass(frozen=True)
class ADPParams(Checked):
    """Gains of the ADP controller: the scenario's ``[controller.adp]`` (Table 1 values,
    configuration A's fusion gains). The observer's, the critic's and the identifier's defaults
    are written once, in their own params (:class:`~ftpf.control.observer.ObserverParams`,
    :class:`~ftpf.control.critic.CriticParams`, :class:`~ftpf.control.identifier.IdentifierParams`); the ftc
    mode replaces some with ``[controller.ftc]`` (:class:`~ftpf.scenario.FtcSpec`).

    ``gain_scaling = "inertia"`` (docs/corrections.md#inertia-scaling): the law, the critic and
    the identifier work in coordinates z with ``dq = L^-T dz``, ``L L^T = M_hat(q) / m_ref``,
    in which every direction has the inertia ``m_ref``; the torque is ``u = L u_z``. Without
    it the paper's joint-independent gains make light distal links (wrist rolls, 1e-4 kg·m^2)
    far too stiff for a 1 kHz loop; the naive mapping ``u = M_hat u / m_ref`` is not passive
    (M_hat P(W) is not symmetric) and diverges on a 3-joint arm. ``regressor`` (the ftc mode's
    model-error identifier) and ``switches`` (the mode's) are set by the scenario builder.
    """

    # fusion gains: a scalar, or one value per joint (configuration B: 0.95, 3.34, 1.45)
    k_deq: float = positive(1.1, vector=True)  # s (velocity weight in m_a)
    k_eq: float = positive(6.4, vector=True)  # 1 (position weight in m_a)
    k_tau: float = nonnegative(4.1, vector=True)  # force-integral weight in m_a
    Q: float = positive(CriticParams.Q)  # cost weight on |m_a|^2
    R: float = positive(CriticParams.R)  # cost weight on |u|^2, 1/(N·m)^2
    rho: float = nonnegative(CriticParams.rho)  # cost weight on |F_hat|^2, 1/(N·m)^2
    alpha_K: float = nonnegative(CriticParams.alpha_K)  # critic learning rate
    W0: tuple = numbers(())  # initial critic weights, n(n+1)/2 values; () = the rule of
                             # ftpf.control.critic.initial_weights ([20, 25, 30] for n = 2)
    p_min: float = positive(CriticParams.p_min)  # eigenvalue band of P(W_K) (critic_band)
    p_max: float = positive(CriticParams.p_max)  # the band's upper edge
    critic_eps: float = positive(CriticParams.eps)  # regularisation of the feedback-cost
                             # gradient dW/dt = -alpha_K e_K h / (h^T h + critic_eps |m|^4)
    alpha1: float = positive(ObserverParams.alpha1)  # 1/s, observer gain on q
    alpha2: float = positive(ObserverParams.alpha2)  # 1/s, observer gain on v
    alpha_F: float = nonnegative(ObserverParams.alpha_F)  # paper's fault adaptation gain
    gamma_F: float = positive(ObserverParams.gamma_F)  # 1/s^2, inertia-scaled fault adaptation gain
                             # (docs/corrections.md#observer-gain)
    centres: tuple = numbers(IdentifierParams.centres)  # rad, RBF centres
    width: float = positive(IdentifierParams.width)  # rad, RBF width b
    alpha_f: float = nonnegative(IdentifierParams.alpha_f)  # RBF f learning rate
    alpha_g: float = nonnegative(IdentifierParams.alpha_g)  # RBF g learning rate
    g_min: float = positive(IdentifierParams.g_min)  # band of g_hat for g_hat = "projected"
    g_max: float = positive(IdentifierParams.g_max)  # the band's upper edge
    gain_scaling: str = choice("none", GAIN_SCALINGS)  # none | inertia: the law in inertia-normalised
                             # coordinates (docs/corrections.md#inertia-scaling)
    m_ref: float = positive(1.0 / 3.0)  # kg·m^2, the inertia whose loop gain the paper's gains set (the
                             # distal joint of the paper's arm, the lightest its gains handle at 1 kHz)
    integral_corner: float = nonnegative(240.0)  # Hz, w_i: the force integral runs at min(1, w_hat / w_i) of its
                             # rate on a surface of contact frequency w_hat (switch integral_schedule;
                             # ftpf.control.contact): K_I = 200 /s holds damping ratios above K_I / (2 w_i) = 0.067
    normal_damping: float = nonnegative(500.0)  # 1/s, the rate b of the normal damping (switch normal_damping):
                             # above the force integral's gain (200 /s in ftc mode)
    normal_damping_corner: float = nonnegative(100.0)  # Hz: the damping fades on surfaces whose contact
                             # frequency is above it (0: all of it on every surface)
    contact_lost: float = nonnegative(0.2)  # share of f_d below which the contact is lost: the force integral
                             # decays and the approach is damped (switch flight_hold)
    flight_damping: float = nonnegative(500.0)  # 1/s, the approach's damping off the surface: it comes back at
                             # f_d / (Lam_hat b_f)
    regressor: RegressorParams = internal(default_factory=RegressorParams)
    switches: ADPSwitches = internal(default_factory=ADPSwitches)


@dataclass(frozen=True)
class BaselineParams(Checked):
    """Gains of the robust hybrid baseline: the scenario's ``[controller.baseline]`` (tuned on
    the paper's 1 kg arm; docs/corrections.md#baseline). ``gain_scaling = "none"``: K_s and k_r
    are joint torques; ``"inertia"``: the feedback is mapped through ``M_hat(q) / m_ref``, so
    light distal joints (a wrist of 0.01 kg·m^2) are not driven far beyond what a 1 kHz loop
    can hold."""

    Lambda: float = positive(10.0)  # 1/s, sliding-surface slope
    K_s: float = nonnegative(20.0)  # N·m·s/rad, linear gain on s
    k_r: float = nonnegative(8.0)  # N·m, robust (sliding) gain (Table 1's epsilon_1 = 8)
    phi: float = positive(0.05)  # rad/s, boundary layer of sat(s / phi)
    k_i: float = nonnegative(50.0)  # 1/s, force-integral gain
    gain_scaling: str = choice("none", GAIN_SCALINGS)  # none | inertia: feedback through M_hat(q) / m_ref
    m_ref: float = positive(1.0)  # kg·m^2, the joint inertia K_s and k_r were tuned for
    integral_corner: float = nonnegative(60.0)  # Hz, w_i: the force integral runs at min(1, w_hat / w_i) of k_i
                             # on a surface of contact frequency w_hat (0: always all of it;
                             # ftpf.control.contact): damping ratios above k_i / (2 w_i) = 0.066
    normal_damping: float = nonnegative(0.0)  # 1/s, the normal damping's rate b (0: off): above k_i
    normal_damping_corner: float = nonnegative(100.0)  # Hz: it fades on surfaces whose contact frequency
                             # is above it (0: all of it on every surface)
    contact_lost: float = nonnegative(0.2)  # share of f_d below which the contact is lost: the force
                             # integral decays and the approach is damped (0: never)
    flight_damping: float = nonnegative(500.0)  # 1/s, the approach's damping off the surface: it comes
                             # back at f_d / (Lam_hat b_f)
