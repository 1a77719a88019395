"""The force sensor of ftpf.run.sensor (scenario [sensor]): its law against a plain reference,
the same reading on both backends, on two robot sizes, and the reading reaching the controller."""

from __future__ import annotations

import numpy as np
import pytest

import ftpf
from ftpf.run.sensor import SensorParams, sense
from ftpf.scenario import SensorSpec, with_overrides


def _reference(f, t, a, bias, drift, delay):
    """The reading of the module docstring, written plainly: low-pass, offset, delay."""
    y = np.empty_like(f)
    for i in range(len(f)):
        y[i] = f[i] if i == 0 else y[i - 1] + a * (f[i] - y[i - 1])
    s = y + bias + drift * t[:, None]
    return np.array([s[max(i - delay, 0)] for i in range(len(f))])


@pytest.mark.parametrize("k", [1, 3])
@pytest.mark.parametrize("delay", [0, 1, 4])
def test_the_reading_is_the_low_pass_offset_and_delay_of_the_force(k, delay):
    rng = np.random.default_rng(k + delay)
    f, t = rng.normal(size=(50, k)), np.arange(50) * 1e-3
    a, bias, drift = rng.uniform(0.1, 1.0, k), rng.normal(size=k), rng.normal(size=k)
    y, line, out = np.zeros(k), np.zeros((delay + 1, k)), np.zeros(k)
    got = np.empty_like(f)
    for i in range(len(f)):
        sense(i, t[i], f[i], a, bias, drift, y, line, out)
        got[i] = out
    np.testing.assert_allclose(got, _reference(f, t, a, bias, drift, delay), rtol=0, atol=1e-13)


def test_an_ideal_sensor_is_not_evaluated():
    assert SensorParams.from_spec(SensorSpec(), 1, 1000.0) is None
    assert SensorParams.from_spec(SensorSpec(delay=1), 1, 1000.0) is not None
    p = SensorParams.from_spec(SensorSpec(bandwidth=100.0), 1, 1000.0)
    assert p.a[0] == pytest.approx(1.0 - np.exp(-2.0 * np.pi * 100.0 / 1000.0))


#: a sensor the corrected mode's force loop survives on paper A (a delay of 2 ticks, or 1 tick
#: with no bandwidth limit, makes it diverge or oscillate within 0.2 s: docs/contact.md)
SENSOR = {"sensor.bias": 0.3, "sensor.drift": 0.05, "sensor.delay": 1, "sensor.bandwidth": 200.0}


@pytest.mark.parametrize("name", ["paper-a", "planar-4-wall"])
def test_both_backends_read_the_sensor_alike(name):
    s = ftpf.load_scenario(name, {"simulation.duration": 0.3, "noise.f_c": 0.01, **SENSOR})
    runs = [ftpf.simulate(with_overrides(s, {"simulation.backend": b})) for b in ("python", "compiled")]
    assert [r.timing["backend"] for r in runs] == ["python", "compiled"] and all(r.success for r in runs)
    for field in ("q", "v", "tau", "f_c"):
        np.testing.assert_allclose(runs[1].__dict__[field], runs[0].__dict__[field], rtol=0, atol=1e-9)
    ideal = ftpf.simulate(with_overrides(s, {k: 0 for k in SENSOR}))
    assert not np.allclose(ideal.tau, runs[0].tau)  # the controller did get the sensor's reading


@pytest.mark.parametrize("name", ["paper-a", "planar-4-wall"])
def test_a_biased_sensor_moves_the_true_force_by_the_bias(name):
    """The force loop drives the reading to f_d, so a sensor that reads b too much leaves the
    true contact force b below f_d (the logged f_c is the true force)."""
    s = ftpf.load_scenario(name, {"simulation.duration": 6.0, "faults": [], "controller.mode": "corrected"})
    bias = 0.5
    ideal, biased = ftpf.simulate(s), ftpf.simulate(with_overrides(s, {"sensor.bias": bias}))
    late = ideal.t > 4.0
    shift = np.mean(biased.f_c[late] - ideal.f_c[late])
    assert shift == pytest.approx(-bias, abs=0.1 * bias)
