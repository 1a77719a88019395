"""Physical validity of a run (ftpf.validity): joint limits and tensile contact, on both
backends and more than one robot size."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import ftpf
from ftpf import validity
from ftpf.errors import ScenarioError
from ftpf.scenario import build, with_overrides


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
    assert r.success and "limits" not in r.message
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
