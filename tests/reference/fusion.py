"""Position-force deviation fusion m_a (the definition after eq. (3)) and its derivative (5).

``m_a = k_deq de + k_eq e + k_tau * integral``, with ``e = q - q_d``, ``de = v - v_d`` and

* ``force_integral="joint"`` (the paper): the integral of the joint-space torque error
  ``e_tau = J^T (f - f_d)``, an n-vector;
* ``force_integral="scalar"`` (docs/corrections.md): ``J^T(q) I_f`` with ``I_f`` the integral of the
  k-vector ``f - f_d``, which keeps the integral action normal to the constraint.

``f`` is the force the law sees: the measured ``f_c = -lambda`` with ``contact_sign="physical"``
(docs/corrections.md), or ``lambda = -f_c`` with ``contact_sign="literal"`` (the paper's eq. (1) read
literally, which makes the force channel positive feedback). ``tau_d = J^T f_d``.

The derivative (5): ``dm_a/dt = k_deq a + v`` with ``v = -k_deq a_d + k_eq de + k_tau e_tau``
(+ ``k_tau Jdot^T I_f`` for the scalar integral).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ftpf.errors import ScenarioError

__all__ = ["FusionParams", "FusionData", "FORCE_INTEGRALS", "CONTACT_SIGNS"]

FORCE_INTEGRALS = ("joint", "scalar")
CONTACT_SIGNS = ("physical", "literal")


def _gain(x, nv: int, name: str) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(x, dtype=float), (nv,)).copy() if np.ndim(x) == 0 else \
        np.asarray(x, dtype=float).copy()
    if arr.shape != (nv,) or not np.all(np.isfinite(arr)):
        raise ScenarioError(f"gain {name} = {x!r} must be a finite scalar or {nv} values",
                            where="fusion gains", hint="a scalar broadcasts to every joint")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class FusionParams:
    """Gains and switches of m_a.

    Attributes
    ----------
    nv, k : int
        Number of joints and of constraint rows.
    k_deq, k_eq, k_tau : ndarray (nv,)
        Velocity, position and force-integral gains (scalars broadcast), s, 1, s/kg-ish.
    force_integral : str
        ``"joint"`` (paper) or ``"scalar"`` (docs/corrections.md fix).
    contact_sign : str
        ``"physical"`` (docs/corrections.md fix: f = f_c) or ``"literal"`` (f = lambda).
    """

    nv: int
    k: int
    k_deq: np.ndarray
    k_eq: np.ndarray
    k_tau: np.ndarray
    force_integral: str = "scalar"
    contact_sign: str = "physical"

    @classmethod
    def make(cls, nv: int, k: int, *, k_deq, k_eq, k_tau, force_integral="scalar",
             contact_sign="physical") -> "FusionParams":
        if force_integral not in FORCE_INTEGRALS:
            raise ScenarioError(f"force_integral '{force_integral}'", where="fusion",
                                hint=f"use one of {FORCE_INTEGRALS}")
        if contact_sign not in CONTACT_SIGNS:
            raise ScenarioError(f"contact_sign '{contact_sign}'", where="fusion",
                                hint=f"use one of {CONTACT_SIGNS}")
        return cls(nv, k, _gain(k_deq, nv, "k_deq"), _gain(k_eq, nv, "k_eq"), _gain(k_tau, nv, "k_tau"),
                   force_integral, contact_sign)

    def create_data(self) -> "FusionData":
        return FusionData(I=np.zeros(self.nv if self.force_integral == "joint" else self.k))

    def seen_force(self, f_c: np.ndarray) -> np.ndarray:
        """The force the law uses: f_c (physical) or lambda = -f_c (literal)."""
        return f_c if self.contact_sign == "physical" else -f_c

    def deviation(self, data: "FusionData", e, de, J) -> np.ndarray:
        """m_a, shape (nv,)."""
        motion, force = self.deviation_parts(data, e, de, J)
        return motion + force

    def deviation_parts(self, data: "FusionData", e, de, J) -> tuple[np.ndarray, np.ndarray]:
        """m_a split into its motion part ``k_deq de + k_eq e`` (a velocity-like vector) and its
        force part ``k_tau * integral`` (a torque-like covector); they transform differently
        under a change of coordinates (the controller's inertia scaling)."""
        integral = data.I if self.force_integral == "joint" else J.T @ data.I
        return self.k_deq * de + self.k_eq * e, self.k_tau * integral

    def torque_error(self, J, f_c, f_d) -> np.ndarray:
        """e_tau = J^T (f - f_d), shape (nv,)."""
        return J.T @ (self.seen_force(f_c) - f_d)

    def v_term(self, data: "FusionData", a_d, de, e_tau, Jdot) -> np.ndarray:
        """v of eq. (5), shape (nv,)."""
        motion, force = self.v_term_parts(data, a_d, de, e_tau, Jdot)
        return motion + force

    def v_term_parts(self, data: "FusionData", a_d, de, e_tau, Jdot) -> tuple[np.ndarray, np.ndarray]:
        """v split as :meth:`deviation_parts`: ``-k_deq a_d + k_eq de`` and ``k_tau e_tau``
        (+ ``k_tau Jdot^T I_f`` for the scalar integral)."""
        force = self.k_tau * e_tau
        if self.force_integral == "scalar":
            force = force + self.k_tau * (Jdot.T @ data.I)
        return -self.k_deq * a_d + self.k_eq * de, force

    def integral_rate(self, J, f_c, f_d) -> np.ndarray:
        """d/dt of the integral state: e_tau (joint) or f - f_d (scalar)."""
        df = self.seen_force(f_c) - f_d
        return J.T @ df if self.force_integral == "joint" else df


@dataclass
class FusionData:
    """The force-integral state: (nv,) for the joint form, (k,) for the scalar form."""

    I: np.ndarray
