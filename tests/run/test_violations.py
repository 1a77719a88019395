"""Physical validity of a run (ftpf.run.violations): joint limits and tensile contact, on both
backends and more than one robot size."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import ftpf
from ftpf.errors import ScenarioError
from ftpf.run import violations as validity
from ftpf.run.build import build
from ftpf.scenario import with_overrides


@pytest.mark.parametrize("n", [2, 7])
def test_joint_limit_violation_finds_the_first_tick_and_skips_unbounded_joints(n):
    t = np.arange(50) * 1e-3
    q = np.zeros((50, n))
    lower, upper = np.full(n, -1.0), np.full(n, 1.0)
    lower[0], upper[0] = -np.inf, 1.8e308  # joint 0 unbounded
    assert validity.joint_limit_violation(t, q, lower, upper) is None
    q[:, 0] = 5.0  # unbounded: no violation
    assert validity.joint_limit_violation(t, q, lower, upper) is None
    q[20:25, n - 1] = -1.5
    i, first, summary = validity.joint_limit_violation(t, q, lower, upper)
    assert i == 20 and f"joint {n - 1}" in first and "q = -1.5" in first
    assert "t = 0.02 s" in summary and "5 ticks" in summary


def test_tensile_contact_finds_the_first_and_last_tick():
    t = np.arange(10) * 0.5
    f = np.full((10, 1), 5.0)
    assert validity.tensile_contact(t, f) is None
    f[0, 0] = -3.0  # tick 0: under zero torque, not checked
    assert validity.tensile_contact(t, f) is None
    f[3, 0], f[6, 0], f[9, 0] = -1.0, -2.5, np.nan
    i, first, summary = validity.tensile_contact(t, f)
    assert i == 3 and "f_c = -1 < 0" in first
    assert "2 ticks between t = 1.5 s and 3 s" in summary and "min f_c = -2.5" in summary


@pytest.fixture(scope="module")
def planar_3_start():
    """The ADP law's start on planar-3-wall pulls on the wall for a few ticks (f_c < 0)."""
    return ftpf.load_scenario("planar-3-wall", overrides={"simulation.duration": 0.1})


@pytest.mark.parametrize("backend", ["python", "compiled"])
def test_tensile_contact_is_noted_by_default(planar_3_start, backend):
    r = ftpf.simulate(with_overrides(planar_3_start, {"simulation.backend": backend}))
    assert r.success and r.message.startswith("completed 0.1 s; the contact was tensile")
    assert np.nanmin(r.f_c) < 0 and len(r) == 101


def test_tensile_contact_stop_ends_the_run_at_the_first_tick(planar_3_start):
    noted = ftpf.simulate(planar_3_start)
    stopped = ftpf.simulate(with_overrides(planar_3_start, {"simulation.tensile_contact": "stop"}))
    first = int(np.argmax(noted.f_c[:, 0] < 0))
    assert not stopped.success and len(stopped) == first + 1
    assert stopped.message.startswith(f"stopped at t = {noted.t[first]:.4f} s: the contact became tensile")
    np.testing.assert_array_equal(stopped.q, noted.q[:first + 1])
    ignored = ftpf.simulate(with_overrides(planar_3_start, {"simulation.tensile_contact": "ignore"}))
    assert ignored.success and ignored.message == "completed 0.1 s"


def test_joint_limits_on_panda():
    s = ftpf.load_scenario("panda-table-line", overrides={"simulation.duration": 0.05})
    b = build(s)
    r = ftpf.simulate(s)
    assert r.success and "position limits" not in r.message
    upper = b.robot.model.upperPositionLimit
    q = r.q.copy()
    q[30:, 3] = upper[3] + 0.1
    bad = dataclasses.replace(r, q=q, message="completed 0.05 s")
    spec = dataclasses.replace(s.simulation, tensile_contact="ignore")
    noted = validity.apply(bad, spec, b.robot.model)
    assert noted.success and noted.message.startswith("completed 0.05 s; joint 3 left its position limits")
    assert "t = 0.03 s; 21 ticks out" in noted.message
    stop = dataclasses.replace(spec, joint_limits="stop")
    stopped = validity.apply(bad, stop, b.robot.model)
    assert not stopped.success and len(stopped) == 31 and stopped.message.startswith("stopped at t = 0.0300 s")


def test_unknown_policy_is_a_clear_error(planar_3_start):
    with pytest.raises(ScenarioError, match=r"simulation.joint_limits = 'warn'.*note"):
        ftpf.simulate(with_overrides(planar_3_start, {"simulation.joint_limits": "warn"}))


@pytest.mark.parametrize("n", [2, 7])
def test_effort_violation_and_the_models_limits(n):
    t = np.arange(20) * 1e-3
    tau = np.zeros((20, n))
    limit = np.full(n, 10.0)
    limit[0] = np.inf
    tau[:, 0] = 1e3  # no limit on joint 0
    assert validity.effort_violation(t, tau, limit) is None
    tau[5:8, n - 1] = -12.0
    i, first, summary = validity.effort_violation(t, tau, limit)
    assert i == 5 and f"joint {n - 1} exceeded its effort limit 10 N·m (u = -12)" in first and "3 ticks" in summary
    assert "was saturated at" in validity.effort_violation(t, tau, limit, saturated=True)[1]
    model = ftpf.Robot.from_example("panda").model.copy()
    model.effortLimit[:2] = [0.0, 1e20]  # no limit given
    lim = validity.effort_limit(model)
    assert np.isinf(lim[:2]).all() and lim[2] == 87.0


def test_effort_limits_note_stop_and_saturate_on_both_backends():
    """Panda's ADP start commands -118.7 N·m on joint 0 (limit 87) at t = 0."""
    s = ftpf.load_scenario("panda-table-line", overrides={"simulation.duration": 0.3})
    noted = ftpf.simulate(s)
    assert noted.success and "joint 0 exceeded its effort limit 87 N·m" in noted.message
    stopped = ftpf.simulate(with_overrides(s, {"simulation.effort_limits": "stop"}))
    assert not stopped.success and len(stopped) == 1 and stopped.message.startswith("stopped at t = 0.0000 s")
    runs = [ftpf.simulate(with_overrides(s, {"simulation.effort_limits": "saturate", "simulation.backend": b}))
            for b in ("python", "compiled")]
    assert [r.timing["backend"] for r in runs] == ["python", "compiled"]
    for r in runs:
        assert r.success and "joint 0 was saturated at its effort limit 87 N·m" in r.message
    for name in ("q", "v", "tau", "f_c", "fault", "fault_hat"):
        np.testing.assert_allclose(runs[1].__dict__[name], runs[0].__dict__[name], rtol=0, atol=1e-9)
    assert not np.allclose(runs[0].f_c, noted.f_c)  # the plant did see the clipped torque


def test_saturation_applies_before_the_fault():
    """Loss of effectiveness acts on the delivered torque: F_a = kappa * sat(u)."""
    s = ftpf.load_scenario("panda-table-line", overrides={
        "simulation.duration": 0.05, "simulation.effort_limits": "saturate", "simulation.backend": "python",
        "faults": [{"kind": "loss_of_effectiveness", "joint": 0, "kappa": 0.5, "onset": 0.0}]})
    r = ftpf.simulate(s)
    assert abs(r.tau[0, 0]) > 87.0 and abs(r.fault[0, 0]) == pytest.approx(0.5 * 87.0)


@pytest.mark.parametrize("backend", ["python", "compiled"])
@pytest.mark.parametrize("name, every", [("paper-a", 10), ("planar-3-wall", 50)])
def test_a_violation_between_two_logged_samples_is_seen(name, every, backend):
    """With simulation.log_every = N the checks see every tick, not only the logged ones: the
    tensile ticks at the start of these runs fall between logged samples, and the decimated run
    notes them as the full run does, and stops at the first one's own tick."""
    s = ftpf.load_scenario(name, overrides={"simulation.duration": 0.1, "simulation.backend": backend})
    full = ftpf.simulate(s)
    first = int(np.argmax(full.f_c[:, 0] < 0))
    assert first > 0 and first % every != 0
    decimated = ftpf.simulate(with_overrides(s, {"simulation.log_every": every}))
    assert decimated.success and (decimated.f_c[:, 0] >= 0).all()  # no logged sample shows it
    summary = full.message.split("; ", 1)[1]
    assert summary.startswith("the contact was tensile") and summary in decimated.message
    assert f"logged one tick in {every}; the checks saw every tick" in decimated.message
    stopped = ftpf.simulate(with_overrides(s, {"simulation.log_every": every, "simulation.tensile_contact": "stop"}))
    assert not stopped.success
    assert stopped.message.startswith(f"stopped at t = {full.t[first]:.4f} s: the contact became tensile")
    assert len(stopped) == -(-first // every) + 1  # the stop tick's row is the last
    assert stopped.t[-1] == pytest.approx(full.t[first]) and stopped.f_c[-1, 0] == full.f_c[first, 0] < 0
    np.testing.assert_array_equal(stopped.q[:-1], full.q[:first:every])
