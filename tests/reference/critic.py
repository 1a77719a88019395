"""Critic NN of the ADP controller: quadratic basis, gradient through P(W), HJB residual (34)
and weight law (35), with the eigenvalue-band projection as a switch.

The value function is approximated as ``K_N(m) = W^T sigma(m)`` over all ``N = n(n+1)/2``
monomials ``m_i m_j`` (i <= j) in lexicographic order (the paper's ``[m1^2, m1 m2, m2^2]`` for
n = 2). Its gradient is ``grad_sigma(m)^T W = P(W) m`` with ``P_ii = 2 W_ii`` and
``P_ij = P_ji = W_ij``.

Model/Data split: :class:`CriticParams` is frozen; :class:`CriticData` holds the weights and is
changed only by :func:`update`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from ftpf.arrays import as_vector
from ftpf.errors import DimensionError

__all__ = ["basis_size", "basis_pairs", "sigma", "grad_sigma", "P_of_W", "W_of_P",
           "initial_weights", "CriticParams", "CriticData", "hjb_residual", "weight_rate",
           "update", "PAPER_W0"]

#: The paper's initial critic weights for n = 2 (Table 1).
PAPER_W0 = (20.0, 25.0, 30.0)


def basis_size(n: int) -> int:
    """N = n(n+1)/2 quadratic monomials of an n-vector."""
    return n * (n + 1) // 2


@lru_cache(maxsize=None)
def basis_pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Index arrays (I, J), each of length N, of the monomials m_I m_J, I <= J, lexicographic
    (cached per n and read-only: they are used at every control tick)."""
    I, J = np.triu_indices(n)
    I.setflags(write=False)
    J.setflags(write=False)
    return I, J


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
    """The symmetric matrix with grad_sigma(m)^T W = P(W) m: P_ii = 2 W_ii, P_ij = W_ij."""
    I, J = basis_pairs(n)
    P = np.zeros((n, n))
    P[I, J] = W
    P = P + P.T  # doubles the diagonal, mirrors the off-diagonal
    return P


def W_of_P(P: np.ndarray) -> np.ndarray:
    """Inverse of :func:`P_of_W` for a symmetric P."""
    n = P.shape[0]
    I, J = basis_pairs(n)
    return np.where(I == J, 0.5, 1.0) * P[I, J]


def initial_weights(n: int, W0=None) -> np.ndarray:
    """Initial critic weights for n joints.

    n = 2 without ``W0``: the paper's [20, 25, 30]. For other n (the documented rule, docs/corrections.md):
    diagonal weights W_ii spread linearly from 20 to 30 over the joints (P_ii from 40 to 60, as
    in the paper), off-diagonal weights W_ij = 25 / (n - 1), which gives the paper's 25 at
    n = 2 and keeps P(W0) diagonally dominant (off-diagonal row sum 25 < 40), hence positive
    definite, for every n.
    """
    if W0 is not None:
        return as_vector(W0, basis_size(n), "W0", where="critic initial weights").copy()
    if n == 1:
        return np.array([20.0])
    I, J = basis_pairs(n)
    diag = np.linspace(20.0, 30.0, n)
    return np.where(I == J, diag[I], 25.0 / (n - 1))


@dataclass(frozen=True)
class CriticParams:
    """Constants of the critic (Table 1 values as defaults).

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
        docs/corrections.md: keep the eigenvalues of P(W) in [p_min, p_max] by zeroing the update that
        would push them out.
    p_min, p_max : float
        The eigenvalue band.
    """

    n: int
    Q: float = 0.19
    R: float = 0.34
    rho: float = 0.02
    alpha_K: float = 0.027
    W0: tuple = field(default=())
    projection: bool = False
    p_min: float = 11.5
    p_max: float = 200.0

    def __post_init__(self):
        if self.n < 1:
            raise DimensionError(f"n = {self.n} joints", where="CriticParams", hint="n >= 1")
        W0 = initial_weights(self.n, self.W0 if len(self.W0) else None)
        object.__setattr__(self, "W0", tuple(float(w) for w in W0))

    def create_data(self) -> "CriticData":
        return CriticData(W=np.array(self.W0))


@dataclass
class CriticData:
    """Mutable critic state: the weights W, shape (N,)."""

    W: np.ndarray


def hjb_residual(params: CriticParams, W: np.ndarray, m: np.ndarray, u: np.ndarray,
                 F_hat: np.ndarray, Mdot_a: np.ndarray) -> tuple[float, np.ndarray]:
    """HJB residual (34): e_K = rho |F_hat|^2 + Q |m|^2 + R |u|^2 + W^T h, h = grad_sigma(m) Mdot_a.

    Returns ``(e_K, h)`` with h of shape (N,).
    """
    h = grad_sigma(m) @ Mdot_a
    e = params.rho * (F_hat @ F_hat) + params.Q * (m @ m) + params.R * (u @ u) + W @ h
    return float(e), h


def weight_rate(params: CriticParams, W: np.ndarray, m: np.ndarray, u: np.ndarray,
                F_hat: np.ndarray, Mdot_a: np.ndarray) -> np.ndarray:
    """Critic weight law (35): dW/dt = -alpha_K e_K h, projected onto the eigenvalue band of
    P(W) when ``params.projection`` (an update that would lower lambda_min below p_min, or
    raise lambda_max above p_max, is zeroed)."""
    e, h = hjb_residual(params, W, m, u, F_hat, Mdot_a)
    dW = -params.alpha_K * e * h
    if params.projection:
        eig, vec = np.linalg.eigh(P_of_W(W, params.n))
        dP = P_of_W(dW, params.n)
        lo, hi = vec[:, 0], vec[:, -1]
        if (eig[0] <= params.p_min and lo @ dP @ lo < 0.0) or \
                (eig[-1] >= params.p_max and hi @ dP @ hi > 0.0):
            return np.zeros_like(dW)
    return dW


def _band(W: np.ndarray, n: int) -> tuple[float, float]:
    eig = np.linalg.eigvalsh(P_of_W(W, n))
    return float(eig[0]), float(eig[-1])


def update(params: CriticParams, data: CriticData, m, u, F_hat, Mdot_a, *, dt: float) -> None:
    """Explicit-Euler step of (35) on ``data.W``. With ``params.projection`` a step that would
    take lambda_min(P) below p_min (or lambda_max above p_max) further than it already is, is
    not taken: the discrete form of the projection, which one large step cannot overshoot."""
    W_new = data.W + dt * weight_rate(params, data.W, np.asarray(m), np.asarray(u),
                                      np.asarray(F_hat), np.asarray(Mdot_a))
    if params.projection:
        lo, hi = _band(data.W, params.n)
        lo_new, hi_new = _band(W_new, params.n)
        if (lo_new < params.p_min and lo_new < lo) or (hi_new > params.p_max and hi_new > hi):
            return
    data.W = W_new
