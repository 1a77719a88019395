"""Position-force deviation fusion m_a (the definition after eq. (3)) and its derivative (5).

``m_a = k_deq de + k_eq e + k_tau * integral``, with ``e = q - q_d``, ``de = v - v_d`` and

* ``force_integral="joint"`` (the paper): the integral of the joint-space torque error
  ``e_tau = J^T (f - f_d)``, an n-vector;
* ``force_integral="scalar"`` (docs/corrections.md#force-integral): ``J^T(q) I_f`` with ``I_f``
  the integral of the k-vector ``f - f_d``, which keeps the integral action normal to the
  constraint.

``f`` is the force the law sees: the measured ``f_c = -lambda`` with ``contact_sign="physical"``
(docs/corrections.md#contact-sign), or ``lambda = -f_c`` with ``contact_sign="literal"`` (the
paper's eq. (1) read literally, which makes the force channel positive feedback).

The derivative (5): ``dm_a/dt = k_deq a + v`` with ``v = -k_deq a_d + k_eq de + k_tau e_tau``
(+ ``k_tau Jdot^T I_f`` for the scalar integral).

:class:`FusionParams` holds the validated settings; the kernels below take its
:meth:`FusionParams.constants` record and write into arrays the caller owns (they allocate
nothing, so the compiled loop and the Python controller call the same code). ``J`` is the
(k, nv) constraint Jacobian, the force vectors have k entries.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .._kernels.jit import kernel
from ..errors import ScenarioError

__all__ = ["FusionParams", "FusionData", "FusionConstants", "FORCE_INTEGRALS", "CONTACT_SIGNS",
           "deviation_parts", "torque_error", "contact_torque", "v_term_parts", "integrate_force"]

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


class FusionConstants(NamedTuple):
    """The record the kernels read (see :class:`FusionParams`)."""

    k_deq: np.ndarray       # (nv,)
    k_eq: np.ndarray        # (nv,)
    k_tau: np.ndarray       # (nv,)
    scalar_integral: bool   # force_integral == "scalar"
    physical_sign: bool     # contact_sign == "physical"


class FusionData(NamedTuple):
    """The force-integral state: (nv,) for the joint form, (k,) for the scalar form."""

    I: np.ndarray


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
        ``"joint"`` (paper) or ``"scalar"`` (corrected).
    contact_sign : str
        ``"physical"`` (corrected: f = f_c) or ``"literal"`` (f = lambda).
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

    def create_data(self) -> FusionData:
        return FusionData(I=np.zeros(self.nv if self.force_integral == "joint" else self.k))

    def constants(self) -> FusionConstants:
        return FusionConstants(np.array(self.k_deq), np.array(self.k_eq), np.array(self.k_tau),
                               self.force_integral == "scalar", self.contact_sign == "physical")


@kernel
def _seen(params, f_c, r):
    """Row r of the force the law uses: f_c (physical) or lambda = -f_c (literal)."""
    return f_c[r] if params.physical_sign else -f_c[r]


@kernel
def deviation_parts(params, data, e, de, J, m_motion, m_force):
    """m_a split into its motion part ``k_deq de + k_eq e`` (a velocity-like vector) and its
    force part ``k_tau * integral`` (a torque-like covector), into m_motion and m_force (nv,);
    they transform differently under the controller's inertia scaling."""
    I = data.I
    for c in range(e.shape[0]):
        m_motion[c] = params.k_deq[c] * de[c] + params.k_eq[c] * e[c]
        if params.scalar_integral:
            s = 0.0
            for r in range(J.shape[0]):
                s += J[r, c] * I[r]
            m_force[c] = params.k_tau[c] * s
        else:
            m_force[c] = params.k_tau[c] * I[c]


@kernel
def torque_error(params, J, f_c, f_d, e_tau):
    """e_tau = J^T (f - f_d) into e_tau (nv,)."""
    for c in range(J.shape[1]):
        s = 0.0
        for r in range(J.shape[0]):
            s += J[r, c] * (_seen(params, f_c, r) - f_d[r])
        e_tau[c] = s


@kernel
def contact_torque(J, f_c, tau_ext):
    """tau_ext = J^T lambda = -J^T f_c, the generalized contact force on the robot (nv,)."""
    for c in range(J.shape[1]):
        s = 0.0
        for r in range(J.shape[0]):
            s += J[r, c] * f_c[r]
        tau_ext[c] = -s


@kernel
def v_term_parts(params, data, a_d, de, e_tau, Jdot, v_motion, v_force):
    """v of eq. (5) split as :func:`deviation_parts`: ``-k_deq a_d + k_eq de`` and
    ``k_tau e_tau`` (+ ``k_tau Jdot^T I_f`` for the scalar integral; Jdot (k, nv) is read only
    then)."""
    I = data.I
    for c in range(a_d.shape[0]):
        v_motion[c] = -params.k_deq[c] * a_d[c] + params.k_eq[c] * de[c]
        v_force[c] = params.k_tau[c] * e_tau[c]
        if params.scalar_integral:
            s = 0.0
            for r in range(Jdot.shape[0]):
                s += Jdot[r, c] * I[r]
            v_force[c] = v_force[c] + params.k_tau[c] * s


@kernel
def integrate_force(params, data, J, f_c, f_d, dt):
    """Explicit-Euler step of the integral state: d/dt = f - f_d (scalar) or e_tau (joint)."""
    I = data.I
    if params.scalar_integral:
        for r in range(J.shape[0]):
            I[r] += dt * (_seen(params, f_c, r) - f_d[r])
    else:
        for c in range(J.shape[1]):
            s = 0.0
            for r in range(J.shape[0]):
                s += J[r, c] * (_seen(params, f_c, r) - f_d[r])
            I[c] += dt * s
