"""Critic NN of the ADP controller: quadratic basis, gradient through P(W), HJB residual (34)
and weight law (35), with the eigenvalue-band projection of docs/corrections.md#critic-band as
a switch.

The value function is approximated as ``K_N(m) = W^T sigma(m)`` over all ``N = n(n+1)/2``
monomials ``m_i m_j`` (i <= j) in lexicographic order (the paper's ``[m1^2, m1 m2, m2^2]`` for
n = 2). Its gradient is ``grad_sigma(m)^T W = P(W) m`` with ``P_ii = 2 W_ii`` and
``P_ij = P_ji = W_ij``.

Model/Data split: :class:`CriticParams` is frozen; :class:`CriticData` holds the weights and is
changed only by the kernel :func:`update`, which allocates nothing (the Python controller and
the compiled loop call the same code).
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import numpy as np

from .._kernels.jit import kernel
from .._kernels.linalg import cholesky_to, copy_matrix_to, copy_to, dot, eigh_to
from ..settings.shapes import as_vector
from .config import CriticParams  # noqa: F401 - this module's API

__all__ = ["basis_size", "basis_pairs", "P_of_W", "W_of_P", "initial_weights", "CriticParams", "CriticData",
           "CriticConstants", "CriticWork", "p_of_w", "hjb_residual", "update", "PAPER_W0"]

#: The paper's initial critic weights for n = 2 (Table 1).
PAPER_W0 = (20.0, 25.0, 30.0)


def basis_size(n: int) -> int:
    """N = n(n+1)/2 quadratic monomials of an n-vector."""
    return n * (n + 1) // 2


@lru_cache(maxsize=None)
def basis_pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Index arrays (I, J), each of length N, of the monomials m_I m_J, I <= J, lexicographic
    (cached per n and read-only)."""
    I, J = np.triu_indices(n)
    I.setflags(write=False)
    J.setflags(write=False)
    return I, J


@kernel
def p_of_w(W, P):
    """P(W) into P (n, n): the symmetric matrix with grad_sigma(m)^T W = P(W) m
    (P_ii = 2 W_ii, P_ij = P_ji = W_ij)."""
    n = P.shape[0]
    r = 0
    for i in range(n):
        for j in range(i, n):
            if i == j:
                P[i, i] = 2.0 * W[r]
            else:
                P[i, j] = W[r]
                P[j, i] = W[r]
            r += 1


def P_of_W(W: np.ndarray, n: int) -> np.ndarray:
    """P(W), (n, n) (allocating, for tests and plots)."""
    P = np.zeros((n, n))
    p_of_w(np.ascontiguousarray(W, dtype=float), P)
    return P


def W_of_P(P: np.ndarray) -> np.ndarray:
    """Inverse of :func:`P_of_W` for a symmetric P."""
    n = P.shape[0]
    I, J = basis_pairs(n)
    return np.where(I == J, 0.5, 1.0) * P[I, J]


def initial_weights(n: int, W0=None) -> np.ndarray:
    """Initial critic weights for n joints.

    n = 2 without ``W0``: the paper's [20, 25, 30]. For other n
    (docs/corrections.md#critic-initial-weights): diagonal weights W_ii spread linearly from 20
    to 30 over the joints (P_ii from 40 to 60, as in the paper), off-diagonal weights
    W_ij = 25 / (n - 1), which gives the paper's 25 at n = 2 and keeps P(W0) diagonally
    dominant (off-diagonal row sum 25 < 40), hence positive definite, for every n.
    """
    if W0 is not None:
        return as_vector(W0, basis_size(n), "W0", where="critic initial weights").copy()
    if n == 1:
        return np.array([20.0])
    I, J = basis_pairs(n)
    diag = np.linspace(20.0, 30.0, n)
    return np.where(I == J, diag[I], 25.0 / (n - 1))


class CriticConstants(NamedTuple):
    """The record the kernels read (see :class:`CriticParams`)."""

    Q: float
    R: float
    rho: float
    alpha_K: float
    band: bool      # the eigenvalue-band projection
    p_min: float
    p_max: float
    normalised: bool  # dW/dt = -alpha_K e_K h / (h^T h + eps |m|^4)
    eps: float


class CriticData(NamedTuple):
    """Mutable critic state, changed in place: the weights W (N,); the eigenvectors V (n, n)
    and eigenvalues w (n,) of the last band test (V warm-starts the next one), which are those
    of P(W_eig) (N,). When W_eig is W the band test reuses them instead of solving again:
    riding the band's edge, the two eigensolves of a tick were most of a 7-joint controller
    step. (Comparing W rather than keeping a flag: a W written from outside is never taken for
    the one solved.)"""

    W: np.ndarray
    V: np.ndarray
    w: np.ndarray
    W_eig: np.ndarray


class CriticWork(NamedTuple):
    """Scratch of :func:`update`: h, dW, W_new (N,); P_new, V2, dP, a, b (n, n); w2 (n,)."""

    h: np.ndarray
    dW: np.ndarray
    W_new: np.ndarray
    P_new: np.ndarray
    V2: np.ndarray
    dP: np.ndarray
    a: np.ndarray
    b: np.ndarray
    w2: np.ndarray

    @classmethod
    def create(cls, n: int) -> "CriticWork":
        N = basis_size(n)
        return cls(*(np.zeros(N) for _ in range(3)), *(np.zeros((n, n)) for _ in range(5)), np.zeros(n))


@kernel
def hjb_residual(params, W, m, u, F_hat, Mdot_a, h):
    """HJB residual (34): returns e_K = rho |F_hat|^2 + Q |m|^2 + R |u|^2 + W^T h, with
    h = grad_sigma(m) Mdot_a written into h (N,)."""
    n = m.shape[0]
    r = 0
    for i in range(n):
        for j in range(i, n):
            h[r] = m[j] * Mdot_a[i] + m[i] * Mdot_a[j]
            r += 1
    return params.rho * dot(F_hat, F_hat) + params.Q * dot(m, m) + params.R * dot(u, u) + dot(W, h)


@kernel
def _gershgorin(P):
    """Bounds (lo, hi) on the eigenvalues of the symmetric P: every eigenvalue lies in [lo, hi]."""
    n = P.shape[0]
    lo, hi = np.inf, -np.inf
    for i in range(n):
        r = 0.0
        for j in range(n):
            if j != i:
                r += abs(P[i, j])
        lo = min(lo, P[i, i] - r)
        hi = max(hi, P[i, i] + r)
    return lo, hi


@kernel
def _same(a, b):
    for r in range(a.shape[0]):
        if a[r] != b[r]:
            return False
    return True


@kernel
def _inside(P, p_min, p_max, lo, hi, S, L):
    """Whether every eigenvalue of the symmetric P lies strictly inside (p_min, p_max), given
    its Gershgorin bounds [lo, hi]: an edge the bounds do not clear is decided by a Cholesky
    factorisation of P - p_min I (or p_max I - P), positive definite or not (S, L (n, n)
    scratch), a tenth of the cost of an eigensolve."""
    n = P.shape[0]
    for sign, shift, clear in ((1.0, -p_min, lo > p_min), (-1.0, p_max, hi < p_max)):
        if clear:
            continue
        for i in range(n):
            for j in range(n):
                S[i, j] = sign * P[i, j] + (shift if i == j else 0.0)
        cholesky_to(S, L)
        for i in range(n):
            if not L[i, i] > 0.0:  # NaN: not positive definite
                return False
    return True


@kernel
def _eigensystem(P, data, a, b):
    """(data.V, data.w) = the eigensystem of P = P(data.W), solved unless already known."""
    if not _same(data.W, data.W_eig):
        eigh_to(P, data.V, data.w, a, b)
        copy_to(data.W, data.W_eig)


@kernel
def update(params, data, P, m, u, F_hat, Mdot_a, dt, work):
    """Explicit-Euler step of the weight law (35), dW/dt = -alpha_K e_K h, in place on
    ``data.W``; P is P(W) (n, n).

    With ``params.band`` the update is projected onto the eigenvalue band of P(W): a rate that
    would lower lambda_min below p_min (or raise lambda_max above p_max) at the band is zeroed,
    and a step that would take lambda_min(P) below p_min (or lambda_max above p_max) further
    than it already is, is not taken (the discrete form of the projection, which one large
    step cannot overshoot). Gershgorin discs strictly inside the band decide both tests
    without an eigendecomposition (the usual case); where they do not, a Cholesky test of
    P - p_min I and p_max I - P does (the case of a P that rides the band's edge from inside);
    only an eigenvalue at or beyond an edge needs the eigensystem."""
    n = m.shape[0]
    W, V, w, W_eig = data.W, data.V, data.w, data.W_eig
    h, dW, W_new, P_new, V2, dP, ea, eb, w2 = work
    e = hjb_residual(params, W, m, u, F_hat, Mdot_a, h)
    gain = params.alpha_K
    if params.normalised:  # scale-free: e_K and h are both quadratic in m
        mm = dot(m, m)
        den = dot(h, h) + params.eps * mm * mm
        gain = params.alpha_K / den if den > 0.0 else 0.0
    for r in range(W.shape[0]):
        dW[r] = -gain * e * h[r]
        W_new[r] = W[r] + dt * dW[r]
    if not params.band:
        copy_to(W_new, W)
        return
    p_min, p_max = params.p_min, params.p_max
    g_lo, g_hi = _gershgorin(P)
    p_of_w(W_new, P_new)
    n_lo, n_hi = _gershgorin(P_new)
    if g_lo > p_min and g_hi < p_max and n_lo >= p_min and n_hi <= p_max:
        copy_to(W_new, W)
        return
    inside = _inside(P, p_min, p_max, g_lo, g_hi, ea, eb)
    if not inside:  # lambda at or beyond an edge: does the rate push it further out?
        _eigensystem(P, data, ea, eb)
        p_of_w(dW, dP)
        qlo = qhi = 0.0  # v_lo^T dP v_lo and v_hi^T dP v_hi
        for i in range(n):
            slo = shi = 0.0
            for j in range(n):
                slo += dP[i, j] * V[j, 0]
                shi += dP[i, j] * V[j, n - 1]
            qlo += V[i, 0] * slo
            qhi += V[i, n - 1] * shi
        if (w[0] <= p_min and qlo < 0.0) or (w[n - 1] >= p_max and qhi > 0.0):
            return  # dW = 0: W stays
    if _inside(P_new, p_min, p_max, n_lo, n_hi, ea, eb):
        copy_to(W_new, W)  # the new band is inside: the second test cannot fail
        return
    if inside:  # P inside, P_new not: the step takes an eigenvalue out of the band, further
        return  # than P's (the test below, decided without solving)
    _eigensystem(P, data, ea, eb)
    copy_matrix_to(V, V2)
    eigh_to(P_new, V2, w2, ea, eb)
    if (w2[0] < p_min and w2[0] < w[0]) or (w2[n - 1] > p_max and w2[n - 1] > w[n - 1]):
        return
    copy_to(W_new, W)
    copy_matrix_to(V2, V)  # P(W) is P_new: its eigensystem is known
    copy_to(w2, w)
    copy_to(W, W_eig)
