"""Small dense linear algebra for the compiled kernels (n <= a few dozen), with no LAPACK:
Cholesky factor and solves, and the symmetric eigenproblem by cyclic Jacobi rotations."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def dot(a, b):
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i]
    return s


@njit(cache=True)
def mv(A, x):
    """A x for a small dense A (no BLAS call: faster at these sizes)."""
    n, m = A.shape
    y = np.zeros(n)
    for i in range(n):
        s = 0.0
        for j in range(m):
            s += A[i, j] * x[j]
        y[i] = s
    return y


@njit(cache=True)
def mtv(A, x):
    """A^T x."""
    n, m = A.shape
    y = np.zeros(m)
    for i in range(n):
        for j in range(m):
            y[j] += A[i, j] * x[i]
    return y


@njit(cache=True)
def congruence(V, A):
    """V^T A V."""
    n = A.shape[0]
    AV = np.zeros((n, n))
    for i in range(n):
        for k in range(n):
            aik = A[i, k]
            for j in range(n):
                AV[i, j] += aik * V[k, j]
    out = np.zeros((n, n))
    for i in range(n):
        for k in range(n):
            vki = V[k, i]
            for j in range(n):
                out[i, j] += vki * AV[k, j]
    return out


@njit(cache=True)
def cholesky(A):
    """Lower L with L L^T = A; raises (a ZeroDivision-free failure: NaN) when A is not SPD."""
    n = A.shape[0]
    L = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            if i == j:
                L[i, i] = np.sqrt(s) if s > 0.0 else np.nan
            else:
                L[i, j] = s / L[j, j]
    return L


@njit(cache=True)
def solve_lower(L, b):
    n = L.shape[0]
    x = np.empty(n)
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * x[k]
        x[i] = s / L[i, i]
    return x


@njit(cache=True)
def solve_upper_t(L, b):
    """x with L^T x = b."""
    n = L.shape[0]
    x = np.empty(n)
    for i in range(n - 1, -1, -1):
        s = b[i]
        for k in range(i + 1, n):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]
    return x


@njit(cache=True)
def chol_solve(L, b):
    """x with (L L^T) x = b."""
    return solve_upper_t(L, solve_lower(L, b))


@njit(cache=True)
def eigh(A):
    """Eigenvalues (ascending) and eigenvectors (columns) of the symmetric A (cyclic Jacobi)."""
    return eigh_warm(A, np.eye(A.shape[0]))


@njit(cache=True)
def eigh_warm(A, V0):
    """:func:`eigh` started from the orthogonal V0 (the eigenvectors of a nearby matrix: a
    slowly changing A then needs one or two sweeps instead of ten)."""
    n = A.shape[0]
    a = congruence(V0, A)
    for i in range(n):  # exactly symmetric
        for j in range(i):
            a[i, j] = a[j, i] = 0.5 * (a[i, j] + a[j, i])
    V = V0.copy()
    for _sweep in range(60):
        off = 0.0
        scale = 0.0
        for i in range(n):
            scale += a[i, i] * a[i, i]
            for j in range(i + 1, n):
                off += a[i, j] * a[i, j]
        if off <= 1e-28 * max(scale, 1e-300):  # off-diagonal below 1e-14 of the diagonal
            break
        for p in range(n - 1):
            for q in range(p + 1, n):
                if a[p, q] == 0.0:
                    continue
                theta = (a[q, q] - a[p, p]) / (2.0 * a[p, q])
                t = (1.0 if theta >= 0 else -1.0) / (abs(theta) + np.sqrt(theta * theta + 1.0))
                c = 1.0 / np.sqrt(t * t + 1.0)
                s = t * c
                for k in range(n):
                    akp, akq = a[k, p], a[k, q]
                    a[k, p] = c * akp - s * akq
                    a[k, q] = s * akp + c * akq
                for k in range(n):
                    apk, aqk = a[p, k], a[q, k]
                    a[p, k] = c * apk - s * aqk
                    a[q, k] = s * apk + c * aqk
                for k in range(n):
                    vkp, vkq = V[k, p], V[k, q]
                    V[k, p] = c * vkp - s * vkq
                    V[k, q] = s * vkp + c * vkq
    w = np.empty(n)
    for i in range(n):
        w[i] = a[i, i]
    order = np.argsort(w)
    return w[order], V[:, order]
