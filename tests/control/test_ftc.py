"""The ftc mode of the ADP controller on the closed loop: the critic's fixed point, the
model-error identifier, the isolation of the fault from the model error, every switch, and
the fair protocol (every controller on the same nominal model unless told otherwise)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from ftpf.analysis import metrics
from ftpf.closed_loop import simulate
from ftpf.control.adp import MODES
from ftpf.errors import ScenarioError
from ftpf.run.build import build
from ftpf.scenario import load_scenario


def _run(name, **overrides):
    return simulate(load_scenario(name, {"controller.mode": "ftc", **overrides}))


def _short_b(**overrides):
    """Configuration B, 4 s, the 5 N·m step from 3 s, detection armed from 2 s."""
    return {"simulation.duration": 4.0, "controller.ftc.t_warmup": 2.0,
            "faults": [{"kind": "step", "joint": 0, "value": 5.0, "onset": 3.0}], **overrides}


def test_critic_reaches_its_fixed_point_from_the_paper_weights():
    """With the feedback cost the HJB residual vanishes at P(W*) = 2 sqrt(Q R) / k_deq I
    (g_hat = 1): from the paper's W0 = [20, 25, 30] B's critic ends there."""
    s = load_scenario("paper-b", {"controller.mode": "ftc", "simulation.duration": 20.0})
    r = simulate(s)
    assert r.success, r.message
    f, k_deq = s.controller.ftc, s.controller.adp.k_deq
    w_star = np.sqrt(f.Q * f.R) / k_deq  # W_ii = P_ii / 2, W_ij = 0
    assert s.controller.adp.W0 == (20.0, 25.0, 30.0)  # the run starts from the paper's weights
    np.testing.assert_allclose(r.W_K[-1], [w_star, 0.0, w_star], rtol=0, atol=1e-2 * w_star)
    # and from far away: it is a fixed point, not where the run happens to stop
    assert np.max(np.abs(r.W_K[100] - [w_star, 0.0, w_star])) > 0.5 * w_star


@pytest.mark.parametrize("config", ["paper-a", "paper-b"])
def test_identifier_learns_the_model_error_before_the_fault(config):
    """The nominal model's links are x1.2 and x0.8 the plant's: the fitted scales approach
    1 / 1.2 and 1 / 0.8 before the fault, and the error shrinks as the fit goes on."""
    truth = np.array([1 / 1.2, 1 / 0.8])
    early = _run(config, **{"simulation.duration": 1.0}).identified
    late = _run(config, **{"simulation.duration": 29.0}).identified
    err_early = np.max(np.abs(np.array(early["model_scale"]) - truth))
    err_late = np.max(np.abs(np.array(late["model_scale"]) - truth))
    assert late["fault_detected_at"] is None  # no fault before 30 s, no detection
    assert err_late < 2e-3, late
    assert err_late < 0.5 * err_early, (early, late)


@pytest.mark.parametrize("config", ["paper-a", "paper-b"])
def test_fault_estimate_separates_from_the_model_error(config):
    """On the nominal model the observer's raw estimate holds fault + model error (the ftc
    mode without the identifier); the ftc estimate F_hat - H[Y] delta is the fault, as close
    to the exact-model run's estimate as the fit allows."""
    ftc = _run(config)
    exact = _run(config, **{"controller.model": "exact"})
    raw = _run(config, **{"controller.switches.model_error": "none", "controller.switches.motion_ff": "nominal"})
    assert ftc.success and exact.success and raw.success
    post = ftc.t >= 31.0
    j = metrics.faulty_joints(ftc)

    def rms(a, b):
        return float(np.sqrt(np.mean((a[post][:, j] - b[post][:, j]) ** 2)))

    assert ftc.identified["fault_detected_at"] is not None and 30.0 <= ftc.identified["fault_detected_at"] < 30.2
    assert rms(ftc.fault_hat, exact.fault_hat) < 0.02
    assert rms(ftc.fault_hat, exact.fault_hat) < 0.2 * rms(raw.fault_hat, exact.fault_hat)
    assert all(metrics.fault_lock_time(ftc, jj, tol=0.5) <= 0.2 for jj in j)


def test_a_fault_below_the_threshold_is_not_detected():
    """0.1 N·m is below the 0.25 N·m threshold: never detected; the fit keeps running (the
    documented case of ftpf.control.regressor)."""
    r = simulate(load_scenario("paper-b", {"controller.mode": "ftc", **_short_b(
        faults=[{"kind": "step", "joint": 0, "value": 0.1, "onset": 3.0}])}))
    assert r.success and r.identified["fault_detected_at"] is None


FTC = MODES["ftc"]
#: every switch of the ftc mode set back alone (model_error with the nominal feedforward,
#: which the learned one needs)
SWITCHES = [{"motion_ff": "nominal"}, {"motion_ff": "none"}, {"contact_ff": False}, {"fault_ff": False},
            {"fresh_force": False}, {"critic_cost": "paper"}, {"feedback_projection": False},
            {"observer_velocity": True}, {"g_hat": "frozen"}, {"motion_ff": "nominal", "model_error": "none"}]


def test_each_switch_changes_the_run():
    base = simulate(load_scenario("paper-b", {"controller.mode": "ftc", **_short_b()}))
    assert base.success
    for change in SWITCHES:
        replace(FTC, **change)  # a valid combination
        r = simulate(load_scenario("paper-b", {"controller.mode": "ftc", **_short_b(
            **{f"controller.switches.{k}": v for k, v in change.items()})}))
        assert r.success, (change, r.message)
        assert len(r) == len(base)
        assert not (np.array_equal(r.tau, base.tau) and np.array_equal(r.fault_hat, base.fault_hat)), change


@pytest.mark.parametrize("name", ["paper-a", "planar-3-wall"])
@pytest.mark.parametrize("kind,mode", [("adp", "paper"), ("adp", "corrected"), ("adp", "ftc"), ("baseline", "corrected")])
def test_fair_protocol_is_the_default(name, kind, mode):
    """Every controller gets the nominal model (masses off by +-20 %), never the plant's
    exact model unless controller.model = "exact" says so."""
    def masses(model):
        return np.array([i.mass for i in model.inertias[1:]])

    built = build(load_scenario(name, {"controller.kind": kind, "controller.mode": mode}))
    plant, ctrl = masses(built.robot.model), masses(built.controller.model)
    assert not np.allclose(ctrl, plant), "a controller was handed the plant's exact model"
    np.testing.assert_allclose(ctrl / plant, [1.2 if i % 2 == 0 else 0.8 for i in range(len(plant))])
    exact = build(load_scenario(name, {"controller.kind": kind, "controller.mode": mode, "controller.model": "exact"}))
    np.testing.assert_array_equal(masses(exact.controller.model), masses(exact.robot.model))


def test_exact_model_and_a_random_model_error_conflict():
    with pytest.raises(ScenarioError, match="nominal"):
        build(load_scenario("paper-a", {"controller.model": "exact", "noise.mass_error": 0.05}))
    with pytest.raises(ScenarioError, match="controller.model"):
        build(load_scenario("paper-a", {"controller.model": "perfect"}))


def test_learned_feedforward_needs_the_identifier():
    with pytest.raises(ScenarioError, match="learned"):
        build(load_scenario("paper-a", {"controller.mode": "ftc", "controller.switches.model_error": "none"}))


@pytest.mark.parametrize("config", ["paper-a", "paper-b"])
def test_ftc_meets_the_paper_claims_and_beats_the_baseline(config):
    """The targets of the mode (60 s, fault at 30 s, 1 kHz, 1 kg links, the fair protocol):
    after the fault max |e_q| <= 2e-3 rad and max |f_c - f_d| <= 2e-3, the fault estimate
    within 0.5 N·m of the fault within 1 s of the onset and staying there, and both errors
    below the baseline's."""
    ftc = _run(config)
    base = simulate(load_scenario(config, {"controller.kind": "baseline"}))
    assert ftc.success and base.success
    post = metrics.fault_onset(ftc) + metrics.POST_FAULT_DELAY
    eq, ef = metrics.max_joint_error(ftc, post).max(), metrics.max_force_error(ftc, post).max()
    assert eq <= 2e-3 and ef <= 2e-3, (eq, ef)
    assert eq < metrics.max_joint_error(base, post).max()
    assert ef < metrics.max_force_error(base, post).max()
    for j in metrics.faulty_joints(ftc):
        assert metrics.fault_lock_time(ftc, j, tol=0.5) <= 1.0


def test_switch_overrides_by_dotted_key():
    """The documented --set controller.switches.<name>=<value> form (it failed with
    "'switches' is not a table" while no switch was set)."""
    from ftpf.scenario import parse_override, with_overrides

    s = load_scenario("paper-b")
    s = with_overrides(s, dict([parse_override("controller.switches.contact_sign=literal")]))
    s = with_overrides(s, dict([parse_override("controller.switches.fault_ff=true")]))
    assert dict(s.controller.switches) == {"contact_sign": "literal", "fault_ff": True}
    with pytest.raises(ScenarioError, match="switches are"):
        build(with_overrides(s, {"controller.switches.no_such_switch": 1}))
