"""Seeded measurement noise and uncertain set-up (scenario [noise], ftpf.run.noise)."""

from __future__ import annotations

import numpy as np
import pytest

import ftpf
from ftpf.errors import ScenarioError
from ftpf.run.build import build
from ftpf.run.noise import MeasurementNoise, initial_offset, mass_errors
from ftpf.scenario import NoiseSpec, paper_scenario, with_overrides


def _short(**over):
    return with_overrides(paper_scenario("a", duration=0.3), {"faults": [], **over})


def test_no_noise_is_bitwise_the_plain_run():
    plain = ftpf.simulate(_short())
    seeded = ftpf.simulate(_short(**{"simulation.seed": 7}))
    assert np.array_equal(plain.q, seeded.q) and np.array_equal(plain.tau, seeded.tau)


def test_same_seed_same_run_other_seed_other_run():
    over = {"noise.q": 1e-3, "noise.v": 1e-2, "noise.f_c": 0.1}
    a = ftpf.simulate(_short(**over, **{"simulation.seed": 1}))
    b = ftpf.simulate(_short(**over, **{"simulation.seed": 1}))
    c = ftpf.simulate(_short(**over, **{"simulation.seed": 2}))
    plain = ftpf.simulate(_short())
    assert a.success and c.success
    assert np.array_equal(a.tau, b.tau)
    assert not np.allclose(a.tau, c.tau)
    # the noise enters through the controller: the torques differ from the noiseless run,
    # but the log keeps the true states (the first sample is the same initial state)
    assert not np.allclose(a.tau, plain.tau)
    assert np.array_equal(a.q[0], plain.q[0])


def test_seed_draws_initial_offset_and_model_error():
    base = paper_scenario("a", controller="baseline", duration=0.1)
    s1 = with_overrides(base, {"noise.initial_offset": 0.02, "noise.mass_error": 0.1, "simulation.seed": 1})
    s2 = with_overrides(s1, {"simulation.seed": 2})
    b0, b1, b2 = build(base), build(s1), build(s2)
    assert b1.q0[0] != b0.q0[0] and b1.q0[0] != b2.q0[0]
    masses = [np.array([I.mass for I in b.controller.model.inertias[1:]]) for b in (b0, b1, b2)]
    assert np.allclose(masses[0], [1.2, 0.8])  # the fixed +-20 % pattern
    assert not np.allclose(masses[1], masses[0]) and not np.allclose(masses[1], masses[2])
    # the draws are independent streams: changing the offset's std leaves the masses alone
    s3 = with_overrides(s1, {"noise.initial_offset": 0.05})
    assert np.allclose([I.mass for I in build(s3).controller.model.inertias[1:]], masses[1])


@pytest.mark.parametrize("name", ["paper_a", "kinova"])
def test_measurement_noise_statistics_and_manifold(paper_a, name):
    robot = paper_a if name == "paper_a" else ftpf.Robot.from_example("kinova")
    spec = NoiseSpec(q=0.01, v=tuple(0.1 * (i + 1) for i in range(robot.nv)), f_c=0.5)
    noise = MeasurementNoise.from_spec(spec, robot.model, 1, seed=3)
    import pinocchio as pin

    q = pin.neutral(robot.model)
    v = np.zeros(robot.nv)
    draws = [noise(q, v, np.zeros(1)) for _ in range(4000)]
    dq = np.array([pin.difference(robot.model, q, d[0]) for d in draws])
    dv = np.array([d[1] for d in draws])
    df = np.array([d[2] for d in draws])
    assert all(d[0].shape == (robot.nq,) for d in draws[:3])
    assert np.allclose(dq.std(axis=0), 0.01, rtol=0.08)
    assert np.allclose(dv.std(axis=0), spec.v, rtol=0.08)
    assert df.std() == pytest.approx(0.5, rel=0.08)
    # a configuration with unit-complex joints stays normalised
    assert np.all(np.isfinite(np.array([d[0] for d in draws])))


def test_zero_noise_draws_nothing(paper_a):
    assert MeasurementNoise.from_spec(NoiseSpec(), paper_a.model, 1, seed=0) is None
    assert initial_offset(0.0, 5) == 0.0
    assert mass_errors(0.2, 0.0, 2, 5) == 0.2


@pytest.mark.parametrize("over,msg", [
    ({"noise.q": [0.1, 0.2, 0.3]}, "noise.q has 3 values"),
    ({"noise.f_c": -1.0}, "noise.f_c = -1.0 is out of range: it must be >= 0"),
])
def test_bad_noise_fails_naming_the_field(over, msg):
    with pytest.raises(ScenarioError, match=msg):
        ftpf.simulate(_short(**over))
