"""Dynamics property checks of any robot, at random configurations.

These are the checks ``ftpf check`` prints and the property tests run on random kit chains:

* ``M symmetric``: CRBA's M equals the matrix built column by column from RNEA
  (M e_i = RNEA(q, 0, e_i) - G), which is symmetric only if the model is consistent;
* ``M positive definite``: smallest eigenvalue of M(q) > 0;
* ``RNEA = M a + C v + G`` with C from ``computeCoriolisMatrix`` and G from
  ``computeGeneralizedGravity``;
* ``Mdot - 2C skew``: Mdot by central finite differences along ``pin.integrate`` (Pinocchio has
  no direct Mdot), N = Mdot - 2C must satisfy N + N^T = 0;
* ``ABA inverts RNEA``: ABA(q, v, RNEA(q, v, a)) = a.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import DimensionError
from .dynamics import mass_matrix
from .robot import Robot

__all__ = ["CheckResult", "check_dynamics", "mass_matrix", "mass_matrix_derivative_fd",
           "format_checks", "RTOL_EXACT", "RTOL_FD", "FD_STEP"]

#: Relative tolerance for identities that hold to round-off (RNEA vs M a + C v + G, ...).
RTOL_EXACT = 1e-9
#: Relative tolerance for identities checked through a central difference of step FD_STEP:
#: truncation O(h^2) ~ 1e-12 plus round-off eps/h ~ 1e-10, with margin.
RTOL_FD = 1e-6
FD_STEP = 1e-6


@dataclass(frozen=True)
class CheckResult:
    """Outcome of one property check: the worst relative error over the samples."""

    name: str
    passed: bool
    worst: float
    tolerance: float
    detail: str = ""


def mass_matrix_derivative_fd(model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray,
                              h: float = FD_STEP) -> np.ndarray:
    """dM/dt along v by a central difference on the configuration manifold."""
    Mp = mass_matrix(model, data, pin.integrate(model, q, v * h))
    Mm = mass_matrix(model, data, pin.integrate(model, q, -v * h))
    return (Mp - Mm) / (2.0 * h)


def _rel(err: float, scale: float) -> float:
    return float(err / max(scale, 1e-12))


def check_dynamics(robot: Robot, *, samples: int = 5, seed: int = 0) -> list[CheckResult]:
    """Run the property checks at ``samples`` (>= 1) random states drawn from ``seed``."""
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 1:
        raise DimensionError(f"samples = {samples!r}: the checks need at least one state", where="check_dynamics",
                             hint="samples = 5 (ftpf check --samples 5)")
    model = robot.model
    data = model.createData()
    rng = np.random.default_rng(seed)
    worst = {"M symmetric": 0.0, "M positive definite": np.inf, "RNEA = M a + C v + G": 0.0,
             "Mdot - 2C skew": 0.0, "ABA inverts RNEA": 0.0}
    zero = np.zeros(model.nv)
    for _ in range(samples):
        q = robot.random_configuration(rng)
        v = rng.standard_normal(model.nv)
        a = rng.standard_normal(model.nv)
        M = mass_matrix(model, data, q)
        G = pin.computeGeneralizedGravity(model, data, q).copy()
        M_cols = np.column_stack([pin.rnea(model, data, q, zero, e) - G for e in np.eye(model.nv)])
        worst["M symmetric"] = max(worst["M symmetric"],
                                   _rel(np.abs(M_cols - M).max() + np.abs(M_cols - M_cols.T).max(),
                                        np.abs(M).max()))
        eig = np.linalg.eigvalsh(M)
        worst["M positive definite"] = min(worst["M positive definite"], eig[0] / eig[-1])
        C = pin.computeCoriolisMatrix(model, data, q, v).copy()
        tau = pin.rnea(model, data, q, v, a).copy()
        rhs = M @ a + C @ v + G
        worst["RNEA = M a + C v + G"] = max(worst["RNEA = M a + C v + G"], _rel(
            np.abs(tau - rhs).max(),
            np.abs(M @ a).max() + np.abs(C @ v).max() + np.abs(G).max()))
        Md = mass_matrix_derivative_fd(model, data, q, v)
        N = Md - 2.0 * C
        # Scale |M| |v|: the natural size of Mdot and C, and what the difference's round-off
        # (eps |M| / h) is relative to; |Mdot| alone can be exactly 0 (a chain whose M is constant).
        worst["Mdot - 2C skew"] = max(worst["Mdot - 2C skew"], _rel(
            np.abs(N + N.T).max(), np.abs(M).max() * np.abs(v).max() + np.abs(Md).max()))
        a_back = pin.aba(model, data, q, v, tau)
        worst["ABA inverts RNEA"] = max(worst["ABA inverts RNEA"],
                                        _rel(np.abs(a_back - a).max(), np.abs(a).max()))
    results = []
    for name, value in worst.items():
        if name == "M positive definite":
            results.append(CheckResult(name, bool(value > 0.0), float(value), 0.0,
                                       "min over samples of lambda_min/lambda_max (must be > 0)"))
        else:
            tol = RTOL_FD if name == "Mdot - 2C skew" else RTOL_EXACT
            results.append(CheckResult(name, bool(value <= tol), float(value), tol,
                                       "max relative error over samples"))
    return results


def format_checks(results: list[CheckResult]) -> str:
    """A short fixed-width table of check results."""
    width = max(len(r.name) for r in results)
    lines = [f"{'check':<{width}}  {'worst':>10}  {'bound':>10}  result"]
    for r in results:
        bound = "> 0" if r.name == "M positive definite" else f"{r.tolerance:.1e}"
        lines.append(f"{r.name:<{width}}  {r.worst:>10.2e}  {bound:>10}  {'ok' if r.passed else 'FAIL'}")
    return "\n".join(lines)
