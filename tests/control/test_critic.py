"""Critic NN: gradient of the quadratic basis against finite differences for n = 1..7,
P(W) m = grad_sigma^T W, the kernels against the printed equations, projection."""

from __future__ import annotations

import numpy as np
import pytest

from ftpf.control.critic import (
    CriticParams,
    CriticWork,
    P_of_W,
    W_of_P,
    basis_size,
    hjb_residual,
    initial_weights,
    update,
)

from ..reference.critic import grad_sigma, sigma

FD_H = 1e-6
#: sigma is quadratic, so the central difference is exact up to round-off eps |m| / h.
FD_TOL = 1e-8


def _loop_sigma(m):
    return np.array([m[i] * m[j] for i in range(m.size) for j in range(i, m.size)])


def _loop_grad(m):
    n = m.size
    rows = []
    for i in range(n):
        for j in range(i, n):
            r = np.zeros(n)
            r[i] += m[j]
            r[j] += m[i]
            rows.append(r)
    return np.array(rows)


@pytest.mark.parametrize("n", range(1, 8))
def test_basis_gradient_and_P(n):
    rng = np.random.default_rng(n)
    m, W = rng.standard_normal(n), rng.standard_normal(basis_size(n))
    assert sigma(m).shape == (n * (n + 1) // 2,)
    np.testing.assert_allclose(sigma(m), _loop_sigma(m))
    G = grad_sigma(m)
    np.testing.assert_allclose(G, _loop_grad(m))
    fd = np.column_stack([(sigma(m + FD_H * e) - sigma(m - FD_H * e)) / (2 * FD_H) for e in np.eye(n)])
    np.testing.assert_allclose(G, fd, atol=FD_TOL)
    P = P_of_W(W, n)
    np.testing.assert_allclose(P, P.T)
    np.testing.assert_allclose(P @ m, G.T @ W, atol=1e-12)
    np.testing.assert_allclose(W_of_P(P), W)
    # the critic value K = W^T sigma is m^T P m / 2
    assert W @ sigma(m) == pytest.approx(0.5 * m @ P @ m)


def test_paper_order_for_two_joints():
    m = np.array([2.0, 3.0])
    np.testing.assert_allclose(sigma(m), [4.0, 6.0, 9.0])
    np.testing.assert_allclose(P_of_W(np.array([20.0, 25.0, 30.0]), 2), [[40, 25], [25, 60]])
    np.testing.assert_allclose(initial_weights(2), [20, 25, 30])


@pytest.mark.parametrize("n", range(1, 8))
def test_initial_weights_rule_is_positive_definite(n):
    P0 = P_of_W(initial_weights(n), n)
    eig = np.linalg.eigvalsh(P0)
    assert eig[0] > 11.5  # above the projection band's default p_min
    np.testing.assert_allclose(np.diag(P0)[[0, -1]], [40, 60] if n > 1 else [40, 40])


@pytest.mark.parametrize("n", [2, 5])
def test_weight_law_matches_the_printed_equations(n):
    rng = np.random.default_rng(10 + n)
    p = CriticParams(n=n)
    W, m, u, F, Md = (rng.standard_normal(basis_size(n)), rng.standard_normal(n), rng.standard_normal(n),
                      rng.standard_normal(n), rng.standard_normal(n))
    h = np.zeros(basis_size(n))
    e = hjb_residual(p.constants(), W, m, u, F, Md, h)
    h_ref = _loop_grad(m) @ Md
    e_ref = p.rho * sum(F**2) + p.Q * sum(m**2) + p.R * sum(u**2) + sum(W * h_ref)
    assert e == pytest.approx(e_ref)
    np.testing.assert_allclose(h, h_ref, atol=1e-14)
    data = p.create_data()
    W0 = data.W.copy()
    e0 = p.rho * sum(F**2) + p.Q * sum(m**2) + p.R * sum(u**2) + W0 @ h_ref
    _step(p, data, m, u, F, Md, 1e-3)
    np.testing.assert_allclose(data.W, W0 + 1e-3 * (-p.alpha_K * e0 * h_ref))


def _step(p, data, m, u, F, Md, dt):
    """One Euler step of the critic kernel (P(W) and the scratch made here)."""
    update(p.constants(), data, P_of_W(data.W, p.n), m, u, F, Md, dt, CriticWork.create(p.n))


def test_projection_stops_lambda_min_at_the_band():
    n = 2
    p = CriticParams(n=n, projection=True, p_min=15.0, alpha_K=0.05)
    data = p.create_data()
    rng = np.random.default_rng(0)
    lam_min = []
    for _ in range(2000):
        m = rng.standard_normal(n)
        _step(p, data, m, 0.5 * rng.standard_normal(n), np.ones(n), -10 * m, 1e-3)
        lam_min.append(np.linalg.eigvalsh(P_of_W(data.W, n))[0])
    free = CriticParams(n=n, alpha_K=0.05)
    fdata = free.create_data()
    rng = np.random.default_rng(0)
    for _ in range(2000):
        m = rng.standard_normal(n)
        _step(free, fdata, m, 0.5 * rng.standard_normal(n), np.ones(n), -10 * m, 1e-3)
    assert np.linalg.eigvalsh(P_of_W(fdata.W, n))[0] < 15.0 - 1.0  # the paper law drifts below
    assert min(lam_min) >= 15.0  # the projected one stops at the band
