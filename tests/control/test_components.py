"""ADP components against plain-loop references: fusion, RBF identifier, observer laws."""

from __future__ import annotations

import numpy as np
import pytest

from ftpf.control import fusion, identifier
from ftpf.control.adp import MODES, switches_for_mode
from ftpf.control.fusion import FusionParams
from ftpf.control.identifier import IdentifierParams
from ftpf.errors import ScenarioError
from ftpf.model.dynamics import nominal_model


def _rbf(p, d, q):
    D = np.zeros(d.Wf.shape)
    f_hat, g_hat = np.zeros(p.nv), np.zeros(p.nv)
    identifier.activations(p.constants(), q, D)
    identifier.estimates(p.constants(), d, D, f_hat, g_hat)
    return D, f_hat, g_hat


def _learn(p, d, D, m, k_deq, u, tau, F, dt):
    identifier.update(p.constants(), d, D, k_deq, m, u, tau, F, dt, np.zeros(d.Wf.shape))


@pytest.mark.parametrize("n", [2, 5])
def test_identifier_laws_match_a_plain_loop(n):
    rng = np.random.default_rng(n)
    p = IdentifierParams(nv=n, centres=(-1.0, 0.0, 1.0, 2.0), g_mode="adapt")
    d = p.create_data()
    d.Wf[:], d.Wg[:] = rng.standard_normal(d.Wf.shape), rng.standard_normal(d.Wg.shape)
    q, m, u, tau, F = (rng.standard_normal(n) for _ in range(5))
    k_deq, dt = np.full(n, 1.1), 1e-3
    D, f_hat, g_hat = _rbf(p, d, q)
    Wf_ref, Wg_ref = d.Wf.copy(), d.Wg.copy()
    for i in range(n):
        for j, c in enumerate(p.centres):
            Dij = np.exp(-(q[i] - c) ** 2 / (2 * p.width**2))
            assert D[i, j] == pytest.approx(Dij)
            Wf_ref[i, j] += dt * p.alpha_f * k_deq[i] * m[i] * Dij
            Wg_ref[i, j] += dt * p.alpha_g * k_deq[i] * m[i] * Dij * (u[i] + tau[i] - F[i])
        assert f_hat[i] == pytest.approx(sum(d.Wf[i, j] * D[i, j] for j in range(4)))
        assert g_hat[i] == pytest.approx(sum(d.Wg[i, j] * D[i, j] for j in range(4)))
    _learn(p, d, D, m, k_deq, u, tau, F, dt)
    np.testing.assert_allclose(d.Wf, Wf_ref)
    np.testing.assert_allclose(d.Wg, Wg_ref)


def test_frozen_and_projected_g_hat():
    p = IdentifierParams(nv=2, g_mode="frozen")
    d = p.create_data()
    Wg0 = d.Wg.copy()
    D = _rbf(p, d, np.zeros(2))[0]
    _learn(p, d, D, np.ones(2), np.ones(2), -100 * np.ones(2), np.zeros(2), np.zeros(2), 1.0)
    np.testing.assert_array_equal(d.Wg, Wg0)
    p = IdentifierParams(nv=2, g_mode="projected", g_min=1.0)
    d = p.create_data()
    for _ in range(100):  # m u < 0 drives g_hat down (docs/corrections.md#g-hat): the band stops it
        _learn(p, d, D, np.ones(2), np.ones(2), -10 * np.ones(2), np.zeros(2), np.zeros(2), 1e-2)
    assert np.all(_rbf(p, d, np.zeros(2))[2] >= 1.0)


def _deviation(p, data, e, de, J):
    m_motion, m_force = np.zeros(p.nv), np.zeros(p.nv)
    fusion.deviation_parts(p.constants(), data, e, de, J, m_motion, m_force)
    return m_motion + m_force


def _torque_error(p, J, f_c, f_d):
    e_tau = np.zeros(p.nv)
    fusion.torque_error(p.constants(), J, f_c, f_d, e_tau)
    return e_tau


def test_fusion_forms():
    rng = np.random.default_rng(0)
    J = rng.standard_normal((1, 3))
    e, de, f_c, f_d = rng.standard_normal(3), rng.standard_normal(3), np.array([2.0]), np.array([5.0])
    joint = FusionParams.make(3, 1, k_deq=1.1, k_eq=6.4, k_tau=4.1, force_integral="joint")
    scalar = FusionParams.make(3, 1, k_deq=1.1, k_eq=6.4, k_tau=4.1, force_integral="scalar")
    dj, ds = joint.create_data(), scalar.create_data()
    assert dj.I.shape == (3,) and ds.I.shape == (1,)
    fusion.integrate_force(joint.constants(), dj, J, f_c, f_d, 1.0)
    fusion.integrate_force(scalar.constants(), ds, J, f_c, f_d, 1.0)
    # with J fixed the two forms agree (docs/corrections.md#force-integral: configuration A)
    np.testing.assert_allclose(_deviation(joint, dj, e, de, J), _deviation(scalar, ds, e, de, J))
    np.testing.assert_allclose(_torque_error(joint, J, f_c, f_d), J.T @ (f_c - f_d))
    literal = FusionParams.make(3, 1, k_deq=1.1, k_eq=6.4, k_tau=4.1, contact_sign="literal")
    np.testing.assert_allclose(_torque_error(literal, J, f_c, f_d), J.T @ (-f_c - f_d))
    with pytest.raises(ScenarioError, match="k_eq"):
        FusionParams.make(3, 1, k_deq=1.1, k_eq=[1, 2], k_tau=4.1)


def test_modes_and_switches():
    assert MODES["corrected"].contact_sign == "physical" and MODES["paper"].contact_sign == "literal"
    sw = switches_for_mode("corrected", g_hat="projected")
    assert sw.g_hat == "projected" and sw.force_integral == "scalar"
    with pytest.raises(ScenarioError, match="unknown mode 'fast'"):
        switches_for_mode("fast")
    with pytest.raises(ScenarioError, match="switches are"):
        switches_for_mode("paper", contact="physical")


def test_nominal_model_scales_link_masses(paper_a):
    nom = nominal_model(paper_a.model, 0.2)
    masses = [nom.inertias[j].mass for j in range(1, nom.njoints)]
    np.testing.assert_allclose(masses, [1.2, 0.8])
    assert [paper_a.model.inertias[j].mass for j in (1, 2)] == [1.0, 1.0]  # the truth is untouched
