"""Small dense linear algebra for the compiled kernels (n <= a few dozen), with no LAPACK:
Cholesky factor and solves, and the symmetric eigenproblem by cyclic Jacobi rotations.

The ``..._to`` kernels write into arrays the caller owns (the loop allocates them once per
run); :func:`cholesky`, :func:`chol_solve` and :func:`eigh` are allocating conveniences."""

from __future__ import annotations

import numpy as np
from numba import njit

from .jit import kernel


@kernel
def dot(a, b):
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i]
    return s


@kernel
def copy_to(src, dst):
    """dst[:] = src for vectors (a slice assignment may allocate: it checks for overlap)."""
    for i in range(src.shape[0]):
        dst[i] = src[i]


@kernel
def copy_matrix_to(src, dst):
    """dst[:, :] = src."""
    for i in range(src.shape[0]):
        for j in range(src.shape[1]):
            dst[i, j] = src[i, j]


@kernel
def mv_to(A, x, y):
    """y = A x for a small dense A (no BLAS call: faster at these sizes)."""
    n, m = A.shape
    for i in range(n):
        s = 0.0
        for j in range(m):
            s += A[i, j] * x[j]
        y[i] = s


@kernel
def mtv_to(A, x, y):
    """y = A^T x."""
    n, m = A.shape
    y[:] = 0.0
    for i in range(n):
        for j in range(m):
            y[j] += A[i, j] * x[i]


@kernel
def cholesky_to(A, L):
    """Lower L with L L^T = A (the strict upper part is left as it was); a non-SPD A gives NaN
    in L, never an exception."""
    n = A.shape[0]
    for i in range(n):
        for j in range(i + 1):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            if i == j:
                L[i, i] = np.sqrt(s) if s > 0.0 else np.nan
            else:
                L[i, j] = s / L[j, j]


@kernel
def solve_lower_to(L, b, x):
    """x with L x = b (x may be b)."""
    for i in range(L.shape[0]):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * x[k]
        x[i] = s / L[i, i]


@kernel
def solve_upper_t_to(L, b, x):
    """x with L^T x = b (x may be b)."""
    n = L.shape[0]
    for i in range(n - 1, -1, -1):
        s = b[i]
        for k in range(i + 1, n):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]


@kernel
def chol_solve_to(L, b, x):
    """x with (L L^T) x = b (x may be b)."""
    solve_lower_to(L, b, x)
    solve_upper_t_to(L, x, x)


@kernel
def eigh_to(A, V, w, a, work):
    """Eigenvalues (ascending, into w) and eigenvectors (columns, into V) of the symmetric A by
    cyclic Jacobi rotations started from the orthogonal V it is given (the eigenvectors of a
    nearby matrix: a slowly changing A then needs one or two sweeps instead of ten). a and work
    are (n, n) scratch."""
    n = A.shape[0]
    for i in range(n):  # a = V^T A V, via work = A V
        for j in range(n):
            s = 0.0
            for k in range(n):
                s += A[i, k] * V[k, j]
            work[i, j] = s
    for i in range(n):
        for j in range(n):
            s = 0.0
            for k in range(n):
                s += V[k, i] * work[k, j]
            a[i, j] = s
    for i in range(n):  # exactly symmetric
        for j in range(i):
            a[i, j] = a[j, i] = 0.5 * (a[i, j] + a[j, i])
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
    for i in range(n):
        w[i] = a[i, i]
    for i in range(n):  # selection sort, the columns of V with their eigenvalues
        j = i
        for k in range(i + 1, n):
            if w[k] < w[j]:
                j = k
        if j != i:
            w[i], w[j] = w[j], w[i]
            for k in range(n):
                V[k, i], V[k, j] = V[k, j], V[k, i]


@njit(cache=True)
def cholesky(A):
    """Lower L with L L^T = A (allocating; NaN when A is not SPD)."""
    L = np.zeros_like(A)
    cholesky_to(A, L)
    return L


@njit(cache=True)
def chol_solve(L, b):
    """x with (L L^T) x = b (allocating)."""
    x = np.empty_like(b)
    chol_solve_to(L, b, x)
    return x


@njit(cache=True)
def eigh(A):
    """Eigenvalues (ascending) and eigenvectors (columns) of the symmetric A (allocating)."""
    n = A.shape[0]
    V, w = np.eye(n), np.empty(n)
    eigh_to(A, V, w, np.empty((n, n)), np.empty((n, n)))
    return w, V
