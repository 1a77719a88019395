"""The critic, eqs. (28)-(35), in numpy: the quadratic basis, its gradient, the HJB residual
(34) and the weight law (35) with the band projection, over the settings of
ftpf.control.critic.CriticParams."""

from __future__ import annotations

import numpy as np

from ftpf.control.critic import basis_pairs


def sigma(m: np.ndarray) -> np.ndarray:
    """The quadratic basis sigma(m), shape (N,)."""
    I, J = basis_pairs(m.shape[0])
    return m[I] * m[J]


def grad_sigma(m: np.ndarray) -> np.ndarray:
    """d sigma / d m, shape (N, n): row (i, j) is m_j e_i + m_i e_j."""
    n = m.shape[0]
    I, J = basis_pairs(n)
    G = np.zeros((I.size, n))
    rows = np.arange(I.size)
    G[rows, I] += m[J]
    G[rows, J] += m[I]
    return G


def P_of_W(W: np.ndarray, n: int) -> np.ndarray:
    """P(W): grad_sigma(m)^T W = P(W) m."""
    I, J = basis_pairs(n)
    P = np.zeros((n, n))
    P[I, J] = W
    return P + P.T


def weight_rate(p, W, m, u, F_hat, Mdot_a) -> np.ndarray:
    """(35): dW/dt = -alpha_K e_K h (normalised by h^T h + eps |m|^4 with ``p.normalised``),
    zeroed when it would push eig P(W) out of the band."""
    h = grad_sigma(m) @ Mdot_a
    e = p.rho * (F_hat @ F_hat) + p.Q * (m @ m) + p.R * (u @ u) + W @ h
    gain = p.alpha_K
    if p.normalised:  # the scale-free gradient of the feedback cost
        den = h @ h + p.eps * (m @ m) ** 2
        gain = p.alpha_K / den if den > 0 else 0.0
    dW = -gain * e * h
    if p.projection:
        eig, vec = np.linalg.eigh(P_of_W(W, p.n))
        dP = P_of_W(dW, p.n)
        lo, hi = vec[:, 0], vec[:, -1]
        if (eig[0] <= p.p_min and lo @ dP @ lo < 0.0) or (eig[-1] >= p.p_max and hi @ dP @ hi > 0.0):
            return np.zeros_like(dW)
    return dW


def update(p, s, m, u, F_hat, Mdot_a, *, dt) -> None:
    """Explicit-Euler step of (35) on s.W; a step that takes the band further out is not taken."""
    W_new = s.W + dt * weight_rate(p, s.W, m, u, F_hat, Mdot_a)
    if p.projection:
        lo, hi = np.linalg.eigvalsh(P_of_W(s.W, p.n))[[0, -1]]
        lo_new, hi_new = np.linalg.eigvalsh(P_of_W(W_new, p.n))[[0, -1]]
        if (lo_new < p.p_min and lo_new < lo) or (hi_new > p.p_max and hi_new > hi):
            return
    s.W = W_new
