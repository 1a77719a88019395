"""m_a (after eq. (3)) and v of eq. (5) in numpy, over the settings of ftpf.control.fusion.FusionParams."""

from __future__ import annotations

import numpy as np


def seen_force(p, f_c: np.ndarray) -> np.ndarray:
    """The force the law uses: f_c (physical) or lambda = -f_c (literal)."""
    return f_c if p.contact_sign == "physical" else -f_c


def deviation_parts(p, I, e, de, J) -> tuple[np.ndarray, np.ndarray]:
    """(k_deq de + k_eq e, k_tau * integral), the integral J^T I (scalar) or I (joint)."""
    integral = I if p.force_integral == "joint" else J.T @ I
    return p.k_deq * de + p.k_eq * e, p.k_tau * integral


def torque_error(p, J, f_c, f_d) -> np.ndarray:
    """e_tau = J^T (f - f_d)."""
    return J.T @ (seen_force(p, f_c) - f_d)


def v_term_parts(p, I, a_d, de, e_tau, Jdot) -> tuple[np.ndarray, np.ndarray]:
    """v of (5) split as deviation_parts (+ k_tau Jdot^T I for the scalar integral)."""
    force = p.k_tau * e_tau
    if p.force_integral == "scalar":
        force = force + p.k_tau * (Jdot.T @ I)
    return -p.k_deq * a_d + p.k_eq * de, force


def integral_rate(p, J, f_c, f_d) -> np.ndarray:
    """d/dt of the integral state: e_tau (joint) or f - f_d (scalar)."""
    df = seen_force(p, f_c) - f_d
    return J.T @ df if p.force_integral == "joint" else df
