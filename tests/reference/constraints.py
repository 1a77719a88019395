"""dJ/dt of a constraint by a central difference on the configuration manifold: the oracle of
the analytic ``Constraint.jacobian_derivative`` (ftpf.plant.constraints) and the one the
reference ADP law (tests/reference/adp.py) reads."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

#: The step of the central difference: its truncation error is O(h^2) |d^3 J|, its round-off
#: about eps |J| / h, both near 1e-10 for h = 1e-6 on arms of metre-long links.
STEP = 1e-6


def jacobian_derivative(constraint, data, model, q, v, h: float = STEP) -> np.ndarray:
    """(J(q (+) h v) - J(q (+) -h v)) / 2h, (k, nv)."""
    v = np.asarray(v, dtype=float)
    Jp = constraint.calc(data, pin.integrate(model, q, h * v), v).J
    Jm = constraint.calc(data, pin.integrate(model, q, -h * v), v).J
    return (Jp - Jm) / (2.0 * h)
