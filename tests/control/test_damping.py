"""The normal damping (ftpf.control.damping): its torque against a plain reference, its
schedule on the measured stiffness (all of it on a soft surface, none on a rigid one), both
backends alike where it acts, and what it is for: the force loops of the ftc mode and of the
baseline stay stable on a soft, lightly damped surface, where without it they diverge; on the
rigid plant it changes nothing."""

from __future__ import annotations

import math

import numpy as np
import pytest

import ftpf
from ftpf.control.damping import DampingData, damping_constants, normal_damping
from ftpf.scenario import with_overrides

from ..compiled.test_compiled import _assert_same, _both


def _reference_torque(J, Lam, v, rates):
    """-J^T Lam diag(rates) J v, written plainly."""
    return -J.T @ (Lam @ (np.asarray(rates) * (J @ v)))


@pytest.mark.parametrize("nv,k", [(2, 1), (4, 1), (6, 2)])
def test_the_torque_is_minus_J_T_Lam_b_J_v(nv, k):
    rng = np.random.default_rng(nv)
    J = rng.standard_normal((k, nv))
    A = rng.standard_normal((k, k))
    Lam = A @ A.T + k * np.eye(k)
    v, u0 = rng.standard_normal(nv), rng.standard_normal(nv)
    u = u0.copy()
    normal_damping(damping_constants(300.0, 0.0), DampingData.create(k), J, v, np.zeros(k), np.zeros(k), Lam, u,
                   1e-3)
    np.testing.assert_allclose(u - u0, _reference_torque(J, Lam, v, [300.0] * k), rtol=1e-12, atol=1e-12)
    off = u0.copy()  # rate 0: nothing
    normal_damping(damping_constants(0.0, 0.0), DampingData.create(k), J, v, np.zeros(k), np.zeros(k), Lam, off, 1e-3)
    np.testing.assert_array_equal(off, u0)


@pytest.mark.parametrize("nv", [2, 5])
def test_the_rate_follows_the_measured_contact_frequency(nv):
    """Held at a force f and a penetration delta, the estimate settles at k = f / delta, and the
    rate at b / (1 + (w / w_s)^8) with w^2 = k / Lam: all of b on a surface well below the
    corner, none on a stiff one, none without penetration (a rigid surface) or without force."""
    rng = np.random.default_rng(7)
    J, v = rng.standard_normal((1, nv)), rng.standard_normal(nv)
    Lam = np.array([[0.25]])
    b, corner = 500.0, 100.0
    ws = 2.0 * math.pi * corner

    def settled(f, delta):
        data, u = DampingData.create(1), np.zeros(nv)
        for _ in range(5000):  # 5 s of 1 kHz ticks: 60 time constants of the 2 Hz estimate
            u[:] = 0.0
            normal_damping(damping_constants(b, corner), data, J, v, np.array([delta]), np.array([f]), Lam, u, 1e-3)
        return data.rate[0], u

    for w in (0.2 * ws, ws, 2.0 * ws):
        f = 10.0
        delta = f / (Lam[0, 0] * w * w)
        rate, u = settled(f, delta)
        assert rate == pytest.approx(b / (1.0 + (w / ws) ** 8), rel=1e-6)
        np.testing.assert_allclose(u, _reference_torque(J, Lam, v, [rate]), rtol=1e-9, atol=1e-12)
    assert settled(10.0, 10.0 / (Lam[0, 0] * (0.1 * ws) ** 2))[0] == pytest.approx(b, rel=1e-6)  # soft: all of b
    assert settled(10.0, 0.0)[0] == 0.0      # no penetration: rigid
    assert settled(10.0, -1e-4)[0] == 0.0    # the tool outside the rigid surface
    assert settled(0.0, 1e-3)[0] == 0.0      # no force: in flight


SOFT = {"environment.contact": "compliant", "environment.stiffness": 1e3, "environment.damping_ratio": 0.1}


@pytest.mark.parametrize("name", ["paper-b", "planar-4-wall"])
@pytest.mark.parametrize("controller", [{"controller.mode": "ftc"}, {"controller.kind": "baseline"}],
                         ids=["ftc", "baseline"])
def test_both_backends_damp_alike(name, controller):
    scenario = ftpf.load_scenario(name, {"simulation.duration": 0.5, "faults": [], **SOFT, **controller})
    python, compiled = _both(scenario)
    _assert_same(python, compiled)
    off = ftpf.simulate(with_overrides(scenario, {"controller.adp.normal_damping": 0.0,
                                                  "controller.baseline.normal_damping": 0.0}))
    n = min(len(off), len(compiled))
    assert not np.allclose(off.tau[:n], compiled.tau[:n], rtol=0, atol=1e-6)  # the damping acts


@pytest.mark.parametrize("name", ["paper-a", "planar-4-wall"])
@pytest.mark.parametrize("controller", [{"controller.mode": "ftc"}, {"controller.kind": "baseline"}],
                         ids=["ftc", "baseline"])
def test_the_force_loop_holds_a_soft_lightly_damped_surface(name, controller):
    """1e3 N/m at damping ratio 0.1: the force integrals (200 /s in ftc mode, 50 /s in the
    baseline) are past what the surface's own damping (d / m = 13 /s on paper A) holds. Without
    the damping the run diverges within 2 s; with it, it completes within 20 % of f_d."""
    scenario = ftpf.load_scenario(name, {"simulation.duration": 4.0, "faults": [], **SOFT, **controller})
    off = ftpf.simulate(with_overrides(scenario, {"controller.adp.normal_damping": 0.0,
                                                  "controller.baseline.normal_damping": 0.0}))
    assert not off.success and off.t[-1] < 2.0, off.message
    on = ftpf.simulate(scenario)
    assert on.success, on.message
    after = on.t >= 2.0
    over = np.max((on.f_c[after, 0] - on.f_d[after, 0]) / np.abs(on.f_d[after, 0]))
    assert over < 0.2


@pytest.mark.parametrize("name", ["paper-a", "planar-4-wall"])
def test_on_the_rigid_plant_the_damping_changes_nothing(name):
    """The rigid surface has no penetration, so the schedule gives no rate: the paper's plant
    runs as it did without the term (the reproduction's numbers stand)."""
    scenario = ftpf.load_scenario(name, {"simulation.duration": 2.0, "controller.mode": "ftc"})
    on = ftpf.simulate(scenario)
    off = ftpf.simulate(with_overrides(scenario, {"controller.adp.normal_damping": 0.0}))
    np.testing.assert_allclose(on.tau, off.tau, rtol=0, atol=1e-9)
    np.testing.assert_allclose(on.f_c, off.f_c, rtol=0, atol=1e-9)
