"""Joint friction of the plant: viscous and regularised Coulomb, the one implementation both
closed-loop backends call.

Each joint j opposes its motion with

    tau_f,j(v_j) = b_j v_j + F_c,j tanh(v_j / v_s)

(``b`` viscous, N·m·s/rad; ``F_c`` the Coulomb level, N·m; ``v_s`` the velocity scale of the
regularisation, rad/s: the Coulomb term reaches 76 % of F_c at v_s and 99.5 % at 3 v_s; a
smooth tanh instead of sign(v), so the dynamics stay Lipschitz and RK4 keeps its order, at the
price of no true stiction: a joint under a torque below F_c creeps at |v| ~ v_s tau / F_c). The
plant is ``M a + C v + G + tau_f(v) = u - F_a + J^T lambda``: friction is the plant's, the
controllers do not know it (a model mismatch, as the real arm's would be). The power it takes
out of the arm is ``v . tau_f(v) = sum_j (b_j v_j^2 + F_c,j v_j tanh(v_j / v_s)) >= 0``.

Settings: ``simulation.viscous_friction``, ``simulation.coulomb_friction`` (a scalar or one
value per joint; 0, the default, is none) and ``simulation.friction_velocity``.
"""

from __future__ import annotations

import math

import numpy as np

from .._kernels.jit import kernel
from ..settings.fields import check_array

__all__ = ["friction_table", "friction_torque", "friction_power"]


def friction_table(viscous, coulomb, velocity: float, nv: int, *, where: str = "SimulatorParams") -> np.ndarray:
    """The (3, nv) table the plant reads (rows b, F_c, v_s), or (0, nv) without friction.
    ``viscous`` and ``coulomb`` are a scalar or nv values, finite and >= 0, ``velocity`` > 0:
    checked with the messages of :class:`~ftpf.settings.fields.Checked`, naming
    ``<where>.viscous_friction``, ... (a ScenarioError)."""
    b = check_array(viscous, f"{where}.viscous_friction", size=nv, scalar=True, ge=0.0)
    fc = check_array(coulomb, f"{where}.coulomb_friction", size=nv, scalar=True, ge=0.0)
    velocity = float(check_array(velocity, f"{where}.friction_velocity", size=1, scalar=True, gt=0.0)[0])
    if not (np.any(b) or np.any(fc)):
        return np.zeros((0, nv))
    return np.ascontiguousarray(np.stack([b, fc, np.full(nv, float(velocity))]))


@kernel
def friction_torque(v, table, out):
    """tau_f(v) into ``out`` (nv,) and returned (zeros for an empty table)."""
    n = v.shape[0]
    if table.shape[0] == 0:
        for c in range(n):
            out[c] = 0.0
        return out
    for c in range(n):
        out[c] = table[0, c] * v[c] + table[1, c] * math.tanh(v[c] / table[2, c])
    return out


def friction_power(v: np.ndarray, table: np.ndarray) -> np.ndarray:
    """The power friction takes out of the arm, v . tau_f(v) (W), per sample of v (T, nv)."""
    v = np.atleast_2d(np.asarray(v, dtype=float))
    if table.shape[0] == 0:
        return np.zeros(len(v))
    return np.sum(table[0] * v**2 + table[1] * v * np.tanh(v / table[2]), axis=1)
