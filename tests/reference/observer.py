"""Adaptive fault observer, eqs. (11)-(12), with the resolutions.

    dx1/dt = x2 + alpha1 (q - x1)
    dx2/dt = f(x_hat) + g(x_hat) (u + tau_ext - F_hat) + alpha2 (v - x2)
    dF_hat/dt = -Gamma_F g^T(x_hat) E2,     E2 = v - x2

``tau_ext = J^T lambda`` is the generalized contact force on the robot (docs/corrections.md). The model
``f, g`` is the rigid-body model of the observer's robot (``model="rigid"``: Pinocchio ABA and
CRBA at x_hat; the paper's (11) writes the true f, g) or the RBF net's f_hat, g_hat
(``model="nn"``). The adaptation gain is the paper's ``Gamma_F = alpha_F I``
(``gain="paper"``) or the ``Gamma_F = gamma_F M M^T`` (``gain="inertia"``), which makes
``dF_hat/dt = -gamma_F M(x1) E2`` and every direction obey s^2 + alpha2 s + gamma_F.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ftpf.dynamics import symmetric_from_upper
from ftpf.errors import ScenarioError

__all__ = ["ObserverParams", "ObserverData", "OBSERVER_GAINS", "OBSERVER_MODELS"]

OBSERVER_GAINS = ("paper", "inertia")
OBSERVER_MODELS = ("rigid", "nn")


@dataclass(frozen=True)
class ObserverParams:
    """Gains of the observer (Table 1 defaults; gamma_F = 56 ~ alpha2^2 / 4, docs/corrections.md).

    Attributes
    ----------
    alpha1, alpha2 : float
        Luenberger gains on q and v, 1/s.
    gain : str
        ``"paper"`` (Gamma_F = alpha_F I) or ``"inertia"`` (Gamma_F = gamma_F M M^T).
    alpha_F : float
        The paper's adaptation gain.
    gamma_F : float
        the inertia-scaled gain, 1/s^2.
    model : str
        ``"rigid"`` or ``"nn"``.
    """

    alpha1: float = 18.0
    alpha2: float = 15.0
    gain: str = "inertia"
    alpha_F: float = 0.05
    gamma_F: float = 56.0
    model: str = "rigid"

    def __post_init__(self):
        if self.gain not in OBSERVER_GAINS:
            raise ScenarioError(f"observer gain '{self.gain}'", where="observer",
                                hint=f"use one of {OBSERVER_GAINS}")
        if self.model not in OBSERVER_MODELS:
            raise ScenarioError(f"observer model '{self.model}'", where="observer",
                                hint=f"use one of {OBSERVER_MODELS}")

    def create_data(self, q0: np.ndarray, v0: np.ndarray) -> "ObserverData":
        return ObserverData(x1=np.array(q0, dtype=float), x2=np.array(v0, dtype=float),
                            F_hat=np.zeros(len(v0)))

    def update(self, data: "ObserverData", model: pin.Model, pdata: pin.Data, q, v, u, tau_ext,
               *, dt: float, f_hat=None, g_hat=None) -> None:
        """Explicit-Euler step of (11)-(12)."""
        x1, x2, F = data.x1, data.x2, data.F_hat
        E2 = v - x2
        drive = u + tau_ext - F
        if self.model == "rigid":
            acc = pin.aba(model, pdata, x1, x2, drive)
            if self.gain == "inertia":
                M = symmetric_from_upper(pin.crba(model, pdata, x1))
                dF = -self.gamma_F * (M @ E2)
            else:
                Minv = symmetric_from_upper(pin.computeMinverse(model, pdata, x1))
                dF = -self.alpha_F * (Minv @ E2)
        else:
            acc = f_hat + g_hat * drive
            dF = -(self.gamma_F / g_hat if self.gain == "inertia" else self.alpha_F * g_hat) * E2
        dx1 = x2 + self.alpha1 * pin.difference(model, x1, q)
        data.x1 = pin.integrate(model, x1, dt * dx1)
        data.x2 = x2 + dt * (acc + self.alpha2 * E2)
        data.F_hat = F + dt * dF


@dataclass
class ObserverData:
    """Observer state: x1 (nq,), x2 (nv,), F_hat (nv,)."""

    x1: np.ndarray
    x2: np.ndarray
    F_hat: np.ndarray
