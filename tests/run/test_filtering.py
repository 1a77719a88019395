"""The measurement filter (ftpf.run.filtering): coefficients, the step response on two robot
sizes, pass-through of unfiltered channels, both backends, and what it buys under noise."""

from __future__ import annotations

import math

import numpy as np
import pytest

import ftpf
from ftpf.analysis import metrics
from ftpf.errors import ScenarioError
from ftpf.run.build import build
from ftpf.run.filtering import FilterParams, coefficient
from ftpf.scenario import FilterSpec, with_overrides


def test_coefficient_and_bad_cutoffs():
    a = coefficient(50.0, 3, 1000.0, "v")
    np.testing.assert_allclose(a, 1.0 - math.exp(-2 * math.pi * 50.0 / 1000.0))
    assert np.all(coefficient(0.0, 2, 1000.0, "q") == 1.0)
    np.testing.assert_array_equal(coefficient([0.0, 10.0], 2, 1000.0, "q") == 1.0, [True, False])
    with pytest.raises(ScenarioError, match=r"filter.v has 2 values, expected 1 or 3"):
        coefficient([1.0, 2.0], 3, 1000.0, "v")
    with pytest.raises(ScenarioError, match=r"filter.f_c = -1.0: cutoffs are finite and >= 0 Hz"):
        coefficient(-1.0, 1, 1000.0, "f_c")


@pytest.mark.parametrize("name", ["paper-a", "panda-table-line"])
def test_step_response_and_pass_through(name):
    s = ftpf.load_scenario(name, overrides={"simulation.duration": 0.01})
    b = build(s)
    nv = b.robot.nv
    assert b.filter is None  # all cutoffs 0: no filter at all
    spec = FilterSpec(q=[0.0] * (nv - 1) + [30.0], v=20.0, f_c=0.0)
    f = FilterParams.from_spec(spec, b.robot.model, 1, 1000.0)
    d = f.create_data()
    q0 = b.q0.copy()
    f.step(d, q0, np.zeros(nv), np.zeros(1))  # y_0 = x_0
    q1 = q0 + 0.1
    a_v = 1.0 - math.exp(-2 * math.pi * 20.0 / 1000.0)
    for k in range(1, 6):
        q, v, fc = f.step(d, q1, np.ones(nv), np.array([3.0]))
        np.testing.assert_allclose(v, 1.0 - (1.0 - a_v) ** k, rtol=1e-12)
    np.testing.assert_array_equal(q[:-1], q1[:-1])  # unfiltered joints pass exactly
    assert q0[-1] < q[-1] < q1[-1] and fc[0] == 3.0


def test_both_backends_filter_alike():
    s = ftpf.load_scenario("paper-b", overrides={"simulation.duration": 0.5, "noise.v": 1e-3, "noise.q": 1e-4,
                                                 "filter.v": 40.0, "filter.q": [80.0, 0.0], "filter.f_c": 100.0})
    py = ftpf.simulate(with_overrides(s, {"simulation.backend": "python"}))
    nb = ftpf.simulate(with_overrides(s, {"simulation.backend": "compiled"}))
    assert py.success and nb.success
    for name in ("q", "v", "tau", "f_c", "fault_hat", "W_K"):
        np.testing.assert_allclose(getattr(nb, name), getattr(py, name), rtol=0, atol=1e-9)


def test_filter_lowers_the_adp_force_error_under_noise():
    """Measured (20 s, seed 1): RMS force error 0.53 unfiltered, 0.16 with v at 20 Hz and q at
    100 Hz; the bound asks for at least a halving."""
    s = ftpf.load_scenario("paper-a", overrides={"simulation.duration": 20.0, "noise.v": 1e-3, "noise.q": 1e-4,
                                                 "simulation.seed": 1})
    raw = ftpf.simulate(s)
    filtered = ftpf.simulate(with_overrides(s, {"filter.v": 20.0, "filter.q": 100.0}))
    assert raw.success and filtered.success
    e_raw = float(np.max(metrics.rms_force_error(raw, 2.0)))
    e_filt = float(np.max(metrics.rms_force_error(filtered, 2.0)))
    assert e_filt < 0.5 * e_raw
    assert np.max(metrics.max_joint_error(filtered, 2.0)) < 0.05
