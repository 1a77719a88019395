"""The surface's handling (ftpf.control.contact): the stiffness it measures, the integral's
schedule and the normal damping on it (against plain references), both backends alike where
they act, and what they are for: on a soft, lightly damped surface the force loops of the ftc
mode and of the baseline stay stable, where without them they diverge or bounce; on the rigid
plant they change nothing; off the surface the integral does not wind up and the tool lands
softly, and neither the fault estimate nor the diagnosis takes that for a fault."""

from __future__ import annotations

import math

import numpy as np
import pytest

import ftpf
from ftpf.control.contact import ContactData, contact_constants, integral_scale, normal_damping, read_contact
from ftpf.scenario import with_overrides

from ..compiled.test_compiled import _assert_same, _both


def _reference_torque(J, Lam, v, rates):
    """-J^T Lam diag(rates) J v, written plainly."""
    return -J.T @ (Lam @ (np.asarray(rates) * (J @ v)))


@pytest.mark.parametrize("nv,k", [(2, 1), (4, 1), (6, 2)])
def test_the_damping_is_minus_J_T_Lam_b_J_v(nv, k):
    rng = np.random.default_rng(nv)
    J = rng.standard_normal((k, nv))
    A = rng.standard_normal((k, k))
    Lam = A @ A.T + k * np.eye(k)
    v, u0 = rng.standard_normal(nv), rng.standard_normal(nv)
    u = u0.copy()
    normal_damping(contact_constants(rate=300.0), ContactData.create(k), J, v, Lam, u)
    np.testing.assert_allclose(u - u0, _reference_torque(J, Lam, v, [300.0] * k), rtol=1e-12, atol=1e-12)
    off = u0.copy()  # rate 0: nothing
    normal_damping(contact_constants(), ContactData.create(k), J, v, Lam, off)
    np.testing.assert_array_equal(off, u0)
    flying = ContactData.create(k)  # off the surface: the flight rate
    flying.flight[:] = 1.0
    u = u0.copy()
    normal_damping(contact_constants(rate=300.0, flight_rate=700.0), flying, J, v, Lam, u)
    np.testing.assert_allclose(u - u0, _reference_torque(J, Lam, v, [700.0] * k), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("nv", [2, 5])
def test_the_schedules_follow_the_measured_contact_frequency(nv):
    """Held at a force f and a penetration delta, the estimate settles at k = f / delta, w^2 =
    k / Lam; the damping's rate at b / (1 + (w / w_s)^8) and the integral's share at
    min(1, w / w_i). A surface without penetration (rigid), or without force, gets no damping
    and the whole integral."""
    rng = np.random.default_rng(7)
    J, v = rng.standard_normal((1, nv)), rng.standard_normal(nv)
    Lam = np.array([[0.25]])
    b, corner, icorner = 500.0, 100.0, 240.0
    ws, wi = 2.0 * math.pi * corner, 2.0 * math.pi * icorner
    params = contact_constants(rate=b, corner=corner, integral_corner=icorner)

    def settled(f, delta):
        data, u = ContactData.create(1), np.zeros(nv)
        for _ in range(5000):  # 5 s of 1 kHz ticks: 60 time constants of the 2 Hz estimate
            u[:] = 0.0
            assert not read_contact(params, data, np.array([f]), np.array([10.0]), np.array([delta]), 1e-3)
            share = integral_scale(params, data, Lam)
            normal_damping(params, data, J, v, Lam, u)
        return data.rate[0], share, u

    for w in (0.2 * ws, ws, 2.0 * ws, 2.0 * wi):
        f = 10.0
        rate, share, u = settled(f, f / (Lam[0, 0] * w * w))
        assert rate == pytest.approx(b / (1.0 + (w / ws) ** 8), rel=1e-6)
        assert share == pytest.approx(min(1.0, w / wi), rel=1e-6)
        np.testing.assert_allclose(u, _reference_torque(J, Lam, v, [rate]), rtol=1e-9, atol=1e-12)
    for f, delta in ((10.0, 0.0), (10.0, -1e-4), (0.0, 1e-3)):  # rigid, outside, no force
        rate, share, _ = settled(f, delta)
        assert rate == 0.0 and share == 1.0


def test_a_row_is_off_the_surface_below_its_share_of_f_d():
    params, data = contact_constants(lost=0.2), ContactData.create(2)
    assert read_contact(params, data, np.array([1.9, 5.0]), np.array([10.0, 10.0]), np.zeros(2), 1e-3)
    assert list(data.flight) == [1.0, 0.0]
    assert not read_contact(params, data, np.array([2.1, -1.0]), np.array([10.0, 0.0]), np.zeros(2), 1e-3)
    assert not read_contact(contact_constants(), data, np.array([0.0]), np.array([10.0]), np.zeros(1), 1e-3)


SOFT = {"environment.contact": "compliant", "environment.stiffness": 1e3, "environment.damping_ratio": 0.1}
#: every controller's handling of a soft surface off: the ftc mode's integral schedule, the
#: corrected mode's damping, the baseline's schedule
OFF = {"controller.switches": (("integral_schedule", False), ("normal_damping", False)),
       "controller.baseline.integral_corner": 0.0}
#: the controllers and what each uses: ftc and the baseline the schedule, corrected the damping
CONTROLLERS = [{"controller.mode": "ftc"}, {"controller.kind": "baseline"}, {"controller.mode": "corrected"}]


@pytest.mark.parametrize("name", ["paper-b", "planar-4-wall"])
@pytest.mark.parametrize("controller", CONTROLLERS, ids=["ftc", "baseline", "corrected"])
def test_both_backends_handle_a_soft_surface_alike(name, controller):
    scenario = ftpf.load_scenario(name, {"simulation.duration": 0.5, "faults": [], **SOFT, **controller})
    python, compiled = _both(scenario)
    _assert_same(python, compiled)
    off = ftpf.simulate(with_overrides(scenario, OFF))
    n = min(len(off), len(compiled))
    assert not np.allclose(off.tau[:n], compiled.tau[:n], rtol=0, atol=1e-6)  # the handling acts


@pytest.mark.parametrize("name,controller,k", [
    ("paper-a", CONTROLLERS[0], 1e3), ("planar-4-wall", CONTROLLERS[0], 1e3),
    ("paper-a", CONTROLLERS[1], 1e3), ("planar-4-wall", CONTROLLERS[1], 1e3),
    ("paper-b", CONTROLLERS[2], 1e4), ("planar-4-wall", CONTROLLERS[2], 1e4)],
    ids=["ftc-paper-a", "ftc-planar-4-wall", "baseline-paper-a", "baseline-planar-4-wall", "corrected-paper-b",
         "corrected-planar-4-wall"])
def test_the_force_loop_holds_a_soft_lightly_damped_surface(name, controller, k):
    """1e3 N/m at damping ratio 0.1: the force integrals (200 /s in ftc mode, 50 /s in the
    baseline) are past what the surface's own damping (d / m = 13 /s on paper A) holds. Without
    the handling the run diverges, or bounces off the surface (the ftc mode's flight handling
    catches it); with it, it stays on the surface within 20 % of f_d. (The corrected mode holds
    1e3 N/m without; it is tested at 1e4.)"""
    scenario = ftpf.load_scenario(name, {"simulation.duration": 4.0, "faults": [], **SOFT, **controller,
                                         "environment.stiffness": k})

    def held(result):
        if not result.success:
            return False
        after = result.t >= 2.0
        over = np.max((result.f_c[after, 0] - result.f_d[after, 0]) / np.abs(result.f_d[after, 0]))
        landed = [e for e in result.contact["events"] if e[0] > 0.1 and e[1] == "separation"]
        return not landed and over < 0.2

    off = ftpf.simulate(with_overrides(scenario, OFF))
    assert not held(off), off.message
    on = ftpf.simulate(scenario)
    assert held(on), on.message


@pytest.mark.parametrize("name", ["paper-a", "planar-4-wall"])
@pytest.mark.parametrize("controller", CONTROLLERS, ids=["ftc", "baseline", "corrected"])
def test_on_the_rigid_plant_the_handling_changes_nothing(name, controller):
    """The rigid surface has no penetration, so it reads as infinitely stiff: the whole integral
    and no damping. The paper's plant runs as without the handling (the reproduction's numbers
    stand)."""
    scenario = ftpf.load_scenario(name, {"simulation.duration": 2.0, **controller})
    on = ftpf.simulate(scenario)
    off = ftpf.simulate(with_overrides(scenario, OFF))
    np.testing.assert_allclose(on.tau, off.tau, rtol=0, atol=1e-9)
    np.testing.assert_allclose(on.f_c, off.f_c, rtol=0, atol=1e-9)


RETRACT = {"environment.contact": "compliant", "environment.stiffness": 1e4, "environment.retract_at": 3.5,
           "environment.retract_depth": 0.01, "environment.retract_ramp": 0.02, "environment.retract_hold": 0.5,
           "environment.retract_back": 0.5, "simulation.duration": 6.0, "faults": []}


def _recontact(result, at):
    """(time in flight, the peak force after the loss over f_d) of a run whose surface left at ``at``."""
    t, f, fd = result.t, result.f_c[:, 0], result.f_d[0, 0]
    lost = t[(t >= at) & (f == 0.0)][0]
    back = t[(t > lost) & (f > 0.5 * fd)][0]
    return back - lost, float(np.max(f[t > lost]) / fd)


@pytest.mark.parametrize("name", ["paper-b", "planar-4-wall"])
@pytest.mark.parametrize("controller", [{"controller.mode": "ftc"}, {"controller.kind": "baseline"}],
                         ids=["ftc", "baseline"])
def test_off_the_surface_the_integral_does_not_wind_up_and_the_tool_lands_softly(name, controller):
    """The surface leaves at 0.5 m/s. With the flight handling the force integral decays in
    flight and the approach is damped: the tool lands within 2 f_d. Without it (the integral
    running, no approach damping) it lands harder."""
    scenario = ftpf.load_scenario(name, {**RETRACT, **controller})
    on = ftpf.simulate(scenario)
    assert on.success, on.message
    flight, peak = _recontact(on, 3.5)
    assert 0.0 < flight < 0.5 and peak <= 2.0
    off = ftpf.simulate(with_overrides(scenario, {"controller.switches": (("flight_hold", False),),
                                                  "controller.baseline.contact_lost": 0.0}))
    assert _recontact(off, 3.5)[1] > peak


def test_the_fault_estimate_and_the_diagnosis_do_not_take_the_lost_contact_for_a_fault():
    """Paper B, ftc: the surface leaves at 15 s and comes back; the actuator fault comes at 30 s.
    The diagnosis names that one fault alone, and the fault estimate stays below the model-error
    identifier's threshold around the loss."""
    scenario = ftpf.load_scenario("paper-b", {**RETRACT, "controller.mode": "ftc", "simulation.duration": 34.0,
                                              "environment.retract_at": 15.0, "faults": [
                                                  {"kind": "step", "joint": 0, "value": 5.0, "onset": 30.0}]})
    result = ftpf.simulate(scenario)
    window = (result.t > 14.0) & (result.t < 18.0)
    assert np.max(np.abs(result.fault_hat[window])) < scenario.controller.ftc.threshold
    diagnosis = ftpf.diagnose(result)
    assert [(f.joint, f.kind) for f in diagnosis.faults] == [(0, "constant")]
    assert diagnosis.faults[0].detected_at > 30.0
