"""The RBF identifier, eqs. (16)-(23), in numpy, over the settings of
ftpf.control.identifier.IdentifierParams."""

from __future__ import annotations

import numpy as np


def activations(p, z: np.ndarray) -> np.ndarray:
    """D (nv, N_c): D_ij = exp(-(z_i - c_j)^2 / (2 b^2))."""
    d = z[:, None] - np.asarray(p.centres)[None, :]
    return np.exp(-(d * d) / (2.0 * p.width**2))


def estimates(p, s, D) -> tuple[np.ndarray, np.ndarray]:
    """(f_hat, diagonal of g_hat); g_hat = 1 in the "unit" mode."""
    g = np.ones(D.shape[0]) if p.g_mode == "unit" else np.sum(s.Wg * D, axis=1)
    return np.sum(s.Wf * D, axis=1), g


def update(p, s, D, m, k_deq, u, tau_ext, F_hat, *, dt) -> None:
    """Explicit-Euler step of (22)-(23) on the weights s (Wf, Wg)."""
    s.Wf = s.Wf + dt * p.alpha_f * (k_deq * m)[:, None] * D
    if p.g_mode in ("frozen", "unit") or p.alpha_g == 0.0:
        return
    Wg = s.Wg + dt * p.alpha_g * (k_deq * m * (u + tau_ext - F_hat))[:, None] * D
    if p.g_mode == "projected":
        g_old, g_new = np.sum(s.Wg * D, axis=1), np.sum(Wg * D, axis=1)
        out = ((g_new < p.g_min) & (g_new < g_old)) | ((g_new > p.g_max) & (g_new > g_old))
        Wg[out] = s.Wg[out]
    s.Wg = Wg
