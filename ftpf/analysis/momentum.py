"""The momentum residual's per-sample terms and its filters, compiled (numba kernels).

:mod:`ftpf.analysis.diagnosis` evaluates the nominal model along a whole logged run, 60 001
samples for a 60 s run at 1 kHz. One kernel call per run does what was a Python loop of five
Pinocchio calls per sample:

* :func:`terms`: at every sample, M(q), b = C(q, v)^T v - g(q) and each body's inverse
  dynamics on two velocity and acceleration series, from :mod:`ftpf.model.chain`
  (:func:`~ftpf.model.chain.body_torques`, :func:`~ftpf.model.chain.lagrangian_gradient`);
* :func:`constraint_jacobians`: the environment's Jacobian row J_Phi at every sample, from
  the compiled plant's constraint (:func:`ftpf.compiled.plant_terms.constraint`);
* :func:`biquad` and :func:`lfilter`, :func:`filtfilt`, :func:`butter2`: the residual's
  linear filters (the observer's lag, its low-pass, the zero-phase Butterworth of v), the
  same recursions as SciPy's ``lfilter``, ``filtfilt`` and ``butter`` (whose module costs two
  seconds to import) for the second-order sections the diagnosis uses.

This module is a kernel source (the diagnosis itself is not: editing it recompiles nothing).
``tests/analysis/test_momentum.py`` checks each against Pinocchio and SciPy.
"""

from __future__ import annotations

import math

import numpy as np

from .._kernels.jit import kernel
from ..compiled.plant_terms import constraint
from ..model.chain import body_torques, chain_arrays, chain_data, lagrangian_gradient

__all__ = ["terms", "sample_terms", "constraint_jacobians", "sample_jacobians", "biquad", "lfilter", "filtfilt",
           "butter2"]


@kernel
def terms(q, v, acc, v_s, acc_s, model, data, M, b, tau_body, tau_smooth):
    """Per sample t (the first axis of every array): M[t] = M(q_t), b[t] = C(q_t, v_t)^T v_t -
    g(q_t), tau_body[t] (n, n) the body torques at (q_t, v_t, acc_t) (column i: body i's own
    motion) and tau_smooth[t] those at (q_t, v_s_t, acc_s_t)."""
    n = v.shape[1]
    for t in range(q.shape[0]):
        body_torques(q[t], v[t], acc[t], model, data)
        lagrangian_gradient(model, data, b[t])
        for i in range(n):
            for j in range(n):
                M[t, i, j] = data.M[i, j]
                tau_body[t, i, j] = data.Yb[i, j]
        body_torques(q[t], v_s[t], acc_s[t], model, data)
        for i in range(n):
            for j in range(n):
                tau_smooth[t, i, j] = data.Yb[i, j]


def sample_terms(model, q, v, acc, v_s, acc_s):
    """(M (T, n, n), b (T, n), tau_body (T, n, n), tau_smooth (T, n, n)) of :func:`terms` on the
    ``pin.Model`` ``model`` (allocating). Raises ValueError for a joint the kernels do not take
    (:func:`ftpf.model.chain.unsupported_joint`)."""
    chain = chain_arrays(model, 0)
    T, n = v.shape
    M, b = np.empty((T, n, n)), np.empty((T, n))
    tau_body, tau_smooth = np.empty((T, n, n)), np.empty((T, n, n))
    args = (np.ascontiguousarray(x, dtype=float) for x in (q, v, acc, v_s, acc_s))
    terms(*args, chain, chain_data(n), M, b, tau_body, tau_smooth)
    return M, b, tau_body, tau_smooth


@kernel
def constraint_jacobians(env, q, v, model, data, J):
    """J[t] (n,) = the Jacobian row of the scalar environment ``env`` (a
    :class:`~ftpf.plant.constraints.ConstraintModel`) at (q_t, v_t), on the chain ``model``."""
    for t in range(q.shape[0]):
        constraint(env, q[t], v[t], model, data, J[t], True)


def sample_jacobians(model, frame_id: int, env, q, v) -> np.ndarray:
    """(T, nv) the rows of :func:`constraint_jacobians` on the ``pin.Model`` ``model`` with its
    tool point at frame ``frame_id`` (allocating; ValueError for a joint the kernels do not
    take)."""
    chain = chain_arrays(model, frame_id)
    J = np.empty((len(q), model.nv))
    constraint_jacobians(env, np.ascontiguousarray(q, dtype=float), np.ascontiguousarray(v, dtype=float), chain,
                         chain_data(model.nv), J)
    return J


@kernel
def biquad(b0, b1, b2, a1, a2, x, z0, z1, y):
    """y (T, m) = x (T, m) through the section (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2)
    per column, in transposed direct form II from the states z0, z1 (m,) (updated in place): the
    recursion of SciPy's ``lfilter``. ``y`` may be ``x``."""
    for t in range(x.shape[0]):
        for c in range(x.shape[1]):
            xt = x[t, c]
            yt = b0 * xt + z0[c]
            z0[c] = b1 * xt - a1 * yt + z1[c]
            z1[c] = b2 * xt - a2 * yt
            y[t, c] = yt


def _columns(x):
    x = np.ascontiguousarray(x, dtype=float)
    return x.reshape(x.shape[0], -1)


def lfilter(b, a, x, zi=None):
    """x (T, ...) through the filter b / a (at most second order, a[0] = 1) along the first axis,
    from the initial states ``zi`` ((order, ...) as SciPy's, or None for zero): as
    ``scipy.signal.lfilter(b, a, x, axis=0, zi=zi)`` but returning y alone."""
    b = np.r_[np.asarray(b, dtype=float), np.zeros(3)][:3]
    a = np.r_[np.asarray(a, dtype=float), np.zeros(3)][:3]
    if a[0] != 1.0:
        raise ValueError(f"a[0] = {a[0]!r}: the filter is normalised (a[0] = 1)")
    X = _columns(x)
    z = np.zeros((2, X.shape[1]))
    if zi is not None:
        zi = np.asarray(zi, dtype=float).reshape(zi.shape[0], -1)
        z[:zi.shape[0]] = zi
    y = np.empty_like(X)
    biquad(b[0], b[1], b[2], a[1], a[2], X, z[0], z[1], y)
    return y.reshape(np.shape(x))


def butter2(wn: float) -> tuple[np.ndarray, np.ndarray]:
    """(b, a) of the digital second-order Butterworth low-pass at ``wn`` (the cutoff over the
    Nyquist frequency, in (0, 1)), by the bilinear transform with prewarping, as
    ``scipy.signal.butter(2, wn)``."""
    k = math.tan(math.pi * wn / 2.0)
    norm = 1.0 + math.sqrt(2.0) * k + k * k
    b0 = k * k / norm
    return (np.array([b0, 2.0 * b0, b0]),
            np.array([1.0, 2.0 * (k * k - 1.0) / norm, (1.0 - math.sqrt(2.0) * k + k * k) / norm]))


def _steady_state(b, a) -> np.ndarray:
    """The states (2,) of a unit step's steady state, as ``scipy.signal.lfilter_zi``."""
    i_minus_a = np.array([[1.0 + a[1], -1.0], [a[2], 1.0]])
    return np.linalg.solve(i_minus_a, b[1:] - a[1:] * b[0])


def filtfilt(b, a, x, padlen: int):
    """x (T, ...) filtered forwards and backwards by the second-order b / a along the first
    axis (zero phase), padded by ``padlen`` samples of odd extension at each end and started
    from the steady state of the edge samples: ``scipy.signal.filtfilt(b, a, x, axis=0,
    padlen=padlen)``."""
    b, a = np.asarray(b, dtype=float), np.asarray(a, dtype=float)
    X = _columns(x)
    if not 0 < padlen < X.shape[0]:
        raise ValueError(f"padlen = {padlen} for {X.shape[0]} samples: 0 < padlen < the samples")
    ext = np.concatenate([2.0 * X[:1] - X[padlen:0:-1], X, 2.0 * X[-1:] - X[-2:-padlen - 2:-1]])
    zi = _steady_state(b, a)
    z = np.outer(zi, ext[0])
    y = np.empty_like(ext)
    biquad(b[0], b[1], b[2], a[1], a[2], ext, z[0], z[1], y)
    back = np.ascontiguousarray(y[::-1])
    z = np.outer(zi, back[0])
    biquad(b[0], b[1], b[2], a[1], a[2], back, z[0], z[1], back)
    return np.ascontiguousarray(back[::-1][padlen:-padlen]).reshape(np.shape(x))
